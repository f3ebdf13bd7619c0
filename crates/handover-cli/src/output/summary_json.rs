//! `summary.json`: the [`Summary`](crate::summary::Summary) as pretty JSON, followed by
//! `failed_outputs`, the output files of the run that could not be written (empty when all
//! were).

use super::{write_file, FailedOutput, Output, RunRecord};
use crate::summary::Summary;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// The summary file, with the outputs written before it that failed.
#[derive(Debug, Clone, Default)]
pub struct SummaryJson {
    /// The outputs that could not be written (`failed_outputs`: `file`, `error`).
    pub failed_outputs: Vec<FailedOutput>,
}

/// What the file holds: the summary's fields, then `failed_outputs`.
#[derive(Serialize)]
struct SummaryFile<'a> {
    #[serde(flatten)]
    summary: &'a Summary,
    failed_outputs: &'a [FailedOutput],
}

impl Output for SummaryJson {
    fn file_name(&self) -> String {
        "summary.json".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        let file = SummaryFile {
            summary: run.summary,
            failed_outputs: &self.failed_outputs,
        };
        write_file(path, |w| {
            serde_json::to_writer_pretty(&mut *w, &file)?;
            writeln!(w)?;
            Ok(())
        })
    }
}
