//! `poses.png` / `poses.svg`: the scene at t = 0, the receiver's contact t_0, the start of the
//! transfer t_start, the giver's release, the haptic cue t_b and the end, side by side with their
//! times, all to one scale: fingers (links, joints, hemispherical tips, bases), the object, the
//! contact forces on the object (normal and tangential arrows, 2 mm per N), the friction cones
//! under Coulomb friction and each contact's mode by colour (the same drawing as `report.html`).
//! The object is its polygon (`object.vertices`, the box by default) at its pose.

use super::figures::{plot_error, GIVER, RECEIVER};
use super::scene::{circumradius, contact_axes, frame_at, frames, outline, Frame};
use super::{write_file, Output, RunRecord};
use handover::model::FINGERS;
use handover::scenario::FrictionKind;
use handover::state::ContactMode;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::io::Write;
use std::path::Path;

/// Pixel size of one panel.
const PANEL: (u32, u32) = (300, 460);
/// Height of the caption strip below the panels [px].
const CAPTION: u32 = 56;
/// Length of a force arrow per newton [m/N].
const FORCE_SCALE: f64 = 0.002;

/// Each finger's hand colour, as in the plots.
const HAND: [RGBColor; FINGERS] = [GIVER, GIVER, RECEIVER, RECEIVER];
const HAND_FILL: [RGBColor; FINGERS] = [
    RGBColor(213, 230, 245),
    RGBColor(213, 230, 245),
    RGBColor(247, 212, 212),
    RGBColor(247, 212, 212),
];
const ROLLING: RGBColor = RGBColor(44, 160, 44);
const SLIDING_POSITIVE: RGBColor = RGBColor(255, 127, 14);
const SLIDING_NEGATIVE: RGBColor = RGBColor(148, 103, 189);
const SEPARATED: RGBColor = RGBColor(154, 154, 154);
const TANGENTIAL: RGBColor = RGBColor(227, 119, 194);
const CONE: RGBColor = RGBColor(255, 191, 0);

fn mode_color(m: ContactMode) -> RGBColor {
    match m {
        ContactMode::Rolling => ROLLING,
        ContactMode::Sliding(handover::state::SlipDirection::Positive) => SLIDING_POSITIVE,
        ContactMode::Sliding(handover::state::SlipDirection::Negative) => SLIDING_NEGATIVE,
        ContactMode::Separated => SEPARATED,
    }
}

/// The instants of the figure that happened, with their labels.
pub fn instants(run: &RunRecord) -> Vec<(String, f64)> {
    let s = run.summary;
    let start = run.rows.first().map_or(0.0, |r| r.time);
    let end = run
        .rows
        .last()
        .map_or(s.end_time, |r| r.time.max(s.end_time));
    let mut v = vec![(format!("t = {start:.3} s"), start)];
    for (label, t) in [
        ("t_0", s.receiver_contact_time),
        ("t_start", s.transfer_start_time),
        ("release", s.giver_release_time),
        ("t_b", s.receiver_cue_time),
    ] {
        if let Some(t) = t {
            v.push((format!("{label} = {t:.3} s"), t));
        }
    }
    v.push((format!("end = {end:.3} s"), end));
    v
}

/// The poses figure on any backend: its size and its drawing.
pub fn size(run: &RunRecord) -> (u32, u32) {
    (PANEL.0 * instants(run).len() as u32, PANEL.1 + CAPTION)
}

/// Draws the poses figure on `root`.
pub fn draw<DB: DrawingBackend>(
    run: &RunRecord,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    super::fonts::install()?;
    root.fill(&WHITE).map_err(plot_error)?;
    let scenario = &run.summary.scenario;
    let model = scenario.model();
    let all = frames(&model, run.rows, run.events);
    let shown: Vec<(String, Frame)> = instants(run)
        .into_iter()
        .filter_map(|(label, t)| frame_at(&all, t).map(|f| (label, *f)))
        .collect();
    let receiver = scenario.has_receiver();
    let radius = model.fingers[0].tip_radius;
    let shape = &model.object.shape;
    let reach = circumradius(shape);
    // One view for every panel: everything drawn at the shown instants, padded.
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut grow = |p: [f64; 2], pad: f64| {
        b[0] = b[0].min(p[0] - pad);
        b[1] = b[1].min(p[1] - pad);
        b[2] = b[2].max(p[0] + pad);
        b[3] = b[3].max(p[1] + pad);
    };
    for (_, f) in &shown {
        grow([f.object[0], f.object[1]], reach);
        for i in 0..FINGERS {
            if i >= 2 && !receiver {
                continue;
            }
            for p in &f.chain[i][..3] {
                grow(*p, 0.004);
            }
            grow(f.tip(i), radius + 0.002);
        }
    }
    let pad = 0.006;
    let b = [b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad];
    let (panels, caption) = root.split_vertically(PANEL.1);
    let areas = panels.split_evenly((1, shown.len().max(1)));
    let title_height = 30.0;
    let usable = (PANEL.0 as f64 - 16.0, PANEL.1 as f64 - title_height - 10.0);
    let k = (usable.0 / (b[2] - b[0])).min(usable.1 / (b[3] - b[1]));
    let offset = (
        0.5 * (PANEL.0 as f64 - k * (b[2] - b[0])),
        title_height + 0.5 * (usable.1 - k * (b[3] - b[1])),
    );
    let px = |p: [f64; 2]| -> (i32, i32) {
        (
            (offset.0 + k * (p[0] - b[0])).round() as i32,
            (offset.1 + k * (b[3] - p[1])).round() as i32,
        )
    };
    let coulomb = scenario.contact.friction == FrictionKind::Coulomb;
    let half_cone = scenario.contact.mu.atan();
    let t0 = run.summary.receiver_contact_time;
    for (area, (label, f)) in areas.iter().zip(&shown) {
        let (w, h) = area.dim_in_pixel();
        area.draw(&Rectangle::new(
            [(0, 0), (w as i32 - 1, h as i32 - 1)],
            RGBColor(225, 225, 225).stroke_width(1),
        ))
        .map_err(plot_error)?;
        area.draw(&Text::new(
            label.clone(),
            (w as i32 / 2, 8),
            (super::fonts::FAMILY, 19)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(plot_error)?;
        // Object.
        let corners: Vec<(i32, i32)> = outline(shape, f.object).into_iter().map(px).collect();
        area.draw(&Polygon::new(
            corners.clone(),
            RGBColor(201, 201, 201).filled(),
        ))
        .map_err(plot_error)?;
        let mut closed = corners.clone();
        closed.extend(corners.first().copied());
        area.draw(&PathElement::new(
            closed,
            RGBColor(68, 68, 68).stroke_width(2),
        ))
        .map_err(plot_error)?;
        for i in 0..FINGERS {
            if i >= 2 && !receiver {
                continue;
            }
            let faded = i >= 2 && t0.is_none_or(|t0| f.time < t0 - 1e-12);
            let alpha = if faded { 0.4 } else { 1.0 };
            let chain = &f.chain[i];
            let tip = f.tip(i);
            // Base.
            let (bx, by) = px(chain[0]);
            let (top, bottom) = if i >= 2 { (by - 8, by) } else { (by, by + 8) };
            area.draw(&Rectangle::new(
                [(bx - 8, top), (bx + 8, bottom)],
                RGBColor(85, 85, 85).mix(alpha).filled(),
            ))
            .map_err(plot_error)?;
            // Links and joints.
            let points: Vec<(i32, i32)> = chain.iter().map(|p| px(*p)).collect();
            area.draw(&PathElement::new(
                points.clone(),
                HAND[i].mix(alpha).stroke_width(5),
            ))
            .map_err(plot_error)?;
            for p in &points[..3] {
                area.draw(&Circle::new(*p, 4, WHITE.filled()))
                    .map_err(plot_error)?;
                area.draw(&Circle::new(*p, 4, BLACK.mix(0.8 * alpha).stroke_width(2)))
                    .map_err(plot_error)?;
            }
            // Hemispherical tip, facing along the last link.
            let d = [tip[0] - chain[2][0], tip[1] - chain[2][1]];
            let len = d[0].hypot(d[1]).max(1e-12);
            let u = [d[0] / len, d[1] / len];
            let pu = [-u[1], u[0]];
            let arc: Vec<(i32, i32)> = (0..=32)
                .map(|k| {
                    let a = std::f64::consts::FRAC_PI_2 - std::f64::consts::PI * k as f64 / 32.0;
                    let (sa, ca) = a.sin_cos();
                    px([
                        tip[0] + radius * (ca * u[0] + sa * pu[0]),
                        tip[1] + radius * (ca * u[1] + sa * pu[1]),
                    ])
                })
                .collect();
            area.draw(&Polygon::new(arc.clone(), HAND_FILL[i].mix(alpha).filled()))
                .map_err(plot_error)?;
            let mut rim = arc.clone();
            rim.push(arc[0]);
            area.draw(&PathElement::new(
                rim,
                mode_color(f.modes[i]).mix(alpha).stroke_width(3),
            ))
            .map_err(plot_error)?;
            area.draw(&Circle::new(px(tip), 2, HAND[i].mix(alpha).filled()))
                .map_err(plot_error)?;
            if !f.modes[i].touching() {
                continue;
            }
            let (n, t) = contact_axes(shape, f.object, tip);
            let p = [tip[0] + radius * n[0], tip[1] + radius * n[1]];
            if coulomb {
                let (sc, cc) = half_cone.sin_cos();
                let length = 0.016;
                let edge = |sign: f64| {
                    px([
                        p[0] - length * (cc * n[0] + sign * sc * t[0]),
                        p[1] - length * (cc * n[1] + sign * sc * t[1]),
                    ])
                };
                area.draw(&Polygon::new(
                    vec![px(p), edge(1.0), edge(-1.0)],
                    CONE.mix(0.25).filled(),
                ))
                .map_err(plot_error)?;
            }
            for (force, axis, color) in [
                (f.normal_force[i], n, BLACK),
                (f.tangential_force[i], t, TANGENTIAL),
            ] {
                let tail = [
                    p[0] - FORCE_SCALE * force * axis[0],
                    p[1] - FORCE_SCALE * force * axis[1],
                ];
                arrow(area, px(tail), px(p), color)?;
            }
            area.draw(&Circle::new(px(p), 4, mode_color(f.modes[i]).filled()))
                .map_err(plot_error)?;
        }
    }
    // Caption: scale and colours.
    let font = (super::fonts::FAMILY, 15).into_font().color(&BLACK);
    let mut items: Vec<(RGBColor, String)> = vec![
        (HAND[0], "giver (fingers 1, 2)".into()),
        (HAND[2], "receiver (3, 4)".into()),
        (ROLLING, "rolling".into()),
        (SLIDING_POSITIVE, "sliding+".into()),
        (SLIDING_NEGATIVE, "sliding-".into()),
        (SEPARATED, "separated".into()),
        (BLACK, "normal force".into()),
        (TANGENTIAL, "tangential force".into()),
    ];
    if coulomb {
        items.push((
            CONE,
            format!("friction cone (mu = {})", scenario.contact.mu),
        ));
    }
    let mut x = 12;
    for (color, text) in &items {
        caption
            .draw(&Rectangle::new([(x, 10), (x + 14, 24)], color.filled()))
            .map_err(plot_error)?;
        caption
            .draw(&Text::new(text.clone(), (x + 19, 10), font.clone()))
            .map_err(plot_error)?;
        x += 28 + 8 * text.len() as i32;
    }
    let note = format!(
        "{}: arrows are the forces on the object, ending at the contact points, {} mm per N \
         ({} N per 10 mm bar); receiver faded before its contact",
        run.summary.name,
        FORCE_SCALE * 1e3,
        0.01 / FORCE_SCALE
    );
    caption
        .draw(&Text::new(note, (12, 34), font.clone()))
        .map_err(plot_error)?;
    // A 10 mm bar at the lower left of the first panel.
    if let Some(first) = areas.first() {
        let scale_px = (k * 0.01).round() as i32;
        let (_, h) = first.dim_in_pixel();
        let y = h as i32 - 14;
        for path in [
            vec![(12, y), (12 + scale_px, y)],
            vec![(12, y - 4), (12, y + 4)],
            vec![(12 + scale_px, y - 4), (12 + scale_px, y + 4)],
        ] {
            first
                .draw(&PathElement::new(path, BLACK.stroke_width(2)))
                .map_err(plot_error)?;
        }
        first
            .draw(&Text::new(
                "10 mm".to_owned(),
                (12 + scale_px + 6, y - 7),
                (super::fonts::FAMILY, 14).into_font().color(&BLACK),
            ))
            .map_err(plot_error)?;
    }
    root.present().map_err(plot_error)?;
    Ok(())
}

/// An arrow from `from` to `to` with its head at `to` (nothing when shorter than 2 px).
fn arrow<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    from: (i32, i32),
    to: (i32, i32),
    color: RGBColor,
) -> anyhow::Result<()> {
    let (dx, dy) = ((to.0 - from.0) as f64, (to.1 - from.1) as f64);
    let len = dx.hypot(dy);
    if len < 2.0 {
        return Ok(());
    }
    let (ux, uy) = (dx / len, dy / len);
    let head = 8.0_f64.min(0.6 * len);
    let base = (to.0 as f64 - head * ux, to.1 as f64 - head * uy);
    let side = |s: f64| {
        (
            (base.0 - s * 0.45 * head * uy).round() as i32,
            (base.1 + s * 0.45 * head * ux).round() as i32,
        )
    };
    area.draw(&PathElement::new(
        vec![from, (base.0.round() as i32, base.1.round() as i32)],
        color.stroke_width(2),
    ))
    .map_err(plot_error)?;
    area.draw(&Polygon::new(
        vec![to, side(1.0), side(-1.0)],
        color.filled(),
    ))
    .map_err(plot_error)?;
    Ok(())
}

/// The poses figure as PNG.
pub struct PosesPng;

/// The poses figure as SVG.
pub struct PosesSvg;

impl Output for PosesPng {
    fn file_name(&self) -> String {
        "poses.png".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        let root =
            super::fonts::TextBackend(BitMapBackend::new(path, size(run))).into_drawing_area();
        draw(run, &root)?;
        drop(root);
        std::fs::File::open(path)?.sync_all()?;
        Ok(())
    }
}

impl Output for PosesSvg {
    fn file_name(&self) -> String {
        "poses.svg".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, size(run)).into_drawing_area();
            draw(run, &root)?;
        }
        write_file(path, |w| Ok(w.write_all(svg.as_bytes())?))
    }
}
