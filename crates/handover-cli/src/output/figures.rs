//! The figures of a run, drawn on any plotters backend (the PNG and SVG outputs share them).
//! Each is marked with vertical lines at the receiver's contact t_0, the start of the transfer
//! t_start and the receiver's haptic cue t_b, where they happened.
//!
//! Text is drawn in the embedded font ([`super::fonts`]). Labels use precomposed characters
//! (λ, θ, μ) and spell out what would need a combining accent (m̂, ẏ): "m_hat", "vertical
//! velocity".

use super::fonts::{self, FAMILY};
use super::RunRecord;
use crate::record::Row;
use anyhow::anyhow;
use handover::scenario::FrictionKind;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Pixel size of every figure.
pub const SIZE: (u32, u32) = (1100, 700);

/// Width of the legend column at the right of a chart [px].
const LEGEND_WIDTH: u32 = 210;

/// Largest number of points per curve (min–max decimation keeps the extremes).
const MAX_POINTS: usize = 2400;

/// The figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    /// Load terms and mass estimates of both hands, with an inset around the giver's release.
    LoadEstimates,
    /// Normal forces f_i and tangential forces λ_i.
    Forces,
    /// Contact offsets Y_1 − Y_2 and Y_3 − Y_4.
    ContactOffsets,
    /// Object orientation θ_o.
    ObjectAngle,
    /// Vertical velocities of the receiver's fingertips, with the haptic-cue threshold.
    ReceiverTipVelocities,
    /// Force angles atan(λ_i / f_i).
    ForceAngles,
}

impl Figure {
    /// Every figure, in file order.
    pub const ALL: [Figure; 6] = [
        Figure::LoadEstimates,
        Figure::Forces,
        Figure::ContactOffsets,
        Figure::ObjectAngle,
        Figure::ReceiverTipVelocities,
        Figure::ForceAngles,
    ];

    /// File stem.
    pub fn name(self) -> &'static str {
        match self {
            Figure::LoadEstimates => "load_estimates",
            Figure::Forces => "forces",
            Figure::ContactOffsets => "contact_offsets",
            Figure::ObjectAngle => "object_angle",
            Figure::ReceiverTipVelocities => "receiver_tip_velocities",
            Figure::ForceAngles => "force_angles",
        }
    }
}

const FINGER_COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
];
pub(crate) const GIVER: RGBColor = RGBColor(31, 119, 180);
pub(crate) const RECEIVER: RGBColor = RGBColor(214, 39, 40);
const GUIDE: RGBColor = RGBColor(110, 110, 110);

/// One curve: a label, a colour, and its pieces (split where the quantity does not exist).
struct Curve {
    label: String,
    color: RGBColor,
    segments: Vec<Vec<(f64, f64)>>,
}

/// One chart of a figure.
struct Panel {
    y_desc: String,
    curves: Vec<Curve>,
    /// Horizontal guide lines (value, label).
    guides: Vec<(f64, String)>,
    /// A note shown when there is nothing to plot.
    empty_note: &'static str,
}

/// Min–max decimation of a piece to at most about `2 · buckets` points.
fn decimate(points: Vec<(f64, f64)>, bucket: f64) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS || bucket <= 0.0 {
        return points;
    }
    let mut out = Vec::new();
    let mut k = 0;
    while k < points.len() {
        let b = (points[k].0 / bucket).floor();
        let mut end = k;
        while end < points.len() && (points[end].0 / bucket).floor() == b {
            end += 1;
        }
        let chunk = &points[k..end];
        let (mut lo, mut hi) = (0, 0);
        for (j, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = j;
            }
            if p.1 > chunk[hi].1 {
                hi = j;
            }
        }
        let (a, b) = (lo.min(hi), lo.max(hi));
        out.push(chunk[0]);
        if a != 0 {
            out.push(chunk[a]);
        }
        if b != a && b != 0 {
            out.push(chunk[b]);
        }
        if chunk.len() - 1 != b && chunk.len() > 1 {
            out.push(chunk[chunk.len() - 1]);
        }
        k = end;
    }
    out
}

fn curve(
    rows: &[Row],
    label: impl Into<String>,
    color: RGBColor,
    f: impl Fn(&Row) -> Option<f64>,
) -> Curve {
    let span = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => b.time - a.time,
        _ => 0.0,
    };
    let bucket = 2.0 * span / MAX_POINTS as f64;
    let mut segments = Vec::new();
    let mut piece = Vec::new();
    for r in rows {
        match f(r).filter(|v| v.is_finite()) {
            Some(v) => piece.push((r.time, v)),
            None if !piece.is_empty() => segments.push(std::mem::take(&mut piece)),
            None => {}
        }
    }
    if !piece.is_empty() {
        segments.push(piece);
    }
    Curve {
        label: label.into(),
        color,
        segments: segments.into_iter().map(|s| decimate(s, bucket)).collect(),
    }
}

fn panels(figure: Figure, run: &RunRecord) -> (String, Vec<Panel>) {
    let rows = run.rows;
    let s = run.summary;
    let name = &s.name;
    let fingers = |label: &str, scale: f64, f: fn(&Row, usize) -> Option<f64>| -> Vec<Curve> {
        (0..4)
            .map(|i| {
                curve(rows, format!("{label} {}", i + 1), FINGER_COLORS[i], |r| {
                    f(r, i).map(|v| v * scale)
                })
            })
            .collect()
    };
    let panel = |y_desc: &str, curves: Vec<Curve>| Panel {
        y_desc: y_desc.into(),
        curves,
        guides: Vec::new(),
        empty_note: "nothing to plot",
    };
    match figure {
        Figure::LoadEstimates => {
            let mut p = panel(
                "load term / mass estimate [kg]",
                vec![
                    curve(rows, "giver: load term (m_hat)", GIVER, |r| r.hands[0].load),
                    curve(rows, "receiver: m_r, then m_hat", RECEIVER, |r| {
                        r.hands[1].load
                    }),
                ],
            );
            p.guides
                .push((s.scenario.object.mass, "object mass m_o".into()));
            (format!("{name}: load estimates of both hands"), vec![p])
        }
        Figure::Forces => (
            format!("{name}: contact forces"),
            vec![
                panel(
                    "normal force f_i [N]",
                    fingers("f, finger", 1.0, |r, i| {
                        r.modes[i].touching().then_some(r.normal_force[i])
                    }),
                ),
                panel(
                    "tangential force λ_i [N]",
                    fingers("λ, finger", 1.0, |r, i| {
                        r.modes[i].touching().then_some(r.tangential_force[i])
                    }),
                ),
            ],
        ),
        Figure::ContactOffsets => {
            let diff = |r: &Row, a: usize, b: usize| {
                Some((r.contact_height[a]? - r.contact_height[b]?) * 1e3)
            };
            (
                format!("{name}: contact offsets on the faces"),
                vec![panel(
                    "contact height difference [mm]",
                    vec![
                        curve(rows, "Y_1 − Y_2 (giver)", GIVER, |r| diff(r, 0, 1)),
                        curve(rows, "Y_3 − Y_4 (receiver)", RECEIVER, |r| diff(r, 2, 3)),
                    ],
                )],
            )
        }
        Figure::ObjectAngle => (
            format!("{name}: object orientation"),
            vec![panel(
                "object angle θ_o [deg]",
                vec![curve(rows, "θ_o", GIVER, |r| {
                    Some(r.object[2].to_degrees())
                })],
            )],
        ),
        Figure::ReceiverTipVelocities => {
            let t0 = s.receiver_contact_time;
            let tip = |i: usize| {
                move |r: &Row| match t0 {
                    Some(t0) if r.time >= t0 => Some(r.tip_velocities[i][1] * 1e3),
                    _ => None,
                }
            };
            let mut p = panel(
                "vertical fingertip velocity [mm/s]",
                vec![
                    curve(rows, "fingertip 3", FINGER_COLORS[2], tip(2)),
                    curve(rows, "fingertip 4", FINGER_COLORS[3], tip(3)),
                ],
            );
            p.empty_note = "no receiver";
            if t0.is_some() {
                p.guides.push((
                    s.scenario.receiver.cue_threshold * 1e3,
                    "haptic-cue threshold".into(),
                ));
            }
            (
                format!("{name}: receiver fingertip velocities (vertical)"),
                vec![p],
            )
        }
        Figure::ForceAngles => {
            let mut p = panel(
                "force angle atan(λ_i / f_i) [deg]",
                fingers("finger", 1.0, |r, i| r.force_angle[i].map(f64::to_degrees)),
            );
            if s.scenario.contact.friction == FrictionKind::Coulomb {
                let cone = s.scenario.contact.mu.atan().to_degrees();
                p.guides.push((cone, "friction cone atan(μ)".into()));
                p.guides.push((-cone, String::new()));
            }
            (format!("{name}: force angles"), vec![p])
        }
    }
}

fn points(panel: &Panel) -> impl Iterator<Item = &(f64, f64)> {
    panel
        .curves
        .iter()
        .flat_map(|c| c.segments.iter().flatten())
}

/// A padded range around `lo..hi` (a unit-wide one around a single value).
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

fn y_range(panel: &Panel, x: (f64, f64)) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(t, v) in points(panel) {
        if t >= x.0 && t <= x.1 {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    for (g, _) in &panel.guides {
        lo = lo.min(*g);
        hi = hi.max(*g);
    }
    padded(lo, hi)
}

/// A tick label with as many decimals as the axis span needs, and no "-0".
fn tick(v: f64, span: f64) -> String {
    let decimals = (1.0 - span.abs().max(1e-300).log10().floor()).clamp(0.0, 12.0) as usize;
    let text = format!("{v:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".into()
    } else {
        text
    }
}

pub(crate) fn plot_error<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// The mapping of a chart's data coordinates (t, value) to pixels.
type PixelMap = Box<dyn Fn(f64, f64) -> (i32, i32)>;

/// Draws one panel on `area` over the times `x` (values `y`); returns the chart's mapping of
/// data to pixels, for placing an inset.
#[allow(clippy::too_many_arguments)]
fn draw_panel<DB: DrawingBackend>(
    whole: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x: (f64, f64),
    y: (f64, f64),
    markers: &[(f64, &str)],
    x_desc: Option<&str>,
    legend: bool,
    font: u32,
) -> anyhow::Result<PixelMap> {
    // The legend in a column of its own at the right, so that it never hides a curve.
    let (area, legend_area) = if legend {
        let (w, _) = whole.dim_in_pixel();
        let (a, b) = whole.split_horizontally(w.saturating_sub(LEGEND_WIDTH));
        (a, Some(b))
    } else {
        (whole.clone(), None)
    };
    let area = &area;
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_top(if markers.is_empty() { 8 } else { 24 })
        .margin_right(20)
        .x_label_area_size(if x_desc.is_some() { 42 } else { 28 })
        .y_label_area_size(5 * font + 3)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(plot_error)?;
    let x_ticks = |v: &f64| tick(*v, x.1 - x.0);
    let y_ticks = |v: &f64| tick(*v, y.1 - y.0);
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_desc.as_str())
        .x_labels(if legend { 10 } else { 5 })
        .y_labels(if legend { 10 } else { 6 })
        .label_style((FAMILY, font))
        .axis_desc_style((FAMILY, font + 2))
        .max_light_lines(2)
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(220, 220, 220))
        .x_label_formatter(&x_ticks)
        .y_label_formatter(&y_ticks);
    if let Some(d) = x_desc {
        mesh.x_desc(d);
    }
    mesh.draw().map_err(plot_error)?;
    // Guides and markers.
    let span = y.1 - y.0;
    // Markers: dashed vertical lines, labelled in the strip above the plotting area.
    let (base_x, base_y) = area.get_base_pixel();
    let top = chart.plotting_area().get_pixel_range().1.start - base_y;
    let mut free_from = i32::MIN;
    for &(t, label) in markers {
        if t < x.0 || t > x.1 {
            continue;
        }
        chart
            .draw_series(DashedLineSeries::new(
                [(t, y.0), (t, y.1)],
                6,
                4,
                GUIDE.stroke_width(1),
            ))
            .map_err(plot_error)?;
        let px = chart.as_coord_spec().translate(&(t, y.1)).0 - base_x;
        let half = (label.len() as i32 * font as i32) / 4 + 2;
        let centre = px.max(free_from + half);
        free_from = centre + half + 4;
        area.draw(&Text::new(
            label.to_owned(),
            (centre, top - 3),
            (FAMILY, font)
                .into_font()
                .color(&GUIDE)
                .pos(Pos::new(HPos::Center, VPos::Bottom)),
        ))
        .map_err(plot_error)?;
    }
    for (v, label) in &panel.guides {
        chart
            .draw_series(DashedLineSeries::new(
                [(x.0, *v), (x.1, *v)],
                3,
                3,
                BLACK.mix(0.6).stroke_width(1),
            ))
            .map_err(plot_error)?;
        if !label.is_empty() {
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (x.0 + 0.16 * (x.1 - x.0), *v + 0.045 * span),
                    (FAMILY, font).into_font().color(&BLACK.mix(0.7)),
                )))
                .map_err(plot_error)?;
        }
    }
    let mut any = false;
    for c in &panel.curves {
        let color = c.color;
        for seg in &c.segments {
            any = true;
            chart
                .draw_series(LineSeries::new(seg.iter().copied(), color.stroke_width(2)))
                .map_err(plot_error)?;
        }
    }
    if !any {
        chart
            .draw_series(std::iter::once(Text::new(
                panel.empty_note,
                (x.0 + 0.4 * (x.1 - x.0), y.0 + 0.5 * span),
                (FAMILY, font + 4).into_font().color(&GUIDE),
            )))
            .map_err(plot_error)?;
    }
    if let Some(legend) = legend_area {
        let top = chart.plotting_area().get_pixel_range().1.start - legend.get_base_pixel().1;
        for (k, c) in panel.curves.iter().enumerate() {
            let y = top + 10 + 24 * k as i32;
            legend
                .draw(&PathElement::new(
                    vec![(0, y), (24, y)],
                    c.color.stroke_width(3),
                ))
                .map_err(plot_error)?;
            legend
                .draw(&Text::new(
                    c.label.clone(),
                    (32, y),
                    (FAMILY, font)
                        .into_font()
                        .color(&BLACK)
                        .pos(Pos::new(HPos::Left, VPos::Center)),
                ))
                .map_err(plot_error)?;
        }
    }
    let mapping = chart.as_coord_spec().clone();
    Ok(Box::new(move |t, v| mapping.translate(&(t, v))))
}

/// Draws `figure` of `run` on `root`.
pub fn draw<DB: DrawingBackend>(
    figure: Figure,
    run: &RunRecord,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    fonts::install()?;
    root.fill(&WHITE).map_err(plot_error)?;
    let (title, panels) = panels(figure, run);
    let root = root.titled(&title, (FAMILY, 24)).map_err(plot_error)?;
    let x = match (run.rows.first(), run.rows.last()) {
        (Some(a), Some(b)) if b.time > a.time => (a.time, b.time),
        _ => (0.0, run.summary.end_time.max(1e-3)),
    };
    let s = run.summary;
    let markers: Vec<(f64, &str)> = [
        (s.receiver_contact_time, "t_0"),
        (s.transfer_start_time, "t_start"),
        (s.receiver_cue_time, "t_b"),
    ]
    .into_iter()
    .filter_map(|(t, l)| t.map(|t| (t, l)))
    .collect();
    let areas = root.split_evenly((panels.len(), 1));
    let last = panels.len() - 1;
    let mut mapping = None;
    for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
        let y = y_range(panel, x);
        let x_desc = (k == last).then_some("t [s]");
        mapping = Some((
            draw_panel(area, panel, x, y, &markers, x_desc, true, 15)?,
            y,
        ));
    }
    if let (Figure::LoadEstimates, Some(release), Some((map, y))) =
        (figure, s.giver_release_time, mapping)
    {
        draw_release_inset(&root, run, release, x, y, &*map)?;
    }
    root.present().map_err(plot_error)?;
    Ok(())
}

/// The inset of the load figure: both hands' load terms from 0.15 s before the giver's release
/// to 0.25 s after, placed in the empty region below the held load between the giver's
/// settling and the receiver's contact (or at the lower right when that region is too small).
fn draw_release_inset<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &RunRecord,
    release: f64,
    x: (f64, f64),
    y: (f64, f64),
    map: &dyn Fn(f64, f64) -> (i32, i32),
) -> anyhow::Result<()> {
    let window = (
        (release - 0.15).max(x.0),
        (release + 0.25).min(x.1).max(release + 1e-3),
    );
    let width = x.1 - x.0;
    let left = x.0 + (1.1f64).max(0.09 * width);
    let right = run
        .summary
        .receiver_contact_time
        .unwrap_or(release)
        .min(window.0)
        - 0.02 * width;
    let (top, bottom) = (y.0 + 0.55 * (y.1 - y.0), y.0 + 0.04 * (y.1 - y.0));
    let (x0, y0) = map(left, top);
    let (x1, y1) = map(
        if right - left > 0.25 * width {
            right
        } else {
            left + 0.35 * width
        },
        bottom,
    );
    let (ox, oy) = root.get_base_pixel();
    let (w, h) = ((x1 - x0).max(200), (y1 - y0).max(140));
    let inset = root
        .clone()
        .shrink(((x0 - ox).max(0), (y0 - oy).max(0)), (w, h));
    inset.fill(&WHITE).map_err(plot_error)?;
    let (iw, ih) = inset.dim_in_pixel();
    inset
        .draw(&Rectangle::new(
            [(0, 0), (iw as i32 - 1, ih as i32 - 1)],
            RGBColor(150, 150, 150).stroke_width(1),
        ))
        .map_err(plot_error)?;
    let inset = inset
        .titled("around the giver's release", (FAMILY, 13))
        .map_err(plot_error)?;
    let rows: Vec<Row> = run
        .rows
        .iter()
        .filter(|r| r.time >= window.0 && r.time <= window.1)
        .copied()
        .collect();
    let zoom = Panel {
        y_desc: String::new(),
        curves: vec![
            curve(&rows, "", GIVER, |r| r.hands[0].load),
            curve(&rows, "", RECEIVER, |r| r.hands[1].load),
        ],
        guides: Vec::new(),
        empty_note: "",
    };
    let iy = y_range(&zoom, window);
    let mut markers = vec![(release, "release")];
    if let Some(cue) = run.summary.receiver_cue_time {
        markers.push((cue, "t_b"));
    }
    let _ = draw_panel(&inset, &zoom, window, iy, &markers, None, false, 11)?;
    Ok(())
}
