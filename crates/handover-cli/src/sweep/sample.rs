//! A sweep ready to run: its samples (grid points, or seeded random draws) computed from the
//! sample index alone, never enumerated, and the sweep's hash.

use super::run::RESULT_COLUMNS;
use super::spec::{bad, Mode, Range, SweepSpec, Vary};
use crate::error::CliError;
use crate::load::{load, Origin, Schema, Source};
use handover::strategy::SplitMix64;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The samples a sweep may have unless `--max-samples` raises the limit.
pub const DEFAULT_MAX_SAMPLES: usize = 1_000_000;

/// The column of `results.csv` that carries the sweep's hash.
pub const HASH_COLUMN: &str = "sweep_hash";

/// The values a grid takes along one varied key, computed on demand.
#[derive(Debug, Clone)]
enum Axis {
    /// Explicit values.
    Values(Vec<toml::Value>),
    /// Evenly spaced values.
    Range(Range),
}

impl Axis {
    fn len(&self) -> usize {
        match self {
            Axis::Values(v) => v.len(),
            Axis::Range(r) => r.count,
        }
    }

    fn get(&self, k: usize) -> toml::Value {
        match self {
            Axis::Values(v) => v[k].clone(),
            Axis::Range(r) => {
                // The ends exactly; between them the weighted mean of the ends, which gives the
                // nearest double to the decimal step more often than from + k·step.
                let last = r.count.saturating_sub(1);
                let v = if k == 0 {
                    r.from
                } else if k >= last {
                    r.to
                } else {
                    (r.from * (last - k) as f64 + r.to * k as f64) / last as f64
                };
                toml::Value::Float(v)
            }
        }
    }
}

/// A sweep ready to run: the spec, where it came from, and how to compute its samples.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The spec.
    pub spec: SweepSpec,
    /// Its name.
    pub name: String,
    /// The sweep file, as given.
    pub file: PathBuf,
    /// The sweep file's text.
    pub text: String,
    /// The base scenario's source.
    pub base: Source,
    /// The varied keys, in order.
    pub keys: Vec<String>,
    /// Per varied key: whether it is a float of the scenario, so that its column shows an
    /// integer given for it as the float it runs as (`1.0`).
    pub float_keys: Vec<bool>,
    /// Number of samples (`usize::MAX` when the grid has more).
    pub count: usize,
    /// Number of samples as a float, exact or not (a grid of 10⁵⁰ points).
    pub count_f64: f64,
    /// The sweep's hash: `sha256:` and 16 hex digits of SHA-256 over the hashes of the sweep file and of the
    /// base scenario as resolved (every key with its value). Empty until computed.
    pub hash: String,
    /// SHA-256 of the sweep file's text (hex).
    pub file_sha256: String,
    /// SHA-256 of the base scenario as resolved, written as TOML (hex).
    pub base_sha256: String,
    /// The grid's axes (grid mode; empty in random mode).
    axes: Vec<Axis>,
}

impl Vary {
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
}

/// The textual form of a value, as `--set` reads it.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => format!("{f:?}"),
        other => other.to_string(),
    }
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A key as the schema lists it: indices written `[]`.
fn schema_form(key: &str) -> String {
    let mut out = String::with_capacity(key.len());
    let mut in_index = false;
    for c in key.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push_str("[]");
            }
            ']' => in_index = false,
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

impl Sweep {
    /// Reads and checks a sweep file, resolves its base and computes the sweep's hash.
    pub fn read(path: &Path) -> Result<Sweep, CliError> {
        let text = crate::load::read_input(path, "sweep file")?;
        let spec = SweepSpec::parse(path, &text)?;
        let in_file = |e: CliError| match e {
            CliError::BadInput(lines) => CliError::BadInput(
                lines
                    .into_iter()
                    .map(|l| format!("{}: base: {l}", path.display()))
                    .collect(),
            ),
            other => other,
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        let base = match (&spec.base.preset, &spec.base.file) {
            (Some(p), None) => crate::load::source(None, Some(p)).map_err(in_file)?,
            (None, Some(f)) => crate::load::source(Some(&dir.join(f)), None).map_err(in_file)?,
            _ => return Err(bad(
                path,
                "base: expected exactly one of `preset = \"NAME\"` or `file = \"SCENARIO.toml\"`",
            )),
        };
        let mut sweep = Sweep::new(path, text, spec, base)?;
        // The base and the fixed overrides must load, and every varied key must exist: a typo
        // fails now, not per row. A varied value that is invalid is that sample's error row.
        let resolved = load(sweep.base.clone(), &[]).map_err(in_file)?;
        load(sweep.base.clone(), &sweep.fixed_sets()).map_err(in_file)?;
        let schema = Schema::new().map_err(anyhow::Error::from)?;
        for (j, key) in sweep.keys.iter().enumerate() {
            let form = schema_form(key);
            if !schema.keys().any(|k| k == form) {
                // The loader's message names the nearest valid key.
                let trial = [format!("{key}={}", value_text(&sweep.first_value(j)))];
                let message = match load(sweep.base.clone(), &trial) {
                    Err(e) => e.to_string(),
                    Ok(_) => format!("unknown key `{key}`"),
                };
                return Err(bad(
                    path,
                    format!("vary `{key}` ([[vary]] entry {}): {message}", j + 1),
                ));
            }
        }
        let resolved_text = toml::to_string(&resolved.scenario)
            .map_err(|e| CliError::Other(anyhow::anyhow!("the base scenario as TOML: {e}")))?;
        sweep.file_sha256 = sha256_hex(sweep.text.as_bytes());
        sweep.base_sha256 = sha256_hex(resolved_text.as_bytes());
        let both = format!("{}\n{}\n", sweep.file_sha256, sweep.base_sha256);
        // Prefixed, so that no reader takes the column for a number (`12e4…` parses as a float).
        sweep.hash = format!("sha256:{}", &sha256_hex(both.as_bytes())[..16]);
        Ok(sweep)
    }

    /// A sweep from its file's text and its base, checked as far as the file alone tells (no
    /// scenario is loaded and no hash computed: [`Sweep::read`] does both; a merge takes them
    /// from the shards' manifests).
    pub fn new(
        file: &Path,
        text: String,
        spec: SweepSpec,
        base: Source,
    ) -> Result<Sweep, CliError> {
        spec.check(file)?;
        let keys: Vec<String> = spec.vary.iter().map(|v| v.key.clone()).collect();
        let schema = handover::scenario::load::Schema::new().ok();
        let float_keys = keys
            .iter()
            .map(|k| schema.as_ref().is_some_and(|s| s.is_float(k)))
            .collect();
        let mut axes = Vec::new();
        let (count, count_f64) = match spec.mode {
            Mode::Grid => {
                for v in &spec.vary {
                    axes.push(match (&v.values, v.range) {
                        (Some(values), _) => Axis::Values(values.clone()),
                        (None, Some(r)) => Axis::Range(r),
                        // `check` has refused an entry with neither.
                        (None, None) => Axis::Values(Vec::new()),
                    });
                }
                axes.iter().fold((1usize, 1.0f64), |(n, x), a| {
                    (n.saturating_mul(a.len()), x * a.len() as f64)
                })
            }
            Mode::Random => {
                let n = spec.sample_count(file)?;
                (n, n as f64)
            }
        };
        let name = spec.name.clone().unwrap_or_else(|| {
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        });
        Ok(Sweep {
            spec,
            name,
            file: file.to_owned(),
            text,
            base,
            keys,
            float_keys,
            count,
            count_f64,
            hash: String::new(),
            file_sha256: String::new(),
            base_sha256: String::new(),
            axes,
        })
    }

    /// The number of samples as text: exact, or `1e50` past what a machine word counts.
    pub fn count_text(&self) -> String {
        if self.count < usize::MAX {
            self.count.to_string()
        } else {
            format!("{:e}", self.count_f64)
        }
    }

    /// Refuses a sweep of more than `max` samples, without enumerating any.
    pub fn check_size(&self, max: usize) -> Result<(), CliError> {
        if self.count <= max && self.count_f64 <= max as f64 {
            return Ok(());
        }
        let (shape, fewer) = if self.spec.mode == Mode::Grid {
            let sizes: Vec<String> = self.axes.iter().map(|a| a.len().to_string()).collect();
            (
                format!(" (a grid of {})", sizes.join(" × ")),
                "sample fewer points (mode = \"random\" with `samples`)",
            )
        } else {
            (String::new(), "lower `samples`")
        };
        Err(bad(
            &self.file,
            format!(
                "{} samples{shape}: more than the limit of {max} samples; raise the limit with --max-samples N, or {fewer}",
                self.count_text()
            ),
        ))
    }

    /// The first value of varied key `j` (a grid's first point, or a random draw of sample 0).
    fn first_value(&self, j: usize) -> toml::Value {
        match self.axes.get(j) {
            Some(a) if a.len() > 0 => a.get(0),
            _ => self.values(0).swap_remove(j),
        }
    }

    /// The values of sample `index`, one per varied key.
    pub fn values(&self, index: usize) -> Vec<toml::Value> {
        match self.spec.mode {
            Mode::Grid => {
                let mut k = index;
                let mut out = vec![toml::Value::Boolean(false); self.keys.len()];
                // The last key varies fastest.
                for (j, a) in self.axes.iter().enumerate().rev() {
                    out[j] = a.get(k % a.len());
                    k /= a.len();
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

    /// The fixed overrides of every sample, as `--set` arguments.
    pub fn fixed_sets(&self) -> Vec<String> {
        self.spec
            .set
            .iter()
            .map(|(k, v)| format!("{k}={}", value_text(v)))
            .collect()
    }

    /// The `--set` overrides of sample `index`: the fixed ones, then the varied ones.
    pub fn sets(&self, index: usize) -> Vec<String> {
        let mut sets = self.fixed_sets();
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
        h.push(HASH_COLUMN.to_string());
        h
    }

    /// How the base is named in a manifest: `preset NAME`, the file's path, or `default`.
    pub fn base_name(&self) -> String {
        match &self.base.origin {
            Origin::Preset(n) => format!("preset {n}"),
            Origin::File(p) => p.clone(),
            Origin::Default => "default".into(),
        }
    }
}
