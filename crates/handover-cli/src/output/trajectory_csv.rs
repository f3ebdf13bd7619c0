//! `trajectory.csv`: one row per recorded instant (every simulation.record_interval). Column
//! names are snake_case words followed by the unit in brackets; finger numbers are the paper's
//! (1, 2 the giver's, 3, 4 the receiver's), `joint_angle_i_j` is finger i's joint j. A quantity
//! that does not exist at an instant (a force angle of a separated contact, a mass estimate of a
//! hand whose estimator is not running, the set points of a hand that is not grasping) is an
//! empty field; no field is ever NaN.

use super::{float_field, write_file, FloatBuffer, Output, RunRecord};
use crate::record::Row;
use handover::model::FINGERS;
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;

/// The trajectory file.
pub struct TrajectoryCsv;

/// The header of `trajectory.csv`.
pub fn trajectory_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "t [s]",
        "object_x [m]",
        "object_y [m]",
        "object_theta [rad]",
        "object_vx [m/s]",
        "object_vy [m/s]",
        "object_omega [rad/s]",
    ]
    .map(String::from)
    .to_vec();
    let per_finger = |h: &mut Vec<String>, name: &str, unit: &str| {
        h.extend((1..=FINGERS).map(|i| format!("{name}_{i} [{unit}]")));
    };
    for (name, unit) in [("joint_angle", "rad"), ("joint_rate", "rad/s")] {
        for i in 1..=FINGERS {
            h.extend((1..=3).map(|j| format!("{name}_{i}_{j} [{unit}]")));
        }
    }
    for (name, unit) in [
        ("tip_x", "m"),
        ("tip_y", "m"),
        ("tip_vx", "m/s"),
        ("tip_vy", "m/s"),
        ("normal_force", "N"),
        ("tangential_force", "N"),
        ("force_angle", "deg"),
        ("contact_height", "m"),
        ("contact_mode", "-"),
    ] {
        per_finger(&mut h, name, unit);
    }
    for hand in ["giver", "receiver"] {
        h.push(format!("{hand}_mass_estimate [kg]"));
        h.push(format!("{hand}_load [kg]"));
        h.push(format!("{hand}_grip_force [N]"));
    }
    per_finger(&mut h, "tangential_estimate", "N");
    for name in ["lyapunov", "actuator_work", "friction_loss", "damping_loss"] {
        h.push(format!("{name} [J]"));
    }
    h
}

/// Appends one row to `line` as a CSV record (no field needs quoting: floats and mode names),
/// each float formatted by [`float_field`] into the reused `buffer`: no allocation per field
/// or per row.
fn push_row(line: &mut Vec<u8>, buffer: &mut FloatBuffer, r: &Row) {
    let field = |line: &mut Vec<u8>, text: &str| {
        if !line.is_empty() {
            line.push(b',');
        }
        line.extend_from_slice(text.as_bytes());
    };
    let mut float = |line: &mut Vec<u8>, v: Option<f64>| field(line, float_field(buffer, v));
    float(line, Some(r.time));
    for &v in r.object.iter().chain(&r.object_velocity) {
        float(line, Some(v));
    }
    for q in r.joint_angles.iter().chain(&r.joint_rates) {
        for &v in q {
            float(line, Some(v));
        }
    }
    for k in 0..2 {
        for p in &r.tips {
            float(line, Some(p[k]));
        }
    }
    for k in 0..2 {
        for p in &r.tip_velocities {
            float(line, Some(p[k]));
        }
    }
    for &v in r.normal_force.iter().chain(&r.tangential_force) {
        float(line, Some(v));
    }
    for a in &r.force_angle {
        float(line, a.map(f64::to_degrees));
    }
    for &y in &r.contact_height {
        float(line, y);
    }
    for m in &r.modes {
        line.extend_from_slice(b",");
        line.extend_from_slice(m.name().as_bytes());
    }
    for h in &r.hands {
        float(line, h.mass_estimate);
        float(line, h.load);
        float(line, h.grip_force);
    }
    for h in &r.hands {
        for &n in &h.tangential_estimates {
            float(line, n);
        }
    }
    for v in [r.lyapunov, r.actuator_work, r.friction_loss, r.damping_loss] {
        float(line, Some(v));
    }
    line.push(b'\n');
}

/// Rows formatted by one task (about 170 kB of text).
const CHUNK_ROWS: usize = 128;

/// Rows formatted before their text is written (about 5 MB of text).
const WINDOW_ROWS: usize = 32 * CHUNK_ROWS;

/// The CSV records of `rows`, one line each.
fn format_rows(rows: &[Row]) -> Vec<u8> {
    let mut buffer = FloatBuffer::new();
    let mut text = Vec::with_capacity(rows.len() * 1536);
    let mut line = Vec::with_capacity(2048);
    for r in rows {
        line.clear();
        push_row(&mut line, &mut buffer, r);
        text.extend_from_slice(&line);
    }
    text
}

impl Output for TrajectoryCsv {
    fn file_name(&self) -> String {
        "trajectory.csv".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        write_file(path, |w| {
            {
                let mut csv = csv::Writer::from_writer(&mut *w);
                csv.write_record(trajectory_header())?;
                csv.flush()?;
            }
            // Rows are formatted in parallel, a window at a time (its text kept in memory
            // only until it is written), and written in order.
            for window in run.rows.chunks(WINDOW_ROWS) {
                let texts: Vec<Vec<u8>> = window.par_chunks(CHUNK_ROWS).map(format_rows).collect();
                for text in &texts {
                    w.write_all(text)?;
                }
            }
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_starts_as_documented_and_has_unique_names() {
        let h = trajectory_header();
        assert_eq!(
            &h[..4],
            [
                "t [s]",
                "object_x [m]",
                "object_y [m]",
                "object_theta [rad]"
            ]
        );
        let mut sorted = h.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), h.len());
    }
}
