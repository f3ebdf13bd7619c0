//! The pair of extended stability (`simulation.extended_stability`): runs that take the
//! seven-stage 5(4) pair where `max_step` and not accuracy bounds the Dormand–Prince 5(4)
//! pair's steps (a grasp held at rest), compared with runs by the Dormand–Prince pairs alone
//! (outcome, phase, contact and impact event times, the object pose, the joint angles and the
//! energy quadratures along the trajectory, the constraint violation, the largest force angles);
//! held grasps that come to rest under its longer steps; and a sampled hand, which keeps the
//! Dormand–Prince pairs.

mod common;
use common::observers::{close_instants, traced, Trace};
use common::{preset, same_physical_events};
use handover::scenario::Scenario;
use handover::sim::{NoObserver, Report, Termination};

fn run(sc: &Scenario, extended: bool) -> (Report, Trace) {
    traced(sc, |o| o.extended_stability = extended)
}

#[test]
fn the_extended_pair_changes_no_outcome_event_or_object_pose() {
    for sc in [
        Scenario::default(),
        preset("robot-giver-initiated"),
        preset("hexagon"),
        preset("weak-giver-initiated"),
        preset("one-hand"),
    ] {
        let name = sc.name.clone();
        let (plain, trace_plain) = run(&sc, false);
        let (extended, trace_extended) = run(&sc, true);
        assert_eq!(plain.termination, extended.termination, "{name}");
        same_physical_events(&name, &plain, &extended);
        assert!(extended.stats.max_constraint_violation <= 1e-12, "{name}");
        for i in 0..4 {
            match (
                plain.stats.max_force_angle[i],
                extended.stats.max_force_angle[i],
            ) {
                (Some(a), Some(b)) => {
                    assert!((a - b).abs() <= 1e-8, "{name}: finger {i}: {a} and {b}")
                }
                (a, b) => assert_eq!(a, b, "{name}: finger {i}"),
            }
        }
        // Every one holds a grasp for a while: the longer steps take fewer evaluations.
        assert!(
            extended.stats.evaluations < plain.stats.evaluations,
            "{name}: {} and {} evaluations",
            extended.stats.evaluations,
            plain.stats.evaluations
        );
        let (p, e) = (&trace_plain.instants, &trace_extended.instants);
        if plain.termination == Termination::EndTime {
            assert_eq!(p.len(), e.len(), "{name}");
        }
        assert!(p.len().abs_diff(e.len()) <= 20, "{name}");
        close_instants(&name, &trace_plain, &trace_extended);
    }
}

/// Steps beyond the stability interval of a held grasp's stiff damped modes would leave them
/// excited at the level of the tolerance (rates near 1e-8 rad/s) however long the grasp is
/// held: the giver holding alone and the receiver holding after the hand-over both come to rest
/// under the longer steps, every joint and the object below 1e-9 rad/s and m/s after 40 s.
#[test]
fn held_grasps_come_to_rest_under_the_extended_pairs_steps() {
    for mut sc in [Scenario::default(), preset("one-hand")] {
        sc.timeline.end = 40.0;
        let mut sim = sc.build().expect("the scenario builds");
        sim.options.record_interval = None;
        let report = sim.run(&mut NoObserver);
        assert_eq!(report.termination, Termination::EndTime, "{}", sc.name);
        let speed = sim.data.state.max_speed();
        assert!(speed < 1e-9, "{}: {speed:e} at 40 s", sc.name);
    }
}

/// A sampled hand's control instants end the steps every period: the pair of extended
/// stability would land on each of them, so the Dormand–Prince pairs keep the stepping, and the
/// run is theirs to the bit.
#[test]
fn a_sampled_hand_keeps_the_dormand_prince_pairs() {
    let mut sc = Scenario::default();
    sc.controller.period = Some(1e-3);
    sc.timeline.end = 6.0;
    let runs = [false, true].map(|extended| {
        let mut sim = sc.build().expect("the scenario builds");
        sim.options.record_interval = None;
        sim.options.extended_stability = extended;
        let report = sim.run(&mut NoObserver);
        (report, sim.data.state)
    });
    assert_eq!(runs[0].0.termination, Termination::EndTime);
    assert_eq!(runs[0].0.stats, runs[1].0.stats);
    assert_eq!(runs[0].1, runs[1].1);
}
