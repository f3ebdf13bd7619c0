//! Coasting fingers: runs with and without coasting compared (outcome, phase, contact and impact
//! event times, the object pose and the fingers' joint angles along the trajectory, the energy
//! quadratures, the constraint violation), and an opened finger driven back into the object
//! while it coasts, whose impact is located as without coasting.

mod common;
use common::observers::{close_instants, traced, Trace};
use common::{move_open_target, physical_events, preset, same_physical_events};
use handover::scenario::Scenario;
use handover::sim::{EventKind, NoObserver, Report, Simulation, Termination};

fn run(sc: &Scenario, coast: bool) -> (Report, Trace) {
    traced(sc, |o| o.coast = coast)
}

#[test]
fn coasting_changes_no_outcome_event_or_object_pose() {
    for sc in [
        Scenario::default(),
        preset("robot-giver-initiated"),
        preset("hexagon"),
    ] {
        let name = sc.name.clone();
        let (apart, trace_apart) = run(&sc, false);
        let (coasted, trace_coasted) = run(&sc, true);
        assert_eq!(apart.termination, coasted.termination, "{name}");
        assert_eq!(coasted.termination, Termination::EndTime, "{name}");
        same_physical_events(&name, &apart, &coasted);
        // The opened giver coasted, and the main integration took fewer steps.
        assert_eq!(apart.stats.coast_steps, 0, "{name}");
        assert!(coasted.stats.coast_steps > 0, "{name}");
        assert!(coasted.stats.steps < apart.stats.steps, "{name}");
        assert!(coasted.stats.max_constraint_violation <= 1e-12, "{name}");
        assert_eq!(trace_apart.instants.len(), trace_coasted.instants.len());
        // The opened giver's fingers are integrated to the same tolerance either way (and fall
        // asleep at step ends a few milliseconds apart, at rates below 1e-5 rad/s).
        close_instants(&name, &trace_apart, &trace_coasted);
    }
}

/// Fig. 1 run to 7.5 s without coasting, recording nothing: the giver has opened and its
/// fingers are clear of the object.
fn fig1_opened_at_7_5s() -> Simulation {
    let mut sim = Scenario::default().build().expect("fig1 builds");
    sim.options.record_interval = None;
    sim.options.coast = false;
    sim.options.end_time = 7.5;
    let first = sim.run(&mut NoObserver);
    assert_eq!(first.termination, Termination::EndTime);
    assert!(sim.hand_open(handover::model::Hand::Giver));
    sim
}

#[test]
fn a_coasting_finger_driven_into_the_object_strikes_it_when_it_would_without_coasting() {
    let mut base = fig1_opened_at_7_5s();
    // The giver's first fingertip is driven back to the object's centre: it swings into the
    // face it let go of.
    let centre = base.data.state.object_position();
    move_open_target(&mut base, 0, |_| centre);
    // It strikes the face about 19 ms later; the run ends before the impacts that follow.
    base.options.end_time = 7.519;
    let runs = [false, true].map(|coast| {
        let mut sim = base.clone();
        sim.options.coast = coast;
        sim.run(&mut NoObserver)
    });
    let (apart, coasted) = (&runs[0], &runs[1]);
    assert_eq!(apart.termination, Termination::EndTime);
    assert_eq!(coasted.termination, Termination::EndTime);
    // It coasted until it struck.
    assert!(coasted.stats.coast_steps > 0);
    same_physical_events("driven into the object", apart, coasted);
    let impacts: Vec<_> = physical_events(coasted)
        .into_iter()
        .filter(|(t, k)| *t > 7.5 && matches!(k, EventKind::Impact { finger: 0, .. }))
        .collect();
    assert_eq!(impacts.len(), 1, "{impacts:?}");
    // The impulses agree as the impact times do.
    let impulse = |r: &Report| {
        r.events
            .iter()
            .find_map(|e| match e.kind {
                EventKind::Impact {
                    finger: 0,
                    normal_impulse,
                    ..
                } if e.time > 7.5 => Some(normal_impulse),
                _ => None,
            })
            .expect("finger 1 strikes the object")
    };
    let (ia, ic) = (impulse(apart), impulse(coasted));
    assert!(ia > 0.0 && (ia - ic).abs() <= 1e-6 * ia, "{ia} and {ic}");
}

/// The settle time and the drop are located within their steps on the dense output: runs that
/// step differently (a quarter of the largest step, coasting on and off) find them at the same
/// instants.
#[test]
fn the_settle_time_and_the_drop_do_not_depend_on_the_steps() {
    let settle = |max_step: f64, coast: bool| {
        let mut sim = Scenario::default().build().expect("fig1 builds");
        sim.options.record_interval = None;
        sim.options.max_step = max_step;
        sim.options.coast = coast;
        let report = sim.run(&mut NoObserver);
        assert_eq!(report.termination, Termination::EndTime);
        (
            report.last_motion.expect("fig1 settles"),
            report.stats.steps,
        )
    };
    let (reference, steps) = settle(0.016, true);
    for (max_step, coast) in [(0.004, true), (0.016, false)] {
        let (t, n) = settle(max_step, coast);
        assert_ne!(n, steps);
        assert!(
            (t - reference).abs() <= 1e-6,
            "settled at {t} and {reference}"
        );
    }
    let drop = |max_step: f64, coast: bool| {
        let mut sim = preset("weak-giver-initiated")
            .build()
            .expect("the preset builds");
        sim.options.record_interval = None;
        sim.options.max_step = max_step;
        sim.options.coast = coast;
        let report = sim.run(&mut NoObserver);
        assert_eq!(report.termination, Termination::Dropped);
        let e = report.events.last().expect("the drop is logged");
        assert!(matches!(e.kind, EventKind::Dropped));
        // Logged where the object reached the drop distance, within the step that found it.
        assert!(e.time <= report.end_time);
        e.time
    };
    let reference = drop(0.016, true);
    for (max_step, coast) in [(0.004, true), (0.016, false)] {
        let t = drop(max_step, coast);
        assert!(
            (t - reference).abs() <= 1e-8,
            "dropped at {t} and {reference}"
        );
    }
}

/// The coasting fingers are the stiff part of the system (their freed distal joints, λ ≈
/// −k_v/I₃): by the Dormand–Prince 5(4) pair their steps sit at its stability bound, and the
/// pair of extended stability, stable about twice as far along the real axis, takes at most 60 %
/// as many on Fig. 1. (`extended_stability` switches the main step's pair too; the two runs end
/// with the object within 1e-9 m of each other.)
#[test]
fn the_coasting_fingers_take_fewer_steps_by_the_pair_of_extended_stability() {
    let runs = [false, true].map(|extended| {
        let mut sim = Scenario::default().build().expect("fig1 builds");
        sim.options.record_interval = None;
        sim.options.extended_stability = extended;
        let report = sim.run(&mut NoObserver);
        (report, sim.data.state)
    });
    let ((plain, plain_end), (extended, extended_end)) = (&runs[0], &runs[1]);
    assert_eq!(plain.termination, Termination::EndTime);
    assert_eq!(extended.termination, Termination::EndTime);
    let (a, b) = (plain.stats.coast_steps, extended.stats.coast_steps);
    assert!(a > 0 && 10 * b <= 6 * a, "coasting steps: {a} and {b}");
    let (p, q) = (plain_end.object_position(), extended_end.object_position());
    assert!((p - q).norm() < 1e-9, "object at {p} and {q}");
}
