//! `handover sweep-merge DIR... --out DIR`: the shards of one sweep into the outputs of the whole
//! sweep, after checking that every shard is there exactly once, is of the same sweep, and is
//! complete. Nothing is written unless all of that holds.

use super::sample::Sweep;
use super::shard::{check_rows, Manifest, Shard};
use super::summary::finish;
use crate::error::CliError;
use anyhow::Context;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What a merge reports.
#[derive(Debug, Clone)]
pub struct MergeReport {
    /// The sweep's name.
    pub name: String,
    /// Shards merged.
    pub shards: usize,
    /// Samples of the sweep.
    pub samples: usize,
    /// The text summary.
    pub summary: String,
}

/// At most this many lines name missing shards; then a count.
const MAX_LISTED: usize = 20;

/// What makes two shards parts of the same sweep.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Identity {
    hash: String,
    shards: usize,
    samples: usize,
    version: String,
}

fn identity(m: &Manifest) -> Identity {
    Identity {
        hash: m.sweep_hash.clone(),
        shards: m.shard.count,
        samples: m.samples,
        version: m.version.clone(),
    }
}

fn describe(m: &Manifest) -> String {
    format!(
        "shard {} of sweep {} (hash {}, {} samples, handover {})",
        m.shard.text(),
        m.sweep,
        m.sweep_hash,
        m.samples,
        m.version
    )
}

/// Checks that the `results.csv` of shard `m` in `dir` is complete: the header of `sweep`, one
/// row per owned sample in order, each of this sweep, and no cut last line.
fn check_complete(dir: &Path, m: &Manifest, sweep: &Sweep) -> Result<(), String> {
    let path = dir.join("results.csv");
    let shard = m.shard;
    let owned = shard.owned(m.samples);
    let resume = format!(
        "finish it with `handover sweep {} --shard {} --out {} --resume`",
        m.sweep_file,
        shard.text(),
        dir.display()
    );
    let text = std::fs::read(&path).map_err(|e| {
        format!(
            "{}: shard {}: cannot read ({e})",
            path.display(),
            shard.text()
        )
    })?;
    if text.last() != Some(&b'\n') {
        return Err(format!(
            "{}: shard {} is incomplete: its last row is cut mid-line (the run was interrupted); {resume}",
            path.display(),
            shard.text()
        ));
    }
    let n = check_rows(&text, &sweep.header(), &m.sweep_hash, shard, owned)
        .map_err(|e| format!("{}: shard {}: {e}", path.display(), shard.text()))?;
    if n < owned {
        return Err(format!(
            "{}: shard {} is incomplete: {n} of its {owned} rows; {resume}",
            path.display(),
            shard.text()
        ));
    }
    Ok(())
}

/// The same directory, whatever the path's spelling (when both exist).
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// Checks the shards in `dirs` and writes the whole sweep's `results.csv` (rows in sample
/// order), `timings.csv`, `manifest.json`, then `summary.txt` and the maps as `handover sweep`
/// does ([`finish`]).
pub fn merge(dirs: &[PathBuf], out: &Path, no_plots: bool) -> Result<MergeReport, CliError> {
    if dirs.is_empty() {
        return Err(CliError::bad_input(
            "sweep-merge: expected at least one shard directory",
        ));
    }
    let mut problems = Vec::new();
    let mut shards: Vec<(&PathBuf, Manifest)> = Vec::new();
    for dir in dirs {
        match Manifest::read(dir) {
            Ok(m) => shards.push((dir, m)),
            Err(e) => problems.push(e.to_string()),
        }
        if same_dir(dir, out) {
            problems.push(format!(
                "--out {}: is one of the shard directories: write the merge elsewhere",
                out.display()
            ));
        }
    }
    if shards.is_empty() {
        return Err(CliError::BadInput(problems));
    }
    // The sweep is the one most directories hold (the first one's on a tie); the others are
    // foreign.
    let mut votes: BTreeMap<Identity, (usize, usize)> = BTreeMap::new();
    for (order, (_, m)) in shards.iter().enumerate() {
        votes.entry(identity(m)).or_insert((0, order)).0 += 1;
    }
    let reference = votes
        .iter()
        .max_by(|a, b| a.1 .0.cmp(&b.1 .0).then(b.1 .1.cmp(&a.1 .1)))
        .map(|(id, _)| id.clone())
        .ok_or_else(|| CliError::bad_input("sweep-merge: no shard"))?;
    let (first_dir, first) = shards
        .iter()
        .find(|(_, m)| identity(m) == reference)
        .map(|(d, m)| (*d, m.clone()))
        .ok_or_else(|| CliError::bad_input("sweep-merge: no shard"))?;
    let mut by_index: BTreeMap<usize, Vec<&PathBuf>> = BTreeMap::new();
    for (dir, m) in &shards {
        if identity(m) != reference {
            problems.push(format!(
                "{}: foreign shard: it holds {}, but {} holds {}",
                dir.display(),
                describe(m),
                first_dir.display(),
                describe(&first)
            ));
        } else {
            by_index.entry(m.shard.index).or_default().push(dir);
        }
    }
    for (k, given) in &by_index {
        if given.len() > 1 {
            let names: Vec<String> = given.iter().map(|d| d.display().to_string()).collect();
            problems.push(format!(
                "shard {k}/{} of sweep {} is given {} times: {}",
                reference.shards,
                first.sweep,
                given.len(),
                names.join(", ")
            ));
        }
    }
    let missing: Vec<usize> = (1..=reference.shards)
        .filter(|k| !by_index.contains_key(k))
        .collect();
    for &k in missing.iter().take(MAX_LISTED) {
        let shard = Shard {
            index: k,
            count: reference.shards,
        };
        problems.push(format!(
            "shard {} of sweep {} is missing ({} samples: i mod {} = {}); run it with `handover sweep {} --shard {}`",
            shard.text(),
            first.sweep,
            shard.owned(reference.samples),
            shard.count,
            k - 1,
            first.sweep_file,
            shard.text()
        ));
    }
    if missing.len() > MAX_LISTED {
        problems.push(format!(
            "… and {} more missing shards of sweep {}",
            missing.len() - MAX_LISTED,
            first.sweep
        ));
    }
    let sweep = first.sweep(first_dir)?;
    for (dir, m) in &shards {
        if identity(m) == reference {
            if let Err(message) = check_complete(dir, m, &sweep) {
                problems.push(message);
            }
        }
    }
    if !problems.is_empty() {
        return Err(CliError::BadInput(problems));
    }
    // All checked: write.
    let mut ordered: Vec<(&PathBuf, Manifest)> = shards;
    ordered.sort_by_key(|(_, m)| m.shard.index);
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output directory", out.display()))?;
    // results.csv and timings.csv under temporary names first, renamed once complete, so that
    // an interrupted merge leaves no file that looks like a whole sweep's.
    let results = out.join("results.csv");
    let results_tmp = crate::output::temporary_path(out, "results.csv");
    let timings_tmp = crate::output::temporary_path(out, "timings.csv");
    let written = (|| -> Result<(), CliError> {
        let mut readers = Vec::new();
        for (dir, _) in &ordered {
            let path = dir.join("results.csv");
            readers.push(
                csv::Reader::from_path(&path)
                    .with_context(|| format!("{}: cannot read", path.display()))?,
            );
        }
        let mut writer = csv::Writer::from_path(&results_tmp)
            .with_context(|| format!("{}: cannot create", results_tmp.display()))?;
        writer
            .write_record(sweep.header())
            .context("write results.csv")?;
        let mut record = csv::ByteRecord::new();
        let n = reference.shards;
        for i in 0..reference.samples {
            let (dir, _) = &ordered[i % n];
            let got = readers[i % n]
                .read_byte_record(&mut record)
                .with_context(|| format!("{}: read results.csv", dir.display()))?;
            if !got {
                return Err(CliError::Other(anyhow::anyhow!(
                    "{}: results.csv ended while merging (changed since it was checked?)",
                    dir.display()
                )));
            }
            writer
                .write_byte_record(&record)
                .context("write results.csv")?;
        }
        writer.flush().context("flush results.csv")?;
        drop(writer);
        write_timings(&ordered, &timings_tmp, reference.samples)?;
        std::fs::rename(&timings_tmp, out.join("timings.csv"))
            .with_context(|| format!("{}: cannot write timings.csv", out.display()))?;
        std::fs::rename(&results_tmp, &results)
            .with_context(|| format!("{}: cannot write", results.display()))?;
        Ok(())
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&results_tmp);
        let _ = std::fs::remove_file(&timings_tmp);
        return Err(e);
    }
    let n = reference.shards;
    Manifest::new(&sweep, Shard::WHOLE).write(out)?;
    let summary = finish(&sweep, out, no_plots)?;
    Ok(MergeReport {
        name: sweep.name.clone(),
        shards: n,
        samples: reference.samples,
        summary,
    })
}

/// The shards' `timings.csv` as one, in sample order (the last time of a sample run twice, by a
/// resume). A shard without one adds nothing: wall times are not results.
fn write_timings(
    shards: &[(&PathBuf, Manifest)],
    path: &Path,
    samples: usize,
) -> Result<(), CliError> {
    let mut times: BTreeMap<usize, String> = BTreeMap::new();
    for (dir, _) in shards {
        let Ok(text) = std::fs::read_to_string(dir.join("timings.csv")) else {
            continue;
        };
        for line in text.lines().skip(1) {
            if let Some((sample, wall)) = line.split_once(',') {
                if let Ok(i) = sample.parse::<usize>() {
                    if i < samples {
                        times.insert(i, wall.to_owned());
                    }
                }
            }
        }
    }
    let mut file = std::io::BufWriter::new(
        std::fs::File::create(path)
            .with_context(|| format!("{}: cannot create", path.display()))?,
    );
    writeln!(file, "sample,wall_time [s]").context("write timings.csv")?;
    for (i, wall) in times {
        writeln!(file, "{i},{wall}").context("write timings.csv")?;
    }
    file.flush().context("write timings.csv")?;
    Ok(())
}
