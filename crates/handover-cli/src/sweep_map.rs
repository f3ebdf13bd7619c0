//! Maps of a sweep: for the two mapped keys, a grid of cells coloured by outcome (and, when the
//! sweep names a numeric column, by that value), one map per combination of the other varied
//! keys, as PNG and SVG.

use crate::sweep::{MapSpec, Sweep, Table};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

const SIZE: (u32, u32) = (900, 700);

/// Colour of an outcome.
fn outcome_colour(outcome: &str) -> RGBColor {
    match outcome {
        "handed_over" => RGBColor(46, 139, 87),
        "giver_kept" => RGBColor(65, 105, 225),
        "dropped" => RGBColor(205, 55, 55),
        "unsettled" => RGBColor(235, 160, 40),
        _ => RGBColor(150, 150, 150),
    }
}

/// A blue-to-yellow scale for s in [0, 1].
fn scale_colour(s: f64) -> RGBColor {
    let s = s.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * s) as u8;
    RGBColor(lerp(40.0, 250.0), lerp(40.0, 220.0), lerp(140.0, 40.0))
}

/// Distinct values of a column in first-seen order, sorted numerically when they all parse.
fn axis(table: &Table, col: usize, rows: &[&Vec<String>]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in rows {
        if !v.contains(&r[col]) {
            v.push(r[col].clone());
        }
    }
    if v.iter().all(|x| x.parse::<f64>().is_ok()) {
        v.sort_by(|a, b| {
            a.parse::<f64>()
                .unwrap_or(0.0)
                .total_cmp(&b.parse::<f64>().unwrap_or(0.0))
        });
    }
    let _ = table;
    v
}

fn plot_error<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting: {e}")
}

/// A facet's value as its title shows it: a number of many digits in four significant ones
/// (`9.587e-5` for 0.00009587379924285257, `0.1235` for 0.123456789), anything else as written.
fn label(text: &str) -> String {
    match text.parse::<f64>() {
        Ok(v) if text.len() > 8 && v.is_finite() && v != 0.0 => {
            handover::scenario::short_number(format!("{v:.3e}").parse().unwrap_or(v))
        }
        _ => text.to_string(),
    }
}

/// The caption's font size: 20 px, or smaller (down to 11 px) so that a long facet fits the map's
/// width (the embedded font's glyphs average about 0.55 em).
fn caption_size<DB: DrawingBackend>(title: &str, area: &DrawingArea<DB, Shift>) -> f64 {
    let width = area.dim_in_pixel().0 as f64 - 30.0;
    let chars = title.chars().count().max(1) as f64;
    (width / (0.55 * chars)).clamp(11.0, 20.0)
}

struct MapData<'a> {
    title: String,
    xs: Vec<String>,
    ys: Vec<String>,
    cells: Vec<(usize, usize, &'a Vec<String>)>,
}

fn draw_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    map: &MapSpec,
    data: &MapData,
    colour: &dyn Fn(&Vec<String>) -> RGBColor,
    legend: &[(String, RGBColor)],
) -> anyhow::Result<()> {
    area.fill(&WHITE).map_err(plot_error)?;
    let (nx, ny) = (data.xs.len(), data.ys.len());
    let mut chart = ChartBuilder::on(area)
        .caption(&data.title, ("sans-serif", caption_size(&data.title, area)))
        .margin(15)
        .margin_right(190)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(0)
        .y_labels(0)
        .x_desc(&map.x)
        .y_desc(&map.y)
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(plot_error)?;
    // Category labels at the cells' centres (every k-th when there are many).
    let style = ("sans-serif", 13).into_font().color(&BLACK);
    let every = |n: usize| n.div_ceil(12).max(1);
    for (i, label) in data.xs.iter().enumerate().step_by(every(nx)) {
        let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
        let half = (label.len() as i32 * 13) / 4;
        area.draw(&Text::new(
            label.clone(),
            (px - half, py + 8),
            style.clone(),
        ))
        .map_err(plot_error)?;
    }
    for (j, label) in data.ys.iter().enumerate().step_by(every(ny)) {
        let (px, py) = chart.backend_coord(&(0.0, j as f64 + 0.5));
        let width = label.len() as i32 * 7 + 8;
        area.draw(&Text::new(
            label.clone(),
            (px - width, py - 6),
            style.clone(),
        ))
        .map_err(plot_error)?;
    }
    chart
        .draw_series(data.cells.iter().map(|(i, j, row)| {
            Rectangle::new(
                [(*i as f64, *j as f64), (*i as f64 + 1.0, *j as f64 + 1.0)],
                colour(row).filled(),
            )
        }))
        .map_err(plot_error)?;
    // Legend at the right.
    let (w, _) = area.dim_in_pixel();
    for (k, (label, c)) in legend.iter().enumerate() {
        let y = 60 + 26 * k as i32;
        let x = w as i32 - 160;
        area.draw(&Rectangle::new([(x, y), (x + 18, y + 18)], c.filled()))
            .map_err(plot_error)?;
        area.draw(&Text::new(
            label.clone(),
            (x + 26, y + 2),
            ("sans-serif", 14),
        ))
        .map_err(plot_error)?;
    }
    Ok(())
}

/// Writes one map as `<stem>.png` and `<stem>.svg`, each under a temporary name first.
fn write_map(
    out: &Path,
    stem: &str,
    map: &MapSpec,
    data: &MapData,
    colour: &dyn Fn(&Vec<String>) -> RGBColor,
    legend: &[(String, RGBColor)],
) -> anyhow::Result<()> {
    for ext in ["png", "svg"] {
        let name = format!("{stem}.{ext}");
        let tmp = crate::output::temporary_path(out, &name);
        if ext == "png" {
            draw_map(
                &crate::output::fonts::TextBackend(BitMapBackend::new(&tmp, SIZE))
                    .into_drawing_area(),
                map,
                data,
                colour,
                legend,
            )?;
        } else {
            draw_map(
                &SVGBackend::new(&tmp, SIZE).into_drawing_area(),
                map,
                data,
                colour,
                legend,
            )?;
        }
        std::fs::rename(&tmp, out.join(&name))?;
    }
    Ok(())
}

/// Draws the outcome map (and the value map) of each facet, PNG and SVG.
pub fn draw_maps(sweep: &Sweep, map: &MapSpec, table: &Table, out: &Path) -> anyhow::Result<()> {
    crate::output::fonts::install()?;
    let (Some(cx), Some(cy), Some(co)) = (
        table.column(&map.x),
        table.column(&map.y),
        table.column("outcome"),
    ) else {
        anyhow::bail!("results.csv lacks the mapped columns");
    };
    let facet_keys: Vec<(String, usize)> = sweep
        .keys
        .iter()
        .filter(|k| **k != map.x && **k != map.y)
        .filter_map(|k| table.column(k).map(|c| (k.clone(), c)))
        .collect();
    let mut facets: BTreeMap<String, Vec<&Vec<String>>> = BTreeMap::new();
    for row in &table.rows {
        let f = facet_keys
            .iter()
            .map(|(k, c)| format!("{k} = {}", label(&row[*c])))
            .collect::<Vec<_>>()
            .join(", ");
        facets.entry(f).or_default().push(row);
    }
    let value_col = map.value.as_deref().and_then(|v| table.column(v));
    for (n, (facet, rows)) in facets.iter().enumerate() {
        let xs = axis(table, cx, rows);
        let ys = axis(table, cy, rows);
        let cells = rows
            .iter()
            .filter_map(|r| {
                let i = xs.iter().position(|x| *x == r[cx])?;
                let j = ys.iter().position(|y| *y == r[cy])?;
                Some((i, j, *r))
            })
            .collect();
        let suffix = if facets.len() > 1 {
            format!("-{}", n + 1)
        } else {
            String::new()
        };
        let title = if facet.is_empty() {
            format!("{}: outcome", sweep.name)
        } else {
            format!("{}: outcome ({facet})", sweep.name)
        };
        let data = MapData {
            title,
            xs,
            ys,
            cells,
        };
        let legend: Vec<(String, RGBColor)> =
            ["handed_over", "giver_kept", "dropped", "unsettled", "error"]
                .iter()
                .map(|o| (o.to_string(), outcome_colour(o)))
                .collect();
        let colour = |r: &Vec<String>| outcome_colour(&r[co]);
        write_map(
            out,
            &format!("map-outcome{suffix}"),
            map,
            &data,
            &colour,
            &legend,
        )?;
        if let (Some(vc), Some(vname)) = (value_col, map.value.as_deref()) {
            let values: Vec<f64> = data
                .cells
                .iter()
                .filter_map(|(_, _, r)| r[vc].parse::<f64>().ok())
                .collect();
            let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let span = if hi > lo { hi - lo } else { 1.0 };
            let colour = move |r: &Vec<String>| match r[vc].parse::<f64>() {
                Ok(v) => scale_colour((v - lo) / span),
                Err(_) => RGBColor(200, 200, 200),
            };
            let legend = if values.is_empty() {
                vec![("no value".to_string(), RGBColor(200, 200, 200))]
            } else {
                vec![
                    (format!("{lo:.4}"), scale_colour(0.0)),
                    (format!("{:.4}", 0.5 * (lo + hi)), scale_colour(0.5)),
                    (format!("{hi:.4}"), scale_colour(1.0)),
                    ("none".to_string(), RGBColor(200, 200, 200)),
                ]
            };
            let values_map = MapData {
                title: data.title.replace("outcome", vname),
                xs: data.xs.clone(),
                ys: data.ys.clone(),
                cells: data.cells.clone(),
            };
            write_map(
                out,
                &format!("map-value{suffix}"),
                map,
                &values_map,
                &colour,
                &legend,
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::label;

    #[test]
    fn facet_labels_keep_four_significant_digits_of_long_numbers() {
        assert_eq!(label("0.00009587379924285257"), "9.587e-5");
        assert_eq!(label("0.123456789"), "0.1235");
        assert_eq!(label("123456789.5"), "1.235e8");
        assert_eq!(label("0.00025"), "0.00025");
        assert_eq!(label("differentiated"), "differentiated");
        assert_eq!(label("0.0"), "0.0");
    }
}
