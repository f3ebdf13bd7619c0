//! `handover sweep SWEEP.toml`: many full simulations of one base scenario with some keys varied
//! (a grid, or seeded random samples), in parallel, streamed to `results.csv` in sample order,
//! resumable, with outcome maps and a text summary.
//!
//! A sweep file:
//!
//! ```toml
//! name = "cap-duration"
//! base = { preset = "fig1" }          # or { file = "my-scenario.toml" }, relative to this file
//! mode = "grid"                       # or "random", with `samples` and `seed`
//! [set]                               # fixed overrides of every sample (dotted keys)
//! "contact.friction" = "coulomb"
//! [[vary]]
//! key = "receiver.load_cap"
//! range = { from = 0.0, to = 0.1, count = 6 }   # or values = [...]; random: uniform/normal
//! [[vary]]
//! key = "giver.strategy"
//! values = ["receiver-initiated", "giver-initiated"]
//! [map]
//! x = "receiver.load_cap"
//! y = "timeline.transfer_duration"
//! value = "giver_release_time"        # optional: a numeric column to map too
//! ```
//!
//! Each sample's overrides go through the same loading and validation as `--set`; a sample that
//! is invalid or whose simulation fails is a row with its error, not the end of the sweep.
//! Results are deterministic whatever the number of jobs (random samples draw from a generator
//! seeded by the seed and the sample's index); wall times go to `timings.csv` so that
//! `results.csv` of a resumed sweep is byte for byte that of an uninterrupted one.

use crate::error::CliError;
use crate::load::{load, Source};
use anyhow::Context;
use handover::analysis::{Outcome, RunMetrics};
use handover::sim::{NoObserver, Termination};
use handover::strategy::SplitMix64;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A sweep file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Name, for the output directory (default: the file's stem).
    pub name: Option<String>,
    /// The base scenario.
    pub base: Base,
    /// `grid` (default) or `random`.
    #[serde(default)]
    pub mode: Mode,
    /// Number of random samples.
    pub samples: Option<usize>,
    /// Seed of the random samples.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Fixed overrides applied to every sample, by dotted key.
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// The varied keys.
    pub vary: Vec<Vary>,
    /// The map to draw.
    pub map: Option<MapSpec>,
}

fn default_seed() -> u64 {
    1
}

/// The base scenario of a sweep.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    /// An embedded preset.
    pub preset: Option<String>,
    /// A scenario file, relative to the sweep file.
    pub file: Option<PathBuf>,
}

/// Grid or random sampling.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Every combination of the listed values.
    #[default]
    Grid,
    /// `samples` independent draws.
    Random,
}

/// One varied key.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    /// Dotted scenario key, as for `--set`.
    pub key: String,
    /// Explicit values (grid), or the choices drawn from uniformly (random).
    pub values: Option<Vec<toml::Value>>,
    /// `count` evenly spaced values from `from` to `to` (grid).
    pub range: Option<Range>,
    /// Uniform on [low, high] (random).
    pub uniform: Option<[f64; 2]>,
    /// Normal with [mean, standard deviation] (random).
    pub normal: Option<[f64; 2]>,
}

/// Evenly spaced values.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// How many (≥ 1; 1 gives `from`).
    pub count: usize,
}

/// A map of two varied keys.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// Key along x.
    pub x: String,
    /// Key along y.
    pub y: String,
    /// A numeric result column mapped as well.
    pub value: Option<String>,
}

/// A sweep ready to run: the spec, where it came from, and its expanded samples.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The spec.
    pub spec: SweepSpec,
    /// Its name.
    pub name: String,
    /// The base scenario's source.
    pub base: Source,
    /// The varied keys, in order.
    pub keys: Vec<String>,
    /// Number of samples.
    pub count: usize,
    /// The grid values of each varied key (grid mode; empty lists in random mode).
    grids: Vec<Vec<toml::Value>>,
}

fn bad(file: &Path, message: impl std::fmt::Display) -> CliError {
    CliError::bad_input(format!("{}: {message}", file.display()))
}

impl Vary {
    /// The grid values of this key.
    fn grid(&self, file: &Path) -> Result<Vec<toml::Value>, CliError> {
        match (&self.values, &self.range) {
            (Some(v), None) if !v.is_empty() => Ok(v.clone()),
            (None, Some(r)) if r.count >= 1 && r.from.is_finite() && r.to.is_finite() => Ok((0
                ..r.count)
                .map(|k| {
                    let s = if r.count == 1 {
                        0.0
                    } else {
                        k as f64 / (r.count - 1) as f64
                    };
                    toml::Value::Float(r.from + s * (r.to - r.from))
                })
                .collect()),
            _ => Err(bad(
                file,
                format!(
                    "vary `{}`: expected either a non-empty `values` list or `range = {{ from, to, count ≥ 1 }}` for a grid",
                    self.key
                ),
            )),
        }
    }

    /// One random draw of this key.
    fn draw(&self, rng: &mut SplitMix64) -> toml::Value {
        if let Some([lo, hi]) = self.uniform {
            return toml::Value::Float(lo + (hi - lo) * rng.uniform());
        }
        if let Some([mean, sd]) = self.normal {
            return toml::Value::Float(mean + sd * rng.normal());
        }
        let values = self.values.as_deref().unwrap_or(&[]);
        let k = ((rng.uniform() * values.len() as f64) as usize).min(values.len() - 1);
        values[k].clone()
    }

    fn check_random(&self, file: &Path) -> Result<(), CliError> {
        let ok = match (&self.uniform, &self.normal, &self.values) {
            (Some([lo, hi]), None, None) => lo.is_finite() && hi.is_finite() && lo <= hi,
            (None, Some([m, sd]), None) => m.is_finite() && sd.is_finite() && *sd >= 0.0,
            (None, None, Some(v)) => !v.is_empty(),
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            Err(bad(
                file,
                format!(
                    "vary `{}`: expected exactly one of `uniform = [low, high]`, `normal = [mean, sd]` or `values = [...]` for random samples",
                    self.key
                ),
            ))
        }
    }
}

/// The textual form of a value, as `--set` reads it.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => format!("{f:?}"),
        other => other.to_string(),
    }
}

/// The value as a results column shows it.
fn value_cell(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        other => other.to_string(),
    }
}

impl Sweep {
    /// Reads and checks a sweep file.
    pub fn read(path: &Path) -> Result<Sweep, CliError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad(path, format!("cannot read the sweep file: {e}")))?;
        let spec: SweepSpec = toml::from_str(&text).map_err(|e| {
            let at = e
                .span()
                .map(|s| {
                    let line = text[..s.start].matches('\n').count() + 1;
                    let col = s.start - text[..s.start].rfind('\n').map_or(0, |p| p + 1) + 1;
                    format!(":{line}:{col}")
                })
                .unwrap_or_default();
            CliError::bad_input(format!("{}{at}: {}", path.display(), e.message()))
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let in_file = |e: CliError| match e {
            CliError::BadInput(lines) => CliError::BadInput(
                lines
                    .into_iter()
                    .map(|l| format!("{}: base: {l}", path.display()))
                    .collect(),
            ),
            other => other,
        };
        let base = match (&spec.base.preset, &spec.base.file) {
            (Some(p), None) => Source::new(None, Some(p)).map_err(in_file)?,
            (None, Some(f)) => Source::new(Some(&dir.join(f)), None).map_err(in_file)?,
            _ => return Err(bad(
                path,
                "base: expected exactly one of `preset = \"NAME\"` or `file = \"SCENARIO.toml\"`",
            )),
        };
        if spec.vary.is_empty() {
            return Err(bad(path, "vary: expected at least one [[vary]] key"));
        }
        let keys: Vec<String> = spec.vary.iter().map(|v| v.key.clone()).collect();
        let mut grids = vec![Vec::new(); spec.vary.len()];
        let count = match spec.mode {
            Mode::Grid => {
                let mut n = 1usize;
                for (j, v) in spec.vary.iter().enumerate() {
                    grids[j] = v.grid(path)?;
                    n = n.saturating_mul(grids[j].len());
                }
                n
            }
            Mode::Random => {
                for v in &spec.vary {
                    v.check_random(path)?;
                }
                match spec.samples {
                    Some(n) if n >= 1 => n,
                    _ => {
                        return Err(bad(
                            path,
                            "samples: expected a whole number ≥ 1 for random samples",
                        ))
                    }
                }
            }
        };
        if let Some(m) = &spec.map {
            for k in [&m.x, &m.y] {
                if !keys.contains(k) {
                    return Err(bad(
                        path,
                        format!(
                            "map: `{k}` is not a varied key (expected one of {})",
                            keys.join(", ")
                        ),
                    ));
                }
            }
        }
        let name = spec.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        });
        let sweep = Sweep {
            spec,
            name,
            base,
            keys,
            count,
            grids,
        };
        // Every fixed override and the first sample must load: a typo fails now, not per row.
        load(sweep.base.clone(), &sweep.sets(0)).map_err(in_file)?;
        Ok(sweep)
    }

    /// The values of sample `index`, one per varied key.
    pub fn values(&self, index: usize) -> Vec<toml::Value> {
        match self.spec.mode {
            Mode::Grid => {
                let mut k = index;
                let mut out = vec![toml::Value::Boolean(false); self.keys.len()];
                // The last key varies fastest.
                for (j, g) in self.grids.iter().enumerate().rev() {
                    out[j] = g[k % g.len()].clone();
                    k /= g.len();
                }
                out
            }
            Mode::Random => self
                .spec
                .vary
                .iter()
                .enumerate()
                .map(|(j, v)| {
                    let mut rng = SplitMix64::new(
                        self.spec
                            .seed
                            .wrapping_mul(0x2545_F491_4F6C_DD1D)
                            .wrapping_add((index as u64) << 16)
                            .wrapping_add(j as u64),
                    );
                    rng.uniform();
                    v.draw(&mut rng)
                })
                .collect(),
        }
    }

    /// The `--set` overrides of sample `index`: the fixed ones, then the varied ones.
    pub fn sets(&self, index: usize) -> Vec<String> {
        let mut sets: Vec<String> = self
            .spec
            .set
            .iter()
            .map(|(k, v)| format!("{k}={}", value_text(v)))
            .collect();
        for (k, v) in self.keys.iter().zip(self.values(index)) {
            sets.push(format!("{k}={}", value_text(&v)));
        }
        sets
    }

    /// The header of `results.csv`.
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["sample".to_string()];
        h.extend(self.keys.iter().cloned());
        h.extend(RESULT_COLUMNS.iter().map(|s| s.to_string()));
        h
    }
}

/// The result columns after the varied keys.
pub const RESULT_COLUMNS: [&str; 14] = [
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
    "steps",
    "end_time [s]",
];

fn cell(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x}"),
        _ => String::new(),
    }
}

/// Runs sample `index`: its row of `results.csv` and its wall time.
fn run_sample(sweep: &Sweep, index: usize) -> (Vec<String>, f64) {
    let start = Instant::now();
    let mut row = vec![index.to_string()];
    let values = sweep.values(index);
    row.extend(values.iter().map(value_cell));
    let result = (|| -> Result<Vec<String>, String> {
        let sets = sweep.sets(index);
        let loaded = load(sweep.base.clone(), &sets).map_err(|e| e.to_string())?;
        let mut sim = loaded.build().map_err(|e| e.to_string())?;
        sim.options.record_interval = None;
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

/// How many complete rows `results.csv` already holds, after cutting a partial last line.
fn completed_rows(path: &Path, header: &[String]) -> Result<usize, CliError> {
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .with_context(|| format!("{}: cannot open to resume", path.display()))?;
    let mut text = String::new();
    file.read_to_string(&mut text)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let keep = text.rfind('\n').map_or(0, |p| p + 1);
    if keep < text.len() {
        file.set_len(keep as u64)
            .with_context(|| format!("{}: cannot cut its partial last line", path.display()))?;
    }
    file.seek(SeekFrom::Start(0)).context("seek")?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(BufReader::new(&file).take(keep as u64));
    let found: Vec<String> = reader
        .headers()
        .map_err(|e| CliError::bad_input(format!("{}: cannot resume: {e}", path.display())))?
        .iter()
        .map(str::to_owned)
        .collect();
    if found != header {
        return Err(CliError::bad_input(format!(
            "{}: cannot resume: its columns are not this sweep's (expected {})",
            path.display(),
            header.join(",")
        )));
    }
    let mut n = 0usize;
    for record in reader.records() {
        let record = record
            .map_err(|e| CliError::bad_input(format!("{}: cannot resume: {e}", path.display())))?;
        if record.get(0) != Some(n.to_string().as_str()) {
            return Err(CliError::bad_input(format!(
                "{}: cannot resume: row {} is sample {:?}, expected {n}",
                path.display(),
                n + 1,
                record.get(0)
            )));
        }
        n += 1;
    }
    Ok(n)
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
}

/// What a finished sweep reports.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// Samples run now (not counting those resumed past).
    pub ran: usize,
    /// Samples in all.
    pub total: usize,
    /// Wall time of this invocation [s].
    pub wall_time: f64,
    /// The text summary.
    pub summary: String,
}

/// Runs the sweep, streaming rows to `results.csv` (flushed after each batch of runs in flight).
pub fn run_sweep(sweep: &Sweep, options: &SweepOptions) -> Result<SweepReport, CliError> {
    std::fs::create_dir_all(&options.out).with_context(|| {
        format!(
            "{}: cannot create the output directory",
            options.out.display()
        )
    })?;
    let results = options.out.join("results.csv");
    let timings = options.out.join("timings.csv");
    let header = sweep.header();
    let done = if options.resume && results.exists() {
        completed_rows(&results, &header)?
    } else {
        0
    };
    if done == 0 {
        let mut w = csv::Writer::from_path(&results)
            .with_context(|| format!("{}: cannot create", results.display()))?;
        w.write_record(&header).context("write header")?;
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
    let progress = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressBar::with_draw_target(Some(sweep.count as u64), ProgressDrawTarget::stderr())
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
    let batch = 4 * threads;
    let mut next = done;
    while next < sweep.count {
        let end = (next + batch).min(sweep.count);
        let rows: Vec<(Vec<String>, f64)> = pool.install(|| {
            (next..end)
                .into_par_iter()
                .map(|i| run_sample(sweep, i))
                .collect()
        });
        for (k, (row, wall)) in rows.iter().enumerate() {
            writer.write_record(row).context("write results.csv")?;
            writeln!(timing, "{},{wall}", next + k).context("write timings.csv")?;
        }
        writer.flush().context("flush results.csv")?;
        timing.flush().context("flush timings.csv")?;
        progress.inc((end - next) as u64);
        next = end;
    }
    progress.finish_and_clear();
    drop(writer);
    let mut wanted: Vec<&str> = sweep.keys.iter().map(String::as_str).collect();
    wanted.push("outcome");
    if let Some(v) = sweep.spec.map.as_ref().and_then(|m| m.value.as_deref()) {
        wanted.push(v);
    }
    let table = read_results(&results, &wanted)?;
    let summary = summarise(sweep, &table);
    crate::output::write_file(&options.out.join("summary.txt"), |w| {
        w.write_all(summary.as_bytes())?;
        Ok(())
    })
    .context("write summary.txt")?;
    if !options.no_plots {
        if let Some(map) = &sweep.spec.map {
            crate::sweep_map::draw_maps(sweep, map, &table, &options.out)
                .context("draw the maps")?;
        }
    }
    Ok(SweepReport {
        ran: sweep.count - done,
        total: sweep.count,
        wall_time: start.elapsed().as_secs_f64(),
        summary,
    })
}

/// `results.csv` as a header and rows of cells.
#[derive(Debug, Clone)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header
            .iter()
            .position(|h| h == name || h.split(" [").next() == Some(name))
    }
}

/// The columns of `results.csv` named in `wanted` (by name, with or without its unit): only what
/// the summary and the maps use is kept in memory.
fn read_results(path: &Path, wanted: &[&str]) -> Result<Table, CliError> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let all: Vec<String> = reader
        .headers()
        .context("results header")?
        .iter()
        .map(str::to_owned)
        .collect();
    let keep: Vec<usize> = (0..all.len())
        .filter(|&c| {
            wanted
                .iter()
                .any(|w| all[c] == *w || all[c].split(" [").next() == Some(w))
        })
        .collect();
    let header = keep.iter().map(|&c| all[c].clone()).collect();
    let mut rows = Vec::new();
    for r in reader.records() {
        let r = r.context("results row")?;
        rows.push(
            keep.iter()
                .map(|&c| r.get(c).unwrap_or("").to_owned())
                .collect(),
        );
    }
    Ok(Table { header, rows })
}

/// Outcome counts, per combination of the values of the unmapped varied keys that take words
/// (all rows together when there are none).
pub fn summarise(sweep: &Sweep, table: &Table) -> String {
    let outcome_col = table.column("outcome").unwrap_or(0);
    // Group by the unmapped keys whose values are words (a strategy, a behaviour), never by a
    // number: a random number makes as many groups as samples.
    let categorical = |k: &String| {
        table
            .column(k)
            .is_some_and(|c| table.rows.iter().all(|r| r[c].parse::<f64>().is_err()))
    };
    let facet_keys: Vec<&String> = sweep
        .keys
        .iter()
        .filter(|k| {
            sweep
                .spec
                .map
                .as_ref()
                .is_none_or(|m| **k != m.x && **k != m.y)
        })
        .filter(|k| categorical(k))
        .collect();
    let mut groups: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    for row in &table.rows {
        let facet = facet_keys
            .iter()
            .filter_map(|k| table.column(k).map(|c| format!("{k} = {}", row[c])))
            .collect::<Vec<_>>()
            .join(", ");
        let facet = if facet.is_empty() {
            "all samples".into()
        } else {
            facet
        };
        *groups
            .entry(facet)
            .or_default()
            .entry(row[outcome_col].clone())
            .or_default() += 1;
    }
    let mut s = format!("sweep {}: {} samples\n", sweep.name, table.rows.len());
    for (facet, counts) in groups {
        let total: usize = counts.values().sum();
        let parts: Vec<String> = counts.iter().map(|(o, n)| format!("{o} {n}")).collect();
        s.push_str(&format!("  {facet}: {} ({total} runs)\n", parts.join(", ")));
    }
    s
}
