//! `trajectory.csv`: one row per recorded instant (every simulation.record_interval). Column
//! names are snake_case words followed by the unit in brackets; finger numbers are the paper's
//! (1, 2 the giver's, 3, 4 the receiver's), `joint_angle_i_j` is finger i's joint j. A quantity
//! that does not exist at an instant (a force angle of a separated contact, a mass estimate of a
//! hand whose estimator is not running, the set points of a hand that is not grasping) is an
//! empty field; no field is ever NaN.

use super::{float_field, write_file, Output, RunRecord};
use crate::record::Row;
use handover::model::FINGERS;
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

/// Writes the fields of one row into `csv` (one record), each float formatted by
/// [`float_field`] into the reused `buffer`: no allocation per field or per row.
fn write_row<W: std::io::Write>(
    csv: &mut csv::Writer<W>,
    buffer: &mut ryu::Buffer,
    r: &Row,
) -> csv::Result<()> {
    let mut float =
        |csv: &mut csv::Writer<W>, v: Option<f64>| csv.write_field(float_field(buffer, v));
    float(csv, Some(r.time))?;
    for &v in r.object.iter().chain(&r.object_velocity) {
        float(csv, Some(v))?;
    }
    for q in r.joint_angles.iter().chain(&r.joint_rates) {
        for &v in q {
            float(csv, Some(v))?;
        }
    }
    for k in 0..2 {
        for p in &r.tips {
            float(csv, Some(p[k]))?;
        }
    }
    for k in 0..2 {
        for p in &r.tip_velocities {
            float(csv, Some(p[k]))?;
        }
    }
    for &v in r.normal_force.iter().chain(&r.tangential_force) {
        float(csv, Some(v))?;
    }
    for a in &r.force_angle {
        float(csv, a.map(f64::to_degrees))?;
    }
    for &y in &r.contact_height {
        float(csv, y)?;
    }
    for m in &r.modes {
        csv.write_field(m.name())?;
    }
    for h in &r.hands {
        float(csv, h.mass_estimate)?;
        float(csv, h.load)?;
        float(csv, h.grip_force)?;
    }
    for h in &r.hands {
        for &n in &h.tangential_estimates {
            float(csv, n)?;
        }
    }
    for v in [r.lyapunov, r.actuator_work, r.friction_loss, r.damping_loss] {
        float(csv, Some(v))?;
    }
    csv.write_record(None::<&[u8]>)
}

impl Output for TrajectoryCsv {
    fn file_name(&self) -> String {
        "trajectory.csv".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        write_file(path, |w| {
            let mut csv = csv::WriterBuilder::new()
                .buffer_capacity(1 << 16)
                .from_writer(w);
            csv.write_record(trajectory_header())?;
            let mut buffer = ryu::Buffer::new();
            for r in run.rows {
                write_row(&mut csv, &mut buffer, r)?;
            }
            csv.flush()?;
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
