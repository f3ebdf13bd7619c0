//! Running a sweep, or one shard of it: each sample a full simulation, in parallel, streamed to
//! `results.csv` in sample order and flushed after each batch of runs in flight; resumable.

use super::sample::Sweep;
use super::shard::{among_first, check_rows, Manifest, Shard};
use super::summary::finish;
use crate::error::CliError;
use crate::load::load;
use anyhow::Context;
use handover::analysis::{Outcome, RunMetrics};
use handover::sim::{NoObserver, Prefix, Termination};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::fs::OpenOptions;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The value as a results column shows it; an integer given for a float key as that float.
fn value_cell(v: &toml::Value, float_key: bool) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => crate::output::float_text(Some(*f)),
        toml::Value::Integer(i) if float_key => crate::output::float_text(Some(*i as f64)),
        other => other.to_string(),
    }
}

/// The result columns after the varied keys.
pub const RESULT_COLUMNS: [&str; 16] = [
    "outcome",
    "error",
    "giver_release_time [s]",
    "receiver_cue_time [s]",
    "settle_time [s]",
    "giver_mass_estimate [kg]",
    "receiver_mass_estimate [kg]",
    "max_force_angle_1 [deg]",
    "max_force_angle_2 [deg]",
    "max_force_angle_3 [deg]",
    "max_force_angle_4 [deg]",
    "max_constraint_violation [m]",
    "max_unmodelled_overlap [m]",
    "events",
    "steps",
    "end_time [s]",
];

fn cell(v: Option<f64>) -> String {
    crate::output::float_text(v)
}

/// Runs sample `index`: its row of `results.csv` and its wall time.
fn run_sample(sweep: &Sweep, index: usize, shared: &SharedPrefix) -> (Vec<String>, f64) {
    let start = Instant::now();
    let mut row = vec![index.to_string()];
    let values = sweep.values(index);
    row.extend(
        values
            .iter()
            .zip(&sweep.float_keys)
            .map(|(v, &float_key)| value_cell(v, float_key)),
    );
    let result = (|| -> Result<Vec<String>, String> {
        let sets = sweep.sets(index);
        let loaded = load(sweep.base.clone(), &sets).map_err(|e| e.to_string())?;
        let mut sim = loaded.build().map_err(|e| e.to_string())?;
        sim.options.record_interval = None;
        if let Some((from, forked)) = shared.prefix.as_ref().and_then(|p| p.fork_from(&sim)) {
            sim = forked;
            let transfer = shared.prefix.as_ref().and_then(Prefix::transfer_start);
            let counter = if transfer == Some(from) {
                &shared.used_transfer
            } else {
                &shared.used
            };
            counter.fetch_add(1, Ordering::Relaxed);
        }
        let report = sim.run(&mut NoObserver);
        let error = match &report.termination {
            Termination::Failed(e) => loaded.scenario.explain(e),
            _ => String::new(),
        };
        let m = RunMetrics::of(&sim, &report);
        let angles = m.max_force_angle_deg();
        Ok(vec![
            m.outcome.map_or("error", Outcome::name).to_string(),
            error,
            cell(m.giver_release_time),
            cell(m.receiver_cue_time),
            cell(m.settle_time),
            cell(m.giver_mass_estimate),
            cell(m.receiver_mass_estimate),
            cell(angles[0]),
            cell(angles[1]),
            cell(angles[2]),
            cell(angles[3]),
            cell(Some(m.max_constraint_violation)),
            cell(Some(m.max_unmodelled_overlap)),
            m.events.to_string(),
            m.steps.to_string(),
            cell(Some(m.end_time)),
        ])
    })();
    match result {
        Ok(cells) => row.extend(cells),
        Err(message) => {
            row.push("error".into());
            row.push(message.replace('\n', "; "));
            row.extend(std::iter::repeat_n(String::new(), RESULT_COLUMNS.len() - 2));
        }
    }
    (row, start.elapsed().as_secs_f64())
}

/// The base scenario's run (with the sweep's fixed `[set]` overrides) up to the receiver's
/// arrival, and on to the start of the transfer, simulated once: the samples that differ from
/// it only in their receiver (and end time) go on from t_0, those whose receiver differs only in
/// what it does from the start of the transfer on from t_start, bit for bit the runs they would
/// be ([`Prefix`]).
struct SharedPrefix {
    prefix: Option<Prefix>,
    /// Runs that went on from the prefix at t_0.
    used: AtomicUsize,
    /// Runs that went on from the prefix at t_start.
    used_transfer: AtomicUsize,
}

impl SharedPrefix {
    fn of(sweep: &Sweep) -> Self {
        let prefix = load(sweep.base.clone(), &sweep.fixed_sets())
            .ok()
            .and_then(|loaded| {
                let mut sim = loaded.build().ok()?;
                sim.options.record_interval = None;
                Prefix::of(&sim)
            });
        SharedPrefix {
            prefix,
            used: AtomicUsize::new(0),
            used_transfer: AtomicUsize::new(0),
        }
    }
}

/// Runs sample `index` of `sweep`: its row of `results.csv` (the sweep's hash last) and its wall
/// time.
fn run_row(sweep: &Sweep, index: usize, shared: &SharedPrefix) -> (Vec<String>, f64) {
    let (mut row, wall) = run_sample(sweep, index, shared);
    row.push(sweep.hash.clone());
    (row, wall)
}

fn cannot_resume(path: &Path, message: impl std::fmt::Display) -> CliError {
    CliError::bad_input(format!(
        "{}: cannot resume: {message}; start afresh without --resume, or give another --out",
        path.display()
    ))
}

/// How many complete rows `results.csv` already holds for `shard` of `sweep`; refuses a file of
/// another sweep or shard, or with more rows than the shard's samples. The file is changed only
/// once it has passed: then a partial last line is cut, and `timings.csv` keeps only the times
/// of the rows kept. A file without one complete line (cut while writing its header) is started
/// afresh (0 rows).
fn completed_rows(
    path: &Path,
    timings: &Path,
    sweep: &Sweep,
    shard: Shard,
) -> Result<usize, CliError> {
    let owned = shard.owned(sweep.count);
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .with_context(|| format!("{}: cannot open to resume", path.display()))?;
    let mut text = Vec::new();
    file.read_to_end(&mut text)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let keep = text.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
    if keep == 0 {
        return Ok(0);
    }
    let rows =
        check_rows(&text[..keep], &sweep.header(), &sweep.hash, shard, owned).map_err(|e| {
            let e = if e.starts_with("it holds more rows") {
                format!("{e} of {}", what(sweep, shard))
            } else if e.contains("of another sweep") {
                format!(
                    "{e}: the sweep file or its base scenario changed ({} is now sweep {})",
                    sweep.file.display(),
                    sweep.name
                )
            } else {
                e
            };
            cannot_resume(path, e)
        })?;
    if keep < text.len() {
        file.set_len(keep as u64)
            .with_context(|| format!("{}: cannot cut its partial last line", path.display()))?;
    }
    keep_timings(timings, shard, rows)?;
    Ok(rows)
}

/// Rewrites `timings.csv` with only the times of the first `rows` samples of `shard` (the last
/// time of each), so that a resume appends no sample twice.
fn keep_timings(path: &Path, shard: Shard, rows: usize) -> Result<(), CliError> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let mut times = std::collections::BTreeMap::new();
    for line in text.lines().skip(1) {
        if let Some((sample, wall)) = line.split_once(',') {
            if let Ok(i) = sample.parse::<usize>() {
                if among_first(shard, rows, i) {
                    times.insert(i, wall.to_owned());
                }
            }
        }
    }
    let mut kept = String::from("sample,wall_time [s]\n");
    for (i, wall) in times {
        kept.push_str(&format!("{i},{wall}\n"));
    }
    std::fs::write(path, kept).with_context(|| format!("{}: cannot rewrite", path.display()))?;
    Ok(())
}

/// `sweep NAME` or `shard K/N of sweep NAME`.
fn what(sweep: &Sweep, shard: Shard) -> String {
    if shard == Shard::WHOLE {
        format!("sweep {}", sweep.name)
    } else {
        format!("shard {} of sweep {}", shard.text(), sweep.name)
    }
}

/// A duration as a person reads it.
pub fn duration_text(seconds: f64) -> String {
    if seconds < 120.0 {
        format!("{seconds:.1} s")
    } else if seconds < 7200.0 {
        format!("{:.1} min", seconds / 60.0)
    } else if seconds < 172_800.0 {
        format!("{:.1} h", seconds / 3600.0)
    } else {
        format!("{:.1} days", seconds / 86_400.0)
    }
}

/// Options of a sweep run.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Worker threads (0: all cores).
    pub jobs: usize,
    /// Continue an interrupted sweep.
    pub resume: bool,
    /// Skip the maps.
    pub no_plots: bool,
    /// The shard to run ([`Shard::WHOLE`]: the whole sweep).
    pub shard: Shard,
}

/// Wall time a batch of runs in flight is sized to take, after the first [s].
const BATCH_WALL: f64 = 0.25;

/// What a finished sweep (or shard) reports.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// Samples run now (not counting those resumed past).
    pub ran: usize,
    /// Samples of this shard (of the sweep when whole).
    pub owned: usize,
    /// Samples of the whole sweep.
    pub total: usize,
    /// Wall time of this invocation [s].
    pub wall_time: f64,
    /// The text summary (a whole sweep; a shard's is written by the merge).
    pub summary: Option<String>,
    /// The base's giver-alone prefix, when runs shared it: its end t_0 [s] and how many runs
    /// went on from it there.
    pub shared_prefix: Option<(f64, usize)>,
    /// The base's prefix continued to the start of the transfer, when runs shared it: its end
    /// t_start [s] and how many runs went on from it there.
    pub transfer_prefix: Option<(f64, usize)>,
}

/// Runs the sweep, or one shard of it, streaming rows to `results.csv` (flushed after each
/// batch of runs in flight) beside its `manifest.json`; a whole sweep then writes its summary
/// and maps ([`finish`]).
pub fn run_sweep(sweep: &Sweep, options: &SweepOptions) -> Result<SweepReport, CliError> {
    let shard = options.shard;
    std::fs::create_dir_all(&options.out).with_context(|| {
        format!(
            "{}: cannot create the output directory",
            options.out.display()
        )
    })?;
    let results = options.out.join("results.csv");
    let timings = options.out.join("timings.csv");
    let owned = shard.owned(sweep.count);
    let done = if options.resume && results.exists() {
        if let Ok(before) = Manifest::read(&options.out) {
            if before.sweep_hash != sweep.hash {
                return Err(cannot_resume(
                    &options.out,
                    format!(
                        "it holds sweep {} with hash {}, and {} is now sweep {} with hash {}: the sweep file or its base scenario changed",
                        before.sweep,
                        before.sweep_hash,
                        sweep.file.display(),
                        sweep.name,
                        sweep.hash
                    ),
                ));
            }
            if before.shard != shard {
                return Err(cannot_resume(
                    &options.out,
                    format!(
                        "it holds shard {}, not shard {}",
                        before.shard.text(),
                        shard.text()
                    ),
                ));
            }
        }
        completed_rows(&results, &timings, sweep, shard)?
    } else {
        0
    };
    Manifest::new(sweep, shard).write(&options.out)?;
    if done == 0 {
        super::summary::remove_derived_outputs(&options.out)?;
        let mut w = csv::Writer::from_path(&results)
            .with_context(|| format!("{}: cannot create", results.display()))?;
        w.write_record(sweep.header()).context("write header")?;
        w.flush().context("flush")?;
        std::fs::write(&timings, "sample,wall_time [s]\n")
            .with_context(|| format!("{}: cannot create", timings.display()))?;
    }
    let out = OpenOptions::new()
        .append(true)
        .open(&results)
        .with_context(|| format!("{}: cannot append", results.display()))?;
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(out);
    let mut timing = OpenOptions::new()
        .append(true)
        .create(true)
        .open(&timings)
        .with_context(|| format!("{}: cannot append", timings.display()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs)
        .build()
        .context("thread pool")?;
    let threads = pool.current_num_threads();
    let mut opening = format!("{}: {} samples", sweep.name, sweep.count_text());
    if shard != Shard::WHOLE {
        opening.push_str(&format!(
            "; shard {}: {owned} of them (the samples i with i mod {} = {})",
            shard.text(),
            shard.count,
            shard.index - 1
        ));
    }
    if done > 0 {
        opening.push_str(&format!("; {done} done before, {} to run", owned - done));
    }
    let plural = if threads == 1 { "" } else { "s" };
    eprintln!("{opening}; {threads} thread{plural}");
    let progress = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressBar::with_draw_target(Some(owned as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    progress.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {per_sec}  {elapsed_precise} elapsed, {eta} left",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.set_position(done as u64);
    let start = Instant::now();
    let shared = SharedPrefix::of(sweep);
    let mut next = done;
    // A first batch of one run per thread times the runs; then batches of about BATCH_WALL
    // seconds (at least four runs per thread), so that threads seldom wait for the last run of
    // a batch while an interruption still loses little.
    let mut batch = threads;
    while next < owned {
        let end = (next + batch).min(owned);
        let rows: Vec<(Vec<String>, f64)> = pool.install(|| {
            (next..end)
                .into_par_iter()
                .map(|j| run_row(sweep, shard.sample(j), &shared))
                .collect()
        });
        for (row, wall) in &rows {
            writer.write_record(row).context("write results.csv")?;
            writeln!(timing, "{},{wall}", row[0]).context("write timings.csv")?;
        }
        writer.flush().context("flush results.csv")?;
        timing.flush().context("flush timings.csv")?;
        if next == done && end < owned {
            let per_run = start.elapsed().as_secs_f64() / (end - next) as f64;
            batch = ((BATCH_WALL / per_run.max(1e-9)) as usize).clamp(4 * threads, 256 * threads);
            progress.suspend(|| {
                eprintln!(
                    "estimated {} for the {} runs left (from the first {})",
                    duration_text(per_run * (owned - end) as f64),
                    owned - end,
                    end - next
                )
            });
        }
        progress.inc((end - next) as u64);
        next = end;
    }
    progress.finish_and_clear();
    drop(writer);
    let summary = if shard == Shard::WHOLE {
        Some(finish(sweep, &options.out, options.no_plots)?)
    } else {
        None
    };
    Ok(SweepReport {
        ran: owned - done,
        owned,
        total: sweep.count,
        wall_time: start.elapsed().as_secs_f64(),
        summary,
        shared_prefix: shared.prefix.as_ref().and_then(|p| {
            let used = shared.used.load(Ordering::Relaxed);
            (used > 0).then_some((p.arrival(), used))
        }),
        transfer_prefix: shared.prefix.as_ref().and_then(|p| {
            let used = shared.used_transfer.load(Ordering::Relaxed);
            p.transfer_start().filter(|_| used > 0).map(|t1| (t1, used))
        }),
    })
}
