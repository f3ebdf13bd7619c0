//! The two Dormand–Prince pairs (`simulation.high_order`): runs that take the Dormand–Prince 8(5,3)
//! pair where accuracy bounds the step, compared with runs by the 5(4) pair alone (outcome, phase,
//! contact and impact event times, the object pose, the joint angles and the energy quadratures
//! along the trajectory, the constraint violation, the largest force angles); and the largest
//! force angle, located within its step, against a fine sampling of the trajectory.

mod common;
use common::observers::{close_instants, traced, Trace};
use common::{preset, same_physical_events};
use handover::scenario::Scenario;
use handover::sim::{NoObserver, Report, Termination};

fn run(sc: &Scenario, high_order: bool) -> (Report, Trace) {
    traced(sc, |o| o.high_order = high_order)
}

#[test]
fn the_high_order_pair_changes_no_outcome_event_or_object_pose() {
    for sc in [
        Scenario::default(),
        preset("robot-giver-initiated"),
        preset("hexagon"),
        preset("weak-giver-initiated"),
    ] {
        let name = sc.name.clone();
        let (five, trace_five) = run(&sc, false);
        let (high, trace_high) = run(&sc, true);
        assert_eq!(five.termination, high.termination, "{name}");
        same_physical_events(&name, &five, &high);
        // Fewer evaluations: the 8(5,3) pair took the steps that accuracy bounds.
        assert!(
            high.stats.evaluations < five.stats.evaluations,
            "{name}: {} and {} evaluations",
            high.stats.evaluations,
            five.stats.evaluations
        );
        assert!(high.stats.steps < five.stats.steps, "{name}");
        assert!(high.stats.max_constraint_violation <= 1e-12, "{name}");
        // The largest force angles, each located within its step on the dense output.
        for i in 0..4 {
            match (five.stats.max_force_angle[i], high.stats.max_force_angle[i]) {
                (Some(a), Some(b)) => {
                    assert!((a - b).abs() <= 1e-8, "{name}: finger {i}: {a} and {b}")
                }
                (a, b) => assert_eq!(a, b, "{name}: finger {i}"),
            }
        }
        let (f, h) = (&trace_five.instants, &trace_high.instants);
        // (A run that drops the object ends at the step that found the drop, whose length
        // differs: the instants up to the drop are compared.)
        if five.termination == Termination::EndTime {
            assert_eq!(f.len(), h.len(), "{name}");
        }
        assert!(f.len().abs_diff(h.len()) <= 20, "{name}");
        close_instants(&name, &trace_five, &trace_high);
    }
}

/// The giver's force angles peak about 38 ms into the grasp, between the ends of the steps
/// (of 2 to 9 ms there): the located peak is the largest angle of a trajectory sampled every
/// 1 µs, to the sampling's own resolution, by either pair.
#[test]
fn the_largest_force_angle_is_located_between_the_steps_ends() {
    let mut sc = Scenario::default();
    sc.timeline.end = 0.05;
    sc.simulation.record_interval = 1e-6;
    for high_order in [false, true] {
        let (report, trace) = run(&sc, high_order);
        assert_eq!(report.termination, Termination::EndTime);
        for i in 0..2 {
            let located = report.stats.max_force_angle[i].expect("the giver's fingers press");
            let sampled = trace.largest_angle[i];
            // Near the peak the angle falls off as about 20 rad/s² times the squared time from
            // it: the samples' best is at most 0.5 µs from it, 5e-12 rad below.
            assert!(
                located >= sampled - 1e-14 && located - sampled <= 1e-11,
                "finger {i}, high order {high_order}: located {located}, sampled {sampled}"
            );
        }
    }
    // Without recording, the same peaks.
    let mut sim = sc.build().expect("the scenario builds");
    sim.options.record_interval = None;
    let quiet = sim.run(&mut NoObserver);
    let (recorded, _) = run(&sc, true);
    for i in 0..2 {
        let (a, b) = (
            quiet.stats.max_force_angle[i].expect("pressing"),
            recorded.stats.max_force_angle[i].expect("pressing"),
        );
        assert!((a - b).abs() <= 1e-12, "finger {i}: {a} and {b}");
    }
}

/// A sampled hand's control instants end the steps every period: the 8(5,3) pair would land on
/// each of them, so the 5(4) pair keeps the stepping, and the run is the 5(4) pair's to the bit.
#[test]
fn a_sampled_hand_keeps_the_five_four_pair() {
    let mut sc = Scenario::default();
    sc.controller.period = Some(1e-3);
    sc.timeline.end = 2.0;
    let runs = [false, true].map(|high_order| {
        let mut sim = sc.build().expect("the scenario builds");
        sim.options.record_interval = None;
        sim.options.high_order = high_order;
        let report = sim.run(&mut NoObserver);
        (report, sim.data.state)
    });
    assert_eq!(runs[0].0.termination, Termination::EndTime);
    assert_eq!(runs[0].0.stats, runs[1].0.stats);
    assert_eq!(runs[0].1, runs[1].1);
}
