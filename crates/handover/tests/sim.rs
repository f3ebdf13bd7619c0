//! Tests of `sim`: every mutable variable of a run lives in its `RunState`, so a run saved at any
//! point (a clone of its state) and resumed in a fresh `Simulation` goes on exactly as the
//! original does; and the recorded instants and events of a run split into segments are those of
//! the run in one piece.

use handover::model::FINGERS;
use handover::scenario::Scenario;
use handover::sim::{Event, EventKind, NoObserver, Observer, Report, Sample, Simulation};

mod common;

/// Keeps the times and object poses of the recorded instants and every event.
#[derive(Default)]
struct Trace {
    samples: Vec<(f64, [f64; 3], [f64; FINGERS])>,
    events: Vec<Event>,
}

impl Observer for Trace {
    fn sample(&mut self, s: &Sample) {
        let p = s.state.object_position();
        self.samples.push((
            s.state.time,
            [p.x, p.y, s.state.object_angle()],
            s.evaluation.normal_force,
        ));
    }

    fn event(&mut self, e: &Event) {
        self.events.push(*e);
    }
}

/// Runs `sim` on to `end`.
fn run_to(sim: &mut Simulation, end: f64, obs: &mut dyn Observer) -> Report {
    sim.options.end_time = end;
    sim.run(obs)
}

#[test]
fn a_run_saved_mid_transfer_and_resumed_from_its_state_goes_on_bit_for_bit() {
    let mut original = common::fig1();
    // Saved during the transfer, between the giver's release and the receiver's cue.
    run_to(&mut original, 7.05, &mut NoObserver);
    let saved = original.data.clone();
    let mut resumed = Simulation::resume(original.model, original.options, saved);
    let (a, b) = (
        run_to(&mut original, 12.0, &mut NoObserver),
        run_to(&mut resumed, 12.0, &mut NoObserver),
    );
    assert_eq!(a, b, "the same report, events and counters");
    assert_eq!(original.data.state, resumed.data.state);
    assert_eq!(original.data.hands, resumed.data.hands);
    assert_eq!(original.data.receiver, resumed.data.receiver);
    assert_eq!(original.quadrature(), resumed.quadrature());
    let cue = a.events.iter().rev().find_map(|e| match e.kind {
        handover::sim::EventKind::Phase(handover::strategy::PhaseChange::Receiver(
            handover::strategy::ReceiverPhase::Estimating,
        )) => Some(e.time),
        _ => None,
    });
    assert!(
        cue.is_some_and(|t| t > 7.05),
        "the cue comes after the save: {cue:?}"
    );
}

#[test]
fn a_run_in_segments_records_the_instants_and_events_of_the_run_in_one_piece() {
    let mut whole = Scenario::default().build().expect("builds");
    whole.options.end_time = 8.0;
    let mut one = Trace::default();
    whole.run(&mut one);
    let mut split = Scenario::default().build().expect("builds");
    let mut parts = Trace::default();
    for end in [5.5, 6.25, 7.031, 8.0] {
        run_to(&mut split, end, &mut parts);
    }
    // A resumed segment records its first instant again only if it was not recorded.
    assert_eq!(one.samples.len(), parts.samples.len());
    let times = |t: &Trace| t.samples.iter().map(|s| s.0).collect::<Vec<_>>();
    assert_eq!(times(&one), times(&parts));
    let kinds = |t: &Trace| {
        t.events
            .iter()
            .map(|e| (e.time, e.kind))
            .collect::<Vec<_>>()
    };
    let (k1, k2) = (kinds(&one), kinds(&parts));
    assert_eq!(k1.len(), k2.len(), "{k1:?}\n{k2:?}");
    // Located events (phases, contacts, impacts) against sleep events, which happen at the end
    // of the first step that finds a finger at rest, so on each run's own step grid.
    let (mut spread, mut sleep_spread): (f64, f64) = (0.0, 0.0);
    for ((t1, e1), (t2, e2)) in k1.iter().zip(&k2) {
        assert_eq!(e1, e2);
        match e1 {
            EventKind::Sleep { .. } => sleep_spread = sleep_spread.max((t1 - t2).abs()),
            _ => spread = spread.max((t1 - t2).abs()),
        }
    }
    let worst = one
        .samples
        .iter()
        .zip(&parts.samples)
        .map(|(a, b)| (0..3).map(|k| (a.1[k] - b.1[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    println!(
        "segmented run: event times within {spread:.1e} s (sleep events {sleep_spread:.1e} s), \
         object poses within {worst:.1e} of the run in one piece"
    );
    // Segment ends restart the stepper (its step sizes differ from there on): the results agree
    // to the integration error (tolerances 1e-8 relative, 1e-10 absolute) and the event times to
    // the event tolerance (1e-10 s) plus that error over the guards' slopes, not bit for bit.
    assert!(spread < 1e-8, "event times differ by {spread:e} s");
    // A sleep event lies on a step end at most one step from the other run's.
    assert!(
        sleep_spread <= whole.options.max_step,
        "sleep events differ by {sleep_spread:e} s"
    );
    assert!(worst < 1e-9, "object poses differ by {worst:e}");
}
