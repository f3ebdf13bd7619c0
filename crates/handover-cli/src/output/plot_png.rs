//! The figures as PNG images.

use super::figures::{draw, Figure, SIZE};
use super::fonts::TextBackend;
use super::{Output, RunRecord};
use plotters::prelude::*;
use std::path::Path;

/// One figure as a PNG file.
pub struct PlotPng(pub Figure);

impl Output for PlotPng {
    fn file_name(&self) -> String {
        format!("{}.png", self.0.name())
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        let root = TextBackend(BitMapBackend::new(path, SIZE)).into_drawing_area();
        draw(self.0, run, &root)?;
        drop(root);
        std::fs::File::open(path)?.sync_all()?;
        Ok(())
    }
}
