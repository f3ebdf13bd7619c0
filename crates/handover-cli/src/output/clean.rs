//! Cleaning an output directory before a run: the files an earlier run wrote there would
//! otherwise sit beside the new ones (the plots of a run with plots beside a rerun with
//! `--no-plots`, the temporary file of a killed run).

use super::outputs;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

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
/// [`super::temporary_path`] makes it, `.{stem}.partial-{pid}.{ext}` for `{stem}.{ext}`, or the
/// name an earlier output is moved to before it is deleted, `.{stem}.earlier-{pid}.{ext}`.
fn partial_of(file: &str, names: &[String]) -> Option<u32> {
    let rest = file.strip_prefix('.')?;
    let (stem, tail) = rest
        .split_once(".partial-")
        .or_else(|| rest.split_once(EARLIER))?;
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

/// The tag of the names earlier outputs are moved to (`.{stem}.earlier-{pid}.{ext}`).
const EARLIER: &str = ".earlier-";

/// The hidden name an earlier output `path` of this process is moved to before it is deleted.
fn earlier_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (stem, ext) = name.rsplit_once('.').unwrap_or((&name, "tmp"));
    path.with_file_name(format!(".{stem}{EARLIER}{}.{ext}", std::process::id()))
}

/// Whether process `pid` is running (on Linux, where `/proc` says so; elsewhere taken as not,
/// so that a stray file is always removed).
fn running(pid: u32) -> bool {
    pid == std::process::id() || Path::new("/proc").join(pid.to_string()).is_dir()
}

/// The earlier outputs of a directory, moved out of their names and being deleted by a thread
/// of their own ([`remove_earlier_outputs`]); [`EarlierOutputs::finish`] (or dropping it) waits
/// until they are gone.
#[must_use = "the earlier outputs are deleted in the background until this is finished"]
pub struct EarlierOutputs {
    /// The paths the outputs had.
    pub removed: Vec<PathBuf>,
    deleting: Option<JoinHandle<Vec<String>>>,
}

impl EarlierOutputs {
    /// Waits until the earlier outputs are deleted; a file that could not be deleted (it keeps
    /// its hidden name, which the next run in the directory removes) is reported on stderr.
    pub fn finish(mut self) {
        self.wait();
    }

    fn wait(&mut self) {
        if let Some(deleting) = self.deleting.take() {
            for error in deleting.join().unwrap_or_default() {
                eprintln!("warning: {error}");
            }
        }
    }
}

impl Drop for EarlierOutputs {
    fn drop(&mut self) {
        self.wait();
    }
}

/// Removes from `dir` the outputs of an earlier run — `summary.json`, `events.csv`,
/// `trajectory.csv`, every plot (PNG and SVG), `report.html`, `poses.png`, `poses.svg` — and the
/// temporary `.NAME.partial-PID.EXT` files of runs that are no longer running; nothing else (a
/// user's other files stay). The summary goes first: an earlier summary beside this run's
/// partial outputs would make them look complete. The outputs leave their names at once (each
/// is renamed to a hidden `.NAME.earlier-PID.EXT`); deleting them, which takes the disk some
/// milliseconds for a large trajectory, goes on in the background while the run proceeds.
pub fn remove_earlier_outputs(dir: &Path) -> anyhow::Result<EarlierOutputs> {
    let names = output_names();
    let mut doomed: Vec<PathBuf> = names.iter().map(|n| dir.join(n)).collect();
    doomed.sort_by_key(|p| !p.ends_with("summary.json"));
    let outputs = doomed.len();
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
    let mut hidden = Vec::new();
    for (k, path) in doomed.into_iter().enumerate() {
        // Only files: a directory a user named like an output is theirs.
        match std::fs::symlink_metadata(&path) {
            Ok(meta) if !meta.is_dir() => {
                // An output leaves its name now; a stray temporary file is hidden already.
                let moved = if k < outputs {
                    let to = earlier_path(&path);
                    std::fs::rename(&path, &to).ok().map(|()| to)
                } else {
                    None
                };
                match moved {
                    Some(to) => hidden.push((to, path.clone())),
                    None => std::fs::remove_file(&path).with_context(|| {
                        format!("cannot remove the earlier output {}", path.display())
                    })?,
                }
                removed.push(path);
            }
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(e).with_context(|| format!("cannot inspect {}", path.display()));
            }
        }
    }
    let deleting = (!hidden.is_empty()).then(|| {
        std::thread::spawn(move || {
            hidden
                .into_iter()
                .filter_map(|(path, was)| {
                    std::fs::remove_file(&path).err().map(|e| {
                        format!(
                            "cannot remove the earlier output {} (moved to {}): {e}",
                            was.display(),
                            path.display()
                        )
                    })
                })
                .collect()
        })
    });
    Ok(EarlierOutputs { removed, deleting })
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
        assert_eq!(
            partial_of(".trajectory.earlier-1234.csv", &names),
            Some(1234)
        );
        assert_eq!(partial_of(".trajectory.earlier-12.txt", &names), None);
        assert_eq!(partial_of(".trajectory.partial-12x.csv", &names), None);
        assert_eq!(partial_of(".trajectory.partial-12.txt", &names), None);
        assert_eq!(partial_of(".notes.partial-12.csv", &names), None);
        assert_eq!(partial_of("trajectory.partial-12.csv", &names), None);
    }
}
