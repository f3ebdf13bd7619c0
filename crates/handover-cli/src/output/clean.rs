//! Cleaning an output directory before a run: the files an earlier run wrote there would
//! otherwise sit beside the new ones (the plots of a run with plots beside a rerun with
//! `--no-plots`, the temporary file of a killed run).

use super::outputs;
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Files a run writes besides those of [`outputs`]: the summary, written last by
/// [`super::write_outputs`].
const OTHER_OUTPUTS: [&str; 1] = ["summary.json"];

/// The names of every file a run writes into its output directory.
pub fn output_names() -> Vec<String> {
    let mut names: Vec<String> = outputs(true, true).iter().map(|o| o.file_name()).collect();
    for name in OTHER_OUTPUTS {
        if !names.iter().any(|n| n == name) {
            names.push(name.to_owned());
        }
    }
    names
}

/// The process id in `file`, when it is the temporary name of one of `names` as
/// [`super::temporary_path`] makes it: `.{stem}.partial-{pid}.{ext}` for `{stem}.{ext}`.
fn partial_of(file: &str, names: &[String]) -> Option<u32> {
    let rest = file.strip_prefix('.')?;
    let (stem, tail) = rest.split_once(".partial-")?;
    let (pid, ext) = tail.split_once('.')?;
    let pid: u32 = pid
        .bytes()
        .all(|b| b.is_ascii_digit())
        .then(|| pid.parse().ok())??;
    names
        .iter()
        .any(|n| n.rsplit_once('.') == Some((stem, ext)))
        .then_some(pid)
}

/// Whether process `pid` is running (on Linux, where `/proc` says so; elsewhere taken as not,
/// so that a stray file is always removed).
fn running(pid: u32) -> bool {
    pid == std::process::id() || Path::new("/proc").join(pid.to_string()).is_dir()
}

/// Removes from `dir` the outputs of an earlier run — `summary.json`, `events.csv`,
/// `trajectory.csv`, every plot (PNG and SVG), `report.html`, `poses.png`, `poses.svg` — and the
/// temporary `.NAME.partial-PID.EXT` files of runs that are no longer running; nothing else (a
/// user's other files stay). The summary goes first: an earlier summary beside this run's
/// partial outputs would make them look complete. Returns the paths removed.
pub fn remove_earlier_outputs(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let names = output_names();
    let mut doomed: Vec<PathBuf> = names.iter().map(|n| dir.join(n)).collect();
    doomed.sort_by_key(|p| !p.ends_with("summary.json"));
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list the output directory {}", dir.display()))?;
    for entry in entries {
        let entry =
            entry.with_context(|| format!("cannot list the output directory {}", dir.display()))?;
        let name = entry.file_name();
        if let Some(pid) = name.to_str().and_then(|n| partial_of(n, &names)) {
            if !running(pid) {
                doomed.push(entry.path());
            }
        }
    }
    let mut removed = Vec::new();
    for path in doomed {
        // Only files: a directory a user named like an output is theirs.
        match std::fs::symlink_metadata(&path) {
            Ok(meta) if !meta.is_dir() => {
                std::fs::remove_file(&path).with_context(|| {
                    format!("cannot remove the earlier output {}", path.display())
                })?;
                removed.push(path);
            }
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(e).with_context(|| format!("cannot inspect {}", path.display()));
            }
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_names_are_recognised_only_for_outputs() {
        let names = output_names();
        assert_eq!(
            partial_of(".trajectory.partial-1234.csv", &names),
            Some(1234)
        );
        assert_eq!(partial_of(".forces.partial-7.svg", &names), Some(7));
        assert_eq!(partial_of(".trajectory.partial-12x.csv", &names), None);
        assert_eq!(partial_of(".trajectory.partial-12.txt", &names), None);
        assert_eq!(partial_of(".notes.partial-12.csv", &names), None);
        assert_eq!(partial_of("trajectory.partial-12.csv", &names), None);
    }
}
