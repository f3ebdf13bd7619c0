//! A sweep's `report.html`: one self-contained page with the outcome counts, the outcome and
//! value maps (the `map-*.svg` files of the output directory, inline), and the results table
//! (sortable by any column), each row with the `handover run` command that re-runs it as a single
//! scenario (the base, then `--set` for every fixed and varied key).

use crate::load::Origin;
use crate::output::report::{escape_html, SCRIPT};
use crate::sweep::Sweep;
use anyhow::Context;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const STYLE: &str = include_str!("../assets/report.css");

/// The most rows the page's results table lists (the counts and maps cover every row; the rest
/// of the table is in `results.csv`).
pub const TABLE_ROWS: usize = 10_000;

/// A shell word, quoted when it holds anything but plain characters.
fn shell_word(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.,/=+:@%[]".contains(c));
    if plain {
        word.to_owned()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// The command that re-runs sample `index` of `sweep` as a single scenario.
pub fn rerun_command(sweep: &Sweep, index: usize) -> String {
    let mut words = vec!["handover".to_owned(), "run".to_owned()];
    match &sweep.base.origin {
        Origin::File(path) => words.push(path.clone()),
        Origin::Preset(name) => {
            words.push("--preset".into());
            words.push(name.clone());
        }
        Origin::Default => {}
    }
    for set in sweep.sets(index) {
        words.push("--set".into());
        words.push(set);
    }
    words
        .iter()
        .map(|w| shell_word(w))
        .collect::<Vec<_>>()
        .join(" ")
}

/// An SVG file's text for inlining in HTML: without its XML declaration and namespace
/// declarations (HTML puts an inline `<svg>` in the SVG namespace by itself), so the page refers
/// to nothing outside it.
fn inline_svg(text: &str) -> String {
    let body = match text.find("<svg") {
        Some(k) => &text[k..],
        None => text,
    };
    let mut out = String::with_capacity(body.len());
    let mut rest = body;
    while let Some(k) = rest.find(" xmlns") {
        out.push_str(&rest[..k]);
        let after = &rest[k + 1..];
        // Skip ` xmlns[:name]="…"`.
        match after
            .find('"')
            .and_then(|q| after[q + 1..].find('"').map(|e| q + 1 + e + 1))
        {
            Some(end) => rest = &after[end..],
            None => {
                rest = after;
                break;
            }
        }
    }
    out.push_str(rest);
    out
}

/// Writes `report.html` into `out` from its `results.csv`, `summary.txt` and `map-*.svg`;
/// returns its path.
pub fn write_sweep_report(sweep: &Sweep, out: &Path) -> anyhow::Result<PathBuf> {
    let results = out.join("results.csv");
    let mut reader = csv::Reader::from_path(&results)
        .with_context(|| format!("{}: cannot read", results.display()))?;
    let header: Vec<String> = reader
        .headers()
        .context("results header")?
        .iter()
        .map(str::to_owned)
        .collect();
    // Outcomes are counted over every row; the table keeps the first `TABLE_ROWS`, so that the
    // page (and the memory to build it) stays bounded however large the sweep.
    let outcome = header.iter().position(|h| h == "outcome");
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut rows = Vec::new();
    let mut total = 0usize;
    for r in reader.records() {
        let r = r.with_context(|| format!("{}: a row", results.display()))?;
        total += 1;
        if let Some(o) = outcome.and_then(|c| r.get(c)) {
            *counts.entry(o.to_owned()).or_default() += 1;
        }
        if rows.len() < TABLE_ROWS {
            rows.push(r.iter().map(str::to_owned).collect::<Vec<_>>());
        }
    }
    let summary = std::fs::read_to_string(out.join("summary.txt")).unwrap_or_default();
    let mut maps: Vec<PathBuf> = std::fs::read_dir(out)
        .with_context(|| format!("{}: cannot list", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("map-") && n.ends_with(".svg"))
        })
        .collect();
    maps.sort();

    let mut body = String::new();
    let title = escape_html(&format!("sweep {}: report", sweep.name));
    let _ = write!(
        body,
        "<header><h1>{title}</h1><p id=\"headline\">{} runs of {}</p></header>\n<main class=\"sweep\">\n",
        total,
        escape_html(&rerun_base(sweep))
    );
    body.push_str("<section class=\"panel\"><h2>Outcome counts</h2><table id=\"counts\">");
    for (o, n) in &counts {
        let _ = write!(
            body,
            "<tr><td>{}</td><td>{n}</td></tr>",
            escape_html(if o.is_empty() { "(none)" } else { o })
        );
    }
    let _ = writeln!(
        body,
        "<tr><td>all</td><td>{}</td></tr></table><pre>{}</pre></section>",
        total,
        escape_html(&summary)
    );
    if !maps.is_empty() {
        body.push_str("<section class=\"panel maps\"><h2>Maps</h2>");
        for m in &maps {
            let text = std::fs::read_to_string(m)
                .with_context(|| format!("{}: cannot read", m.display()))?;
            let name = m.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            let _ = write!(
                body,
                "<figure><figcaption>{}</figcaption>{}</figure>",
                escape_html(name),
                inline_svg(&text)
            );
        }
        body.push_str("</section>\n");
    }
    body.push_str(
        "<section class=\"panel results\"><h2>Results</h2><p>Click a column's name to sort by it; \
         the last column re-runs the row as a single scenario.</p>",
    );
    if rows.len() < total {
        let _ = write!(
            body,
            "<p id=\"truncated\">The table lists the first {} of the {total} rows; every row is in \
             results.csv.</p>",
            rows.len()
        );
    }
    body.push_str("<table id=\"results\" class=\"sortable\"><thead><tr>");
    for h in &header {
        let _ = write!(body, "<th>{}</th>", escape_html(h));
    }
    body.push_str("<th>re-run</th></tr></thead><tbody>");
    let sample = header.iter().position(|h| h == "sample");
    for (k, r) in rows.iter().enumerate() {
        let index = sample.and_then(|c| r[c].parse::<usize>().ok()).unwrap_or(k);
        let class = outcome.map_or("", |c| r[c].as_str());
        let _ = write!(
            body,
            "<tr class=\"result-row {}\" data-sample=\"{index}\">",
            escape_html(class)
        );
        for cell in r {
            let _ = write!(body, "<td>{}</td>", escape_html(cell));
        }
        let _ = write!(
            body,
            "<td><code>{}</code></td></tr>",
            escape_html(&rerun_command(sweep, index))
        );
    }
    body.push_str("</tbody></table></section>\n</main>\n");
    let page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{title}</title>\n<style>\n{STYLE}\n</style>\n</head>\n<body>\n{body}<script>\n{SCRIPT}\n</script>\n</body>\n</html>\n"
    );
    let target = out.join("report.html");
    let temporary = crate::output::temporary_path(out, "report.html");
    crate::output::write_file(&temporary, |w| {
        std::io::Write::write_all(w, page.as_bytes())?;
        Ok(())
    })
    .and_then(|()| std::fs::rename(&temporary, &target).map_err(Into::into))
    .with_context(|| format!("cannot write {}", target.display()))?;
    Ok(target)
}

/// The base of the re-run commands, for the headline.
fn rerun_base(sweep: &Sweep) -> String {
    match &sweep.base.origin {
        Origin::File(path) => format!("the scenario {path}"),
        Origin::Preset(name) => format!("the preset {name}"),
        Origin::Default => "the default scenario".into(),
    }
}
