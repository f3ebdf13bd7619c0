//! The output files of a run, one format per file behind one trait, each written atomically.

mod clean;
mod events_csv;
pub mod figures;
pub mod fonts;
mod plot_png;
mod plot_svg;
pub mod poses;
pub mod report;
pub mod scene;
mod summary_json;
mod trajectory_csv;

pub use clean::{output_names, remove_earlier_outputs, EarlierOutputs};
pub use events_csv::{event_detail, event_kind, EventsCsv, EVENTS_HEADER};
pub use figures::Figure;
pub use plot_png::PlotPng;
pub use plot_svg::PlotSvg;
pub use poses::{PosesPng, PosesSvg};
pub use report::ReportHtml;
pub use summary_json::SummaryJson;
pub use trajectory_csv::{trajectory_header, TrajectoryCsv, TrajectoryStream};

use crate::record::Row;
use crate::summary::Summary;
use anyhow::Context;
use handover::sim::Event;
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What a run produced: everything an output is written from.
#[derive(Debug, Clone, Copy)]
pub struct RunRecord<'a> {
    /// The summary.
    pub summary: &'a Summary,
    /// Every recorded instant.
    pub rows: &'a [Row],
    /// Every event.
    pub events: &'a [Event],
}

/// One output file (shared by the threads that write the outputs in parallel).
pub trait Output: Sync {
    /// The file's name in the output directory.
    fn file_name(&self) -> String;
    /// Writes the file at `path` (a temporary name with the same extension, renamed afterwards).
    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()>;
}

/// Creates `path` and hands a buffered writer of it to `body`, then flushes it to disk.
pub fn write_file(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<&File>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let file = File::create(path)?;
    let mut w = BufWriter::new(&file);
    body(&mut w)?;
    w.flush()?;
    drop(w);
    file.sync_all()?;
    Ok(())
}

/// The temporary name `output` is written under before it is renamed: hidden, in the same
/// directory, with the same extension (the PNG encoder picks its format by extension).
pub fn temporary_path(dir: &Path, name: &str) -> PathBuf {
    let (stem, ext) = name.rsplit_once('.').unwrap_or((name, "tmp"));
    dir.join(format!(".{stem}.partial-{}.{ext}", std::process::id()))
}

/// Writes `output` into `dir` atomically: under a temporary name, then renamed, so that an
/// interrupted run never leaves a half-written file under the final name.
pub fn write_atomically(
    dir: &Path,
    output: &dyn Output,
    run: &RunRecord,
) -> anyhow::Result<PathBuf> {
    let name = output.file_name();
    let target = dir.join(&name);
    let temporary = temporary_path(dir, &name);
    let result = output
        .write(run, &temporary)
        .and_then(|()| std::fs::rename(&temporary, &target).map_err(Into::into));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&temporary);
        return Err(e).with_context(|| format!("cannot write {}", target.display()));
    }
    Ok(target)
}

/// The outputs of a run other than the summary, in writing order: the event log and the
/// trajectory first, then the plots (PNG and SVG) and the poses figure unless `plots` is false,
/// and `report.html` unless `plots` or `report` is false. The summary, [`SummaryJson`], is
/// written after them by [`write_outputs`], listing any that failed.
pub fn outputs(plots: bool, report: bool) -> Vec<Box<dyn Output>> {
    outputs_with(TrajectoryCsv::default(), plots, report)
}

/// [`outputs`] with the trajectory `trajectory` (one written during the run, say).
pub fn outputs_with(trajectory: TrajectoryCsv, plots: bool, report: bool) -> Vec<Box<dyn Output>> {
    let mut v: Vec<Box<dyn Output>> = vec![Box::new(EventsCsv), Box::new(trajectory)];
    if plots {
        for figure in Figure::ALL {
            v.push(Box::new(PlotPng(figure)));
            v.push(Box::new(PlotSvg(figure)));
        }
        v.push(Box::new(PosesPng));
        v.push(Box::new(PosesSvg));
        if report {
            v.push(Box::new(ReportHtml));
        }
    }
    v
}

/// An output file that could not be written, as `summary.json` lists it in `failed_outputs`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FailedOutput {
    /// The file's name in the output directory.
    pub file: String,
    /// Why it could not be written.
    pub error: String,
}

/// What [`write_outputs`] wrote and what it could not.
#[derive(Debug, Clone, Default)]
pub struct WrittenOutputs {
    /// The files written, by name, in writing order.
    pub written: Vec<String>,
    /// The files that failed, with their errors (the summary's failure last, if it failed).
    pub failed: Vec<FailedOutput>,
}

impl WrittenOutputs {
    /// The names of the files that failed, in writing order.
    pub fn failed_names(&self) -> Vec<&str> {
        self.failed.iter().map(|f| f.file.as_str()).collect()
    }
}

/// The message of a panic caught while writing an output.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Writes `output` atomically, turning an error or a panic into a [`FailedOutput`].
fn write_isolated(dir: &Path, output: &dyn Output, run: &RunRecord) -> Result<(), FailedOutput> {
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        write_atomically(dir, output, run)
    }));
    let error = match result {
        Ok(Ok(_)) => return Ok(()),
        Ok(Err(e)) => format!("{e:#}"),
        Err(payload) => format!(
            "cannot write {}: panicked: {}",
            dir.join(output.file_name()).display(),
            panic_message(payload.as_ref())
        ),
    };
    Err(FailedOutput {
        file: output.file_name(),
        error,
    })
}

/// Writes every output of `files` into `dir`, each on its own and in parallel: one that fails (an error, or a
/// panic inside a plotting library) is reported on stderr and costs none of the others. Then
/// writes `summary.json` last, with the failures in its `failed_outputs`, so that the
/// summary, the event log and the trajectory are written whatever happens to the plots.
/// (The summary every output succeeding would have is written to disk, under its temporary
/// name, alongside them, and given its name once they all have theirs; if one failed, it is
/// written again with the failure.)
pub fn write_outputs(dir: &Path, files: &[Box<dyn Output>], run: &RunRecord) -> WrittenOutputs {
    let mut report = WrittenOutputs::default();
    let summary = SummaryJson::default();
    let early = temporary_path(dir, &summary.file_name());
    // Written in parallel (the plots, the page and the trajectory take about as long), reported
    // in order.
    let (results, written_early) = rayon::join(
        || {
            files
                .par_iter()
                .map(|output| write_isolated(dir, output.as_ref(), run))
                .collect::<Vec<_>>()
        },
        || {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| summary.write(run, &early)))
                .is_ok_and(|r| r.is_ok())
        },
    );
    for (output, result) in files.iter().zip(results) {
        match result {
            Ok(()) => report.written.push(output.file_name()),
            Err(failed) => {
                eprintln!("error: {}", failed.error);
                report.failed.push(failed);
            }
        }
    }
    if written_early
        && report.failed.is_empty()
        && std::fs::rename(&early, dir.join(summary.file_name())).is_ok()
    {
        report.written.push(summary.file_name());
        return report;
    }
    let _ = std::fs::remove_file(&early);
    let summary = SummaryJson {
        failed_outputs: report.failed.clone(),
    };
    match write_isolated(dir, &summary, run) {
        Ok(()) => report.written.push(summary.file_name()),
        Err(failed) => {
            eprintln!("error: {}", failed.error);
            report.failed.push(failed);
        }
    }
    report
}

/// The reused buffer [`float_field`] formats into (Żmij's shortest round-trip digits).
pub type FloatBuffer = zmij::Buffer;

/// Formats a float field of a CSV file (`trajectory.csv`, `events.csv`, `results.csv`) into
/// `buffer`: the shortest text that reads back to the same bits, always with a decimal point
/// or an exponent (`0.0`, `1.0`, `1.5e-7`), so that every reader types its column as a float;
/// an empty field where the quantity does not exist (`None`) and never NaN or infinity (those
/// become an empty field too). The one formatting of floats of every CSV output.
pub fn float_field(buffer: &mut FloatBuffer, value: Option<f64>) -> &str {
    match value {
        Some(v) if v.is_finite() => buffer.format_finite(v),
        _ => "",
    }
}

/// [`float_field`] as an owned string, for the writers that build a record of strings.
pub fn float_text(value: Option<f64>) -> String {
    float_field(&mut FloatBuffer::new(), value).to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bit patterns spread over every exponent and sign, with the edge values.
    fn samples() -> impl Iterator<Item = f64> {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let spread = (0..200_000).map(move |_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            f64::from_bits(state)
        });
        [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-7,
            123456789.0,
            1e16,
            1e300,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::MIN,
        ]
        .into_iter()
        .chain(spread)
    }

    #[test]
    fn float_fields_read_back_to_the_same_bits_and_never_as_integers() {
        let mut buffer = FloatBuffer::new();
        let mut finite = 0;
        for v in samples() {
            let text = float_field(&mut buffer, Some(v));
            if !v.is_finite() {
                assert_eq!(text, "", "{v}");
                continue;
            }
            finite += 1;
            assert!(text.contains('.') || text.contains('e'), "{v}: {text}");
            assert!(!text.contains(','), "{text}");
            let back: f64 = text.parse().unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(back.to_bits(), v.to_bits(), "{text}");
            // At most the 17 significant digits any f64 needs.
            let digits: String = text
                .split('e')
                .next()
                .unwrap_or_default()
                .chars()
                .filter(char::is_ascii_digit)
                .collect();
            assert!(digits.trim_start_matches('0').len() <= 17, "{text}");
        }
        assert!(finite > 150_000, "{finite}");
        assert_eq!(float_field(&mut buffer, Some(0.0)), "0.0");
        assert_eq!(float_field(&mut buffer, Some(2.0)), "2.0");
        assert_eq!(float_field(&mut buffer, Some(f64::NAN)), "");
        assert_eq!(float_field(&mut buffer, Some(f64::INFINITY)), "");
        assert_eq!(float_field(&mut buffer, None), "");
        assert_eq!(float_text(Some(-1.5e-7)), "-1.5e-7");
    }
}
