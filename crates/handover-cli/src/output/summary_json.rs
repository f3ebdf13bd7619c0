//! `summary.json`: the [`Summary`](crate::summary::Summary) as pretty JSON.

use super::{write_file, Output, RunRecord};
use std::io::Write;
use std::path::Path;

/// The summary file.
pub struct SummaryJson;

impl Output for SummaryJson {
    fn file_name(&self) -> String {
        "summary.json".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        write_file(path, |w| {
            serde_json::to_writer_pretty(&mut *w, run.summary)?;
            writeln!(w)?;
            Ok(())
        })
    }
}
