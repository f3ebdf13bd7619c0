//! What a sweep makes of its results: `summary.txt` and the maps, written by [`finish`] for a
//! whole sweep and for a merge of shards alike.

use super::sample::Sweep;
use crate::error::CliError;
use anyhow::Context;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// Removes from `out` what [`finish`] derives from `results.csv` — `summary.txt`, `report.html`
/// and the maps (`map-outcome*`, `map-value*`, PNG and SVG) — so that a sweep run again (with
/// `--no-plots`, or with fewer combinations) leaves none of an earlier sweep's beside its
/// results. Nothing else is touched.
pub fn remove_derived_outputs(out: &Path) -> Result<(), CliError> {
    let Ok(entries) = std::fs::read_dir(out) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let map = (name.starts_with("map-outcome") || name.starts_with("map-value"))
            && (name.ends_with(".png") || name.ends_with(".svg"));
        if (map || name == "summary.txt" || name == "report.html") && entry.path().is_file() {
            std::fs::remove_file(entry.path())
                .with_context(|| format!("{}: cannot remove", entry.path().display()))?;
        }
    }
    Ok(())
}

/// Writes every output a sweep derives from its `results.csv` in `out` (complete, in sample
/// order), after removing those of an earlier sweep: `summary.txt`, and, unless `no_plots`, the
/// maps and `report.html`. Both `handover sweep` and
/// `handover sweep-merge` end here, so an output added here is written by both. Returns the
/// summary's text.
pub fn finish(sweep: &Sweep, out: &Path, no_plots: bool) -> Result<String, CliError> {
    remove_derived_outputs(out)?;
    let results = out.join("results.csv");
    let mut wanted: Vec<&str> = sweep.keys.iter().map(String::as_str).collect();
    wanted.push("outcome");
    if let Some(v) = sweep.spec.map.as_ref().and_then(|m| m.value.as_deref()) {
        wanted.push(v);
    }
    let table = read_results(&results, &wanted)?;
    let summary = summarise(sweep, &table);
    crate::output::write_file(&out.join("summary.txt"), |w| {
        w.write_all(summary.as_bytes())?;
        Ok(())
    })
    .context("write summary.txt")?;
    if !no_plots {
        if let Some(map) = &sweep.spec.map {
            crate::sweep_map::draw_maps(sweep, map, &table, out).context("draw the maps")?;
        }
        crate::sweep_report::write_sweep_report(sweep, out)?;
    }
    Ok(summary)
}
/// `results.csv` as a header and rows of cells.
#[derive(Debug, Clone)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header
            .iter()
            .position(|h| h == name || h.split(" [").next() == Some(name))
    }
}

/// The columns of `results.csv` named in `wanted` (by name, with or without its unit): only what
/// the summary and the maps use is kept in memory.
fn read_results(path: &Path, wanted: &[&str]) -> Result<Table, CliError> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let all: Vec<String> = reader
        .headers()
        .context("results header")?
        .iter()
        .map(str::to_owned)
        .collect();
    let keep: Vec<usize> = (0..all.len())
        .filter(|&c| {
            wanted
                .iter()
                .any(|w| all[c] == *w || all[c].split(" [").next() == Some(w))
        })
        .collect();
    let header = keep.iter().map(|&c| all[c].clone()).collect();
    let mut rows = Vec::new();
    for r in reader.records() {
        let r = r.context("results row")?;
        rows.push(
            keep.iter()
                .map(|&c| r.get(c).unwrap_or("").to_owned())
                .collect(),
        );
    }
    Ok(Table { header, rows })
}

/// Outcome counts, per combination of the values of the unmapped varied keys that take words
/// (all rows together when there are none).
pub fn summarise(sweep: &Sweep, table: &Table) -> String {
    let outcome_col = table.column("outcome").unwrap_or(0);
    // Group by the unmapped keys whose values are words (a strategy, a behaviour), never by a
    // number: a random number makes as many groups as samples.
    let categorical = |k: &String| {
        table
            .column(k)
            .is_some_and(|c| table.rows.iter().all(|r| r[c].parse::<f64>().is_err()))
    };
    let facet_keys: Vec<&String> = sweep
        .keys
        .iter()
        .filter(|k| {
            sweep
                .spec
                .map
                .as_ref()
                .is_none_or(|m| **k != m.x && **k != m.y)
        })
        .filter(|k| categorical(k))
        .collect();
    let mut groups: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    for row in &table.rows {
        let facet = facet_keys
            .iter()
            .filter_map(|k| table.column(k).map(|c| format!("{k} = {}", row[c])))
            .collect::<Vec<_>>()
            .join(", ");
        let facet = if facet.is_empty() {
            "all samples".into()
        } else {
            facet
        };
        *groups
            .entry(facet)
            .or_default()
            .entry(row[outcome_col].clone())
            .or_default() += 1;
    }
    let mut s = format!("sweep {}: {} samples\n", sweep.name, table.rows.len());
    for (facet, counts) in groups {
        let total: usize = counts.values().sum();
        let parts: Vec<String> = counts.iter().map(|(o, n)| format!("{o} {n}")).collect();
        s.push_str(&format!("  {facet}: {} ({total} runs)\n", parts.join(", ")));
    }
    s
}
