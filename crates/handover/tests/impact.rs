//! Impacts, budgets and outcomes: a plastic impact never pulls (its normal impulses are
//! non-negative across random scenarios), a contact that would close and open at the same place
//! is resolved or stops the run with a named cause, every run is finite, and a grazing giver
//! finger does not keep the object.

use handover::analysis::{Outcome, RunMetrics};
use handover::closed_loop::ClosedLoop;
use handover::scenario::{BehaviourSpec, FrictionKind, Scenario};
use handover::sim::{EventKind, NoObserver, Report, SimError, Termination};
use handover::strategy::{GiverStrategyKind, SplitMix64};

/// Normal impulses below this are a pulling impact [N·s].
const PULL: f64 = -1e-12;

fn run(s: &Scenario) -> Report {
    let mut sim = s.build().expect("a valid scenario");
    sim.options.record_interval = None;
    sim.run(&mut NoObserver)
}

fn impulses(r: &Report) -> impl Iterator<Item = f64> + '_ {
    r.events.iter().filter_map(|e| match e.kind {
        EventKind::Impact { normal_impulse, .. } => Some(normal_impulse),
        _ => None,
    })
}

/// A scenario drawn at random around Fig. 1: strategies, receivers, friction, mass, width,
/// grips, slopes, rates and durations varied jointly.
fn random_scenario(rng: &mut SplitMix64) -> Scenario {
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    let mut s = Scenario::default();
    s.timeline.end = 8.5;
    s.giver.strategy = if u(0.0, 1.0) < 0.5 {
        GiverStrategyKind::ReceiverInitiated
    } else {
        GiverStrategyKind::GiverInitiated
    };
    let behaviours = [
        BehaviourSpec::Robot,
        BehaviourSpec::Estimating,
        BehaviourSpec::Weak,
        BehaviourSpec::Delayed,
        BehaviourSpec::Slow,
        BehaviourSpec::Hesitant,
    ];
    s.receiver.behaviour = behaviours[(u(0.0, 6.0) as usize).min(5)];
    if u(0.0, 1.0) < 0.5 {
        s.contact.friction = FrictionKind::Coulomb;
    }
    s.contact.mu = u(0.3, 1.5);
    s.object.mass = u(0.02, 0.3);
    s.object.width = u(0.015, 0.03);
    s.giver.grip_force = u(0.5, 8.0);
    s.giver.grip_slope = u(0.0, 100.0);
    s.giver.final_grip = u(0.0, 1.0);
    s.receiver.initial_grip = u(0.0, 1.0);
    s.receiver.grip_slope = u(0.0, 100.0);
    s.receiver.load_rate = u(0.02, 0.5);
    s.receiver.grip_force = u(0.05, 2.0);
    s.controller.damping = u(0.0002, 0.005);
    s.timeline.transfer_duration = u(0.1, 1.5);
    s
}

#[test]
fn no_impact_pulls_across_300_random_runs() {
    let mut rng = SplitMix64::new(18);
    let scenarios: Vec<Scenario> = (0..300).map(|_| random_scenario(&mut rng)).collect();
    let results: Vec<(usize, usize, f64, Termination)> = std::thread::scope(|scope| {
        let chunks: Vec<_> = scenarios
            .chunks(75)
            .enumerate()
            .map(|(c, chunk)| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .enumerate()
                        .filter_map(|(k, s)| {
                            s.validate().ok()?;
                            let r = run(s);
                            let n = impulses(&r).count();
                            let least = impulses(&r).fold(f64::INFINITY, f64::min);
                            Some((75 * c + k, n, least, r.termination))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        chunks
            .into_iter()
            .flat_map(|h| h.join().expect("a run does not panic"))
            .collect()
    });
    assert!(results.len() > 250, "most random scenarios are valid");
    let impacts: usize = results.iter().map(|r| r.1).sum();
    assert!(impacts > 0, "the random runs strike faces");
    for (k, _, least, _) in &results {
        assert!(
            *least >= PULL,
            "run {k}: an impact with normal impulse {least:e} N·s"
        );
    }
}

#[test]
fn a_receiver_without_grip_ends_with_a_clear_cause_not_a_loop() {
    let mut s = Scenario::default();
    s.receiver.grip_slope = 0.0;
    let r = run(&s);
    assert!(r.events.len() < 1000, "{} events", r.events.len());
    match &r.termination {
        Termination::Failed(e @ SimError::UnresolvableImpact { .. }) => {
            assert!(e.to_string().contains("finger 4"), "{e}");
        }
        Termination::Failed(e @ SimError::Budget { .. }) => panic!("looped until {e}"),
        _ => {}
    }
    assert!(impulses(&r).all(|p| p >= PULL));
}

#[test]
fn a_run_stops_at_its_event_budget_and_names_it() {
    let mut s = Scenario::default();
    s.simulation.max_events = 5.0;
    let r = run(&s);
    let Termination::Failed(e @ SimError::Budget { key, time, .. }) = &r.termination else {
        panic!("{:?}", r.termination);
    };
    assert_eq!(*key, "simulation.max_events");
    assert_eq!(
        r.events.len(),
        6,
        "it stops at the first step beyond the budget"
    );
    assert!(*time >= r.events[5].time && *time < 12.0);
    assert!(e.to_string().contains("simulation.max_events = 5"), "{e}");
}

#[test]
fn a_run_stops_at_its_step_budget() {
    // (Validation refuses a budget the end time cannot meet: set on the options directly.)
    let mut sim = Scenario::default().build().expect("fig1");
    sim.options.record_interval = None;
    sim.options.budgets.max_steps = 200.0;
    let r = sim.run(&mut NoObserver);
    let Termination::Failed(SimError::Budget { key, .. }) = &r.termination else {
        panic!("{:?}", r.termination);
    };
    assert_eq!(*key, "simulation.max_steps");
    assert_eq!(r.stats.steps + r.stats.rejected, 201);
}

#[test]
fn values_that_never_finish_are_refused() {
    let refused = |edit: &dyn Fn(&mut Scenario), key: &str| {
        let mut s = Scenario::default();
        edit(&mut s);
        let errors = s.validate().expect_err(key);
        assert!(errors.iter().any(|e| e.key == key), "{key}: {errors:?}");
    };
    refused(&|s| s.simulation.max_step = 1e-12, "simulation.max_step");
    refused(
        &|s| {
            s.timeline.end = 1e300;
            s.simulation.record_interval = 1e300;
        },
        "simulation.max_step",
    );
    refused(&|s| s.timeline.end = 1e5, "timeline.end");
    refused(
        &|s| s.simulation.record_interval = 1e-9,
        "simulation.record_interval",
    );
    refused(
        &|s| s.giver.placements[0].orientation = 1e300,
        "giver.placements[0].orientation",
    );
    assert!(Scenario::default().validate().is_ok());
}

#[test]
fn a_giver_finger_that_grazes_does_not_keep_the_object() {
    // From a wide random sweep: the giver-initiated giver has opened; its finger 2 still
    // brushes the object with a few tens of mN while the slow receiver grips it with ~19 N.
    let mut s = Scenario::default();
    s.giver.strategy = GiverStrategyKind::GiverInitiated;
    s.receiver.behaviour = BehaviourSpec::Slow;
    s.contact.friction = FrictionKind::Coulomb;
    s.contact.mu = 0.9283309382892189;
    s.object.mass = 0.21772364384705276;
    s.object.width = 0.02207855204995189;
    s.giver.grip_force = 5.860295374177494;
    s.giver.grip_slope = 17.462138660071393;
    s.giver.final_grip = 0.3653602986500345;
    s.receiver.initial_grip = 0.47934956151759267;
    s.receiver.grip_slope = 40.75324672113098;
    s.receiver.load_rate = 0.1864890355311204;
    s.receiver.grip_force = 0.1761659056614615;
    s.receiver.cue_threshold = 0.010493843108372617;
    s.controller.damping = 0.0003575917102917284;
    s.timeline.transfer_duration = 0.9084716232542236;
    let mut sim = s.build().expect("valid");
    sim.options.record_interval = None;
    let report = sim.run(&mut NoObserver);
    let m = RunMetrics::of(&sim, &report);
    // The forces at the end, recomputed: finger 2 touches with under 1 % of the contact force.
    let st = sim.data.state;
    let e = ClosedLoop::at(&sim.model, &sim.data.hands, &st)
        .expect("evaluation")
        .evaluation;
    let force = |i: usize| e.normal_force[i].hypot(e.tangential_force[i]);
    assert!(st.modes[1].touching() && !st.modes[0].touching());
    assert!(force(1) > 0.0 && force(1) < 0.01 * (force(1) + force(2) + force(3)));
    assert!(force(2) > 1.0 && force(3) > 1.0, "the receiver grips");
    assert_eq!(m.grazing, [false, true, false, false]);
    assert_eq!(m.outcome, Some(Outcome::HandedOver));
    assert_eq!(m.events, report.events.len() as u64);
}
