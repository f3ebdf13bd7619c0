//! Objects of any convex shape (docs/model.md, "Object shapes"): the polygon and its checks,
//! the edge and vertex contact rows against finite differences, a tip rolled across a corner,
//! a tip dropped onto a corner, the weak receiver's drop over the corners, and the wedge and the
//! hexagon handed over.
//!
//! Reference values do not come from the code under test: central differences of the gap and
//! of material points written here (the tip's point fixed in the tip, the vertex fixed in the
//! object), the closed-form area, centroid and inertia of a rectangle, brute-force distances,
//! the margins' zeros extrapolated from states integrated to fixed end times, the grip's
//! potential written here, and Newton–Euler for the object.
#![allow(clippy::unwrap_used)]

use handover::analysis::closed_loop_evaluation;
use handover::control::{GraspController, GraspGains};
use handover::dynamics::{self, contact_frame_on, feature_margin, ContactFrame};
use handover::model::{Elbow, Feature, Friction, Model, Polygon, PolygonError, FINGERS, OBJECT};
use handover::placement::{place_finger, placed_state, table_ii_joints, Placement};
use handover::scenario::Scenario;
use handover::sim::{Event, EventKind, Options, Simulation, Termination};
use handover::state::{ContactMode, State};
use nalgebra::{Matrix2x3, Vector2, Vector3, Vector6};
use proptest::prelude::*;
use std::f64::consts::PI;

mod common;
use common::observers::Recorder;
use common::preset;
use common::reference::{
    gradient6, joint_angles, joint_rates, rel_err, rel_err_scalar, rot, row6, small_config, stack,
    H,
};

// ---------------------------------------------------------------------------------------------
// 1. The polygon
// ---------------------------------------------------------------------------------------------

/// A wedge 24 mm wide at the bottom and 16 mm at the top, 36 mm high, about its centroid.
fn wedge() -> Polygon {
    let (a, b, h) = (0.012, 0.008, 0.018);
    // Centroid height of the trapezoid from its mid-height: (h_o/2)(b − a) / (3 (a + b)).
    let c = h * (b - a) / (3.0 * (a + b));
    Polygon::new(&[[a, -h - c], [b, h - c], [-b, h - c], [-a, -h - c]]).unwrap()
}

/// A regular hexagon of circumradius 15 mm with a vertex up.
fn hexagon() -> Polygon {
    let v: Vec<[f64; 2]> = (0..6)
        .map(|k| {
            let a = PI / 2.0 + k as f64 * PI / 3.0 + PI / 6.0;
            [0.015 * a.cos(), 0.015 * a.sin()]
        })
        .collect();
    Polygon::new(&v).unwrap()
}

fn shapes() -> [Polygon; 4] {
    [
        Polygon::rectangle(0.02, 0.036),
        wedge(),
        hexagon(),
        Polygon::new(&[[0.02, -0.01], [0.0, 0.015], [-0.012, -0.008]]).unwrap(),
    ]
}

#[test]
fn a_polygon_is_checked_and_a_clockwise_one_reversed() {
    let ccw = [[0.01, -0.01], [0.01, 0.01], [-0.01, 0.01], [-0.01, -0.01]];
    let cw: Vec<[f64; 2]> = std::iter::once(ccw[0])
        .chain(ccw[1..].iter().rev().copied())
        .collect();
    let p = Polygon::new(&cw).unwrap();
    assert_eq!(p, Polygon::new(&ccw).unwrap());
    assert!(p.area() > 0.0);
    assert!(matches!(
        Polygon::new(&ccw[..2]),
        Err(PolygonError::Count(2))
    ));
    assert!(matches!(
        Polygon::new(&[[0.01, -0.01], [0.0, 0.0], [0.01, 0.01], [-0.01, 0.0]]),
        Err(PolygonError::NotConvex(_))
    ));
    assert!(matches!(
        Polygon::new(&[[0.01, 0.001], [0.02, 0.01], [0.0, 0.01]]),
        Err(PolygonError::OriginOutside(..))
    ));
    assert!(matches!(
        Polygon::new(&[[0.01, -0.01], [f64::NAN, 0.01], [-0.01, 0.01]]),
        Err(PolygonError::NotFinite(1))
    ));
    // A pentagram turns the same way at every vertex but winds twice.
    let star: Vec<[f64; 2]> = (0..5)
        .map(|k| {
            let a = k as f64 * 4.0 * PI / 5.0;
            [a.cos(), a.sin()]
        })
        .collect();
    assert!(Polygon::new(&star).is_err());
}

#[test]
fn the_uniform_rectangle_has_the_closed_form_area_centroid_and_inertia() {
    let (l, h, m) = (0.02, 0.036, 0.08);
    let p = Polygon::rectangle(l, h);
    assert!((p.area() - l * h).abs() <= 1e-18);
    assert!(p.centroid().norm() <= 1e-18);
    let exact = m * (l * l + h * h) / 12.0;
    assert!((p.uniform_inertia(m) - exact).abs() <= 1e-15 * exact);
    // The box's faces: edge 0 right (normal +x), edge 2 left (normal −x), exactly.
    assert_eq!(p.normal(0), Vector2::new(1.0, 0.0));
    assert_eq!(p.normal(2).x, -1.0);
    assert_eq!(p.offset(0), 0.5 * l);
}

proptest! {
    #![proptest_config(small_config(256))]

    /// The signed distance and the nearest feature against a brute-force distance to the
    /// outline sampled along every edge.
    #[test]
    fn the_nearest_feature_and_distance_match_brute_force(
        which in 0..4usize,
        x in -0.04..0.04f64,
        y in -0.04..0.04f64,
    ) {
        let shape = shapes()[which];
        let p = Vector2::new(x, y);
        let (feature, d) = shape.nearest(&p);
        let n = shape.len();
        let mut brute = f64::INFINITY;
        let samples = 4000;
        for k in 0..n {
            let (a, b) = (shape.vertex(k), shape.vertex((k + 1) % n));
            for j in 0..=samples {
                let s = j as f64 / samples as f64;
                brute = brute.min((a + (b - a) * s - p).norm());
            }
        }
        let inside = (0..n).all(|k| shape.normal(k).dot(&(p - shape.vertex(k))) <= 0.0);
        let step = 0.05 / samples as f64;
        if inside {
            prop_assert!(d <= 0.0 && (d + brute).abs() <= step, "{d} vs −{brute}");
        } else {
            prop_assert!((d - brute).abs() <= step, "{d} vs {brute}");
            let to_feature = match feature {
                Feature::Vertex(k) => (p - shape.vertex(k)).norm(),
                Feature::Edge(k) => shape.normal(k).dot(&(p - shape.vertex(k))),
            };
            prop_assert!((to_feature - d).abs() <= 1e-15);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Edge and vertex rows against finite differences
// ---------------------------------------------------------------------------------------------

fn model_with(shape: Polygon) -> Model {
    let mut m = Model::paper();
    m.object.shape = shape;
    m
}

fn frame_on(
    model: &Model,
    i: usize,
    feature: Feature,
    x: &Vector6<f64>,
    v: &Vector6<f64>,
) -> ContactFrame {
    let q = x.fixed_rows::<3>(0).into_owned();
    let qd = v.fixed_rows::<3>(0).into_owned();
    let pose = x.fixed_rows::<3>(3).into_owned();
    let twist = v.fixed_rows::<3>(3).into_owned();
    let kin = model.fingers[i].kinematics(&q, &qd);
    contact_frame_on(model, i, feature, &kin, &qd, &pose, &twist)
}

fn object_pose() -> impl Strategy<Value = Vector3<f64>> {
    (-0.03..0.06f64, 0.0..0.14f64, -PI..PI).prop_map(|(x, y, t)| Vector3::new(x, y, t))
}

fn object_twist() -> impl Strategy<Value = Vector3<f64>> {
    (-0.3..0.3f64, -0.3..0.3f64, -3.0..3.0f64).prop_map(|(x, y, t)| Vector3::new(x, y, t))
}

/// The feature `code` of a shape: even codes edges, odd codes vertices.
fn feature_of(shape: &Polygon, code: usize) -> Feature {
    let k = (code / 2) % shape.len();
    if code % 2 == 0 {
        Feature::Edge(k)
    } else {
        Feature::Vertex(k)
    }
}

/// Velocity of the tip's material point at the contact (the point of the tip at p_t + r n,
/// fixed in the tip) and of the object's point there (fixed in the object), by central
/// differences of the points carried by each body along x + s ẋ.
fn material_velocities(
    model: &Model,
    i: usize,
    c: &ContactFrame,
    x: &Vector6<f64>,
    v: &Vector6<f64>,
) -> (Vector2<f64>, Vector2<f64>) {
    let r = model.fingers[i].tip_radius;
    let q = x.fixed_rows::<3>(0).into_owned();
    let finger = &model.fingers[i];
    let phi = q.sum();
    // The tip's point in the tip's frame, and the object's point in the object's frame.
    let in_tip = rot(-phi, c.normal * r);
    let in_object = c.point_in_object;
    let at = |s: f64| {
        let xs = x + v * s;
        let qs = xs.fixed_rows::<3>(0).into_owned();
        let tip = finger.tip_position(&qs) + rot(qs.sum(), in_tip);
        let obj = Vector2::new(xs[3], xs[4]) + rot(xs[5], in_object);
        (tip, obj)
    };
    let (p, m) = (at(H), at(-H));
    ((p.0 - m.0) / (2.0 * H), (p.1 - m.1) / (2.0 * H))
}

proptest! {
    #![proptest_config(small_config(512))]

    /// On every edge and every vertex of four shapes: the normal row is ∇(−gap); the slip
    /// velocity A ẋ is the tangential velocity of the tip's material point at the contact
    /// relative to the object's material point there (on an edge its point under the contact,
    /// on a vertex the vertex); on an edge the rolling row is ∇Φ_A; and the velocity products
    /// Ḋ ẋ, Ȧ ẋ are the rates of the rows along the motion times ẋ.
    #[test]
    fn edge_and_vertex_rows_and_velocity_products_match_finite_differences(
        which in 0..4usize,
        code in 0..32usize,
        i in 0..FINGERS,
        q in joint_angles(),
        qd in joint_rates(),
        pose in object_pose(),
        twist in object_twist(),
    ) {
        let model = model_with(shapes()[which]);
        let feature = feature_of(&model.object.shape, code);
        let x = stack(&q, &pose);
        let v = stack(&qd, &twist);
        let c = frame_on(&model, i, feature, &x, &v);
        prop_assert_eq!(c.feature, feature);
        // Central differences of |p_v − p_t| lose digits as (h/ρ)²: keep the tip 2 cm off a
        // vertex (the rows at contact, ρ = r, are checked below against the rolling coordinate).
        let r = model.fingers[i].tip_radius;
        prop_assume!(matches!(feature, Feature::Edge(_)) || c.gap + r > 0.02);
        let zero = Vector6::zeros();
        let at = |x: &Vector6<f64>| frame_on(&model, i, feature, x, &zero);

        let d_fd = gradient6(|x| -at(x).gap, &x);
        let d = row6(&c.normal_row);
        let e = rel_err(&d, &d_fd, 0.0);
        prop_assert!(e <= 1e-6, "{feature:?}: normal row {d} vs FD {d_fd}: {e}");

        let floor = 1e-2 * 0.1 * v.norm() + 1e-12;
        let (tip_v, obj_v) = material_velocities(&model, i, &c, &x, &v);
        let slip = c.tangent.dot(&(tip_v - obj_v));
        let e = rel_err_scalar(c.slip_velocity, slip, floor);
        prop_assert!(e <= 1e-6, "{feature:?}: slip {} vs material points {slip}: {e}", c.slip_velocity);
        if matches!(feature, Feature::Edge(_)) {
            let a_fd = gradient6(|x| at(x).rolling_coordinate, &x);
            let a = row6(&c.tangent_row);
            let e = rel_err(&a, &a_fd, 0.0);
            prop_assert!(e <= 1e-6, "{feature:?}: rolling row {a} vs FD {a_fd}: {e}");
        }

        let (plus, minus) = (at(&(x + v * H)), at(&(x - v * H)));
        let floor = 1e-2 * 0.1 * v.norm_squared() + 1e-12;
        let d_rate = (row6(&plus.normal_row) - row6(&minus.normal_row)) / (2.0 * H);
        let e = rel_err_scalar(c.normal_bias, d_rate.dot(&v), floor);
        prop_assert!(e <= 1e-6, "{feature:?}: normal bias {} vs FD {}: {e}", c.normal_bias, d_rate.dot(&v));
        let a_rate = (row6(&plus.tangent_row) - row6(&minus.tangent_row)) / (2.0 * H);
        let e = rel_err_scalar(c.tangent_bias, a_rate.dot(&v), floor);
        prop_assert!(e <= 1e-6, "{feature:?}: tangent bias {} vs FD {}: {e}", c.tangent_bias, a_rate.dot(&v));
    }

    /// On a vertex, with the tip touching it (|p_v − p_t| = r): the rolling row is the gradient
    /// of Φ_A = r(φ − θ_o − β) along the contact (on the normal row's null space), so that
    /// rolling keeps Φ_A constant.
    #[test]
    fn a_vertex_rolling_row_is_the_gradient_of_its_rolling_coordinate_in_contact(
        which in 0..4usize,
        k in 0..8usize,
        i in 0..FINGERS,
        q in joint_angles(),
        around in -1.0..1.0f64,
        theta in -PI..PI,
    ) {
        let model = model_with(shapes()[which]);
        let shape = model.object.shape;
        let k = k % shape.len();
        let r = model.fingers[i].tip_radius;
        // The object placed so that the tip touches vertex k from within its region.
        let (before, after) = (shape.normal((k + shape.len() - 1) % shape.len()), shape.normal(k));
        let mid = (before + after).normalize();
        let spread = before.dot(&mid).clamp(-1.0, 1.0).acos();
        let dir = rot(around * spread, mid);
        let tip = model.fingers[i].tip_position(&q);
        let vertex_world = tip - rot(theta, dir) * r;
        let p_o = vertex_world - rot(theta, shape.vertex(k));
        let x = stack(&q, &Vector3::new(p_o.x, p_o.y, theta));
        let zero = Vector6::zeros();
        let at = |x: &Vector6<f64>| frame_on(&model, i, Feature::Vertex(k), x, &zero);
        let c = at(&x);
        prop_assert!(c.gap.abs() <= 1e-15);
        let a_fd = gradient6(|x| at(x).rolling_coordinate, &x);
        let a = row6(&c.tangent_row);
        let e = rel_err(&a, &a_fd, 0.0);
        prop_assert!(e <= 1e-6, "rolling row {a} vs FD {a_fd}: {e}");
    }
}

// ---------------------------------------------------------------------------------------------
// 3. A tip rolled across a corner
// ---------------------------------------------------------------------------------------------

/// Gains with no damping and no tangential term (γ_i huge), gravity off.
fn passive_hands(model: &Model) -> [GraspController; 2] {
    let gains = GraspGains {
        damping: 0.0,
        tangential_gain: 1e30,
        estimator_gain: 0.1,
    };
    [
        GraspController::new([model.fingers[0], model.fingers[1]], model.gravity, gains),
        GraspController::new([model.fingers[2], model.fingers[3]], model.gravity, gains),
    ]
}

const GRIP: f64 = 0.5;

/// The giver's two fingers on the upright box (ideal friction, no gravity, no damping), finger
/// 1 2 mm below its face's top corner, finger 2 low on its face, the object moving down and
/// turning: finger 1's contact rolls up onto the top-left corner, finger 2's up its face, over
/// the top-right corner and onto the top edge (until 0.414 s, before finger 1 lets go).
fn corner_roll() -> Simulation {
    let mut model = Model::paper();
    model.gravity = 0.0;
    model.friction = Friction::Ideal;
    let pose = Vector3::new(0.01, 0.0635, 0.0);
    let top = 0.5 * model.object.height;
    let placements = [
        Some(Placement {
            edge: None,
            contact_height: top - 0.002,
            orientation: 1.2,
            elbow: Elbow::Negative,
        }),
        Some(Placement {
            edge: None,
            contact_height: -0.008,
            orientation: PI - 0.3,
            elbow: Elbow::Positive,
        }),
        None,
        None,
    ];
    let mut state = placed_state(&model, &pose, &placements, &table_ii_joints()).unwrap();
    state.velocity[OBJECT + 1] = -0.05;
    state.velocity[OBJECT + 2] = -0.5;
    dynamics::project_velocity(&model, &mut state).unwrap();
    let options = Options {
        end_time: 0.414,
        record_interval: Some(1e-4),
        relative_tolerance: 1e-11,
        position_tolerance: 1e-13,
        velocity_tolerance: 1e-11,
        ..Options::default()
    };
    Simulation::new(
        model,
        state,
        passive_hands(&model),
        common::gripping_giver(GRIP),
        None,
        options,
    )
}

/// Kinetic energy plus the grip's potential (f_d / 4r) |p_t2 − p_t1|², written here: the
/// grip law's torques s_i (f_d / 2r) J_viᵀ (p_tb − p_ta) are its negative gradient.
fn passive_energy(model: &Model, s: &State) -> f64 {
    let r = model.fingers[0].tip_radius;
    let p1 = model.fingers[0].tip_position(&s.joint_angles(0));
    let p2 = model.fingers[1].tip_position(&s.joint_angles(1));
    dynamics::kinetic_energy(model, s) + GRIP / (4.0 * r) * (p2 - p1).norm_squared()
}

/// A copy of `sim` run on (unrecorded) to `t`.
fn run_until(sim: &Simulation, t: f64) -> Simulation {
    let mut s = sim.clone();
    s.options.end_time = t;
    s.options.record_interval = None;
    let report = s.run(&mut handover::sim::NoObserver);
    assert!(!matches!(report.termination, Termination::Failed(_)));
    s
}

/// The zero of `g` just before `te`, extrapolated linearly from copies of `sim` integrated to
/// te − 2δ and te − δ (δ = 1e-7 s).
fn extrapolated_zero(sim: &Simulation, te: f64, g: impl Fn(&Simulation) -> f64) -> f64 {
    let delta = 1e-7;
    let (t1, t2) = (te - 2.0 * delta, te - delta);
    let (g1, g2) = (g(&run_until(sim, t1)), g(&run_until(sim, t2)));
    t2 - g2 * (t2 - t1) / (g2 - g1)
}

/// Contact `i`'s margin on `feature` at the state of `s`.
fn margin(s: &Simulation, i: usize, feature: Feature) -> f64 {
    let (_, _, c) = dynamics::state_stage(&s.model, &s.data.state);
    feature_margin(&s.model.object.shape, feature, &c[i].tip_in_object)
}

#[test]
fn a_tip_rolled_across_a_corner_passes_onto_the_vertex_and_the_next_edge_at_the_margins_zeros() {
    let seg = corner_roll();
    let mut sim = seg.clone();
    let mut rec = Recorder::default();
    let report = sim.run(&mut rec);
    for e in &rec.events {
        println!("{:.12} {:?}", e.time, e.kind);
    }
    assert_eq!(
        report.termination,
        Termination::EndTime,
        "{:?}",
        report.termination
    );
    let switches = rec.feature_events();
    let path = |i: usize| -> Vec<_> {
        switches
            .iter()
            .filter(|s| s.1 == i)
            .map(|s| (s.2, s.3))
            .collect()
    };
    // Finger 1: off the left face (edge 2) onto the top-left corner (vertex 2); finger 2: off
    // the right face (edge 0) onto the top-right corner (vertex 1), then onto the top edge
    // (edge 1).
    assert_eq!(path(0), [(Feature::Edge(2), Feature::Vertex(2))]);
    assert_eq!(
        path(1),
        [
            (Feature::Edge(0), Feature::Vertex(1)),
            (Feature::Vertex(1), Feature::Edge(1))
        ]
    );
    // The contact rolled throughout: no mode change, no impulse.
    assert!(
        !rec.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Contact { .. } | EventKind::Impact { .. })),
        "{:?}",
        rec.events
    );
    for &(te, i, from, _) in &switches {
        let tz = extrapolated_zero(&seg, te, |s| margin(s, i, from));
        println!("{from:?}: event {te:.12} s, margin zero {tz:.12} s");
        assert!((te - tz).abs() <= 2e-10, "{te} vs {tz}");
    }
    let violation = report.stats.max_constraint_violation;
    let e0 = passive_energy(&seg.model, &seg.data.state);
    let drift = rec
        .recs
        .iter()
        .map(|r| (passive_energy(&seg.model, &r.state) - e0).abs() / e0)
        .fold(0.0, f64::max);
    let worst_gap = rec
        .recs
        .iter()
        .map(|r| r.contacts[0].gap.abs().max(r.contacts[1].gap.abs()))
        .fold(0.0, f64::max);
    println!(
        "violation {violation:.2e} m, recorded gaps ≤ {worst_gap:.2e} m, energy drift {drift:.2e} (E = {e0:.6e} J)"
    );
    assert!(violation <= 1e-9 && worst_gap <= 1e-9);
    assert!(drift <= 1e-8, "energy drift {drift:e}");
}

// ---------------------------------------------------------------------------------------------
// 4. A tip dropped onto a corner
// ---------------------------------------------------------------------------------------------

/// Finger 1 alone (the others locked away), its tip 0.5 mm above the box's top-left corner along
/// the corner's bisector and moving onto it at 0.1 m/s; no gravity.
fn corner_drop() -> Simulation {
    let mut model = Model::paper();
    model.gravity = 0.0;
    let pose = Vector3::new(0.01, 0.05, 0.0);
    let corner = model.object.shape.vertex(2);
    let out = Vector2::new(-1.0, 1.0).normalize();
    let r = model.fingers[0].tip_radius;
    let tip = Vector2::new(pose.x, pose.y) + corner + out * (r + 5e-4);
    let q0 = model.fingers[0]
        .inverse_kinematics(tip, 1.2, Elbow::Negative)
        .unwrap();
    let mut parked = table_ii_joints();
    parked[0] = q0;
    parked[1] = Vector3::new(PI / 2.0 - 0.5, 0.0, 0.0);
    let mut state = placed_state(&model, &pose, &[None; FINGERS], &parked).unwrap();
    state.locked = [false, true, true, true];
    let qd = common::tip_rates(&model.fingers[0], &q0, -out * 0.1);
    state.set_joint_rates(0, &qd);
    let options = Options {
        end_time: 0.01,
        record_interval: Some(1e-5),
        relative_tolerance: 1e-10,
        position_tolerance: 1e-12,
        velocity_tolerance: 1e-10,
        ..Options::default()
    };
    let hands = passive_hands(&model);
    Simulation::new(
        model,
        state,
        hands,
        common::gripping_giver(GRIP),
        None,
        options,
    )
}

#[test]
fn a_tip_dropped_onto_a_corner_strikes_the_vertex_at_the_located_instant_and_balances_momentum() {
    let seg = corner_drop();
    let mut sim = seg.clone();
    let mut rec = Recorder::default();
    let report = sim.run(&mut rec);
    for e in &rec.events {
        println!("{:.12} {:?}", e.time, e.kind);
    }
    assert_eq!(report.termination, Termination::EndTime);
    let hits: Vec<_> = rec
        .events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Impact {
                finger: 0,
                normal_impulse,
                tangential_impulse,
            } => Some((e.time, normal_impulse, tangential_impulse)),
            _ => None,
        })
        .collect();
    assert_eq!(hits.len(), 1, "{:?}", rec.events);
    let (te, p, p_t) = hits[0];
    // The impact instant is the zero of the clearance (to the vertex) before it.
    let clearance_zero = extrapolated_zero(&seg, te, |s| {
        let (_, _, c) = dynamics::state_stage(&s.model, &s.data.state);
        assert_eq!(c[0].feature, Feature::Vertex(2));
        dynamics::clearance(&s.model, 0, &c[0])
    });
    println!("impact at {te:.12} s, clearance zero {clearance_zero:.12} s, P = {p:.6e} N s, P_t = {p_t:.3e} N s");
    assert!((te - clearance_zero).abs() <= 2e-10);
    assert!(p > 0.0);
    assert_eq!(sim.data.state.features[0], Feature::Vertex(2));

    // Momentum balance of the impulse, from just before to just after the impact, at the
    // impact's configuration: the object's momentum change is P n + P_t t with n along the tip
    // → vertex line, its moment about the centre of mass that of the impulse at the vertex; the
    // finger's generalised momentum change −J_cᵀ (P n + P_t t).
    let delta = 1e-8;
    let minus = run_until(&seg, te - delta);
    let mut plus = minus.clone();
    plus.options.end_time = te + delta;
    plus.options.record_interval = None;
    plus.run(&mut handover::sim::NoObserver);
    let acc = |s: &Simulation| {
        closed_loop_evaluation(&s.model, &s.data.hands, &s.data.state)
            .unwrap()
            .acceleration
    };
    let v_minus = minus.data.state.velocity + acc(&minus) * (te - minus.data.state.time);
    let v_plus = plus.data.state.velocity - acc(&plus) * (plus.data.state.time - te);
    let model = seg.model;
    let at = plus.data.state;
    let q = at.joint_angles(0);
    let tip = model.fingers[0].tip_position(&q);
    let vertex = at.object_position() + rot(at.object_angle(), model.object.shape.vertex(2));
    let n = (vertex - tip).normalize();
    let t = Vector2::new(-n.y, n.x);
    let impulse = n * p + t * p_t;
    let dv = v_plus - v_minus;
    let o = &model.object;
    let arm = vertex - at.object_position();
    let cross = arm.x * impulse.y - arm.y * impulse.x;
    let object_res = (o.mass * dv[OBJECT] - impulse.x)
        .abs()
        .max((o.mass * dv[OBJECT + 1] - impulse.y).abs())
        .max((o.inertia * dv[OBJECT + 2] - cross).abs() / arm.norm())
        / impulse.norm();
    let r = model.fingers[0].tip_radius;
    let jc: Matrix2x3<f64> =
        model.fingers[0].tip_jacobian(&q) + t * nalgebra::RowVector3::repeat(r);
    let generalised = jc.transpose() * impulse;
    let dq = dv.fixed_rows::<3>(0).into_owned();
    let finger_res =
        (model.fingers[0].mass_matrix(&q) * dq + generalised).norm() / generalised.norm();
    println!("momentum residuals: object {object_res:.1e}, finger {finger_res:.1e}");
    assert!(object_res <= 1e-6 && finger_res <= 1e-6);
    let (_, _, c) = dynamics::state_stage(&model, &plus.data.state);
    assert!(c[0].approach_velocity.abs() <= 1e-12);
    // No overlap anywhere along the run.
    assert_eq!(report.stats.max_unmodelled_overlap, 0.0);
    let min_clear = rec
        .recs
        .iter()
        .map(|r| dynamics::clearance(&model, 0, &r.contacts[0]))
        .fold(f64::INFINITY, f64::min);
    assert!(min_clear >= -1e-9, "{min_clear:e}");
}

// ---------------------------------------------------------------------------------------------
// 5. The presets: the weak receiver's drop over the corners, the wedge and the hexagon
// ---------------------------------------------------------------------------------------------

#[test]
fn the_weak_receivers_drop_meets_the_corners_without_overlap() {
    let sc = preset("weak-giver-initiated");
    assert_eq!(sc.contact.mu, 1.0);
    let mut sim = sc.build().unwrap();
    let mut rec = Recorder::default();
    let report = sim.run(&mut rec);
    assert_eq!(report.termination, Termination::Dropped);
    assert_eq!(report.stats.max_unmodelled_overlap, 0.0);
    assert!(!rec
        .events
        .iter()
        .any(|e| matches!(e.kind, EventKind::Overlap { .. })));
    let corners: Vec<_> = rec
        .feature_events()
        .into_iter()
        .filter(|e| matches!(e.3, Feature::Vertex(_)))
        .collect();
    println!("{corners:?}");
    // Both receiver fingers meet a top corner: finger 3 the left (vertex 2), finger 4 the
    // right (vertex 1).
    assert!(corners
        .iter()
        .any(|e| e.1 == 2 && e.3 == Feature::Vertex(2)));
    assert!(corners
        .iter()
        .any(|e| e.1 == 3 && e.3 == Feature::Vertex(1)));
    let min_clear = rec
        .recs
        .iter()
        .flat_map(|r| (0..FINGERS).map(move |i| (r, i)))
        .filter(|(r, i)| !r.state.modes[*i].touching() && !r.state.locked[*i])
        .map(|(r, i)| dynamics::clearance(&sim.model, i, &r.contacts[i]))
        .fold(f64::INFINITY, f64::min);
    assert!(min_clear >= -1e-9, "{min_clear:e}");
}

/// The giver's mass estimate at the last recorded instant before the transfer starts, and
/// every feature event.
#[derive(Default)]
struct EstimateBeforeTransfer {
    transfer_start: f64,
    estimate: Option<f64>,
    events: Vec<Event>,
}

impl handover::sim::Observer for EstimateBeforeTransfer {
    fn sample(&mut self, s: &handover::sim::Sample) {
        if s.state.time < self.transfer_start {
            self.estimate = s.control[0].mass_estimate;
        }
    }
    fn event(&mut self, e: &Event) {
        self.events.push(*e);
    }
}

#[test]
fn the_wedge_and_the_hexagon_are_handed_over_with_the_givers_estimate_at_m_o() {
    for name in ["wedge", "hexagon"] {
        let sc = preset(name);
        assert!(sc.object.vertices.is_some());
        let mut sim = sc.build().unwrap();
        let m_o = sim.model.object.mass;
        assert_eq!(m_o, 0.08);
        let mut obs = EstimateBeforeTransfer {
            transfer_start: sc.timeline.transfer_start,
            ..Default::default()
        };
        let report = sim.run(&mut obs);
        let outcome = handover::analysis::metrics::outcome(&sim, &report);
        let estimate = obs.estimate.unwrap();
        println!(
            "{name}: {outcome:?}, giver's estimate before the transfer {estimate:.9} kg ({:.2e} of m_o), release {:?}",
            (estimate - m_o).abs() / m_o,
            sim.data.giver.release_time
        );
        assert_eq!(
            outcome,
            Some(handover::analysis::metrics::Outcome::HandedOver)
        );
        assert!((estimate - m_o).abs() <= 1e-3 * m_o);
        // No contact ever reaches a corner: every switch would be a feature event.
        assert!(!obs.events.iter().any(|e| matches!(
            e.kind,
            EventKind::Feature { .. } | EventKind::Overlap { .. }
        )));
        assert_eq!(report.stats.max_unmodelled_overlap, 0.0);
    }
}

#[test]
fn fig1_on_the_box_is_unchanged() {
    // The release and cue instants of the paper's Fig. 1 as the two-face contact model computed
    // them before contacts on every edge and vertex (its events.csv): no contact of Fig. 1 ever
    // reaches an end of its face, so the run is the same.
    let (release, cue) = (7.030005529443423, 7.07280012588706);
    let mut sim = common::fig1();
    let mut obs = EstimateBeforeTransfer {
        transfer_start: 6.5,
        ..Default::default()
    };
    let report = sim.run(&mut obs);
    let outcome = handover::analysis::metrics::outcome(&sim, &report);
    assert_eq!(
        outcome,
        Some(handover::analysis::metrics::Outcome::HandedOver)
    );
    let r = sim.data.giver.release_time.unwrap();
    let c = sim.data.receiver.unwrap().strategy.cue_time.unwrap();
    println!("release {r:.12} s, cue {c:.12} s");
    assert!((r - release).abs() <= 1e-9 && (c - cue).abs() <= 1e-9);
    assert!(!obs.events.iter().any(|e| matches!(
        e.kind,
        EventKind::Feature { .. } | EventKind::Overlap { .. }
    )));
    assert_eq!(report.stats.max_unmodelled_overlap, 0.0);
}

// ---------------------------------------------------------------------------------------------
// 6. Scenario keys: the vertices and the placements' edges
// ---------------------------------------------------------------------------------------------

fn messages(sc: &Scenario) -> Vec<String> {
    sc.validate()
        .unwrap_err()
        .iter()
        .map(|e| e.to_string())
        .collect()
}

#[test]
fn bad_vertices_and_edges_are_refused_naming_the_key_and_value() {
    let mut sc = Scenario::default();
    sc.object.vertices = Some(vec![[0.01, -0.01], [0.0, 0.0], [0.01, 0.01], [-0.01, 0.0]]);
    let m = messages(&sc);
    assert!(
        m.iter().any(|m| m.starts_with(
            "object.vertices = [[0.01, -0.01], [0, 0], [0.01, 0.01], [-0.01, 0]]: expected the \
             vertices of a convex polygon"
        ) && m.contains("not convex at vertex")),
        "{m:?}"
    );
    sc.object.vertices = Some(vec![[0.01, 0.001], [0.02, 0.01], [0.0, 0.01]]);
    let m = messages(&sc);
    assert!(m.iter().any(|m| m.contains("not strictly inside")), "{m:?}");
    sc.object.vertices = Some(vec![[0.01, f64::NAN], [0.02, 0.01], [0.0, 0.01]]);
    let m = messages(&sc);
    assert!(
        m.iter()
            .any(|m| m.starts_with("object.vertices[0][1] = NaN")),
        "{m:?}"
    );
    // A uniform object's centre of mass is its centroid.
    sc.object.vertices = Some(vec![[0.02, -0.01], [0.0, 0.02], [-0.01, -0.01]]);
    sc.object.uniform_inertia = true;
    let m = messages(&sc);
    assert!(m.iter().any(|m| m.contains("centroid")), "{m:?}");
    // An edge that does not exist, and a height off its edge.
    let mut sc = Scenario::default();
    sc.giver.placements[0].edge = Some(4);
    sc.receiver.placements[1].edge = Some(1);
    sc.receiver.placements[1].contact_height = 0.011;
    let m = messages(&sc);
    assert!(
        m.contains(&"giver.placements[0].edge = 4: expected an edge of the object, 0 to 3".into()),
        "{m:?}"
    );
    assert!(
        m.contains(
            &"receiver.placements[1].contact_height = 0.011: expected a height on edge 1, within \
              ±0.01 m of its midpoint"
                .into()
        ),
        "{m:?}"
    );
}

#[test]
fn a_polygon_object_builds_with_its_inertia_given_or_uniform() {
    let mut sc = preset("wedge");
    let sim = sc.build().unwrap();
    assert_eq!(sim.model.object.inertia, Scenario::default().object.inertia);
    assert_eq!(sim.model.object.shape.len(), 4);
    let (w, h) = (sim.model.object.width, sim.model.object.height);
    assert!((w - 0.024).abs() <= 1e-15 && (h - 0.036).abs() <= 1e-15);
    sc.object.uniform_inertia = true;
    let sim = sc.build().unwrap();
    // The trapezoid about its centroid, from its parallel-axis decomposition written here:
    // a rectangle 16 × 36 mm and two triangles 4 × 36 mm.
    let shape = sim.model.object.shape;
    let m = sc.object.mass;
    let density = m / shape.area();
    let (b, hh) = (0.016, 0.036);
    let rect_mass = density * b * hh;
    let rect_centre_y = 0.0192 - 0.5 * hh;
    let rect = rect_mass * ((b * b + hh * hh) / 12.0 + rect_centre_y * rect_centre_y);
    // Each triangle: legs 4 mm (along x) and 36 mm, right angle at its top inner corner
    // (±0.008, 0.0192), third vertex (±0.012, −0.0168).
    let tri_mass = density * 0.5 * 0.004 * hh;
    let (cx, cy) = (0.008 + 0.004 / 3.0, 0.0192 - 2.0 * hh / 3.0);
    let tri_own = tri_mass * (0.004f64.powi(2) + hh * hh) / 18.0;
    let tri = tri_own + tri_mass * (cx * cx + cy * cy);
    let expected = rect + 2.0 * tri;
    println!(
        "uniform wedge I_o {:.9e} vs {expected:.9e}",
        sim.model.object.inertia
    );
    assert!((sim.model.object.inertia - expected).abs() <= 1e-12 * expected);
}

#[test]
fn a_finger_placed_on_a_named_edge_touches_it_at_its_contact_height() {
    let model = model_with(hexagon());
    let shape = model.object.shape;
    let pose = Vector3::new(0.012, 0.07, 0.1);
    // Finger 3 from above on the upper-left edge (edge 0 of this hexagon, its outward normal at
    // 150°; the edge facing the finger by default is edge 1, at 210°), 3 mm above its midpoint.
    assert_eq!(handover::model::default_edge(&model.object, 2), 1);
    let p = Placement {
        edge: Some(0),
        contact_height: 0.003,
        orientation: -1.2,
        elbow: Elbow::Positive,
    };
    let q = place_finger(&model, 2, &pose, &p).unwrap();
    let kin = model.fingers[2].kinematics(&q, &Vector3::zeros());
    let c = contact_frame_on(
        &model,
        2,
        Feature::Edge(0),
        &kin,
        &Vector3::zeros(),
        &pose,
        &Vector3::zeros(),
    );
    assert!(c.gap.abs() <= 1e-15, "{}", c.gap);
    let (a, b) = (shape.vertex(0), shape.vertex(1));
    let mid = 0.5 * (a + b);
    let up = if b.y > a.y { b - a } else { a - b }.normalize();
    assert!(((c.point_in_object - mid).dot(&up) - 0.003).abs() <= 1e-15);
    assert!(feature_margin(&shape, Feature::Edge(0), &c.tip_in_object) > 0.0);
    let (read, gap) = handover::placement::read_placement_on(&model, 2, 0, &q, &pose);
    assert!(gap.abs() <= 1e-15 && (read.contact_height - 0.003).abs() <= 1e-15);
    assert_eq!(read.edge, Some(0));
    // A state placed there touches edge 0.
    let mut placements = [None; FINGERS];
    placements[2] = Some(p);
    let state = placed_state(&model, &pose, &placements, &table_ii_joints()).unwrap();
    assert_eq!(state.features[2], Feature::Edge(0));
    assert_eq!(state.modes[2], ContactMode::Rolling);
}

#[test]
fn the_equilibrium_check_holds_for_the_wedge_and_the_hexagon() {
    for (name, giver_parallel) in [("wedge", false), ("hexagon", true)] {
        let stages = handover::analysis::equilibrium_check(&preset(name)).unwrap();
        let names: Vec<_> = stages.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["giver alone", "both hands", "receiver alone"]);
        for s in &stages {
            let worst = s.relations.iter().map(|r| r.residual).fold(0.0, f64::max);
            let has = |eq: &str| s.relations.iter().any(|r| r.equation == eq);
            println!(
                "{name}, {}: {} relations, worst residual {worst:.1e}",
                s.name,
                s.relations.len()
            );
            assert!(s.settled && worst <= 1e-6, "{name}, {}: {worst:e}", s.name);
            assert!(has("(5) x") && has("(5) y") && has("(5) θ"));
            // The relations of the parallel faces where, and only where, the hand touches them:
            // the hexagon's giver on its vertical edges; the wedge's faces lean, and the
            // hexagon's receiver holds slanted edges.
            let parallel = s.name == "giver alone" && giver_parallel;
            assert_eq!(
                has("(11)") && has("(14)") && has("(15)"),
                parallel,
                "{name}, {}",
                s.name
            );
            assert!(!has("(19)") && !has("(23)"));
        }
        assert!(stages[1].relations.iter().any(|r| r.equation == "(18)"));
    }
}

#[test]
fn the_energy_balance_holds_while_sliding_contacts_pass_onto_the_corners() {
    // The weak receiver's drop (Coulomb μ = 1): the receiver's contacts slide up their faces and
    // onto the top corners, still sliding, until they let go. From 6 s to the first of those
    // separations, E − ∫u·q̇ + ∫friction stays constant across both feature switches.
    let sc = preset("weak-giver-initiated");
    let mut sim = sc.build().unwrap();
    let mut rec = Recorder::default();
    sim.run(&mut rec);
    let corners: Vec<_> = rec
        .feature_events()
        .into_iter()
        .filter(|e| e.1 >= 2)
        .collect();
    assert_eq!(corners.len(), 2, "{corners:?}");
    let let_go = rec
        .contact_events()
        .into_iter()
        .find(|e| e.0 > corners[1].0 && e.1 >= 2 && e.3 == ContactMode::Separated)
        .expect("a receiver contact lets go")
        .0;
    let w = rec.samples_between(6.0, let_go);
    let b = |r: &common::observers::Rec| r.energy - r.work + r.friction;
    let balance = w
        .iter()
        .map(|r| (b(r) - b(&w[0])).abs())
        .fold(0.0, f64::max);
    let across = rec.samples_between(corners[0].0 - 2e-3, let_go);
    let friction = across[across.len() - 1].friction - across[0].friction;
    println!(
        "corners at {:.6} s and {:.6} s, let go at {let_go:.6} s: balance error {balance:.1e} J, friction loss across the corners {friction:.3e} J",
        corners[0].0, corners[1].0
    );
    assert!(friction > 0.0);
    assert!(balance <= 1e-9, "balance error {balance:e} J");
}
