//! Contact modes (docs/model.md, "Contact modes"): rolling, sliding and separated contacts, and the located events
//! that switch between them.
//!
//! What these tests protect:
//! - kinetic Coulomb sliding: an object squeezed below its friction limit slides down at
//!   ÿ_o = −g + μ(f_1 + f_2)/m_o; above the limit it holds without creep; a slip that stops
//!   sticks again at the located zero of the slip velocity;
//! - separation at the located zero of the normal force, then exact free fall and the drop;
//! - inelastic impacts: no penetration, impulses that balance the finger's and the object's
//!   momentum, no energy gain;
//! - the energy balance E(t₂) − E(t₁) = ∫u·q̇ dt − ∫μ f |v_slip| dt through sliding phases;
//! - contact event times independent of the integrator's step size and tolerance;
//! - consistent modes after every switch (no tension, no cone violation, no penetration).
//!
//! Reference values do not come from the code under test: the closed-form normal force of a
//! symmetric grasp with vertical faces, Newton–Euler for the object and the Jacobian of the
//! fingertip's material point written here, differences of recorded velocities, and zero
//! crossings extrapolated from states integrated to fixed end times (no state event involved).
//!
//! The "squeeze" set-up: the giver alone, its fingers placed mirror-symmetrically on an upright
//! object centred between its bases (θ_o = 0: vertical faces, horizontal normals), so that only
//! the tangential (friction) forces can carry the weight, and the grip law's push
//! f_d (l + 2r)/(2r) along the horizontal span is exactly the normal force of the static grasp.
#![allow(clippy::unwrap_used)]

use handover::analysis::{closed_loop_evaluation, settle};
use handover::contact::{law, ContactLaw};
use handover::control::{GripLaw, LoadLaw};
use handover::dynamics::{self, ContactFrame};
use handover::model::{face_of, Elbow, Face, Friction, Hand, Model, FINGERS, OBJECT};
use handover::placement::Placement;
use handover::placement::{place_finger, placed_state, table_ii_joints, TABLE_II_PLACEMENTS};
use handover::scenario::{BehaviourSpec, FrictionKind, Scenario};
use handover::sim::{Event, EventKind, ModeReason, Options, Report, Simulation, Termination};
use handover::state::{ContactMode, Coordinates, SlipDirection, State};
use handover::strategy::GiverStrategyKind;
use nalgebra::{Matrix2x3, Vector2, Vector3};
use std::f64::consts::PI;
use std::sync::OnceLock;

mod common;
use common::observers::{Rec, Recorder};

// ---------------------------------------------------------------------------------------------
// Set-ups
// ---------------------------------------------------------------------------------------------

/// The upright object centred between the giver's bases (0, 0) and (0.02, 0) [m, m, rad].
const UPRIGHT: [f64; 3] = [0.01, 0.0635, 0.0];

fn tighten(sc: &mut Scenario) {
    sc.simulation.relative_tolerance = 1e-10;
    sc.simulation.position_tolerance = 1e-12;
    sc.simulation.velocity_tolerance = 1e-10;
}

/// The giver alone squeezing the upright object with grip f_d = `grip`, fingers 1 and 2 placed
/// as mirror images (Table II's contact height and fingertip angle of finger 1), m̂(0) = 0.
fn squeeze(friction: FrictionKind, mu: f64, grip: f64) -> Scenario {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::None;
    sc.contact.friction = friction;
    sc.contact.mu = mu;
    sc.giver.grip_force = grip;
    sc.giver.initial_estimate = 0.0;
    sc.object.pose = UPRIGHT;
    let p = TABLE_II_PLACEMENTS[0];
    sc.giver.placements = [
        Placement {
            elbow: Elbow::Negative,
            ..p
        },
        Placement {
            orientation: PI - p.orientation,
            elbow: Elbow::Positive,
            ..p
        },
    ];
    tighten(&mut sc);
    sc
}

/// Builds the scenario and runs it for 0 s: the giver has taken hold and the modes are resolved.
/// With m̂(0) = 0 the estimator's load term is exactly 0 at t = 0, so replacing it afterwards by
/// `LoadLaw::Constant(0.0)` changes nothing at the instant the modes were resolved.
fn start(sc: &Scenario, rec: &mut Recorder) -> Simulation {
    let mut sim = sc.build().expect("valid scenario");
    sim.options.end_time = 0.0;
    let report = sim.run(rec);
    assert_eq!(report.termination, Termination::EndTime);
    sim
}

/// A copy of `sim` run on (unrecorded) to `t`.
fn run_until(sim: &Simulation, t: f64) -> Simulation {
    let mut s = sim.clone();
    s.options.end_time = t;
    s.options.record_interval = None;
    let report = s.run(&mut handover::sim::NoObserver);
    assert!(
        !matches!(report.termination, Termination::Failed(_)),
        "{:?}",
        report.termination
    );
    assert!(
        (s.data.state.time - t).abs() <= 1e-15,
        "stopped at {}",
        s.data.state.time
    );
    s
}

/// The zero of `g` just before `te`, extrapolated linearly from copies of `sim` integrated to
/// te − 2δ and te − δ (δ = 1e-7 s: the error of the linear extrapolation, g̈ δ²/ġ, is far below
/// the event tolerance for the guards here).
fn extrapolated_zero(sim: &Simulation, te: f64, g: impl Fn(&Simulation) -> f64) -> f64 {
    let delta = 1e-7;
    let (t1, t2) = (te - 2.0 * delta, te - delta);
    let (g1, g2) = (g(&run_until(sim, t1)), g(&run_until(sim, t2)));
    t2 - g2 * (t2 - t1) / (g2 - g1)
}

fn normal_force(sim: &Simulation, i: usize) -> f64 {
    closed_loop_evaluation(&sim.model, &sim.data.hands, &sim.data.state)
        .unwrap()
        .normal_force[i]
}

fn contact(sim: &Simulation, i: usize) -> ContactFrame {
    dynamics::kinematics_stage(
        &sim.model,
        &sim.data.state.position,
        &sim.data.state.velocity,
    )
    .2[i]
}

/// Inward normal and tangent of finger `i`'s face at object angle θ, from the geometry.
fn normal_and_tangent(i: usize, theta: f64) -> (Vector2<f64>, Vector2<f64>) {
    let (s, c) = theta.sin_cos();
    let n = match face_of(i) {
        Face::Left => Vector2::new(c, s),
        Face::Right => Vector2::new(-c, -s),
    };
    (n, Vector2::new(-n.y, n.x))
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// The slide: μ = 0.02, f_d = 4.5 N (F = 9 N, 2μF = 0.36 N < m_o g = 0.785 N), load term 0.
/// Returns the simulation as it was when the load term was set (for re-runs), the finished one,
/// its report and its records.
fn slide_run() -> (Simulation, Simulation, Report, Recorder) {
    let mut sc = squeeze(FrictionKind::Coulomb, 0.02, 4.5);
    sc.simulation.record_interval = 2e-4;
    let mut rec = Recorder::default();
    let mut sim = start(&sc, &mut rec);
    sim.data.hands[0].load = LoadLaw::Constant(0.0);
    sim.options.end_time = 0.3;
    let seg = sim.clone();
    let report = sim.run(&mut rec);
    (seg, sim, report, rec)
}

/// The hold then the slip that stops: μ = 0.1, f_d = 1.5 N (2μF = 0.6 N < m_o g), load term 0,
/// until t = 0.05 s (the contacts slide from ≈ 0.032 s); then f_d = 4.5 N (2μF = 1.8 N) and
/// load term m_o.
const STICK_SWITCH: f64 = 0.05;

fn stick_run() -> (Simulation, Simulation, Recorder) {
    let mut sc = squeeze(FrictionKind::Coulomb, 0.1, 1.5);
    sc.simulation.record_interval = 2e-4;
    let mut rec = Recorder::default();
    let mut sim = start(&sc, &mut rec);
    sim.data.hands[0].load = LoadLaw::Constant(0.0);
    sim.options.end_time = STICK_SWITCH;
    sim.run(&mut rec);
    sim.data.hands[0].grip = GripLaw::Constant(4.5);
    sim.data.hands[0].load = LoadLaw::Constant(sim.model.object.mass);
    sim.options.end_time = 0.3;
    let seg = sim.clone();
    let report = sim.run(&mut rec);
    assert_eq!(report.termination, Termination::EndTime);
    (seg, sim, rec)
}

/// The separation: ideal friction, f_d = 4.5 N, load term m_o, settled; then the grip ramped
/// from 4.5 N to −0.5 N over 0.1 s (the fingers pulled apart), then the hand opened, until the
/// object drops. Returns the simulation at the start of the ramp, the finished one, the ramp's
/// start time, the time the hand opened, the final report and the records from the ramp on.
struct SeparationRun {
    ramp_start_sim: Simulation,
    sim: Simulation,
    ramp_start: f64,
    opened: f64,
    report: Report,
    rec: Recorder,
}

const RAMP: (f64, f64, f64) = (0.1, 4.5, -0.5);

fn separation_run() -> SeparationRun {
    let sc = squeeze(FrictionKind::Ideal, 1.0, RAMP.1);
    let mut rec = Recorder::default();
    let mut sim = start(&sc, &mut rec);
    sim.data.hands[0].load = LoadLaw::Constant(sim.model.object.mass);
    sim.options.end_time = 1.0;
    settle(&mut sim, 1e-11, 30.0, "squeeze").expect("settles");
    let ramp_start = sim.data.state.time;
    sim.data.hands[0].grip = GripLaw::Ramp {
        start: ramp_start,
        end: ramp_start + RAMP.0,
        from: RAMP.1,
        to: RAMP.2,
    };
    sim.options.record_interval = Some(1e-4);
    sim.options.end_time = ramp_start + RAMP.0;
    let ramp_start_sim = sim.clone();
    let mut rec = Recorder::default();
    let report = sim.run(&mut rec);
    assert_eq!(report.termination, Termination::EndTime);
    let opened = sim.data.state.time;
    let m = sim.data.state.hand_measurement(Hand::Giver);
    sim.data.hands[0].open(&m);
    sim.options.end_time = opened + 1.0;
    let report = sim.run(&mut rec);
    SeparationRun {
        ramp_start_sim,
        sim,
        ramp_start,
        opened,
        report,
        rec,
    }
}

/// Finger 1 alone (fingers 2–4 locked out of the way), its tip `gap0` from the left face of the
/// free upright object and moving toward it at `speed` (tip velocity +x, no rotation), the
/// object moving with `object_velocity`. The giver holds with no grip and no load term: its
/// fingers are gravity-compensated and damped, with the N̂ springs of eq. (7).
fn impact_setup(
    friction: Friction,
    gap0: f64,
    speed: f64,
    object_velocity: [f64; 3],
) -> Simulation {
    let mut model = Model::paper();
    model.friction = friction;
    let pose = Vector3::from(UPRIGHT);
    // Placed on the face of the object moved gap0 to the left: gap0 from its real face.
    let shifted = Vector3::new(UPRIGHT[0] - gap0, UPRIGHT[1], UPRIGHT[2]);
    let p = Placement {
        elbow: Elbow::Negative,
        ..TABLE_II_PLACEMENTS[0]
    };
    let q0 = place_finger(&model, 0, &shifted, &p).unwrap();
    let mut parked = table_ii_joints();
    parked[0] = q0;
    parked[1] = Vector3::new(PI / 2.0 - 0.5, 0.0, 0.0);
    let mut state = placed_state(&model, &pose, &[None; FINGERS], &parked).unwrap();
    state.locked = [false, true, true, true];
    let qd = common::tip_rates(&model.fingers[0], &q0, Vector2::new(speed, 0.0));
    state.set_joint_rates(0, &qd);
    for k in 0..3 {
        state.velocity[OBJECT + k] = object_velocity[k];
    }
    let hands = common::paper_hands(&model);
    let giver = common::holding_giver();
    let options = Options {
        end_time: 0.04,
        record_interval: Some(1e-5),
        relative_tolerance: 1e-10,
        position_tolerance: 1e-12,
        velocity_tolerance: 1e-10,
        ..Options::default()
    };
    Simulation::new(model, state, hands, giver, None, options)
}

/// The paper's weak receiver with the giver-initiated strategy under Coulomb μ = 1, at a
/// largest step and a relative tolerance; runs are cached (several tests read them).
struct WeakRun {
    max_step: f64,
    relative_tolerance: f64,
    model: Model,
    report: Report,
    rec: Recorder,
}

fn weak_scenario() -> Scenario {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::Weak;
    sc.giver.strategy = GiverStrategyKind::GiverInitiated;
    sc.contact.friction = FrictionKind::Coulomb;
    sc.contact.mu = 1.0;
    sc
}

fn weak_runs() -> &'static [WeakRun] {
    static RUNS: OnceLock<Vec<WeakRun>> = OnceLock::new();
    RUNS.get_or_init(|| {
        [(0.01, 1e-8), (0.002, 1e-10), (0.01, 1e-10), (0.002, 1e-8)]
            .into_iter()
            .map(|(max_step, relative_tolerance)| {
                let mut sc = weak_scenario();
                sc.simulation.max_step = max_step;
                sc.simulation.relative_tolerance = relative_tolerance;
                let mut sim = sc.build().expect("valid scenario");
                let mut rec = Recorder::default();
                let report = sim.run(&mut rec);
                WeakRun {
                    max_step,
                    relative_tolerance,
                    model: sim.model,
                    report,
                    rec,
                }
            })
            .collect()
    })
}

// ---------------------------------------------------------------------------------------------
// Mode consistency
// ---------------------------------------------------------------------------------------------

/// The modes at t = 0 of a scenario: the giver's contacts rolling, the receiver's apart.
const GIVER_HOLDS: [ContactMode; FINGERS] = [
    ContactMode::Rolling,
    ContactMode::Rolling,
    ContactMode::Separated,
    ContactMode::Separated,
];

/// Worst violations of the mode conditions found in a run.
#[derive(Debug, Default, Clone, Copy)]
struct Consistency {
    /// Event groups (simultaneous events with a contact change) checked.
    groups: usize,
    /// Samples checked.
    samples: usize,
    /// Most negative normal force of a touching contact [N].
    tension: f64,
    /// Largest |λ| / (μ f) of a rolling contact under Coulomb friction.
    cone: f64,
    /// Largest |λ − μ σ f| of a sliding contact [N].
    sliding: f64,
    /// Largest −gap of a separated contact whose tip faces its face (|Y| ≤ h_o/2) [m].
    penetration: f64,
    /// Largest −σ·(slip velocity) of a sliding contact (slip against its mode's direction) [m/s].
    wrong_slip: f64,
    /// Largest |gap| of a touching contact [m].
    touching_gap: f64,
}

fn check_forces(
    c: &mut Consistency,
    mu: f64,
    modes: &[ContactMode; FINGERS],
    f: &[f64; FINGERS],
    l: &[f64; FINGERS],
) {
    for i in 0..FINGERS {
        match modes[i] {
            ContactMode::Rolling => {
                c.tension = c.tension.min(f[i]);
                if mu.is_finite() && f[i] > 0.0 {
                    c.cone = c.cone.max(l[i].abs() / (mu * f[i]));
                }
            }
            ContactMode::Sliding(dir) => {
                c.tension = c.tension.min(f[i]);
                c.sliding = c.sliding.max((l[i] - mu * dir.sign() * f[i]).abs());
            }
            ContactMode::Separated => {
                c.sliding = c.sliding.max(f[i].abs()).max(l[i].abs());
            }
        }
    }
}

fn check_sample(c: &mut Consistency, model: &Model, r: &Rec, reported: &[bool; FINGERS]) {
    let half = 0.5 * model.object.height;
    for i in 0..FINGERS {
        if r.state.locked[i] {
            continue;
        }
        let k = &r.contacts[i];
        match r.state.modes[i] {
            ContactMode::Separated => {
                if k.point_in_object.y.abs() <= half && !reported[i] {
                    c.penetration = c.penetration.max(-k.gap);
                }
            }
            ContactMode::Sliding(dir) => {
                c.wrong_slip = c.wrong_slip.max(-dir.sign() * k.slip_velocity);
                c.touching_gap = c.touching_gap.max(k.gap.abs());
            }
            ContactMode::Rolling => c.touching_gap = c.touching_gap.max(k.gap.abs()),
        }
    }
}

/// Checks the modes after every group of simultaneous events that changed a contact (with the
/// forces logged by the group's last event, i.e. after the resolution), the first sample after
/// each group, and every sample.
fn consistency(model: &Model, initial: [ContactMode; FINGERS], rec: &Recorder) -> Consistency {
    let mu = model.friction.mu();
    let mut c = Consistency::default();
    let mut modes = initial;
    let ev = &rec.events;
    let mut k = 0;
    while k < ev.len() {
        let t = ev[k].time;
        let mut end = k;
        let mut changed = false;
        while end < ev.len() && ev[end].time == t {
            if let EventKind::Contact { finger, to, .. } = ev[end].kind {
                modes[finger] = to;
                changed = true;
            }
            changed |= matches!(ev[end].kind, EventKind::Impact { .. });
            end += 1;
        }
        if changed {
            let last = &ev[end - 1];
            check_forces(
                &mut c,
                mu,
                &modes,
                &last.normal_force,
                &last.tangential_force,
            );
            c.groups += 1;
            let next_event = ev.get(end).map_or(f64::INFINITY, |e| e.time);
            if let Some(r) = rec.recs.iter().find(|r| r.t() > t) {
                if r.t() < next_event {
                    assert_eq!(
                        r.state.modes,
                        modes,
                        "modes at {} after the events at {t}",
                        r.t()
                    );
                }
            }
        }
        k = end;
    }
    // A separated tip that the simulation reported as overlapping the object off its face (an
    // end or a corner, not modelled as contacts) is exempt from the penetration check from the
    // report until it touches again; any other penetration is a failure.
    let mut reported = [false; FINGERS];
    let mut next_event = 0;
    for r in &rec.recs {
        while next_event < ev.len() && ev[next_event].time <= r.t() {
            match ev[next_event].kind {
                EventKind::Overlap { finger } => reported[finger] = true,
                EventKind::Contact { finger, to, .. } if to.touching() => reported[finger] = false,
                _ => {}
            }
            next_event += 1;
        }
        check_forces(&mut c, mu, &r.state.modes, &r.normal, &r.tangential);
        check_sample(&mut c, model, r, &reported);
        c.samples += 1;
    }
    c
}

/// The conditions of the contact law (docs/model.md, "Contact law and tolerances") with their tolerances: f ≥ −1e-9 N (round-off of forces of
/// order 1–10 N), |λ| ≤ μ f (1 + 1e-9) on rolling contacts, λ = μ σ f to 1e-12 N on sliding
/// ones, no separated tip more than 1e-9 m inside its face, touching gaps ≤ 1e-9 m, and slip
/// against the sliding direction ≤ 1e-9 m/s (a slip that stops is switched at its located zero,
/// within 1e-10 s of slip deceleration ≲ 10 m/s²).
fn assert_consistent(name: &str, c: &Consistency) {
    println!("{name}: {c:?}");
    assert!(
        c.tension >= -law::FORCE_TOLERANCE,
        "{name}: tension {:e} N",
        c.tension
    );
    assert!(
        c.cone <= 1.0 + 1e-9,
        "{name}: force outside the cone, ratio {}",
        c.cone
    );
    assert!(
        c.sliding <= 1e-12,
        "{name}: sliding force off μ f by {:e} N",
        c.sliding
    );
    assert!(
        c.penetration <= law::GAP_TOLERANCE,
        "{name}: penetration {:e} m",
        c.penetration
    );
    assert!(
        c.touching_gap <= law::GAP_TOLERANCE,
        "{name}: touching gap {:e} m",
        c.touching_gap
    );
    assert!(
        c.wrong_slip <= law::SPEED_TOLERANCE,
        "{name}: slip against its mode {:e} m/s",
        c.wrong_slip
    );
}

// ---------------------------------------------------------------------------------------------
// 1. Sliding under Coulomb friction, holding without creep, sticking again
// ---------------------------------------------------------------------------------------------

#[test]
fn object_squeezed_below_its_friction_limit_slides_down_at_minus_g_plus_two_mu_f_over_m() {
    let (seg, sim, report, rec) = slide_run();
    let model = sim.model;
    let (mu, grip) = (0.02, 4.5);
    let (m_o, g) = (model.object.mass, model.gravity);
    let (l, r) = (model.object.width, model.fingers[0].tip_radius);
    let big_f = grip * (l + 2.0 * r) / (2.0 * r);
    assert!(2.0 * mu * big_f < m_o * g);
    let (t_slide, t_off) = slide_events(&rec, &report);
    check_sliding_phase(&model, &rec, mu, big_f, (t_slide, t_off));
    check_slide_event_times(&seg, &model, mu, (t_slide, t_off));
}

/// The squeeze's events: both contacts start to slide together, then reach the face's end.
fn slide_events(rec: &Recorder, report: &Report) -> (f64, f64) {
    let ev = rec.contact_events();
    // Both contacts start to slide together (the grasp is symmetric), the fingertips moving up
    // relative to the object: along +t on the left face (t = +y) and −t on the right (t = −y).
    let slide: Vec<_> = ev
        .iter()
        .filter(|e| e.4 == ModeReason::ConeExceeded)
        .collect();
    assert_eq!(slide.len(), 2, "{ev:?}");
    for e in &slide {
        let dir = [SlipDirection::Positive, SlipDirection::Negative][e.1];
        assert_eq!(e.3, ContactMode::Sliding(dir), "finger {}", e.1 + 1);
    }
    assert!((slide[0].0 - slide[1].0).abs() <= 1e-9);
    let t_slide = slide[0].0;
    let t_off = rec
        .first_corner()
        .expect("the contacts reach the face's end");
    assert!(!matches!(report.termination, Termination::Failed(_)));

    (t_slide, t_off)
}

/// Inside the sliding phase (t_slide, t_off): ÿ_o against −g + μΣf/m_o and −g + 2μF/m_o, and
/// Newton–Euler for the object.
fn check_sliding_phase(model: &Model, rec: &Recorder, mu: f64, big_f: f64, phase: (f64, f64)) {
    let (t_slide, t_off) = phase;
    let (m_o, g) = (model.object.mass, model.gravity);
    let r = model.fingers[0].tip_radius;
    // The measured change of ẏ_o over two intervals against Simpson's
    // rule on ÿ_o = −g + μ(f_1 + f_2)/m_o (vertical faces: the normals carry no weight).
    let w = rec.samples_between(t_slide + 1e-3, t_off - 1e-3);
    assert!(w.len() > 400, "{} samples", w.len());
    let predicted = |r: &Rec| -g + mu * (r.normal[0] + r.normal[1]) / m_o;
    let (mut worst_fd, mut worst_ci, mut worst_newton, mut worst_theta) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut worst_f: f64 = 0.0;
    for k in 1..w.len() - 1 {
        let (a, b, c) = (&w[k - 1], &w[k], &w[k + 1]);
        let h = c.t() - b.t();
        assert!((b.t() - a.t() - h).abs() < 1e-12);
        let dv = c.state.velocity[OBJECT + 1] - a.state.velocity[OBJECT + 1];
        let simpson = h / 3.0 * (predicted(a) + 4.0 * predicted(b) + predicted(c));
        worst_fd = worst_fd.max((dv - simpson).abs() / (2.0 * h));
        // Configuration-independent: the nominal normal force F of the balanced grasp, against
        // the measured acceleration.
        worst_ci = worst_ci.max((dv / (2.0 * h) - (-g + 2.0 * mu * big_f / m_o)).abs());
        worst_f = worst_f.max((b.normal[0] - big_f).abs().max((b.normal[1] - big_f).abs()) / big_f);
        worst_theta = worst_theta.max(b.state.object_angle().abs());
    }
    // Newton–Euler for the object, written here: forces f n + λ t with λ = μ f sign(slip).
    for b in &w {
        let theta = b.state.object_angle();
        let p_o = b.state.object_position();
        let (mut force, mut torque) = (Vector2::new(0.0, -m_o * g), 0.0);
        for i in 0..2 {
            let (n, t) = normal_and_tangent(i, theta);
            let slip = b.contacts[i].slip_velocity;
            let lambda = mu * b.normal[i] * slip.signum();
            assert!(slip.abs() > 1e-6);
            assert!((b.tangential[i] - lambda).abs() <= 1e-15 * b.normal[i]);
            let fc = n * b.normal[i] + t * lambda;
            let tip = b.state.position.fixed_rows::<3>(3 * i).into_owned();
            let p_c = model.fingers[i].tip_position(&tip) + n * r;
            force += fc;
            torque += cross(&(p_c - p_o), &fc);
        }
        let a = b.acceleration;
        let res = (m_o * a[OBJECT] - force.x)
            .abs()
            .max((m_o * a[OBJECT + 1] - force.y).abs())
            .max((model.object.inertia * a[OBJECT + 2] - torque).abs());
        worst_newton = worst_newton.max(res);
    }
    println!(
        "slides from {t_slide:.9} s to the face's end at {t_off:.9} s ({} samples): \
         FD of ẏ_o vs −g + μΣf/m_o: {worst_fd:.2e} m/s²; Newton–Euler residual {worst_newton:.2e} N; \
         ÿ_o vs −g + 2μF/m_o = {:.5} m/s²: {worst_ci:.2e} m/s² (normal forces within {:.2}% of F = {big_f} N); |θ_o| ≤ {worst_theta:.1e}",
        w.len(),
        -g + 2.0 * mu * big_f / m_o,
        100.0 * worst_f
    );
    // The velocity samples carry integration errors of order 1e-9 m/s (relative tolerance
    // 1e-10 on speeds ≤ 0.6 m/s, accumulated), over 2h = 4e-4 s: 5e-6 m/s².
    assert!(
        worst_fd <= 5e-6,
        "ÿ_o off −g + μΣf/m_o by {worst_fd:e} m/s²"
    );
    assert!(
        worst_newton <= 1e-12,
        "Newton–Euler residual {worst_newton:e}"
    );
    // The normal forces differ from F = f_d (l + 2r)/2r by the fingers' inertial reaction while
    // friction drags them down (≈ 1%): ÿ_o = −g + 2μF/m_o within 2% of 2μF/m_o.
    assert!(
        worst_ci <= 0.02 * 2.0 * mu * big_f / m_o,
        "ÿ_o off −g + 2μF/m_o by {worst_ci:e} m/s²"
    );
    assert!(
        worst_theta <= 1e-12,
        "the faces tilted: θ_o = {worst_theta:e}"
    );
}

/// The cone and face events of the squeeze at their located times.
fn check_slide_event_times(seg: &Simulation, model: &Model, mu: f64, events: (f64, f64)) {
    let (t_slide, t_off) = events;
    // The cone and face events at their located times, against zeros extrapolated from states
    // integrated to fixed times before them.
    let mu_f_minus_lambda = |s: &Simulation| {
        let e = closed_loop_evaluation(&s.model, &s.data.hands, &s.data.state).unwrap();
        mu * e.normal_force[0] - e.tangential_force[0].abs()
    };
    let half = 0.5 * model.object.height;
    let t_cone = extrapolated_zero(seg, t_slide, mu_f_minus_lambda);
    let t_face = extrapolated_zero(seg, t_off, |s| half - contact(s, 0).point_in_object.y.abs());
    println!(
        "cone event {t_slide:.12} s vs extrapolated {t_cone:.12} s ({:.1e} s); face event {t_off:.12} s vs {t_face:.12} s ({:.1e} s)",
        t_slide - t_cone,
        t_off - t_face
    );
    // The event is the right end of a bracket narrower than the event tolerance (1e-10 s).
    for (te, tx) in [(t_slide, t_cone), (t_off, t_face)] {
        assert!(
            te - tx >= -1e-12 && te - tx <= 2e-10,
            "event {te} vs zero {tx}"
        );
    }
}

#[test]
fn object_squeezed_above_its_friction_limit_holds_without_creep() {
    let (mu, grip) = (0.1, 4.5);
    let sc = squeeze(FrictionKind::Coulomb, mu, grip);
    let mut rec = Recorder::default();
    let mut sim = start(&sc, &mut rec);
    let model = sim.model;
    let (m_o, g) = (model.object.mass, model.gravity);
    let r = model.fingers[0].tip_radius;
    let big_f = grip * (model.object.width + 2.0 * r) / (2.0 * r);
    assert!(2.0 * mu * big_f > m_o * g);
    // The fingers push up by the load term m_o g; only friction passes it on to the object.
    sim.data.hands[0].load = LoadLaw::Constant(m_o);
    sim.options.end_time = 1.0;
    sim.run(&mut rec);
    settle(&mut sim, 1e-12, 30.0, "squeeze").expect("settles");
    let t_s = sim.data.state.time;
    let y_s = sim.data.state.object_position().y;
    sim.options.record_interval = Some(1e-2);
    sim.options.end_time = t_s + 10.0;
    let report = sim.run(&mut rec);
    assert_eq!(report.termination, Termination::EndTime);
    assert!(
        rec.events
            .iter()
            .all(|e| matches!(e.kind, EventKind::Phase(_))),
        "the contacts never slide: {:?}",
        rec.events
    );
    let held = rec.samples_between(t_s - 1e-9, f64::INFINITY);
    let (mut drift, mut slip, mut cone) = (0.0f64, 0.0f64, 0.0f64);
    for r in &held {
        drift = drift.max((r.state.object_position().y - y_s).abs());
        for i in 0..2 {
            assert_eq!(r.state.modes[i], ContactMode::Rolling);
            slip =
                slip.max((r.contacts[i].rolling_coordinate - r.state.rolling_reference[i]).abs());
            cone = cone.max(r.tangential[i].abs() / (mu * r.normal[i]));
        }
    }
    drift = drift.max((sim.data.state.object_position().y - y_s).abs());
    println!(
        "held from {t_s:.1} s for 10 s: vertical drift {drift:.2e} m, rolling-constraint residual {slip:.2e} m, \
         |λ|/μf ≤ {cone:.4} (λ = {:.6} N, f = {:.6} N)",
        held[0].tangential[0], held[0].normal[0]
    );
    assert!(held.len() >= 1000);
    assert!(drift <= 1e-9, "the object crept {drift:e} m");
    assert!(slip <= 1e-12, "the contacts slipped {slip:e} m");
    assert!(cone < 1.0);
    // The weight is carried by the tangential forces alone: λ_1 − λ_2 = m_o g (t = ±y).
    let r = held[held.len() - 1];
    assert!((r.tangential[0] - r.tangential[1] - m_o * g).abs() <= 1e-9 * m_o * g);
}

#[test]
fn sliding_contacts_stick_again_where_the_slip_velocity_crosses_zero() {
    let (seg, _sim, rec) = stick_run();
    let ev = rec.contact_events();
    // Both contacts slide (in either order: the grasp is symmetric), then both stick.
    assert_eq!(ev.len(), 4, "{ev:?}");
    for (k, reason, to) in [
        (0, ModeReason::ConeExceeded, None),
        (2, ModeReason::SlipStopped, Some(ContactMode::Rolling)),
    ] {
        assert!(ev[k].4 == reason && ev[k + 1].4 == reason, "{ev:?}");
        assert_eq!(ev[k].1 + ev[k + 1].1, 1, "{ev:?}");
        assert!((ev[k].0 - ev[k + 1].0).abs() <= 1e-9);
        if let Some(to) = to {
            assert!(ev[k].3 == to && ev[k + 1].3 == to);
        }
    }
    let te = ev[3].0;
    assert!(ev[0].0 < STICK_SWITCH && ev[2].0 > STICK_SWITCH);
    // The cone holds after the switch (the forces logged with the last of the two events).
    let last = rec
        .events
        .iter()
        .rev()
        .find(|e| e.time == te)
        .expect("logged");
    for i in 0..2 {
        let ratio = last.tangential_force[i].abs() / (0.1 * last.normal_force[i]);
        assert!(ratio < 1.0, "finger {}: |λ|/μf = {ratio}", i + 1);
    }
    // Independent: the zero of each slip velocity extrapolated from states before the event.
    for i in 0..2 {
        let sigma = if i == 0 { 1.0 } else { -1.0 };
        let tx = extrapolated_zero(&seg, te, |s| sigma * contact(s, i).slip_velocity);
        println!(
            "finger {}: slip stops at {te:.12} s (located), {tx:.12} s (extrapolated): {:.1e} s",
            i + 1,
            te - tx
        );
        assert!(te - tx >= -1e-12 && te - tx <= 2e-10, "{te} vs {tx}");
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Separation, free fall, drop
// ---------------------------------------------------------------------------------------------

#[test]
fn fingers_pulled_off_the_faces_separate_at_the_zero_of_the_normal_force_then_the_object_falls_freely(
) {
    let run = separation_run();
    let te2 = check_separations(&run);
    check_free_fall(&run, te2);
    check_drop(&run);
}

/// The two separations at the zero of the normal force: against the closed form, against a
/// zero extrapolated from states before it, and against a finer run. Returns the second one.
fn check_separations(run: &SeparationRun) -> f64 {
    let sep: Vec<_> = run
        .rec
        .contact_events()
        .into_iter()
        .filter(|e| e.3 == ContactMode::Separated)
        .collect();
    assert_eq!(sep.len(), 2, "{sep:?}");
    assert!(sep.iter().all(|e| e.4 == ModeReason::Tension));
    let (te1, te2) = (sep[0].0, sep[1].0);
    // Closed form: the settled symmetric grasp with vertical faces does not move while its
    // grip changes, so f_i = f_d (l + 2r)/(2r) = 2 f_d(t), zero where the ramp crosses 0.
    let (dt, from, to) = RAMP;
    let t_star = run.ramp_start + dt * from / (from - to);
    let mut residual: f64 = 0.0;
    for r in run.rec.samples_between(run.ramp_start, te1) {
        let f_d = from + (to - from) * (r.t() - run.ramp_start) / dt;
        residual = residual.max(
            (r.normal[0] - 2.0 * f_d)
                .abs()
                .max((r.normal[1] - 2.0 * f_d).abs()),
        );
    }
    let slope = 2.0 * (from - to) / dt;
    // Independent 2: the zero of f extrapolated from states integrated to fixed times before it.
    let i1 = sep[0].1;
    let tx = extrapolated_zero(&run.ramp_start_sim, te1, |s| normal_force(s, i1));
    // Independent 3: the same run at a fifth of the step and a hundredth of the tolerance.
    let mut fine = run.ramp_start_sim.clone();
    fine.options.max_step = 0.002;
    fine.options.relative_tolerance = 1e-12;
    fine.options.velocity_tolerance = 1e-12;
    fine.options.position_tolerance = 1e-14;
    fine.options.record_interval = None;
    let mut fine_rec = Recorder::default();
    fine.run(&mut fine_rec);
    let fine_sep: Vec<f64> = fine_rec
        .contact_events()
        .into_iter()
        .filter(|e| e.3 == ContactMode::Separated)
        .map(|e| e.0)
        .collect();
    println!(
        "separations at {te1:.12} s and {te2:.12} s; closed form {t_star:.12} s (|f − 2 f_d| ≤ {residual:.1e} N, \
         slope {slope} N/s); extrapolated {tx:.12} s; finer run {fine_sep:.12?} s",
    );
    assert!(residual <= 1e-8, "f − 2 f_d = {residual:e} N");
    assert!(
        (te1 - t_star).abs() <= residual / slope + 2e-10,
        "separation at {te1}, closed form {t_star}"
    );
    assert!(te1 - tx >= -1e-12 && te1 - tx <= 2e-10, "{te1} vs {tx}");
    assert_eq!(fine_sep.len(), 2);
    assert!((fine_sep[0] - te1).abs() <= 1e-8 && (fine_sep[1] - te2).abs() <= 1e-8);

    te2
}

/// Free fall from the second separation `te2`: the exact parabola.
fn check_free_fall(run: &SeparationRun, te2: f64) {
    let g = run.sim.model.gravity;
    let reference = *run
        .rec
        .recs
        .iter()
        .find(|r| r.t() > te2)
        .expect("recorded after the separation");
    let (p0, v0) = (
        reference
            .state
            .position
            .fixed_rows::<3>(OBJECT)
            .into_owned(),
        reference
            .state
            .velocity
            .fixed_rows::<3>(OBJECT)
            .into_owned(),
    );
    let (mut worst_p, mut worst_v, mut n) = (0.0f64, 0.0f64, 0);
    for r in run.rec.samples_between(reference.t(), f64::INFINITY) {
        let tau = r.t() - reference.t();
        let p = r.state.position.fixed_rows::<3>(OBJECT).into_owned();
        let v = r.state.velocity.fixed_rows::<3>(OBJECT).into_owned();
        let p_exact = p0 + v0 * tau - Vector3::new(0.0, 0.5 * g * tau * tau, 0.0);
        let v_exact = v0 - Vector3::new(0.0, g * tau, 0.0);
        worst_p = worst_p.max((p - p_exact).amax());
        worst_v = worst_v.max((v - v_exact).amax());
        assert!(r.state.modes.iter().all(|m| !m.touching()));
        n += 1;
    }
    let span = run.rec.recs[run.rec.recs.len() - 1].t() - reference.t();
    println!(
        "free fall over {n} samples ({span:.4} s) from {:.6} s: position error {worst_p:.1e} m, velocity error {worst_v:.1e} m/s \
         (an acceleration error of at most {:.1e} m/s²)",
        reference.t(),
        2.0 * worst_p / (span * span)
    );
    // ÿ = −g to 1e-11 relative over ≤ 0.1 s: 1e-11 g T²/2 ≈ 5e-13 m, plus round-off of the
    // 0.06 m coordinates.
    assert!(worst_p <= 1e-12, "position error {worst_p:e} m");
    assert!(worst_v <= 1e-11, "velocity error {worst_v:e} m/s");
}

/// The drop: reported once the object is drop_distance below the lowest fingertip.
fn check_drop(run: &SeparationRun) {
    let model = run.sim.model;
    assert_eq!(run.report.termination, Termination::Dropped);
    assert!(matches!(
        run.rec.events.last().map(|e| e.kind),
        Some(EventKind::Dropped)
    ));
    let s = &run.sim.data.state;
    let lowest = |s: &State| {
        (0..2)
            .map(|i| model.fingers[i].tip_position(&s.joint_angles(i)).y)
            .fold(f64::INFINITY, f64::min)
    };
    let d = run.sim.options.drop_distance;
    let below = lowest(s) - s.object_position().y;
    let before = run
        .rec
        .recs
        .iter()
        .rfind(|r| r.t() <= run.report.end_time - run.sim.options.max_step)
        .expect("recorded");
    let below_before = lowest(&before.state) - before.state.object_position().y;
    println!(
        "dropped at {:.6} s (opened at {:.3} s): object {below:.5} m below the lowest tip, {below_before:.5} m one step earlier",
        run.report.end_time, run.opened
    );
    assert!(below > d && below_before < d);
}

/// Opening the hand (`GraspController::open`) between two run segments: the contacts are in
/// tension from the first instant of the second segment and must separate there.
#[test]
fn opening_the_hand_between_run_segments_separates_its_contacts_at_once() {
    let sc = squeeze(FrictionKind::Ideal, 1.0, 4.5);
    let mut rec = Recorder::default();
    let mut sim = start(&sc, &mut rec);
    sim.data.hands[0].load = LoadLaw::Constant(sim.model.object.mass);
    sim.options.end_time = 0.5;
    sim.run(&mut rec);
    let m = sim.data.state.hand_measurement(Hand::Giver);
    sim.data.hands[0].open(&m);
    sim.options.end_time = 0.6;
    let mut rec = Recorder::default();
    sim.run(&mut rec);
    let worst = rec
        .recs
        .iter()
        .flat_map(|r| {
            (0..2)
                .filter(|&i| r.state.modes[i].touching())
                .map(move |i| (r.t(), r.normal[i]))
        })
        .fold((0.0, 0.0), |w, x| if x.1 < w.1 { x } else { w });
    let sep: Vec<_> = rec
        .contact_events()
        .into_iter()
        .filter(|e| e.3 == ContactMode::Separated)
        .map(|e| e.0)
        .collect();
    println!(
        "most tensile touching contact: f = {:.4} N at {:.4} s; separations at {sep:?}",
        worst.1, worst.0
    );
    assert!(
        worst.1 >= -1e-9,
        "f = {} N at t = {} s on a rolling contact",
        worst.1,
        worst.0
    );
    assert!(
        sep.len() == 2 && sep.iter().all(|&t| t - 0.5 <= 1e-9),
        "{sep:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// 3. Impacts
// ---------------------------------------------------------------------------------------------

/// The impulse balance of contact `i` between the velocities `before` and `after` at the
/// configuration of `at`, for the normal impulse P and tangential impulse P_t: the object's
/// momentum change against P n + P_t t (and its moment about the centre of mass), the finger's
/// generalised momentum change against −J_cᵀ (P n + P_t t), with J_c = J_v + r t J_ω the
/// Jacobian of the fingertip's material point at the contact. Returns the two residuals
/// relative to |P n + P_t t| and to the finger's |J_cᵀ (P n + P_t t)|.
fn impulse_balance(
    model: &Model,
    at: &State,
    before: &Coordinates,
    after: &Coordinates,
    i: usize,
    p: f64,
    p_t: f64,
) -> (f64, f64) {
    let r = model.fingers[i].tip_radius;
    let (n, t) = normal_and_tangent(i, at.object_angle());
    let q = at.joint_angles(i);
    let impulse = n * p + t * p_t;
    let p_c = model.fingers[i].tip_position(&q) + n * r;
    let arm = p_c - at.object_position();
    let dv = after - before;
    let o = &model.object;
    let object = (o.mass * dv[OBJECT] - impulse.x)
        .abs()
        .max((o.mass * dv[OBJECT + 1] - impulse.y).abs())
        .max((o.inertia * dv[OBJECT + 2] - cross(&arm, &impulse)).abs() / arm.norm())
        / impulse.norm();
    let jv = model.fingers[i].tip_jacobian(&q);
    let jc: Matrix2x3<f64> = jv + t * nalgebra::RowVector3::repeat(r);
    let generalised = jc.transpose() * impulse;
    let dq = dv.fixed_rows::<3>(3 * i).into_owned();
    let finger = (model.fingers[i].mass_matrix(&q) * dq + generalised).norm() / generalised.norm();
    (object, finger)
}

fn impulses(rec: &Recorder, i: usize) -> Vec<(f64, f64, f64)> {
    rec.events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Impact {
                finger,
                normal_impulse,
                tangential_impulse,
            } if finger == i => Some((e.time, normal_impulse, tangential_impulse)),
            _ => None,
        })
        .collect()
}

#[test]
fn fingertip_driven_onto_a_face_strikes_it_inelastically_without_penetration() {
    let seg = impact_setup(Friction::Ideal, 2e-4, 0.1, [0.0; 3]);
    let te = check_impact_without_penetration(&seg);
    check_impact_balance(&seg, te);
}

/// The driven fingertip's one impact: located, logged as a rolling impact, and with no
/// penetration at any recorded instant (every 10 µs) nor just before it. Returns its time.
fn check_impact_without_penetration(seg: &Simulation) -> f64 {
    let mut sim = seg.clone();
    let mut rec = Recorder::default();
    let report = sim.run(&mut rec);
    assert_eq!(report.termination, Termination::EndTime);
    let hits = impulses(&rec, 0);
    assert_eq!(hits.len(), 1, "{:?}", rec.events);
    let te = hits[0].0;
    assert!(rec.contact_events().iter().any(|e| e.0 == te
        && e.2 == ContactMode::Separated
        && e.3 == ContactMode::Rolling
        && e.4 == ModeReason::Impact));
    let c = consistency(&sim.model, seg.data.state.modes, &rec);
    let min_gap = rec
        .recs
        .iter()
        .map(|r| r.contacts[0].gap)
        .fold(f64::INFINITY, f64::min);
    let pre = run_until(seg, te - 2e-10);
    let k = contact(&pre, 0);
    let gap_at_impact = k.gap - k.approach_velocity * 2e-10;
    println!(
        "impact at {te:.12} s: gap at impact {gap_at_impact:.1e} m, smallest recorded gap {min_gap:.1e} m"
    );
    assert_consistent("impact (ideal)", &c);
    assert!(min_gap >= -1e-9, "penetration {min_gap:e} m");
    assert!(
        (-1e-9..=1e-9).contains(&gap_at_impact),
        "gap at impact {gap_at_impact:e} m"
    );
    te
}

/// The impact at `te` re-run from just before it: the impulse balances the finger's and the
/// object's momentum, and the kinetic energy lost is ½ Δẋᵀ M Δẋ (a perfectly inelastic impact
/// is the M-orthogonal projection); afterwards the contact neither approaches nor slips.
fn check_impact_balance(seg: &Simulation, te: f64) {
    let model = seg.model;
    // Velocities just before and after, corrected to the impact instant by the accelerations
    // there (the remaining error is of order jerk·δ², with δ = 1e-8 s).
    let delta = 1e-8;
    let minus = run_until(seg, te - delta);
    let mut plus = minus.clone();
    plus.options.end_time = te + delta;
    plus.options.record_interval = None;
    let mut plus_rec = Recorder::default();
    plus.run(&mut plus_rec);
    let hit = impulses(&plus_rec, 0);
    assert_eq!(hit.len(), 1);
    let (t_hit, p, p_t) = hit[0];
    let acc = |s: &Simulation| {
        closed_loop_evaluation(&s.model, &s.data.hands, &s.data.state)
            .unwrap()
            .acceleration
    };
    let v_minus = minus.data.state.velocity + acc(&minus) * (t_hit - minus.data.state.time);
    let v_plus = plus.data.state.velocity - acc(&plus) * (plus.data.state.time - t_hit);
    let (object_res, finger_res) =
        impulse_balance(&model, &plus.data.state, &v_minus, &v_plus, 0, p, p_t);
    let ke = |v: &Coordinates| {
        let mut s = plus.data.state;
        s.velocity = *v;
        dynamics::kinetic_energy(&model, &s)
    };
    let (ke_minus, ke_plus) = (ke(&v_minus), ke(&v_plus));
    let dv = v_plus - v_minus;
    let mut dv_state = plus.data.state;
    dv_state.velocity = dv;
    let loss = dynamics::kinetic_energy(&model, &dv_state);
    let after = contact(&plus, 0);
    println!(
        "impact re-run: {t_hit:.12} s: P = {p:.6e} N·s, P_t = {p_t:.6e} N·s; momentum residuals object {object_res:.1e}, finger {finger_res:.1e}; \
         KE {ke_minus:.9e} → {ke_plus:.9e} J (loss {:.9e} J, ½ΔẋᵀMΔẋ = {loss:.9e} J); after: approach {:.1e} m/s, slip {:.1e} m/s",
        ke_minus - ke_plus,
        after.approach_velocity,
        after.slip_velocity
    );
    assert!((t_hit - te).abs() <= 2e-10);
    assert!(p > 0.0);
    assert!(
        object_res <= 1e-6 && finger_res <= 1e-6,
        "{object_res:e} {finger_res:e}"
    );
    assert!(ke_plus < ke_minus);
    assert!(((ke_minus - ke_plus) - loss).abs() <= 1e-6 * loss);
    assert!(after.approach_velocity.abs() <= 1e-12 && after.slip_velocity.abs() <= 1e-12);
}

/// An impact resolved at the start of a run (the tip placed 1e-11 m inside the face while
/// approaching at 0.1 m/s, the object falling at 0.05 m/s): the state before and after are
/// exact, and M_s Δẋ = −Σ (rows)ᵀ P must hold to round-off.
fn exact_impact(friction: Friction) -> (Simulation, State, State, Recorder) {
    let mut sim = impact_setup(friction, -1e-11, 0.1, [0.0, -0.05, 0.0]);
    let before = sim.data.state;
    sim.options.end_time = 0.0;
    let mut rec = Recorder::default();
    sim.run(&mut rec);
    let after = sim.data.state;
    (sim, before, after, rec)
}

fn check_exact_impact(friction: Friction) {
    let (sim, before, after, rec) = exact_impact(friction);
    let model = sim.model;
    let hits = impulses(&rec, 0);
    assert_eq!(hits.len(), 1, "{:?}", rec.events);
    let (_, p, p_t) = hits[0];
    for e in &rec.events {
        println!("  {:?}", e.kind);
    }
    let (object_res, finger_res) =
        impulse_balance(&model, &after, &before.velocity, &after.velocity, 0, p, p_t);
    let (_, _, c0) = dynamics::kinematics_stage(&model, &before.position, &before.velocity);
    let (_, _, c1) = dynamics::kinematics_stage(&model, &after.position, &after.velocity);
    let (ke0, ke1) = (
        dynamics::kinetic_energy(&model, &before),
        dynamics::kinetic_energy(&model, &after),
    );
    println!(
        "{friction:?}: P = {p:.9e}, P_t = {p_t:.9e} N·s (|P_t|/P = {:.4}); momentum residuals object {object_res:.1e}, \
         finger {finger_res:.1e}; slip {:.4e} → {:.4e} m/s, approach {:.1e} → {:.1e} m/s; KE {ke0:.9e} → {ke1:.9e} J; final mode {:?}",
        p_t.abs() / p,
        c0[0].slip_velocity,
        c1[0].slip_velocity,
        c0[0].approach_velocity,
        c1[0].approach_velocity,
        after.modes[0]
    );
    assert!(p > 0.0);
    assert!(
        object_res <= 1e-12 && finger_res <= 1e-12,
        "{object_res:e} {finger_res:e}"
    );
    assert!(c1[0].approach_velocity.abs() <= 1e-12);
    assert!(ke1 <= ke0);
    let mu = model.friction.mu();
    assert!(
        p_t.abs() <= mu * p * (1.0 + 1e-9),
        "impulse outside the cone: {p_t} vs μP = {}",
        mu * p
    );
    if p_t.abs() < mu * p * (1.0 - 1e-9) {
        // Sticking: no slip after.
        assert!(c1[0].slip_velocity.abs() <= 1e-12);
    } else {
        // Sliding: friction opposed the slip and did not reverse it.
        assert!(
            p_t * c0[0].slip_velocity > 0.0 && c1[0].slip_velocity * c0[0].slip_velocity >= 0.0
        );
    }
}

#[test]
fn rolling_impact_impulse_balances_finger_and_object_momentum_exactly() {
    check_exact_impact(Friction::Ideal);
}

#[test]
fn sliding_impact_impulse_balances_finger_and_object_momentum_exactly() {
    check_exact_impact(Friction::Coulomb { mu: 0.1 });
}

/// Every impact is made where the gap closes: the gap just before it is zero, not negative.
#[test]
fn fingertip_coming_back_past_the_end_of_its_face_is_not_struck_from_inside_the_object() {
    let (seg, _, _, rec) = slide_run();
    let half = 0.5 * seg.model.object.height;
    let mut worst: f64 = 0.0;
    for (te, i) in rec.events.iter().filter_map(|e| match e.kind {
        EventKind::Impact { finger, .. } => Some((e.time, finger)),
        _ => None,
    }) {
        let pre = run_until(&seg, te - 2e-10);
        let k = contact(&pre, i);
        println!(
            "impact of finger {} at {te:.9} s: just before, gap {:.3e} m at Y = {:.6} m (h_o/2 = {half} m)",
            i + 1,
            k.gap,
            k.point_in_object.y
        );
        worst = worst.max(-k.gap);
    }
    assert!(worst <= 1e-9, "an impact at {worst:e} m of penetration");
    // Passing the end of the face, the tips go onto the object's corners as contacts: nothing
    // overlaps the object.
    assert!(rec.first_corner().is_some(), "no contact reached a corner");
    assert!(
        !rec.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Overlap { .. })),
        "an overlap reported"
    );
}

// ---------------------------------------------------------------------------------------------
// 4. Energy through sliding phases
// ---------------------------------------------------------------------------------------------

/// Largest |b(t) − b(t_0)| of the balance b = E − ∫u·q̇ + ∫friction over `w`, the largest rise
/// of E − ∫u·q̇ between samples, the largest error of the friction loss's increments against
/// Simpson's rule on μ Σ f |v_slip| (as a power, relative to the largest friction power; over
/// intervals without events), and the smallest increment of the friction loss.
fn energy_balance(mu: f64, w: &[Rec], events: &[Event]) -> (f64, f64, f64, f64) {
    let b = |r: &Rec| r.energy - r.work + r.friction;
    let (mut balance, mut rise, mut rate, mut growth) =
        (0.0f64, f64::NEG_INFINITY, 0.0f64, f64::INFINITY);
    let mut peak: f64 = 0.0;
    let power = |r: &Rec| -> f64 {
        (0..FINGERS)
            .filter(|&i| matches!(r.state.modes[i], ContactMode::Sliding(_)))
            .map(|i| mu * r.normal[i] * r.contacts[i].slip_velocity.abs())
            .sum()
    };
    for k in 0..w.len() {
        balance = balance.max((b(&w[k]) - b(&w[0])).abs());
        if k > 0 {
            let (x, y) = (&w[k - 1], &w[k]);
            rise = rise.max((y.energy - y.work) - (x.energy - x.work));
            growth = growth.min(y.friction - x.friction);
        }
        // Simpson's rule needs a smooth integrand: skip the intervals with an event inside.
        let smooth = |a: f64, b: f64| !events.iter().any(|e| e.time > a && e.time <= b);
        if k > 0 && k + 1 < w.len() && smooth(w[k - 1].t(), w[k + 1].t()) {
            let (x, y, z) = (&w[k - 1], &w[k], &w[k + 1]);
            let h = z.t() - y.t();
            let simpson = h / 3.0 * (power(x) + 4.0 * power(y) + power(z));
            let measured = z.friction - x.friction;
            rate = rate.max((measured - simpson).abs() / (2.0 * h));
            peak = peak.max(power(y));
        }
    }
    (balance, rise, rate / peak, growth)
}

#[test]
fn energy_balance_holds_through_sliding_phases() {
    check_squeeze_energy_balance();
    check_weak_receiver_energy_balance();
}

/// The squeezed object sliding down (μ = 0.02), from the start (rolling) through the cone event
/// to the face's end: ΔE = ∫u·q̇ − ∫friction, and V + ∫W + ∫friction constant.
fn check_squeeze_energy_balance() {
    let (_, _, _, rec) = slide_run();
    let ev = rec.contact_events();
    let t_slide = ev[0].0;
    let t_off = rec.first_corner().expect("off face");
    let sliding = rec.samples_between(t_slide, t_off);
    let whole = rec.samples_between(-1.0, t_off);
    let (balance, rise, rate, growth) = energy_balance(0.02, &sliding, &rec.events);
    let (balance_whole, _, _, _) = energy_balance(0.02, &whole, &rec.events);
    let first = sliding[0];
    let last = sliding[sliding.len() - 1];
    let (de, dw, df) = (
        last.energy - first.energy,
        last.work - first.work,
        last.friction - first.friction,
    );
    // Constant set points: V + ∫W + ∫friction is constant too (eq. 25 with friction).
    let v = |r: &Rec| r.lyapunov + r.damping + r.friction;
    let lyap = whole
        .iter()
        .map(|r| (v(r) - v(&whole[0])).abs())
        .fold(0.0, f64::max);
    println!(
        "squeeze slide [{:.4}, {:.4}] s: ΔE = {de:.9e} J, work of the torques {dw:.9e} J, friction loss {df:.9e} J; \
         balance error {balance:.1e} J ({balance_whole:.1e} J from t = 0 through the cone event); \
         largest rise of E − ∫u·q̇ between samples {rise:.1e} J; friction-loss increments vs μΣf|v|: {rate:.1e} relative; \
         smallest increment {growth:.3e} J; V + ∫W + ∫friction constant to {lyap:.1e} J",
        first.t(),
        last.t()
    );
    // The quadratures are integrated with an absolute tolerance of 1e-9 J per step; the balance
    // holds far better than that: 1e-10 J against a friction loss of ≈ 0.009 J.
    assert!(df > 1e-3);
    assert!(
        balance <= 1e-10 && balance_whole <= 1e-10,
        "{balance:e} {balance_whole:e}"
    );
    assert!(rise <= 1e-12, "E − ∫u·q̇ rose by {rise:e} J");
    // The friction quadrature is error-controlled to 1e-9 J absolute per step (≈ 1.4e-5 of the
    // peak friction power over 2h = 4e-4 s), and Simpson's rule on 2e-4 s samples of μ Σ f|v|
    // has its own h⁴ error just after the onset of slip; 1e-7 of the peak power bounds both.
    assert!(rate <= 1e-7, "friction loss rate off by {rate:e}");
    assert!(growth > 0.0);
    assert!(lyap <= 1e-10, "{lyap:e}");
}

/// The weak receiver under Coulomb μ = 1: the receiver slides from ≈ 6.91 s, the giver opens at
/// 7 s, the object slides out past the receiver's fingertips at ≈ 7.06 s.
fn check_weak_receiver_energy_balance() {
    for run in &weak_runs()[..2] {
        let t_off = run.rec.first_corner().expect("off face");
        let w = run.rec.samples_between(6.0, t_off);
        let (balance, rise, rate, growth) = energy_balance(1.0, &w, &run.rec.events);
        let s = run.rec.samples_between(6.9, t_off);
        let df = s[s.len() - 1].friction - s[0].friction;
        println!(
            "weak receiver (max step {}, rtol {:e}) [6.0, {t_off:.4}] s: friction loss {df:.6e} J, balance error {balance:.1e} J, \
             friction-loss increments vs μΣf|v|: {rate:.1e} relative, smallest increment {growth:.1e} J, largest rise of E − ∫u·q̇ {rise:.1e} J",
            run.max_step, run.relative_tolerance
        );
        // The quadratures' absolute tolerance, 1e-9 J per step, bounds the balance error at
        // either tolerance; E − ∫u·q̇ may rise only by integration noise.
        assert!(df > 1e-3);
        assert!(balance <= 1e-9, "balance error {balance:e} J");
        assert!(rise <= 1e-9, "E − ∫u·q̇ rose by {rise:e} J");
        // Here the samples are 1 ms apart: Simpson's h⁴ error is 625 times that at 0.2 ms
        // (4e-9 of the peak power above), ≈ 3e-6; 5e-5 leaves room for the receiver's faster
        // transients.
        assert!(rate <= 5e-5, "friction loss rate off by {rate:e}");
        assert!(growth >= 0.0);
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Event times independent of the step size
// ---------------------------------------------------------------------------------------------

/// The guard of a contact event, evaluated at a recorded instant, in the sense that it becomes
/// negative at the event (docs/model.md, "Contact law and tolerances"): f for tension, μ f − |λ| for the cone, h_o/2 − |Y| for
/// the face, σ·slip for a slip that stops.
fn guard(model: &Model, r: &Rec, finger: usize, reason: ModeReason) -> Option<f64> {
    let law = ContactLaw::of(model);
    match reason {
        ModeReason::Tension => Some(law.tension_margin(r.normal[finger])),
        ModeReason::ConeExceeded => law.cone_margin(r.normal[finger], r.tangential[finger]),
        ModeReason::OffFace => Some(law.face_margin(r.contacts[finger].point_in_object.y)),
        _ => None,
    }
}

#[test]
fn contact_event_times_do_not_depend_on_the_step_size_or_tolerance() {
    let runs = weak_runs();
    let reference = &runs[1]; // max step 0.002 s, relative tolerance 1e-10
    check_same_contact_events(runs, reference);
    let ev_ref = reference.rec.contact_events();
    let slide = ev_ref
        .iter()
        .find(|e| matches!(e.3, ContactMode::Sliding(_)))
        .expect("the receiver slides")
        .0;
    assert!((6.85..6.95).contains(&slide), "slides from {slide}");
    assert!(
        (7.05..7.2).contains(&reference.report.end_time),
        "dropped at {}",
        reference.report.end_time
    );
    for run in runs {
        let ev = run.rec.contact_events();
        for (e, r) in ev.iter().zip(ev_ref.iter()) {
            let dt = (e.0 - r.0).abs();
            // The spread the tolerances allow: the difference of the two runs' guard values at
            // the last instant both recorded before the event (the trajectory error at these
            // tolerances, as the guard sees it), divided by the guard's slope there, with a
            // factor 4 for the error's growth over the last millisecond, plus the event bracket
            // (1e-10 s) of each run. Placement and time events (t_0, t_start, 7 s) are exact.
            let located = matches!(
                e.4,
                ModeReason::Tension | ModeReason::ConeExceeded | ModeReason::OffFace
            );
            let allowed = if !located {
                1e-12
            } else {
                located_spread(reference, run, e, r)
            };
            println!(
                "  finger {} {} → {} ({}): {:.12} s vs {:.12} s: spread {dt:.1e} s, allowed {allowed:.1e} s",
                e.1 + 1,
                e.2.name(),
                e.3.name(),
                e.4.name(),
                e.0,
                r.0
            );
            assert!(dt <= allowed, "{dt:e} > {allowed:e}");
        }
        // The drop is not a located event: it is noticed at the end of a step, at most one
        // largest step late.
        assert!(
            (run.report.end_time - reference.report.end_time).abs()
                <= run.max_step.max(reference.max_step)
        );
    }
}

/// Every run has the same contact events in the same order as the reference, and drops.
fn check_same_contact_events(runs: &[WeakRun], reference: &WeakRun) {
    let key = |run: &WeakRun| -> Vec<(usize, ContactMode, ContactMode, ModeReason)> {
        run.rec
            .contact_events()
            .iter()
            .map(|e| (e.1, e.2, e.3, e.4))
            .collect()
    };
    for run in runs {
        println!(
            "max step {} s, rtol {:e}: {:?} at {:.6} s, {} steps",
            run.max_step,
            run.relative_tolerance,
            run.report.termination,
            run.report.end_time,
            run.report.stats.steps
        );
        assert_eq!(run.report.termination, Termination::Dropped);
        assert_eq!(
            key(run),
            key(reference),
            "the same contact events in the same order"
        );
    }
}

/// A contact event as the recorder lists it: (time, finger, from, to, reason).
type ContactEvent = (f64, usize, ContactMode, ContactMode, ModeReason);

/// The spread of a located event's time that the tolerances allow: the difference of the two
/// runs' guard values at the last instant both recorded before the event (the trajectory error
/// at these tolerances, as the guard sees it), divided by the guard's slope there, with a factor
/// 4 for the error's growth over the last millisecond, plus the event bracket (1e-10 s) of each
/// run.
fn located_spread(reference: &WeakRun, run: &WeakRun, e: &ContactEvent, r: &ContactEvent) -> f64 {
    let before: Vec<&Rec> = reference
        .rec
        .recs
        .iter()
        .filter(|x| x.t() < r.0.min(e.0))
        .collect();
    let (a, b) = (before[before.len() - 2], before[before.len() - 1]);
    let other = run
        .rec
        .recs
        .iter()
        .find(|x| (x.t() - b.t()).abs() < 1e-12)
        .expect("common instant");
    let g_ref = guard(&run.model, b, e.1, e.4).expect("guard");
    let g_run = guard(&run.model, other, e.1, e.4).expect("guard");
    let slope = (g_ref - guard(&run.model, a, e.1, e.4).expect("guard")) / (b.t() - a.t());
    4.0 * (g_ref - g_run).abs() / slope.abs() + 2e-10
}

// ---------------------------------------------------------------------------------------------
// 6. Mode consistency
// ---------------------------------------------------------------------------------------------

#[test]
fn contact_modes_are_consistent_after_every_switch() {
    let (seg, sim, _, rec) = slide_run();
    assert_consistent(
        "squeeze slide",
        &consistency(&sim.model, seg.data.state.modes, &rec),
    );
    let (_, sim, rec) = stick_run();
    assert_consistent(
        "squeeze slip then stick",
        &consistency(&sim.model, GIVER_HOLDS, &rec),
    );
    let run = separation_run();
    assert_consistent(
        "squeeze pulled apart",
        &consistency(
            &run.sim.model,
            run.ramp_start_sim.data.state.modes,
            &run.rec,
        ),
    );
    for friction in [Friction::Ideal, Friction::Coulomb { mu: 0.1 }] {
        let seg = impact_setup(friction, 2e-4, 0.1, [0.0, -0.05, 0.0]);
        let mut sim = seg.clone();
        let mut rec = Recorder::default();
        sim.run(&mut rec);
        assert!(!impulses(&rec, 0).is_empty());
        assert_consistent(
            &format!("impact {friction:?}"),
            &consistency(&sim.model, seg.data.state.modes, &rec),
        );
    }
    for run in weak_runs() {
        let c = consistency(&run.model, GIVER_HOLDS, &run.rec);
        assert!(c.groups >= 5);
        assert_consistent(
            &format!(
                "weak receiver (max step {}, rtol {:e})",
                run.max_step, run.relative_tolerance
            ),
            &c,
        );
    }
}
