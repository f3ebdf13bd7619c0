//! The output files of a run, one format per file behind one trait, each written atomically.

mod clean;
mod events_csv;
pub mod figures;
mod plot_png;
mod plot_svg;
mod summary_json;
mod trajectory_csv;

pub use clean::{output_names, remove_earlier_outputs};
pub use events_csv::{event_detail, event_kind, EventsCsv, EVENTS_HEADER};
pub use figures::Figure;
pub use plot_png::PlotPng;
pub use plot_svg::PlotSvg;
pub use summary_json::SummaryJson;
pub use trajectory_csv::{trajectory_header, TrajectoryCsv};

use crate::record::Row;
use crate::summary::Summary;
use anyhow::Context;
use handover::sim::Event;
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

/// One output file.
pub trait Output {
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

/// The outputs of a run: events, trajectory, the plots (PNG and SVG) unless `plots` is false,
/// and the summary last (so that a complete summary means a complete set of outputs).
pub fn outputs(plots: bool) -> Vec<Box<dyn Output>> {
    let mut v: Vec<Box<dyn Output>> = vec![Box::new(EventsCsv), Box::new(TrajectoryCsv)];
    if plots {
        for figure in Figure::ALL {
            v.push(Box::new(PlotPng(figure)));
            v.push(Box::new(PlotSvg(figure)));
        }
    }
    v.push(Box::new(SummaryJson));
    v
}

/// A number as a CSV field: its shortest round-trip form, in exponent notation when very small
/// or large; never NaN or infinity (those become an empty field).
pub fn number(v: f64) -> String {
    if !v.is_finite() {
        String::new()
    } else if v == 0.0 || (1e-4..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// An optional number as a CSV field (empty when absent).
pub fn optional(v: Option<f64>) -> String {
    v.map(number).unwrap_or_default()
}
