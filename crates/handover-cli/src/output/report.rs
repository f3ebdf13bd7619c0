//! `report.html`: one self-contained page (no network: the script, the style and the data are
//! inline) that animates the scene of a run — fingers, tips, bases, object, contact forces,
//! friction cones, contact modes, phases — with a time slider, playback, the event log, the
//! plots with a cursor, the summary and the scenario as run.
//!
//! The data are the frames of [`super::scene`], as columns of integers (each quantity rounded to
//! a fixed step, [`COLUMNS`], and stored as differences from the previous frame), so the page
//! shows the pose to 1e-9 m and 1e-9 rad, the precision the tests compare with
//! `trajectory.csv`. The drawing code is `assets/report.js` (the scene part of it is
//! self-contained, for reuse by other pages).
//!
//! `report.html#t=7.05` opens at 7.05 s. The scene's root carries `data-t` (the shown time, s),
//! the element `object` carries `data-x`, `data-y`, `data-theta` (m, m, rad) and `tip-1` …
//! `tip-4` carry `data-x`, `data-y` of the tip centres (m).

use super::events_csv::{event_detail, event_kind};
use super::scene::{frames, Frame};
use super::{write_file, Output, RunRecord};
use handover::model::Model;
use handover::model::FINGERS;
use handover::scenario::{FrictionKind, Scenario};
use handover::sim::EventKind;
use handover::state::{ContactMode, SlipDirection};
use serde_json::json;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// The page's template, style and script.
const TEMPLATE: &str = include_str!("../../assets/report.html");
const STYLE: &str = include_str!("../../assets/report.css");
/// The scene drawing and the page's behaviour.
pub const SCRIPT: &str = include_str!("../../assets/report.js");

/// The report page.
pub struct ReportHtml;

/// Reads one quantity of a frame (None where it does not exist).
pub type Quantity = Box<dyn Fn(&Frame) -> Option<f64>>;

/// How one quantity of a frame is stored: its name in the page, its step (the unit of the stored
/// integers), and how to read it.
pub struct Column {
    /// Name in the page's data.
    pub name: String,
    /// Step of the stored integers (value = integer × step).
    pub step: f64,
    /// The value of a frame (None where it does not exist).
    pub value: Quantity,
    /// Whether the integers are stored as differences from the previous frame's.
    pub delta: bool,
}

fn column(
    name: impl Into<String>,
    step: f64,
    value: impl Fn(&Frame) -> Option<f64> + 'static,
) -> Column {
    Column {
        name: name.into(),
        step,
        value: Box::new(value),
        delta: true,
    }
}

/// Code of a contact mode in the page: 0 rolling, 1 sliding+, 2 sliding−, 3 separated.
/// The code of a contact mode in the page's frames (`HandoverScene`: 0 rolling, 1 sliding+,
/// 2 sliding−, 3 separated).
pub fn mode_code(m: ContactMode) -> f64 {
    match m {
        ContactMode::Rolling => 0.0,
        ContactMode::Sliding(SlipDirection::Positive) => 1.0,
        ContactMode::Sliding(SlipDirection::Negative) => 2.0,
        ContactMode::Separated => 3.0,
    }
}

/// Steps of the stored quantities: time, pose and tip centres 1e-9 (s, m, rad); the link joints
/// 1e-7 m (drawn, not compared); forces 1e-6 N; loads and estimates 1e-8 kg; velocities 1e-7 m/s.
pub const POSE_STEP: f64 = 1e-9;

/// Every stored column.
pub fn columns() -> Vec<Column> {
    let mut c = vec![
        column("t", POSE_STEP, |f| Some(f.time)),
        column("x", POSE_STEP, |f| Some(f.object[0])),
        column("y", POSE_STEP, |f| Some(f.object[1])),
        column("theta", POSE_STEP, |f| Some(f.object[2])),
    ];
    for i in 0..FINGERS {
        c.push(column(format!("tip_x_{}", i + 1), POSE_STEP, move |f| {
            Some(f.tip(i)[0])
        }));
        c.push(column(format!("tip_y_{}", i + 1), POSE_STEP, move |f| {
            Some(f.tip(i)[1])
        }));
        for j in 1..3 {
            for k in 0..2 {
                let axis = ["x", "y"][k];
                c.push(column(
                    format!("joint_{axis}_{}_{}", i + 1, j + 1),
                    1e-7,
                    move |f| Some(f.chain[i][j][k]),
                ));
            }
        }
        c.push(column(format!("f_{}", i + 1), 1e-6, move |f| {
            Some(f.normal_force[i])
        }));
        c.push(column(format!("lambda_{}", i + 1), 1e-6, move |f| {
            Some(f.tangential_force[i])
        }));
        let mut mode = column(format!("mode_{}", i + 1), 1.0, move |f| {
            Some(mode_code(f.modes[i]))
        });
        mode.delta = false;
        c.push(mode);
        c.push(column(format!("tip_vy_{}", i + 1), 1e-7, move |f| {
            Some(f.tip_velocities[i][1])
        }));
    }
    for (h, hand) in ["giver", "receiver"].into_iter().enumerate() {
        c.push(column(format!("{hand}_load"), 1e-8, move |f| {
            f.hands[h].load
        }));
        c.push(column(format!("{hand}_estimate"), 1e-8, move |f| {
            f.hands[h].mass_estimate
        }));
    }
    c
}

/// A column as a JSON array of integers (differences when `delta`), null where absent.
fn encode(frames: &[Frame], col: &Column) -> String {
    let mut s = String::with_capacity(frames.len() * 4);
    s.push('[');
    let mut last: i64 = 0;
    for (k, f) in frames.iter().enumerate() {
        if k > 0 {
            s.push(',');
        }
        match (col.value)(f).filter(|v| v.is_finite()) {
            Some(v) => {
                let n = (v / col.step).round() as i64;
                let _ = write!(s, "{}", if col.delta { n - last } else { n });
                last = n;
            }
            None => s.push_str("null"),
        }
    }
    s.push(']');
    s
}

/// JSON text safe inside a `<script>` element and free of `http:`/`https:` (a colon after
/// those letters, inside a string, becomes `\u003a`): the page refers to nothing outside it.
pub fn inline_json(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let lower = text.to_ascii_lowercase();
    for (k, c) in text.char_indices() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            ':' if lower[..k].ends_with("http") || lower[..k].ends_with("https") => {
                out.push_str("\\u003a")
            }
            _ => out.push(c),
        }
    }
    out
}

/// Text escaped for HTML.
pub fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page's data: the frames, the events, the geometry, the marks, the summary.
pub fn data(run: &RunRecord) -> anyhow::Result<String> {
    let s = run.summary;
    let scenario = &s.scenario;
    let model = scenario.model();
    let frames = frames(&model, run.rows, run.events);
    let mut cols = String::from("{");
    for (k, c) in columns().iter().enumerate() {
        if k > 0 {
            cols.push(',');
        }
        let _ = write!(
            cols,
            "\"{}\":{{\"step\":{:e},\"delta\":{},\"values\":{}}}",
            c.name,
            c.step,
            c.delta,
            encode(&frames, c)
        );
    }
    cols.push('}');
    let events: Vec<_> = run
        .events
        .iter()
        .map(|e| {
            let (hand, phase) = match e.kind {
                EventKind::Phase(_) => {
                    let d = event_detail(&e.kind);
                    let (h, p) = d.split_once(": ").unwrap_or(("", ""));
                    (Some(h.to_owned()), Some(p.to_owned()))
                }
                _ => (None, None),
            };
            json!({
                "t": e.time,
                "kind": event_kind(&e.kind),
                "detail": event_detail(&e.kind),
                "hand": hand,
                "phase": phase,
            })
        })
        .collect();
    let geometry = geometry(scenario, &model);
    let marks = json!({
        "t_0": s.receiver_contact_time,
        "t_start": s.transfer_start_time,
        "release": s.giver_release_time,
        "t_b": s.receiver_cue_time,
    });
    let head = json!({
        "name": s.name,
        "geometry": geometry,
        "marks": marks,
        "events": events,
        "summary": s,
        "scenario_toml": toml::to_string_pretty(scenario)?,
        "frame_count": frames.len(),
    });
    let mut text = serde_json::to_string(&head)?;
    // Append the columns to the object (both are plain JSON).
    text.pop();
    let _ = write!(text, ",\"columns\":{cols}}}");
    Ok(inline_json(&text))
}

/// The scene's geometry as `HandoverScene` takes it (report.js), with the cue threshold and
/// the object's mass: `vertices` is the object's outline in its body frame (counter-clockwise,
/// [m], as `object.vertices` or the box of `width` × `height`), `width` and `height` its extent
/// along x_O and y_O.
pub fn geometry(scenario: &Scenario, model: &Model) -> serde_json::Value {
    json!({
        "bases": model.fingers.iter().map(|f| [f.base.x, f.base.y]).collect::<Vec<_>>(),
        "tip_radius": model.fingers[0].tip_radius,
        "width": model.object.width,
        "height": model.object.height,
        "vertices": model.object.shape.vertices().iter().map(|v| [v.x, v.y]).collect::<Vec<_>>(),
        "friction": match scenario.contact.friction {
            FrictionKind::Ideal => "ideal",
            FrictionKind::Coulomb => "coulomb",
        },
        "mu": scenario.contact.mu,
        "has_receiver": scenario.has_receiver(),
        "cue_threshold": scenario.receiver.cue_threshold,
        "object_mass": scenario.object.mass,
    })
}

/// The whole page.
pub fn page(run: &RunRecord) -> anyhow::Result<String> {
    let title = escape_html(&format!("{}: hand-over report", run.summary.name));
    let data = data(run)?;
    // Each placeholder of the template replaced once, in one pass (inserted text is never
    // searched again).
    let mut out = String::with_capacity(TEMPLATE.len() + SCRIPT.len() + data.len());
    let mut rest = TEMPLATE;
    while let Some(start) = rest.find("{{") {
        let Some(len) = rest[start..].find("}}") else {
            break;
        };
        out.push_str(&rest[..start]);
        match &rest[start + 2..start + len] {
            "TITLE" => out.push_str(&title),
            "STYLE" => out.push_str(STYLE),
            "SCRIPT" => out.push_str(SCRIPT),
            "DATA" => out.push_str(&data),
            other => anyhow::bail!("report template: unknown placeholder {other}"),
        }
        rest = &rest[start + len + 2..];
    }
    out.push_str(rest);
    Ok(out)
}

impl Output for ReportHtml {
    fn file_name(&self) -> String {
        "report.html".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        let text = page(run)?;
        write_file(path, |w| Ok(w.write_all(text.as_bytes())?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_json_refers_to_nothing_outside_and_cannot_close_the_script() {
        let text = serde_json::to_string(&json!({
            "description": "see HTTPS://example.org and http://x, </script><script>",
            "http": "a key named http is not a reference"
        }))
        .unwrap();
        let inlined = inline_json(&text);
        let lower = inlined.to_ascii_lowercase();
        assert!(
            !lower.contains("http:") && !lower.contains("https:"),
            "{inlined}"
        );
        assert!(!lower.contains("</script"), "{inlined}");
        // Still the same JSON.
        let back: serde_json::Value = serde_json::from_str(&inlined).unwrap();
        let original: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, original);
    }

    #[test]
    fn encoded_columns_decode_to_the_values_rounded_to_their_step() {
        let values = [0.017729212989830077, -0.0029481927464316, 0.0, 1e-10, 12.0];
        let mut frames = Vec::new();
        for v in values {
            frames.push(Frame {
                time: v,
                row: None,
                object: [0.0; 3],
                joint_angles: [[0.0; 3]; FINGERS],
                chain: [[[0.0; 2]; 4]; FINGERS],
                normal_force: [0.0; FINGERS],
                tangential_force: [0.0; FINGERS],
                modes: [ContactMode::Separated; FINGERS],
                hands: [crate::record::HandRow {
                    mass_estimate: None,
                    load: None,
                    grip_force: None,
                    tangential_estimates: [None; 2],
                }; 2],
                tip_velocities: [[0.0; 2]; FINGERS],
            });
        }
        let t = &columns()[0];
        let encoded: Vec<i64> = serde_json::from_str(&encode(&frames, t)).unwrap();
        let mut n = 0;
        for (d, v) in encoded.iter().zip(values) {
            n += d;
            assert!((n as f64 * POSE_STEP - v).abs() <= 0.5 * POSE_STEP * (1.0 + 1e-9));
        }
        // An absent value is null and leaves the running sum alone.
        let estimate = columns()
            .into_iter()
            .find(|c| c.name == "giver_estimate")
            .unwrap();
        assert_eq!(encode(&frames, &estimate), "[null,null,null,null,null]");
    }
}
