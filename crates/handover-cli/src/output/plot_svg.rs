//! The figures as SVG images.

use super::figures::{draw, Figure, SIZE};
use super::{write_file, Output, RunRecord};
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;

/// One figure as an SVG file.
pub struct PlotSvg(pub Figure);

impl Output for PlotSvg {
    fn file_name(&self) -> String {
        format!("{}.svg", self.0.name())
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            draw(self.0, run, &root)?;
        }
        write_file(path, |w| Ok(w.write_all(svg.as_bytes())?))
    }
}
