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

/// Fields of a row of `trajectory.csv`.
const COLUMNS: usize = 81;

/// Float fields of a row: all but the four contact modes.
const FLOATS: usize = COLUMNS - FINGERS;

/// Float fields before the contact modes.
const FLOATS_BEFORE_MODES: usize = 63;

/// Room for one field in a row being formatted: its comma and at most 24 bytes of float text
/// (a mode name is shorter), rounded up so that a remembered field is copied whole.
const SLOT: usize = 32;

/// Room for one row being formatted: a slot per field and the line end.
const ROW_ROOM: usize = COLUMNS * SLOT + 1;

/// What a column last held: no value yet (a NaN pattern, never a finite value's bits).
const UNSET: u64 = 0x7ff8_0000_0000_0001;
/// An empty field (another NaN pattern): a quantity that does not exist, or is not finite.
const EMPTY: u64 = u64::MAX;

/// The bits of a field's value, [`EMPTY`] where [`float_field`] writes an empty field.
fn key(value: Option<f64>) -> u64 {
    match value {
        Some(v) if v.is_finite() => v.to_bits(),
        _ => EMPTY,
    }
}

/// The float fields of `r` in column order (as [`key`]s), the contact modes left out.
fn keys(r: &Row) -> [u64; FLOATS] {
    let mut k = [EMPTY; FLOATS];
    let mut n = 0;
    let mut put = |v: Option<f64>| {
        k[n] = key(v);
        n += 1;
    };
    put(Some(r.time));
    for &v in r.object.iter().chain(&r.object_velocity) {
        put(Some(v));
    }
    for q in r.joint_angles.iter().chain(&r.joint_rates) {
        for &v in q {
            put(Some(v));
        }
    }
    for k in 0..2 {
        for p in &r.tips {
            put(Some(p[k]));
        }
    }
    for k in 0..2 {
        for p in &r.tip_velocities {
            put(Some(p[k]));
        }
    }
    for &v in r.normal_force.iter().chain(&r.tangential_force) {
        put(Some(v));
    }
    for a in &r.force_angle {
        put(a.map(f64::to_degrees));
    }
    for &y in &r.contact_height {
        put(y);
    }
    // (The contact modes come here, after FLOATS_BEFORE_MODES floats.)
    for h in &r.hands {
        put(h.mass_estimate);
        put(h.load);
        put(h.grip_force);
    }
    for h in &r.hands {
        for &e in &h.tangential_estimates {
            put(e);
        }
    }
    for v in [r.lyapunov, r.actuator_work, r.friction_loss, r.damping_loss] {
        put(Some(v));
    }
    debug_assert_eq!(n, FLOATS);
    k
}

/// Formats rows of `trajectory.csv` as CSV records (no field needs quoting: floats and mode
/// names), each float by [`float_field`] into a reused buffer: no allocation per field or per
/// row. Each float column's last value is remembered with its text, so that a field equal bit
/// for bit to the one above it (a locked finger's angles, a set point held constant, the zero
/// force of a separated contact, an empty field) is copied rather than formatted again: the
/// same text.
struct RowFormatter {
    buffer: FloatBuffer,
    /// Per float column: the [`key`] of its last value, or [`UNSET`].
    last: [u64; FLOATS],
    /// Per float column: its last field, with the comma before it (none for the first column).
    text: [[u8; SLOT]; FLOATS],
    /// Per float column: the length of its last field in `text`.
    len: [usize; FLOATS],
}

impl RowFormatter {
    fn new() -> Self {
        RowFormatter {
            buffer: FloatBuffer::new(),
            last: [UNSET; FLOATS],
            text: [[0; SLOT]; FLOATS],
            len: [0; FLOATS],
        }
    }

    /// Appends the records of `rows` to `out` from position `at` (`out` grown as needed, never
    /// shrunk: bytes past the returned end are left over from earlier use) and returns where
    /// they end.
    fn format(&mut self, rows: &[Row], out: &mut Vec<u8>, mut at: usize) -> usize {
        for r in rows {
            if out.len() < at + ROW_ROOM {
                out.resize((at + ROW_ROOM).max(2 * out.len()), 0);
            }
            at = self.row(r, &mut out[at..at + ROW_ROOM]) + at;
        }
        at
    }

    /// Writes float column `c` (its [`key`] `key`) at `at` in `out` and returns where it ends.
    /// (A new text goes to the output and to the column's slot, neither read back at once.)
    #[inline(always)]
    fn float(&mut self, c: usize, key: u64, out: &mut [u8], at: usize) -> usize {
        if self.last[c] == key {
            out[at..at + SLOT].copy_from_slice(&self.text[c]);
            return at + self.len[c];
        }
        self.last[c] = key;
        let comma = usize::from(c != 0);
        let value = (key != EMPTY).then(|| f64::from_bits(key));
        let text = float_field(&mut self.buffer, value).as_bytes();
        let end = comma + text.len();
        out[at] = b',';
        out[at + comma..at + end].copy_from_slice(text);
        let slot = &mut self.text[c];
        slot[0] = b',';
        slot[comma..end].copy_from_slice(text);
        self.len[c] = end;
        at + end
    }

    /// Writes the record of `r` at the start of `out` ([`ROW_ROOM`] bytes) and returns its
    /// length.
    fn row(&mut self, r: &Row, out: &mut [u8]) -> usize {
        let keys = keys(r);
        let mut at = 0;
        for (c, &key) in keys.iter().enumerate().take(FLOATS_BEFORE_MODES) {
            at = self.float(c, key, out, at);
        }
        for m in &r.modes {
            let name = m.name().as_bytes();
            out[at] = b',';
            out[at + 1..at + 1 + name.len()].copy_from_slice(name);
            at += 1 + name.len();
        }
        for (c, &key) in keys.iter().enumerate().skip(FLOATS_BEFORE_MODES) {
            at = self.float(c, key, out, at);
        }
        out[at] = b'\n';
        at + 1
    }
}

/// Rows formatted by one task (about 170 kB of text).
const CHUNK_ROWS: usize = 128;

/// Rows formatted before their text is written (about 5 MB of text).
const WINDOW_ROWS: usize = 32 * CHUNK_ROWS;

/// The CSV records of `rows`, one line each.
fn format_rows(rows: &[Row]) -> Vec<u8> {
    let mut text = Vec::new();
    let end = RowFormatter::new().format(rows, &mut text, 0);
    text.truncate(end);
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

/// Bytes written to the trajectory between two requests to flush it to disk in the background.
const EARLY_SYNC_BYTES: usize = 2 << 20;

/// Flushes a file being written to disk in the background, every [`EARLY_SYNC_BYTES`], so that
/// the disk writes it while the run goes on and the final flush ([`write_file`]) has little
/// left to wait for. A background flush that fails is left to that final flush to report.
struct EarlySync {
    since: usize,
    requests: Option<mpsc::SyncSender<()>>,
    syncer: Option<JoinHandle<()>>,
}

impl EarlySync {
    fn start(file: &std::fs::File) -> anyhow::Result<Self> {
        let file = file.try_clone()?;
        // One request waiting at most: a request made while the disk is busy is one flush.
        let (requests, pending) = mpsc::sync_channel::<()>(1);
        let syncer = std::thread::spawn(move || {
            for () in pending {
                let _ = file.sync_data();
            }
        });
        Ok(EarlySync {
            since: 0,
            requests: Some(requests),
            syncer: Some(syncer),
        })
    }

    /// Counts `bytes` handed to the file (not buffered: the text of whole chunks is written
    /// straight through the writer's buffer).
    fn wrote(&mut self, bytes: usize) {
        self.since += bytes;
        if self.since >= EARLY_SYNC_BYTES {
            self.since = 0;
            if let Some(requests) = &self.requests {
                let _ = requests.try_send(());
            }
        }
    }

    /// Waits for the background flush under way, if any.
    fn finish(&mut self) {
        self.requests = None;
        if let Some(syncer) = self.syncer.take() {
            let _ = syncer.join();
        }
    }
}

impl Drop for EarlySync {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Formatted chunks at most that wait for an earlier one (still being formatted) to be written.
const WAITING_CHUNKS: usize = 4;

/// A formatted chunk: its number in the stream, its text buffer and the length of its text.
type Formatted = (usize, Vec<u8>, usize);

/// A chunk of rows with its number in the stream.
type Chunk = (usize, Vec<Row>);

/// What the threads formatting a stream share: the chunks not yet taken, and the text buffers
/// written out and ready to be formatted into again (they keep their length, so that they are
/// zeroed once only).
struct Shared {
    chunks: Mutex<mpsc::Receiver<Chunk>>,
    buffers: Mutex<Vec<Vec<u8>>>,
    /// Chunks formatted, emptied, to be filled again (fresh memory costs page faults).
    spare: Mutex<Vec<Vec<Row>>>,
}

impl Shared {
    /// The next chunk, waiting for one; `None` once the stream has ended.
    fn next_chunk(&self) -> Option<Chunk> {
        self.chunks
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .recv()
            .ok()
    }

    /// The next chunk if one is waiting and the writer is not taking one (it holds the lock
    /// while it waits for a chunk). With `wait`, waits for the lock (safe only once the stream
    /// has ended, when the writer never waits for a chunk).
    fn waiting_chunk(&self, wait: bool) -> Option<Chunk> {
        let chunks = if wait {
            self.chunks
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
        } else {
            match self.chunks.try_lock() {
                Ok(chunks) => chunks,
                Err(std::sync::TryLockError::Poisoned(p)) => p.into_inner(),
                Err(std::sync::TryLockError::WouldBlock) => return None,
            }
        };
        chunks.try_recv().ok()
    }

    /// Formats a chunk with `formatter` into a reused buffer (and keeps the chunk's own for
    /// reuse).
    fn format(&self, formatter: &mut RowFormatter, (k, mut rows): Chunk) -> Formatted {
        let mut text = self
            .buffers
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .pop()
            .unwrap_or_default();
        let end = formatter.format(&rows, &mut text, 0);
        rows.clear();
        self.spare
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push(rows);
        (k, text, end)
    }

    /// An empty chunk to fill.
    fn empty_chunk(&self) -> Vec<Row> {
        self.spare
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .pop()
            .unwrap_or_else(|| Vec::with_capacity(CHUNK_ROWS))
    }

    fn recycle(&self, text: Vec<u8>) {
        self.buffers
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push(text);
    }
}

/// Formatted chunks put back in order and written.
struct InOrder {
    /// Chunks formatted, by number, waiting for an earlier one.
    waiting: std::collections::BTreeMap<usize, (Vec<u8>, usize)>,
    /// The number of the next chunk to write.
    next: usize,
}

impl InOrder {
    /// Files a formatted chunk and writes the chunks that are ready, in order.
    fn file(
        &mut self,
        (k, text, end): Formatted,
        w: &mut impl Write,
        early: &mut EarlySync,
        shared: &Shared,
    ) -> std::io::Result<()> {
        self.waiting.insert(k, (text, end));
        while let Some((text, end)) = self.waiting.remove(&self.next) {
            w.write_all(&text[..end])?;
            early.wrote(end);
            self.next += 1;
            shared.recycle(text);
        }
        Ok(())
    }
}

/// The body of the stream's writer: the header, then the chunks formatted by this thread (each
/// taking the next chunk) or by the simulation's thread while it would otherwise wait (received
/// from `formatted`), written in order, the file flushed to disk on the way ([`EarlySync`]).
fn write_stream(
    w: &mut std::io::BufWriter<&std::fs::File>,
    shared: &Shared,
    formatted: mpsc::Receiver<Formatted>,
) -> anyhow::Result<()> {
    write_header(w)?;
    let mut early = EarlySync::start(w.get_ref())?;
    let mut order = InOrder {
        waiting: std::collections::BTreeMap::new(),
        next: 0,
    };
    let mut formatter = RowFormatter::new();
    while let Some(chunk) = shared.next_chunk() {
        order.file(shared.format(&mut formatter, chunk), w, &mut early, shared)?;
        for chunk in formatted.try_iter() {
            order.file(chunk, w, &mut early, shared)?;
        }
        // Chunks formatted here wait for at most a few formatted elsewhere.
        while order.waiting.len() > WAITING_CHUNKS {
            let Ok(chunk) = formatted.recv() else { break };
            order.file(chunk, w, &mut early, shared)?;
        }
    }
    // The stream has ended: the chunks still being formatted elsewhere.
    for chunk in formatted.iter() {
        order.file(chunk, w, &mut early, shared)?;
    }
    anyhow::ensure!(
        order.waiting.is_empty(),
        "the trajectory's formatting stopped before chunk {}",
        order.next
    );
    early.finish();
    Ok(())
}

/// `trajectory.csv` written while the run goes on: the recorded rows are handed over a chunk at
/// a time to a thread of their own, which formats them and writes them to the file's temporary
/// name in the output directory ([`super::temporary_path`]), so that the formatting overlaps the
/// simulation. [`TrajectoryCsv::streamed`] finishes it (the last rows, the flush to disk) when
/// the outputs are written, and renames it like any other output. Memory stays bounded: when
/// the writer is [`STREAM_CHUNKS`] chunks behind, the simulation's thread formats one of them
/// itself instead of going on (and it formats what is left when the run ends, beside the
/// writer).
pub struct TrajectoryStream {
    path: PathBuf,
    pending: Vec<Row>,
    /// Chunks sent so far.
    sent: usize,
    sender: Option<mpsc::SyncSender<Chunk>>,
    shared: std::sync::Arc<Shared>,
    /// Where chunks formatted on this side go to be written.
    done: Option<mpsc::Sender<Formatted>>,
    formatter: Box<RowFormatter>,
    writer: Option<JoinHandle<anyhow::Result<()>>>,
}

impl TrajectoryStream {
    /// Starts writing the trajectory of a run into `dir` (under its temporary name).
    pub fn start(dir: &Path) -> Self {
        let path = temporary_path(dir, "trajectory.csv");
        let (sender, receiver) = mpsc::sync_channel::<Chunk>(STREAM_CHUNKS);
        let (done, formatted) = mpsc::channel::<Formatted>();
        let shared = std::sync::Arc::new(Shared {
            chunks: Mutex::new(receiver),
            buffers: Mutex::new(Vec::new()),
            spare: Mutex::new(Vec::new()),
        });
        let target = path.clone();
        let writer_shared = shared.clone();
        let writer = std::thread::spawn(move || {
            write_file(&target, |w| write_stream(w, &writer_shared, formatted))
        });
        TrajectoryStream {
            path,
            pending: Vec::with_capacity(CHUNK_ROWS),
            sent: 0,
            sender: Some(sender),
            shared,
            done: Some(done),
            formatter: Box::new(RowFormatter::new()),
            writer: Some(writer),
        }
    }

    /// Formats a chunk waiting for the writer, if one is, and hands it to the writer; whether
    /// one was. `ended`: the stream has ended (see [`Shared::waiting_chunk`]).
    fn help(&mut self, ended: bool) -> bool {
        let Some(done) = &self.done else {
            return false;
        };
        let Some(chunk) = self.shared.waiting_chunk(ended) else {
            return false;
        };
        let formatted = self.shared.format(&mut self.formatter, chunk);
        if done.send(formatted).is_err() {
            self.done = None;
        }
        true
    }

    /// Appends a recorded row.
    pub fn push(&mut self, row: &Row) {
        self.push_with(|| *row);
    }

    /// Appends the row `row` makes (built where it is kept).
    pub fn push_with(&mut self, row: impl FnOnce() -> Row) {
        self.pending.push(row());
        if self.pending.len() >= CHUNK_ROWS {
            self.send();
        }
    }

    fn send(&mut self) {
        let rows = std::mem::replace(&mut self.pending, self.shared.empty_chunk());
        // A writer that stopped (on an error) has dropped its receiver: the error is reported
        // when the stream is finished.
        let mut chunk = (self.sent, rows);
        self.sent += 1;
        while let Some(sender) = &self.sender {
            match sender.try_send(chunk) {
                Ok(()) => return,
                Err(mpsc::TrySendError::Full(c)) => chunk = c,
                Err(mpsc::TrySendError::Disconnected(_)) => break,
            }
            // The writer is behind: help it rather than wait, if there is a chunk to format.
            if !self.help(false) {
                if let Some(sender) = &self.sender {
                    if sender.send(chunk).is_ok() {
                        return;
                    }
                }
                break;
            }
        }
        self.sender = None;
    }

    /// Writes the last rows and waits for the file to be on disk.
    fn finish(&mut self) -> anyhow::Result<()> {
        if !self.pending.is_empty() {
            self.send();
        }
        self.sender = None;
        // The chunks the writer has not taken yet are formatted here too.
        while self.help(true) {}
        self.done = None;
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
            self.done = None;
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
        assert_eq!(h.len(), COLUMNS);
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
