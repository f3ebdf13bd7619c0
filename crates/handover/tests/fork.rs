//! Shared prefixes (`sim::Prefix`): a run continued from the giver-alone prefix of another run
//! that differs from it only in its receiver is that run, bit for bit.

use handover::analysis::metrics::RunMetrics;
use handover::scenario::load::{load, Origin, Source};
use handover::sim::{NoObserver, Prefix, Report, Simulation, Termination};

/// The default scenario with `sets` (dotted-key overrides), built to record nothing.
fn built(sets: &[&str]) -> Simulation {
    let source = Source {
        origin: Origin::Default,
        text: String::new(),
    };
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let loaded = load(source, &sets).expect("the overrides load");
    let mut sim = loaded.scenario.build().expect("the scenario builds");
    sim.options.record_interval = None;
    sim
}

fn run(mut sim: Simulation) -> (Simulation, Report) {
    let report = sim.run(&mut NoObserver);
    (sim, report)
}

/// Everything a run's outputs are made of, compared exactly.
fn assert_same_run(a: &(Simulation, Report), b: &(Simulation, Report), what: &str) {
    assert_eq!(
        a.1, b.1,
        "{what}: report (termination, times, stats, events)"
    );
    assert_eq!(a.0.data.state, b.0.data.state, "{what}: final state");
    assert_eq!(
        a.0.quadrature(),
        b.0.quadrature(),
        "{what}: energy quadratures"
    );
    let (ma, mb) = (RunMetrics::of(&a.0, &a.1), RunMetrics::of(&b.0, &b.1));
    assert_eq!(format!("{ma:?}"), format!("{mb:?}"), "{what}: metrics");
}

#[test]
fn runs_that_differ_in_their_receiver_continue_from_one_prefix_bit_for_bit() {
    let base = built(&[]);
    let prefix = Prefix::of(&base).expect("the default run has a shared prefix");
    assert_eq!(prefix.arrival(), 5.5, "t_0 of the paper's Fig. 1");
    let variants: [&[&str]; 6] = [
        &[],
        &["receiver.load_rate=0.3"],
        &["receiver.cue=\"ramp-relative\""],
        &["receiver.behaviour=\"hesitant\""],
        &["receiver.grip_force=3.0", "receiver.cue_threshold=0.002"],
        &["timeline.end=9.0"],
    ];
    for sets in variants {
        let sample = built(sets);
        let what = format!("{sets:?}");
        assert_eq!(base.shared_prefix_end(&sample), Some(5.5), "{what}");
        let forked = prefix.fork(&sample).expect("the sample shares the prefix");
        let a = run(sample);
        let b = run(forked);
        assert_eq!(a.1.termination, Termination::EndTime, "{what}: a whole run");
        assert!(a.1.stats.steps > 500, "{what}: a whole run");
        assert_same_run(&a, &b, &what);
    }
}

#[test]
fn runs_whose_receivers_differ_from_the_transfer_on_continue_from_the_longer_prefix_bit_for_bit() {
    let base = built(&[]);
    let prefix = Prefix::of(&base).expect("the default run has a shared prefix");
    assert_eq!(
        prefix.transfer_start(),
        Some(6.5),
        "t_start of the paper's Fig. 1"
    );
    let variants: [&[&str]; 9] = [
        &[],
        &["receiver.load_cap=0.07"],
        &["receiver.load_rate=0.3", "receiver.cue_threshold=0.002"],
        &["receiver.cue=\"ramp-relative\""],
        &["receiver.behaviour=\"hesitant\""],
        &["receiver.behaviour=\"weak\"", "receiver.load_cap=0.05"],
        &["receiver.behaviour=\"delayed\"", "receiver.delay=0.2"],
        &["receiver.behaviour=\"noisy\"", "receiver.seed=3"],
        &["receiver.grip_slope=12.0", "timeline.end=9.0"],
    ];
    for sets in variants {
        let sample = built(sets);
        let what = format!("{sets:?}");
        assert_eq!(base.transfer_prefix_end(&sample), Some(6.5), "{what}");
        let (from, forked) = prefix.fork_from(&sample).expect("the sample shares it");
        assert_eq!(from, 6.5, "{what}");
        let (mut own, mut fork) = (Events::default(), Events::default());
        let mut a = sample;
        let ra = a.run(&mut own);
        let mut b = forked;
        let rb = b.run(&mut fork);
        assert!(ra.stats.steps > 500, "{what}: a whole run");
        assert_same_run(&(a, ra), &(b, rb), &what);
        assert!(own.0.len() > 5, "{what}");
        assert_eq!(own.0, fork.0, "{what}: the observer's events");
    }
    // Receivers that act differently between t_0 and t_start go on from t_0 only: another
    // f_init, another controller, other placements, a behaviour that acts from its contact.
    for sets in [
        &["receiver.initial_grip=1.5"][..],
        &["receiver.estimator_gain=50.0"],
        &["receiver.behaviour=\"estimating\""],
        &["receiver.placements[0].contact_height=0.005"],
        &["timeline.end=6.0"],
    ] {
        let sample = built(sets);
        let what = format!("{sets:?}");
        assert_eq!(base.transfer_prefix_end(&sample), None, "{what}");
        assert_eq!(base.shared_prefix_end(&sample), Some(5.5), "{what}");
        let (from, forked) = prefix.fork_from(&sample).expect("the sample shares t_0");
        assert_eq!(from, 5.5, "{what}");
        assert_same_run(&run(sample), &run(forked), &what);
    }
}

#[test]
fn runs_that_differ_before_the_receiver_arrives_share_no_prefix() {
    let base = built(&[]);
    let prefix = Prefix::of(&base).expect("the default run has a shared prefix");
    for sets in [
        &["object.mass=0.1"][..],
        &["giver.grip_force=5.0"],
        &["timeline.receiver_contact=6.0"],
        &["simulation.relative_tolerance=1e-9"],
        &["contact.friction=\"coulomb\""],
    ] {
        let sample = built(sets);
        assert_eq!(base.shared_prefix_end(&sample), None, "{sets:?}");
        assert!(prefix.fork(&sample).is_none(), "{sets:?}");
    }
    // A run that records, or has a sampled receiver, has no prefix to share.
    let mut recording = built(&[]);
    recording.options.record_interval = Some(1e-3);
    assert!(Prefix::of(&recording).is_none());
    assert!(Prefix::of(&built(&["controller.period=0.001"])).is_none());
}

/// The events an observer gets, with their times and forces.
#[derive(Default)]
struct Events(Vec<String>);

impl handover::sim::Observer for Events {
    fn sample(&mut self, _: &handover::sim::Sample) {}
    fn event(&mut self, e: &handover::sim::Event) {
        self.0.push(format!("{e:?}"));
    }
}

#[test]
fn a_forked_run_gives_its_observer_every_event_and_uses_the_sample_s_own_receiver_model() {
    let base = built(&[]);
    let prefix = Prefix::of(&base).expect("the default run has a shared prefix");
    // A receiver whose controller has finger models of its own (heavier links, another
    // gravity) is the sample's, not the base's, in the forked run too.
    let mut sample = built(&["receiver.load_rate=0.3"]);
    sample.data.hands[1].gravity = 9.7;
    for link in &mut sample.data.hands[1].fingers[0].links {
        link.mass *= 1.1;
    }
    let forked = prefix.fork(&sample).expect("the sample shares the prefix");
    let (mut own, mut fork) = (Events::default(), Events::default());
    let mut a = sample;
    let ra = a.run(&mut own);
    let mut b = forked;
    let rb = b.run(&mut fork);
    assert_same_run(&(a, ra), &(b, rb), "receiver with its own model");
    assert!(own.0.len() > 10);
    assert_eq!(own.0, fork.0, "the observer's events");
}
