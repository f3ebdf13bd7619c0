//! Heap allocations on the hot paths, counted with `allocation-counter` (a counting global
//! allocator in this test binary; it counts the current thread's allocations only, so tests
//! running in parallel do not disturb each other).
//!
//! - one dynamics evaluation, one projection, one Dormand–Prince step of the closed loop and one
//!   controller update (in each hand mode) allocate nothing;
//! - the accepted steps of a running simulation between events allocate nothing: a run resumed
//!   over an event-free interval allocates exactly once, for the event log that its `Report`
//!   clones, however many steps it takes;
//! - a whole run allocates only for its event log (a few growths of the `Vec`, and the clone).
//!
//! Run with `--nocapture` to see the counts.

use allocation_counter::{measure, AllocationInfo};
use handover::closed_loop::{vector_field, vector_of, ClosedLoop};
use handover::control::HandMode;
use handover::dynamics::{self, Evaluation};
use handover::integrate::{dopri5_step, Tolerance};
use handover::model::{Hand, DOF};
use handover::sim::{NoObserver, Report, Simulation, Termination, Vector};

mod common;
use common::{fig1, grasp, one_hand};

fn report(what: &str, info: &AllocationInfo) {
    println!(
        "{what}: {} allocations, {} bytes",
        info.count_total, info.bytes_total
    );
}

#[test]
fn one_dynamics_evaluation_does_not_allocate() {
    let g = grasp(true);
    let tau = g.torques();
    let mut result = None;
    let info = measure(|| result = Some(dynamics::evaluate(&g.model, &g.state, &tau)));
    report("dynamics::evaluate", &info);
    let e = result.expect("measured").expect("the grasp evaluates");
    assert!(e.normal_force.iter().all(|f| *f > 0.0), "{e:?}");
    assert_eq!(info.count_total, 0);

    let mut scratch = Evaluation::zeroed();
    let mut result = None;
    let info = measure(|| {
        result = Some(dynamics::evaluate_into(
            &g.model,
            &g.state,
            &tau,
            &mut scratch,
        ))
    });
    report("dynamics::evaluate_into", &info);
    result.expect("measured").expect("the grasp evaluates");
    assert_eq!(scratch.normal_force, e.normal_force);
    assert_eq!(info.count_total, 0);
}

#[test]
fn projection_does_not_allocate() {
    let g = grasp(true);
    let mut state = g.state;
    state.position[DOF - 1] += 1e-7;
    let mut result = None;
    let info = measure(|| result = Some(dynamics::project(&g.model, &mut state)));
    report("dynamics::project", &info);
    let before = result.expect("measured").expect("the grasp projects");
    assert!(before > 0.0);
    assert_eq!(info.count_total, 0);
}

#[test]
fn one_dopri5_step_of_the_closed_loop_does_not_allocate() {
    let g = grasp(true);
    let y0 = vector_of(&g.state, &[0.0; 3]);
    let tol = Tolerance {
        relative: 1e-8,
        absolute: Vector::repeat(1e-9),
    };
    let mut workspace = ClosedLoop::zeroed();
    let mut f =
        |t: f64, y: &Vector| vector_field(&g.model, &g.hands, &g.state, t, y, &mut workspace);
    let dy0 = f(0.0, &y0).expect("the grasp evaluates");
    let mut result = None;
    let info = measure(|| {
        let step = dopri5_step(&mut f, 0.0, &y0, &dy0, 1e-3, &tol);
        // The dense output is part of a step's use in the loop.
        let mid = step.as_ref().ok().map(|s| s.interpolate(5e-4));
        result = Some((step, mid));
    });
    report("integrate::dopri5_step (6 closed-loop evaluations)", &info);
    let (step, mid) = result.expect("measured");
    assert!(step.expect("the step succeeds").error.is_finite());
    assert!(mid
        .expect("the step succeeds")
        .iter()
        .all(|v| v.is_finite()));
    assert_eq!(info.count_total, 0);
}

#[test]
fn controller_update_does_not_allocate_in_any_mode() {
    let g = grasp(true);
    let m = Hand::ALL.map(|h| g.state.hand_measurement(h));
    let mut opened = g.hands[0];
    opened.open(&m[0]);
    let mut idle = g.hands[1];
    idle.mode = HandMode::Idle;
    let cases = [
        ("giver grasping, estimator running", g.hands[0], m[0]),
        ("receiver touching, constant grip", g.hands[1], m[1]),
        ("giver opening", opened, m[0]),
        ("idle", idle, m[1]),
    ];
    for (name, hand, m) in cases {
        let mut out = None;
        let info = measure(|| {
            out = Some(hand.update(&m));
            let _ = std::hint::black_box(hand.damping_power(&m));
            let _ = std::hint::black_box(hand.next_kink(m.time));
        });
        report(&format!("GraspController::update ({name})"), &info);
        assert!(out
            .expect("measured")
            .torques
            .iter()
            .all(|t| t.iter().all(|v| v.is_finite())));
        assert_eq!(info.count_total, 0, "{name}");
    }
}

/// Runs `sim` to `from` (unmeasured), then from `from` to `to` measured; the interval must hold
/// no event. Returns the measured allocations and the accepted steps in the interval.
fn measure_event_free_interval(
    mut sim: Simulation,
    from: f64,
    to: f64,
) -> (AllocationInfo, u64, Report) {
    sim.options.end_time = from;
    let first = sim.run(&mut NoObserver);
    assert_eq!(first.termination, Termination::EndTime, "{first:?}");
    sim.options.end_time = to;
    let mut report = None;
    let info = measure(|| report = Some(sim.run(&mut NoObserver)));
    let report = report.expect("measured");
    assert_eq!(report.termination, Termination::EndTime, "{report:?}");
    assert_eq!(
        report.events.len(),
        first.events.len(),
        "the interval [{from}, {to}] s must hold no event: {:?}",
        &report.events[first.events.len()..]
    );
    (info, report.stats.steps - first.stats.steps, report)
}

#[test]
fn accepted_steps_between_events_do_not_allocate() {
    // The one-hand hold, and two stretches of the paper's Fig. 1: the giver alone before the
    // receiver's contact at 5.5 s, and all four fingers in contact while the load moves
    // (between the transfer start at 6.5 s and the giver's release at about 7.03 s); after the
    // release, the receiver alone with the opened giver's fingers awake (no sleeping: they
    // would fall asleep at about 7.8 s and 9.35 s, events), and with both of them asleep.
    let awake = || {
        let mut sim = fig1();
        sim.options.sleep = false;
        sim
    };
    let cases = [
        ("one hand, [0.5, 3] s", one_hand(), 0.5, 3.0),
        ("fig1, giver alone, [1, 5.4] s", fig1(), 1.0, 5.4),
        ("fig1, four fingers, [6.6, 7.0] s", fig1(), 6.6, 7.0),
        ("fig1, receiver alone, [7.2, 12] s", awake(), 7.2, 12.0),
        (
            "fig1, receiver alone, giver asleep, [9.4, 12] s",
            fig1(),
            9.4,
            12.0,
        ),
    ];
    for (name, sim, from, to) in cases {
        let (info, steps, report) = measure_event_free_interval(sim, from, to);
        println!(
            "Simulation::run over {name}: {steps} accepted steps, {} allocations ({} bytes): \
             {} per step beyond the Report's clone of the event log",
            info.count_total,
            info.bytes_total,
            (info.count_total as f64 - 1.0) / steps as f64,
        );
        // Enough steps that an allocation in any of them would show (the 8(5,3) pair takes
        // about 40 over the four fingers' 0.4 s).
        assert!(steps > 30, "{name}: {steps} steps");
        // The one allocation is `Report::events`, cloned from the (non-empty) event log.
        assert!(!report.events.is_empty());
        assert_eq!(info.count_total, 1, "{name}");
    }
}

#[test]
fn whole_runs_allocate_only_for_their_event_log() {
    for (name, mut sim) in [("one hand, 3 s", one_hand()), ("fig1, 12 s", fig1())] {
        let mut report = None;
        let info = measure(|| report = Some(sim.run(&mut NoObserver)));
        let report = report.expect("measured");
        let s = report.stats;
        println!(
            "Simulation::run ({name}): {:?}, {} steps, {} evaluations, {} events, {} allocations \
             ({} bytes), {:.4} per step",
            report.termination,
            s.steps,
            s.evaluations,
            report.events.len(),
            info.count_total,
            info.bytes_total,
            info.count_total as f64 / s.steps as f64,
        );
        assert_eq!(report.termination, Termination::EndTime);
        // The event log grows by doubling (at most one allocation per event), and the Report
        // clones it once.
        assert!(
            info.count_total <= report.events.len() as u64 + 1,
            "{name}: {} allocations for {} events",
            info.count_total,
            report.events.len()
        );
    }
}

#[test]
fn the_counter_counts() {
    let info = measure(|| {
        let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
        assert_eq!(v.len(), 3);
    });
    assert_eq!(info.count_total, 1);
}
