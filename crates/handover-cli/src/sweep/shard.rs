//! Shards of a sweep and their manifests.
//!
//! Shard K of N (1 ≤ K ≤ N) owns the samples whose index i satisfies i mod N = K − 1: every
//! N-th sample, starting at K − 1 (cargo-nextest's `count:K/N`). Not contiguous blocks: a grid
//! varies its last key fastest, so a block would give one shard all the samples of one value of
//! the first key (one strategy, say), and the shards' run times would follow that key's cost;
//! taking every N-th sample gives each shard the same mix of the whole sweep, so the shards of
//! a job array take about the same time, and any complete shard is already a thinned-out
//! preview of the whole sweep.

use super::sample::Sweep;
use crate::error::CliError;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The name of a sweep directory's manifest.
pub const MANIFEST: &str = "manifest.json";

/// Shard `index` of `count` (1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, 1 ≤ K ≤ N.
    pub index: usize,
    /// N ≥ 1.
    pub count: usize,
}

impl Shard {
    /// The whole sweep: shard 1 of 1.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// `K/N`, with 1 ≤ K ≤ N.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let expected = "expected K/N with whole numbers 1 ≤ K ≤ N (e.g. 2/8), or `auto`";
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("--shard {text}: {expected}"))?;
        let (Ok(index), Ok(count)) = (k.trim().parse::<usize>(), n.trim().parse::<usize>()) else {
            return Err(format!("--shard {text}: {expected}"));
        };
        if index < 1 || index > count {
            return Err(format!("--shard {text}: {expected}"));
        }
        Ok(Shard { index, count })
    }

    /// K and N of a SLURM job-array task: K = (SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN) /
    /// SLURM_ARRAY_TASK_STEP + 1 (the step 1 when unset), N = SLURM_ARRAY_TASK_COUNT; an array
    /// that is not one range (SLURM_ARRAY_TASK_MAX, when set, tells) is refused. `var` reads an
    /// environment variable.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        let get = |name: &str| -> Result<usize, String> {
            let text = var(name).ok_or_else(|| {
                format!("--shard auto: {name} is not set: run inside a SLURM job array (sbatch --array=1-N), or give --shard K/N")
            })?;
            text.trim()
                .parse::<usize>()
                .map_err(|_| format!("--shard auto: {name}={text}: expected a whole number ≥ 0"))
        };
        let id = get("SLURM_ARRAY_TASK_ID")?;
        let min = get("SLURM_ARRAY_TASK_MIN")?;
        let count = get("SLURM_ARRAY_TASK_COUNT")?;
        let step = match var("SLURM_ARRAY_TASK_STEP") {
            Some(_) => get("SLURM_ARRAY_TASK_STEP")?.max(1),
            None => 1,
        };
        let offset = id.checked_sub(min).ok_or_else(|| {
            format!("--shard auto: SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}")
        })?;
        let index = offset / step + 1;
        // An array of a list of tasks (--array=3,7) is not one range: its tasks would not be
        // shards 1..N of one split.
        let one_range = match var("SLURM_ARRAY_TASK_MAX") {
            Some(_) => {
                let max = get("SLURM_ARRAY_TASK_MAX")?;
                max >= min && (max - min) % step == 0 && (max - min) / step + 1 == count
            }
            None => true,
        };
        if count == 0 || offset % step != 0 || index > count || !one_range {
            return Err(format!(
                "--shard auto: task {id} of an array from {min} with step {step} and {count} tasks is not one of tasks 1..{count}: the array must be one range (--array=1-N); to rerun some shards, give --shard K/N"
            ));
        }
        Ok(Shard { index, count })
    }

    /// The j-th sample this shard owns.
    pub fn sample(&self, j: usize) -> usize {
        self.index - 1 + j * self.count
    }

    /// How many of `total` samples this shard owns.
    pub fn owned(&self, total: usize) -> usize {
        let first = self.index - 1;
        if total > first {
            (total - first - 1) / self.count + 1
        } else {
            0
        }
    }

    /// `2/8`.
    pub fn text(&self) -> String {
        format!("{}/{}", self.index, self.count)
    }
}

/// The samples a shard owns: `count` indices `first`, `first + step`, ….
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Owned {
    /// The first index (K − 1).
    pub first: usize,
    /// The step between indices (N).
    pub step: usize,
    /// How many.
    pub count: usize,
}

/// The base scenario as a manifest keeps it: where it came from and its text.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ManifestBase {
    /// `preset NAME`, the file's path, or `default`.
    pub origin: String,
    /// The scenario text.
    pub text: String,
}

/// `manifest.json` of a sweep's output directory: which sweep, which shard, which samples, which
/// tool. It holds the sweep file and the base scenario's text, so that a merge needs nothing
/// else.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// `handover`.
    pub tool: String,
    /// The tool's version.
    pub version: String,
    /// The sweep's name.
    pub sweep: String,
    /// The sweep's hash (also the last column of every row of `results.csv`).
    pub sweep_hash: String,
    /// SHA-256 of the sweep file's text.
    pub sweep_file_sha256: String,
    /// SHA-256 of the base scenario as resolved (every key with its value, as TOML).
    pub base_sha256: String,
    /// Samples of the whole sweep.
    pub samples: usize,
    /// This shard (1/1 for a whole sweep).
    pub shard: Shard,
    /// How samples are assigned to shards.
    pub assignment: String,
    /// The samples this shard owns.
    pub owned: Owned,
    /// The sweep file, as given.
    pub sweep_file: String,
    /// The sweep file's text.
    pub sweep_text: String,
    /// The base scenario.
    pub base: ManifestBase,
}

impl Manifest {
    /// The manifest of `shard` of `sweep`.
    pub fn new(sweep: &Sweep, shard: Shard) -> Manifest {
        Manifest {
            tool: "handover".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            sweep: sweep.name.clone(),
            sweep_hash: sweep.hash.clone(),
            sweep_file_sha256: sweep.file_sha256.clone(),
            base_sha256: sweep.base_sha256.clone(),
            samples: sweep.count,
            shard,
            assignment: "sample i belongs to shard K of N when i mod N = K - 1".into(),
            owned: Owned {
                first: shard.index - 1,
                step: shard.count,
                count: shard.owned(sweep.count),
            },
            sweep_file: sweep.file.display().to_string(),
            sweep_text: sweep.text.clone(),
            base: ManifestBase {
                origin: sweep.base_name(),
                text: sweep.base.text.clone(),
            },
        }
    }

    /// Reads `DIR/manifest.json`.
    pub fn read(dir: &Path) -> Result<Manifest, CliError> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            CliError::bad_input(format!(
                "{}: cannot read the manifest ({e}): {} is not the output directory of `handover sweep`",
                path.display(),
                dir.display()
            ))
        })?;
        serde_json::from_str(&text).map_err(|e| {
            CliError::bad_input(format!("{}: not a sweep manifest: {e}", path.display()))
        })
    }

    /// Writes `DIR/manifest.json`.
    pub fn write(&self, dir: &Path) -> Result<(), CliError> {
        let path = dir.join(MANIFEST);
        let mut text = serde_json::to_string_pretty(self).context("manifest as JSON")?;
        text.push('\n');
        std::fs::write(&path, text).with_context(|| format!("{}: cannot write", path.display()))?;
        Ok(())
    }

    /// The sweep this manifest describes (its hash included), without reading any file.
    pub fn sweep(&self, dir: &Path) -> Result<Sweep, CliError> {
        use crate::load::{Origin, Source};
        let origin = match self.base.origin.strip_prefix("preset ") {
            Some(name) => Origin::Preset(name.to_owned()),
            None if self.base.origin == "default" => Origin::Default,
            None => Origin::File(self.base.origin.clone()),
        };
        let base = Source {
            origin,
            text: self.base.text.clone(),
        };
        let file = Path::new(&self.sweep_file);
        let in_manifest = |e: CliError| match e {
            CliError::BadInput(lines) => CliError::BadInput(
                lines
                    .into_iter()
                    .map(|l| format!("{}: {l}", dir.join(MANIFEST).display()))
                    .collect(),
            ),
            other => other,
        };
        let spec = super::spec::SweepSpec::parse(file, &self.sweep_text).map_err(in_manifest)?;
        let mut sweep =
            Sweep::new(file, self.sweep_text.clone(), spec, base).map_err(in_manifest)?;
        sweep.hash = self.sweep_hash.clone();
        sweep.file_sha256 = self.sweep_file_sha256.clone();
        sweep.base_sha256 = self.base_sha256.clone();
        Ok(sweep)
    }
}

/// Checks the complete lines `text` of a shard's `results.csv` against its sweep: the sweep's
/// `header`, then one row per owned sample in order (at most `owned`), each carrying `hash`.
/// Returns how many rows there are; the error says what is wrong, without the file's name. Both
/// a resume and a merge check a shard's rows with this.
pub fn check_rows(
    text: &[u8],
    header: &[String],
    hash: &str,
    shard: Shard,
    owned: usize,
) -> Result<usize, String> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(text);
    let found: Vec<String> = reader
        .headers()
        .map_err(|e| format!("it is damaged: {e}"))?
        .iter()
        .map(str::to_owned)
        .collect();
    if found != header {
        return Err(format!(
            "its columns are not this sweep's (expected {})",
            header.join(",")
        ));
    }
    let hash_col = header.len() - 1;
    let mut n = 0usize;
    for record in reader.records() {
        let record = record.map_err(|e| format!("it is damaged: {e}"))?;
        if n >= owned {
            return Err(format!("it holds more rows than the {owned} samples"));
        }
        let row_hash = record.get(hash_col).unwrap_or("");
        if row_hash != hash {
            return Err(format!(
                "row {} is of another sweep (sweep_hash {row_hash}, expected {hash})",
                n + 1
            ));
        }
        let expected = shard.sample(n);
        if record.get(0) != Some(expected.to_string().as_str()) {
            return Err(format!(
                "row {} is sample {}, expected {expected}",
                n + 1,
                record.get(0).unwrap_or("")
            ));
        }
        n += 1;
    }
    Ok(n)
}

/// Whether sample `i` is among the first `rows` samples of `shard`.
pub fn among_first(shard: Shard, rows: usize, i: usize) -> bool {
    let first = shard.index - 1;
    i >= first && (i - first) % shard.count == 0 && (i - first) / shard.count < rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_samples() {
        for total in [0, 1, 5, 12, 13] {
            for n in 1..=7 {
                let mut seen = vec![0; total];
                for k in 1..=n {
                    let s = Shard { index: k, count: n };
                    for j in 0..s.owned(total) {
                        seen[s.sample(j)] += 1;
                    }
                    assert!(s.sample(s.owned(total)) >= total);
                }
                assert!(seen.iter().all(|&c| c == 1), "{total} {n}: {seen:?}");
            }
        }
    }

    #[test]
    fn shard_text_is_checked() {
        assert_eq!(Shard::parse("2/8"), Ok(Shard { index: 2, count: 8 }));
        for bad in ["0/3", "4/3", "3", "a/b", "1/0", "-1/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn slurm_variables_give_the_shard() {
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |name: &str| {
                vars.iter()
                    .find(|(k, _)| *k == name)
                    .map(|(_, v)| v.to_string())
            }
        };
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "12"),
            ("SLURM_ARRAY_TASK_MIN", "10"),
            ("SLURM_ARRAY_TASK_COUNT", "5"),
        ]));
        assert_eq!(s, Ok(Shard { index: 3, count: 5 }));
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ]));
        assert_eq!(s, Ok(Shard { index: 3, count: 3 }));
        let list = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ]));
        assert!(list.unwrap_err().contains("one range"));
        let missing = Shard::from_slurm(env(&[("SLURM_ARRAY_TASK_ID", "1")]));
        assert!(missing.unwrap_err().contains("SLURM_ARRAY_TASK_MIN"));
        let outside = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "9"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ]));
        assert!(outside.unwrap_err().contains("one range"));
    }
}
