//! The sweep file: its schema, and the checks that make a bad file an error naming the file, the
//! `[[vary]]` entry, the value and what was expected.

use crate::error::CliError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// Number of random samples: a whole number ≥ 1 (`1e6` is accepted).
    pub samples: Option<toml::Value>,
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
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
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
    /// How many (≥ 2, or 1 when `from` = `to`).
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

/// A bad-input error naming the sweep file.
pub(crate) fn bad(file: &Path, message: impl std::fmt::Display) -> CliError {
    CliError::bad_input(format!("{}: {message}", file.display()))
}

/// A number as messages show it: the shortest text that reads back to it (`1e300`, `0.05`).
fn short(x: f64) -> String {
    format!("{x:?}")
}

impl SweepSpec {
    /// Parses a sweep file's text (`file` names it in messages).
    pub fn parse(file: &Path, text: &str) -> Result<SweepSpec, CliError> {
        toml::from_str(text).map_err(|e| {
            let at = e
                .span()
                .map(|s| {
                    let line = text[..s.start].matches('\n').count() + 1;
                    let col = s.start - text[..s.start].rfind('\n').map_or(0, |p| p + 1) + 1;
                    format!(":{line}:{col}")
                })
                .unwrap_or_default();
            CliError::bad_input(format!("{}{at}: {}", file.display(), e.message()))
        })
    }

    /// The number of random samples, checked.
    pub fn sample_count(&self, file: &Path) -> Result<usize, CliError> {
        let expected = "expected a whole number ≥ 1 for random samples";
        match &self.samples {
            None => Err(bad(file, format!("samples: missing: {expected}"))),
            Some(toml::Value::Integer(n)) if *n >= 1 => {
                usize::try_from(*n).map_err(|_| bad(file, format!("samples = {n}: {expected}")))
            }
            // 1e10 is a whole number written as a float; anything past 2^64 saturates, and is
            // refused by the sample limit.
            Some(toml::Value::Float(x)) if x.is_finite() && *x >= 1.0 && x.fract() == 0.0 => {
                Ok(*x as usize)
            }
            Some(toml::Value::Float(x)) => {
                Err(bad(file, format!("samples = {}: {expected}", short(*x))))
            }
            Some(other) => Err(bad(file, format!("samples = {other}: {expected}"))),
        }
    }

    /// Checks what the file alone can tell: each `[[vary]]` entry fits the mode, no key is varied
    /// twice or both fixed and varied, the map names varied keys.
    pub fn check(&self, file: &Path) -> Result<(), CliError> {
        if self.vary.is_empty() {
            return Err(bad(file, "vary: expected at least one [[vary]] key"));
        }
        let mut problems = Vec::new();
        let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
        for (j, v) in self.vary.iter().enumerate() {
            if let Some(first) = seen.insert(v.key.as_str(), j) {
                problems.push(format!(
                    "{}: vary `{}` is given twice ([[vary]] entries {} and {}): each key is varied once; list all its values in one entry",
                    file.display(),
                    v.key,
                    first + 1,
                    j + 1
                ));
            }
            if self.set.contains_key(&v.key) {
                problems.push(format!(
                    "{}: `{}` is both in [set] and varied: the fixed value would never run; remove one",
                    file.display(),
                    v.key
                ));
            }
            let checked = match self.mode {
                Mode::Grid => v.check_grid(),
                Mode::Random => v.check_random(),
            };
            if let Err(message) = checked {
                problems.push(format!(
                    "{}: vary `{}` ([[vary]] entry {}): {message}",
                    file.display(),
                    v.key,
                    j + 1
                ));
            }
        }
        if let Some(m) = &self.map {
            if m.x == m.y {
                problems.push(format!(
                    "{}: map: x = y = `{}`: expected two different varied keys",
                    file.display(),
                    m.x
                ));
            }
            for k in [&m.x, &m.y] {
                if !self.vary.iter().any(|v| &v.key == k) {
                    let keys: Vec<&str> = self.vary.iter().map(|v| v.key.as_str()).collect();
                    problems.push(format!(
                        "{}: map: `{k}` is not a varied key (expected one of {})",
                        file.display(),
                        keys.join(", ")
                    ));
                }
            }
        }
        if self.mode == Mode::Random {
            if let Err(e) = self.sample_count(file) {
                problems.push(e.to_string());
            }
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(CliError::BadInput(problems))
        }
    }
}

impl Vary {
    /// A grid entry: `values` or `range`, one of them.
    fn check_grid(&self) -> Result<(), String> {
        for (given, name) in [(self.uniform, "uniform"), (self.normal, "normal")] {
            if given.is_some() {
                return Err(format!(
                    "`{name}` is for random sweeps (mode = \"random\"); a grid takes `values = [...]` or `range = {{ from, to, count }}`"
                ));
            }
        }
        match (&self.values, &self.range) {
            (Some(_), Some(_)) => {
                Err("give either `values` or `range`, not both".into())
            }
            (Some(v), None) if v.is_empty() => {
                Err("values = []: expected at least one value".into())
            }
            (Some(_), None) => Ok(()),
            (None, Some(r)) => {
                if r.count == 0 {
                    Err("range.count = 0: expected a whole number ≥ 1".into())
                } else if r.count == 1 && r.from != r.to {
                    Err(format!(
                        "range = {{ from = {}, to = {}, count = 1 }}: one value cannot span two ends; expected count ≥ 2, or from = to",
                        short(r.from),
                        short(r.to)
                    ))
                } else if !r.from.is_finite() || !r.to.is_finite() {
                    Err(format!(
                        "range = {{ from = {}, to = {} }}: expected finite numbers",
                        short(r.from),
                        short(r.to)
                    ))
                } else {
                    Ok(())
                }
            }
            (None, None) => Err(
                "expected either a non-empty `values` list or `range = { from, to, count ≥ 1 }` for a grid"
                    .into(),
            ),
        }
    }

    /// A random entry: one of `uniform`, `normal` or `values`.
    fn check_random(&self) -> Result<(), String> {
        if self.range.is_some() {
            return Err(
                "`range` is for grid sweeps; random samples take `uniform = [low, high]`, `normal = [mean, sd]` or `values = [...]`"
                    .into(),
            );
        }
        let given: Vec<&str> = [
            (self.uniform.is_some(), "uniform"),
            (self.normal.is_some(), "normal"),
            (self.values.is_some(), "values"),
        ]
        .iter()
        .filter(|(g, _)| *g)
        .map(|(_, n)| *n)
        .collect();
        if given.len() > 1 {
            return Err(format!(
                "give one of `uniform`, `normal` or `values`, not {}",
                given.join(" and ")
            ));
        }
        if let Some([lo, hi]) = self.uniform {
            if !lo.is_finite() || !hi.is_finite() {
                return Err(format!(
                    "uniform = [{}, {}]: expected finite numbers",
                    short(lo),
                    short(hi)
                ));
            }
            if lo > hi {
                return Err(format!(
                    "uniform = [{}, {}]: expected low ≤ high (uniform = [{}, {}])",
                    short(lo),
                    short(hi),
                    short(hi),
                    short(lo)
                ));
            }
            return Ok(());
        }
        if let Some([mean, sd]) = self.normal {
            if !mean.is_finite() || !sd.is_finite() {
                return Err(format!(
                    "normal = [{}, {}]: expected finite numbers",
                    short(mean),
                    short(sd)
                ));
            }
            if sd < 0.0 {
                return Err(format!(
                    "normal = [{}, {}]: expected a standard deviation ≥ 0",
                    short(mean),
                    short(sd)
                ));
            }
            return Ok(());
        }
        match &self.values {
            Some(v) if v.is_empty() => Err("values = []: expected at least one value".into()),
            Some(_) => Ok(()),
            None => Err(
                "expected one of `uniform = [low, high]`, `normal = [mean, sd]` or `values = [...]` for random samples"
                    .into(),
            ),
        }
    }
}
