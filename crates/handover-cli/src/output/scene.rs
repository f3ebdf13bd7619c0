//! The scene of a run as frames: what `report.html` animates and `poses.png`/`poses.svg` draw.
//!
//! A frame is a recorded instant (every `stride`-th row of the trajectory, so that frames are at
//! most [`MAX_FRAME_INTERVAL`] apart, and the last row), or an event instant. The recorded rows
//! are the simulated state itself. At an event instant the state right after the event is not a
//! recorded row; its frame takes the contact forces the event carries (those of the state right
//! after it), the contact modes of the row before with the instant's mode changes applied, and
//! the configuration of the first recorded row after it, moved back to the event's time along
//! that row's velocities (off by at most ½ a Δt² for an acceleration a and the record interval
//! Δt: 5e-8 m at 1 m/s² and 1 ms). Using the row after keeps a jump at the instant itself (the
//! receiver's placement at t_0) on the right side.

use crate::record::{HandRow, Row};
use handover::model::{Feature, Model, Polygon, FINGERS};
use handover::sim::{Event, EventKind};
use handover::state::ContactMode;
use nalgebra::Vector2;

/// Largest interval between consecutive frames (when the record interval allows it) [s].
pub const MAX_FRAME_INTERVAL: f64 = 0.01;

/// One instant of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Time t [s].
    pub time: f64,
    /// The recorded row this frame is (None for an event instant).
    pub row: Option<usize>,
    /// Object pose [x_o m, y_o m, θ_o rad].
    pub object: [f64; 3],
    /// Joint angles q_ij [rad].
    pub joint_angles: [[f64; 3]; FINGERS],
    /// Positions of each finger's base, second and third joint, and tip centre [m].
    pub chain: [[[f64; 2]; 4]; FINGERS],
    /// Normal forces f_i [N].
    pub normal_force: [f64; FINGERS],
    /// Tangential forces λ_i [N].
    pub tangential_force: [f64; FINGERS],
    /// Contact modes.
    pub modes: [ContactMode; FINGERS],
    /// The hands' set points and estimates (at an event instant: those of the row after).
    pub hands: [HandRow; 2],
    /// Fingertip-centre velocities ṗ_ti [m/s].
    pub tip_velocities: [[f64; 2]; FINGERS],
}

impl Frame {
    /// Tip centre p_ti of finger `i` [m].
    pub fn tip(&self, i: usize) -> [f64; 2] {
        self.chain[i][3]
    }

    /// Force angle atan(λ_i / f_i) of a touching contact [rad].
    pub fn force_angle(&self, i: usize) -> Option<f64> {
        self.modes[i]
            .touching()
            .then(|| self.tangential_force[i].atan2(self.normal_force[i]))
    }
}

/// Positions of the joints and the tip of `finger` at `q`: base, joints 2 and 3, tip centre.
fn chain(model: &Model, finger: usize, q: &[f64; 3]) -> [[f64; 2]; 4] {
    let f = &model.fingers[finger];
    let mut p = [f.base.x, f.base.y];
    let mut out = [p; 4];
    let mut angle = 0.0;
    for j in 0..3 {
        angle += q[j];
        p[0] += f.links[j].length * angle.cos();
        p[1] += f.links[j].length * angle.sin();
        out[j + 1] = p;
    }
    out
}

/// The frame of recorded row `k`; its tip centres are the recorded ones.
pub fn row_frame(model: &Model, rows: &[Row], k: usize) -> Frame {
    let r = &rows[k];
    let mut chains: [[[f64; 2]; 4]; FINGERS] =
        std::array::from_fn(|i| chain(model, i, &r.joint_angles[i]));
    for (c, tip) in chains.iter_mut().zip(&r.tips) {
        c[3] = *tip;
    }
    Frame {
        time: r.time,
        row: Some(k),
        object: r.object,
        joint_angles: r.joint_angles,
        chain: chains,
        normal_force: r.normal_force,
        tangential_force: r.tangential_force,
        modes: r.modes,
        hands: r.hands,
        tip_velocities: r.tip_velocities,
    }
}

/// The frame at the instant of the last of `events`: every event after the row before it, up to
/// and including the instant.
fn event_frame(model: &Model, rows: &[Row], events: &[Event]) -> Option<Frame> {
    let last = events.last()?;
    let t = last.time;
    // The first row strictly after the instant (else the last row), moved to t.
    let after = rows.partition_point(|r| r.time <= t + 1e-12);
    let source = rows.get(after).or(rows.last())?;
    let dt = t - source.time;
    let shift =
        |p: &[f64; 3], v: &[f64; 3]| -> [f64; 3] { std::array::from_fn(|k| p[k] + v[k] * dt) };
    let object = shift(&source.object, &source.object_velocity);
    let joint_angles: [[f64; 3]; FINGERS] =
        std::array::from_fn(|i| shift(&source.joint_angles[i], &source.joint_rates[i]));
    // Modes: those of the row before, with the mode changes up to the instant applied.
    let mut modes = after.checked_sub(1).map_or(source.modes, |k| rows[k].modes);
    for e in events {
        if let EventKind::Contact { finger, to, .. } = e.kind {
            modes[finger] = to;
        }
    }
    Some(Frame {
        time: t,
        row: None,
        object,
        joint_angles,
        chain: std::array::from_fn(|i| chain(model, i, &joint_angles[i])),
        normal_force: last.normal_force,
        tangential_force: last.tangential_force,
        modes,
        hands: source.hands,
        tip_velocities: source.tip_velocities,
    })
}

/// Every `stride`-th row (at most [`MAX_FRAME_INTERVAL`] apart) and the last, and every event
/// instant, in time order (an event frame after a row frame of the same time: it shows the state
/// right after the event).
pub fn frames(model: &Model, rows: &[Row], events: &[Event]) -> Vec<Frame> {
    let interval = match rows {
        [a, b, ..] => b.time - a.time,
        _ => MAX_FRAME_INTERVAL,
    };
    let stride = ((MAX_FRAME_INTERVAL + 1e-12) / interval).floor().max(1.0) as usize;
    let mut out: Vec<Frame> = Vec::with_capacity(rows.len() / stride + events.len() + 2);
    let mut picked: Vec<usize> = (0..rows.len()).step_by(stride).collect();
    if let Some(last) = rows.len().checked_sub(1) {
        if picked.last() != Some(&last) {
            picked.push(last);
        }
    }
    // Events grouped by instant; each group's frame applies every contact change since the row
    // before it, so that two instants between the same rows are both right.
    let mut instants: Vec<Frame> = Vec::new();
    let mut start = 0;
    while start < events.len() {
        let t = events[start].time;
        let mut end = start + 1;
        while end < events.len() && events[end].time == t {
            end += 1;
        }
        let row_before = rows.partition_point(|r| r.time <= t + 1e-12);
        let row_time = row_before
            .checked_sub(1)
            .map_or(f64::NEG_INFINITY, |k| rows[k].time);
        let first = events[..end]
            .iter()
            .position(|e| e.time > row_time + 1e-12)
            .unwrap_or(start);
        if let Some(f) = event_frame(model, rows, &events[first..end]) {
            instants.push(f);
        }
        start = end;
    }
    let mut rows_iter = picked.into_iter().peekable();
    let mut instants_iter = instants.into_iter().peekable();
    loop {
        let next_row = rows_iter.peek().map(|&k| rows[k].time);
        let next_event = instants_iter.peek().map(|f| f.time);
        match (next_row, next_event) {
            (Some(tr), Some(te)) if tr <= te + 1e-12 => {
                out.push(row_frame(model, rows, rows_iter.next().unwrap_or_default()))
            }
            (Some(_), Some(_)) | (None, Some(_)) => {
                out.extend(instants_iter.next());
            }
            (Some(_), None) => {
                out.push(row_frame(model, rows, rows_iter.next().unwrap_or_default()))
            }
            (None, None) => break,
        }
    }
    out
}

/// The frame shown at time `t`: the last frame at or before it (the first when `t` is earlier).
pub fn frame_at(frames: &[Frame], t: f64) -> Option<&Frame> {
    let k = frames.partition_point(|f| f.time <= t + 1e-12);
    frames.get(k.saturating_sub(1))
}

/// Unit normal n_ci (inward: from the tip centre into the object) and tangent
/// t_ci = R(π/2) n_ci of a fingertip centred at `tip` against the object `shape` at pose
/// `object` [x_o m, y_o m, θ_o rad], taken at the feature nearest the tip centre as the contact
/// takes it: an edge's inward normal while the tip centre is over the edge, the tip centre →
/// vertex line on a vertex.
pub fn contact_axes(shape: &Polygon, object: [f64; 3], tip: [f64; 2]) -> ([f64; 2], [f64; 2]) {
    let (s, c) = object[2].sin_cos();
    let d = [tip[0] - object[0], tip[1] - object[1]];
    let local = Vector2::new(c * d[0] + s * d[1], -s * d[0] + c * d[1]);
    let body = match shape.nearest(&local).0 {
        Feature::Edge(k) => -shape.normal(k),
        Feature::Vertex(k) => (shape.vertex(k) - local)
            .try_normalize(0.0)
            .unwrap_or_else(|| -shape.normal(shape.previous_edge(k))),
    };
    let n = [c * body.x - s * body.y, s * body.x + c * body.y];
    (n, [-n[1], n[0]])
}

/// The object's outline at pose `object` [x_o m, y_o m, θ_o rad]: its vertices in {P} [m].
pub fn outline(shape: &Polygon, object: [f64; 3]) -> Vec<[f64; 2]> {
    let (s, c) = object[2].sin_cos();
    shape
        .vertices()
        .iter()
        .map(|v| [object[0] + c * v.x - s * v.y, object[1] + s * v.x + c * v.y])
        .collect()
}

/// The object's circumradius about its centre of mass, max_k |v_k| [m].
pub fn circumradius(shape: &Polygon) -> f64 {
    shape
        .vertices()
        .iter()
        .map(|v| v.norm())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Recorder;
    use handover::scenario::Scenario;

    fn fig1_until(end: f64) -> (Model, Vec<Row>, Vec<Event>) {
        let mut scenario = Scenario::default();
        scenario.timeline.end = end;
        let mut sim = scenario.build().unwrap();
        let mut recorder = Recorder::new(indicatif::ProgressBar::hidden());
        let _ = sim.run(&mut recorder);
        (sim.model, recorder.rows, recorder.events)
    }

    /// Gap between finger `i`'s tip and its face of the box: |n·(p_t − p_o)| − (l/2 + r) [m].
    fn gap(model: &Model, f: &Frame, i: usize) -> f64 {
        let theta = f.object[2];
        let sign = match handover::model::face_of(i) {
            handover::model::Face::Left => 1.0,
            handover::model::Face::Right => -1.0,
        };
        let n = [sign * theta.cos(), sign * theta.sin()];
        let tip = f.tip(i);
        let d = n[0] * (tip[0] - f.object[0]) + n[1] * (tip[1] - f.object[1]);
        d.abs() - (0.5 * model.object.width + model.fingers[i].tip_radius)
    }

    #[test]
    fn contact_axes_follow_the_nearest_edge_or_vertex_of_any_polygon() {
        let hexagon = Polygon::new(&[
            [0.01, -0.008],
            [0.01, 0.008],
            [0.0, 0.022],
            [-0.01, 0.008],
            [-0.01, -0.008],
            [0.0, -0.022],
        ])
        .unwrap();
        let (r, theta): (f64, f64) = (0.005, 0.3);
        let pose = [0.02, 0.06, theta];
        let (s, c) = theta.sin_cos();
        let world = |v: Vector2<f64>| [pose[0] + c * v.x - s * v.y, pose[1] + s * v.x + c * v.y];
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-12;
        for k in 0..hexagon.len() {
            // A tip on edge k, a third of the way along: its inward normal, turned with the object.
            let on_edge = hexagon.vertex(k)
                + hexagon.direction(k) * (hexagon.length(k) / 3.0)
                + hexagon.normal(k) * r;
            let (n, t) = contact_axes(&hexagon, pose, world(on_edge));
            let inward = -hexagon.normal(k);
            assert!(close(
                n,
                [c * inward.x - s * inward.y, s * inward.x + c * inward.y]
            ));
            assert!(close(t, [-n[1], n[0]]));
            // A tip beyond vertex k (between its two edges' normals): along the line to the vertex.
            let out = (hexagon.normal(k) + hexagon.normal(hexagon.previous_edge(k))).normalize();
            let tip = world(hexagon.vertex(k) + out * r);
            let (n, _) = contact_axes(&hexagon, pose, tip);
            let vertex = world(hexagon.vertex(k));
            assert!(
                close(n, [(vertex[0] - tip[0]) / r, (vertex[1] - tip[1]) / r]),
                "{k}"
            );
        }
        // On the box, the faces' normals of fingers 1 (left) and 2 (right).
        let model = Scenario::default().model();
        let shape = &model.object.shape;
        let a = 0.5 * model.object.width + r;
        let (n, _) = contact_axes(shape, pose, world(Vector2::new(-a, 0.004)));
        assert!(close(n, [c, s]));
        let (n, _) = contact_axes(shape, pose, world(Vector2::new(a, -0.004)));
        assert!(close(n, [-c, -s]));
    }

    #[test]
    fn frames_are_close_enough_and_include_every_event_with_the_state_after_it() {
        let (model, rows, events) = fig1_until(7.2);
        let frames = frames(&model, &rows, &events);
        for w in frames.windows(2) {
            assert!(w[1].time >= w[0].time && w[1].time - w[0].time <= MAX_FRAME_INTERVAL + 1e-9);
        }
        for e in &events {
            let f = frames
                .iter()
                .rev()
                .find(|f| f.time == e.time && f.row.is_none())
                .unwrap();
            assert_eq!(
                f.normal_force,
                events
                    .iter()
                    .rev()
                    .find(|x| x.time == e.time)
                    .unwrap()
                    .normal_force
            );
            if let EventKind::Contact { finger, .. } = e.kind {
                // The last change of this finger at this instant is the frame's mode.
                let last = events
                    .iter()
                    .rev()
                    .find_map(|x| match x.kind {
                        EventKind::Contact { finger: g, to, .. }
                            if g == finger && x.time == e.time =>
                        {
                            Some(to)
                        }
                        _ => None,
                    })
                    .unwrap();
                assert_eq!(f.modes[finger], last);
            }
        }
        // At t_0 the recorded row is the state before the receiver's placement (its tips apart
        // off the faces); the event's frame is after it, the tips on the faces.
        let t0 = 5.5;
        let row = frames
            .iter()
            .find(|f| f.time == t0 && f.row.is_some())
            .unwrap();
        let placed = frames
            .iter()
            .find(|f| f.time == t0 && f.row.is_none())
            .unwrap();
        for i in 2..4 {
            assert!(
                gap(&model, row, i).abs() > 1e-5,
                "row gap {}",
                gap(&model, row, i)
            );
            assert!(
                gap(&model, placed, i).abs() < 1e-7,
                "placed gap {}",
                gap(&model, placed, i)
            );
            assert!(placed.modes[i].touching());
        }
        // Away from such a jump, the frame of an event (moved back from the row after it) agrees
        // with the row before it moved forward, within ½ a Δt² from each side (a: the largest
        // acceleration of the rows' velocities around the instant, Δt: the record interval).
        let release = events
            .iter()
            .find(|e| matches!(e.kind, EventKind::Contact { finger: 0, .. }) && e.time > 7.0)
            .unwrap();
        let f = frames
            .iter()
            .find(|f| f.time == release.time && f.row.is_none())
            .unwrap();
        let b = rows.iter().rposition(|r| r.time < release.time).unwrap();
        let before = &rows[b];
        let dt = release.time - before.time;
        let interval = rows[b + 1].time - before.time;
        let near = &rows[b - 1..b + 3];
        let largest = |v: &dyn Fn(&Row) -> f64| {
            near.windows(2)
                .map(|w| ((v(&w[1]) - v(&w[0])) / interval).abs())
                .fold(0.0, f64::max)
        };
        for k in 0..3 {
            let forward = before.object[k] + before.object_velocity[k] * dt;
            let bound = largest(&|r: &Row| r.object_velocity[k]) * interval * interval;
            assert!(
                (f.object[k] - forward).abs() <= bound,
                "{k}: {} against {forward} (bound {bound:e})",
                f.object[k]
            );
            assert!(bound < 1e-5);
        }
        for i in 0..FINGERS {
            for j in 0..3 {
                let forward = before.joint_angles[i][j] + before.joint_rates[i][j] * dt;
                let bound = largest(&|r: &Row| r.joint_rates[i][j]) * interval * interval;
                assert!((f.joint_angles[i][j] - forward).abs() <= bound, "{i} {j}");
            }
        }
    }
}
