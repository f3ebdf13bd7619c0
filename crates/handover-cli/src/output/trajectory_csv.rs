//! `trajectory.csv`: one row per recorded instant (every simulation.record_interval). Column
//! names are snake_case words followed by the unit in brackets; finger numbers are the paper's
//! (1, 2 the giver's, 3, 4 the receiver's), `joint_angle_i_j` is finger i's joint j. A quantity
//! that does not exist at an instant (a force angle of a separated contact, a mass estimate of a
//! hand whose estimator is not running, the set points of a hand that is not grasping) is an
//! empty field; no field is ever NaN.

use super::{float_field, temporary_path, write_file, FloatBuffer, Output, RunRecord};
use crate::record::Row;
use handover::model::FINGERS;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{mpsc, Mutex};
use std::thread::JoinHandle;

/// The trajectory file: written from the recorded rows, or finished from the
/// [`TrajectoryStream`] that wrote it during the run.
pub struct TrajectoryCsv {
    stream: Mutex<Option<TrajectoryStream>>,
}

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
    line.reserve(ROW_BYTES);
    // The first field (the time) without a comma, every other one after one.
    line.extend_from_slice(float_field(buffer, Some(r.time)).as_bytes());
    let mut float = |line: &mut Vec<u8>, v: Option<f64>| {
        line.push(b',');
        line.extend_from_slice(float_field(buffer, v).as_bytes());
    };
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

/// Room reserved for a row: its 81 fields (floats of at most 24 bytes, mode names shorter),
/// each with its comma, and the line end.
const ROW_BYTES: usize = 81 * 25 + 1;

/// Rows formatted by one task (about 170 kB of text).
const CHUNK_ROWS: usize = 128;

/// Rows formatted before their text is written (about 5 MB of text).
const WINDOW_ROWS: usize = 32 * CHUNK_ROWS;

/// The CSV records of `rows`, one line each.
fn format_rows(rows: &[Row]) -> Vec<u8> {
    let mut text = Vec::with_capacity(rows.len() * 1536);
    let mut buffer = FloatBuffer::new();
    for r in rows {
        push_row(&mut text, &mut buffer, r);
    }
    text
}

/// Writes the header line of `trajectory.csv`.
fn write_header(w: &mut impl Write) -> anyhow::Result<()> {
    let mut csv = csv::Writer::from_writer(w);
    csv.write_record(trajectory_header())?;
    csv.flush()?;
    Ok(())
}

/// Chunks of rows the simulation may run ahead of the thread writing them.
const STREAM_CHUNKS: usize = 16;

/// `trajectory.csv` written while the run goes on: the recorded rows are handed over a chunk at
/// a time to a thread of their own, which formats them and writes them to the file's temporary
/// name in the output directory ([`super::temporary_path`]), so that the formatting overlaps the
/// simulation. [`TrajectoryCsv::streamed`] finishes it (the last rows, the flush to disk) when
/// the outputs are written, and renames it like any other output. Memory stays bounded: the
/// simulation waits when the writer is [`STREAM_CHUNKS`] chunks behind.
pub struct TrajectoryStream {
    path: PathBuf,
    pending: Vec<Row>,
    sender: Option<mpsc::SyncSender<Vec<Row>>>,
    writer: Option<JoinHandle<anyhow::Result<()>>>,
}

impl TrajectoryStream {
    /// Starts writing the trajectory of a run into `dir` (under its temporary name).
    pub fn start(dir: &Path) -> Self {
        let path = temporary_path(dir, "trajectory.csv");
        let (sender, receiver) = mpsc::sync_channel::<Vec<Row>>(STREAM_CHUNKS);
        let target = path.clone();
        let writer = std::thread::spawn(move || {
            write_file(&target, |w| {
                write_header(w)?;
                for rows in receiver {
                    w.write_all(&format_rows(&rows))?;
                }
                Ok(())
            })
        });
        TrajectoryStream {
            path,
            pending: Vec::with_capacity(CHUNK_ROWS),
            sender: Some(sender),
            writer: Some(writer),
        }
    }

    /// Appends a recorded row.
    pub fn push(&mut self, row: &Row) {
        self.pending.push(*row);
        if self.pending.len() >= CHUNK_ROWS {
            self.send();
        }
    }

    fn send(&mut self) {
        let rows = std::mem::replace(&mut self.pending, Vec::with_capacity(CHUNK_ROWS));
        // A writer that stopped (on an error) has dropped its receiver: the error is reported
        // when the stream is finished.
        if let Some(sender) = &self.sender {
            if sender.send(rows).is_err() {
                self.sender = None;
            }
        }
    }

    /// Writes the last rows and waits for the file to be on disk.
    fn finish(&mut self) -> anyhow::Result<()> {
        if !self.pending.is_empty() {
            self.send();
        }
        self.sender = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(payload)) => std::panic::resume_unwind(payload),
            None => anyhow::bail!("the trajectory was already written"),
        }
    }
}

impl Drop for TrajectoryStream {
    /// A stream never finished leaves no temporary file behind.
    fn drop(&mut self) {
        if self.writer.is_some() {
            self.sender = None;
            if let Some(writer) = self.writer.take() {
                let _ = writer.join();
            }
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

impl TrajectoryCsv {
    /// The trajectory as it was written during the run by `stream` (for the same output
    /// directory): writing it finishes the stream.
    pub fn streamed(stream: TrajectoryStream) -> Self {
        TrajectoryCsv {
            stream: Mutex::new(Some(stream)),
        }
    }
}

impl Default for TrajectoryCsv {
    /// The trajectory written from the recorded rows when the outputs are written.
    fn default() -> Self {
        TrajectoryCsv {
            stream: Mutex::new(None),
        }
    }
}

impl Output for TrajectoryCsv {
    fn file_name(&self) -> String {
        "trajectory.csv".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        let stream = self
            .stream
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        if let Some(mut stream) = stream {
            stream.finish()?;
            if stream.path != path {
                std::fs::rename(&stream.path, path)?;
            }
            return Ok(());
        }
        write_file(path, |w| {
            write_header(w)?;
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
    use crate::output::write_atomically;
    use crate::record::Recorder;
    use crate::summary::Summary;
    use handover::scenario::Scenario;
    use indicatif::ProgressBar;

    /// Streamed during a run (several chunks and a part chunk), the file is byte for byte the
    /// one written from the recorded rows afterwards; a stream dropped unfinished leaves no
    /// temporary file.
    #[test]
    fn a_streamed_trajectory_is_the_one_written_from_the_rows() {
        let mut scenario = Scenario::default();
        scenario.timeline.end = 0.7;
        let mut sim = scenario.build().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let stream = TrajectoryStream::start(dir.path());
        let mut recorder = Recorder::streaming(ProgressBar::hidden(), stream, true);
        let report = sim.run(&mut recorder);
        assert!(recorder.rows.len() > 5 * CHUNK_ROWS && recorder.rows.len() % CHUNK_ROWS != 0);
        let summary = Summary::new(&scenario, &sim, &report, 0.0);
        let run = RunRecord {
            summary: &summary,
            rows: &recorder.rows,
            events: &recorder.events,
        };
        let streamed = TrajectoryCsv::streamed(recorder.trajectory.take().unwrap());
        let streamed = std::fs::read(write_atomically(dir.path(), &streamed, &run).unwrap());
        let other = tempfile::tempdir().unwrap();
        let written = write_atomically(other.path(), &TrajectoryCsv::default(), &run).unwrap();
        let written = std::fs::read(written).unwrap();
        assert_eq!(streamed.unwrap(), written);
        let lines = written.iter().filter(|&&b| b == b'\n').count();
        assert_eq!(lines, recorder.rows.len() + 1);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["trajectory.csv"]);

        let dropped = tempfile::tempdir().unwrap();
        {
            let mut stream = TrajectoryStream::start(dropped.path());
            for r in &recorder.rows[..2 * CHUNK_ROWS] {
                stream.push(r);
            }
        }
        assert_eq!(std::fs::read_dir(dropped.path()).unwrap().count(), 0);
    }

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
