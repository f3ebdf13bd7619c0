//! Hand policies of one's own: Algorithm 2 written as a sampled policy (the example
//! `custom_receiver`) reproduces the built-in robotic receiver's Fig. 1 hand-over; a policy's
//! error and a bad command stop the run with an error naming the hand and the time.

#[path = "../examples/custom_receiver.rs"]
mod custom_receiver;

use handover::model::Hand;
use handover::scenario::Scenario;
use handover::sim::{NoObserver, SimError, Termination};
use handover::strategy::{Command, ControlPolicy, GripCommand, Observation, PolicyError};

#[test]
fn algorithm_2_as_a_policy_reproduces_fig1() {
    // Loading period 1 µs: the sampled cue lags the located one by less than that.
    let (release, cue, handed) = custom_receiver::compare(1e-6);
    assert_eq!(handed, [true, true]);
    let [Some(r0), Some(r1)] = release else {
        panic!("no release: {release:?}")
    };
    let [Some(c0), Some(c1)] = cue else {
        panic!("no cue: {cue:?}")
    };
    assert!((r0 - 7.030006).abs() < 1e-6, "built-in release {r0}");
    assert!((c0 - 7.0728).abs() < 1e-6, "built-in cue {c0}");
    // The release comes before the cue: the policy's load law is the built-in's, so the
    // giver's release is the same event.
    assert!((r1 - r0).abs() < 1e-9, "release {r1} vs {r0}");
    assert!(c1 >= c0 - 1e-9 && c1 - c0 < 1e-6, "cue {c1} vs {c0}");
}

#[test]
fn a_coarse_policy_sees_the_cue_within_its_period() {
    let (_, cue, handed) = custom_receiver::compare(1e-3);
    assert_eq!(handed, [true, true]);
    let [Some(c0), Some(c1)] = cue else {
        panic!("no cue: {cue:?}")
    };
    let d = c1 - c0;
    assert!((0.0..1e-3).contains(&d), "cue lag {d}");
}

#[derive(Clone)]
struct Failing {
    after: u32,
    nan: bool,
}

impl ControlPolicy for Failing {
    fn control_period(&self) -> f64 {
        0.01
    }
    fn update(&mut self, obs: &Observation) -> Result<Command, PolicyError> {
        if self.after == 0 {
            if self.nan {
                return Ok(Command {
                    grip: Some(GripCommand::Constant(f64::NAN)),
                    ..Command::default()
                });
            }
            return Err(PolicyError(format!("gave up at {}", obs.time)));
        }
        self.after -= 1;
        Ok(Command::default())
    }
    fn boxed_clone(&self) -> Box<dyn ControlPolicy> {
        Box::new(self.clone())
    }
}

fn run_with(policy: Failing) -> Termination {
    let mut sim = Scenario::default()
        .build()
        .expect("the default scenario is valid");
    sim.set_policy(Hand::Receiver, Box::new(policy));
    sim.run(&mut NoObserver).termination
}

#[test]
fn a_failing_policy_stops_the_run_at_its_control_instant() {
    match run_with(Failing {
        after: 3,
        nan: false,
    }) {
        Termination::Failed(SimError::Policy {
            time,
            hand,
            message,
        }) => {
            assert_eq!(hand, "receiver");
            // First call at t_0 = 5.5 s, then every 10 ms: the fourth after it fails.
            assert!((time - 5.53).abs() < 1e-9, "{time}");
            assert!(message.starts_with("gave up at 5.53"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    match run_with(Failing {
        after: 0,
        nan: true,
    }) {
        Termination::Failed(e @ SimError::Policy { .. }) => {
            let text = e.to_string();
            assert!(text.contains("grip_force = NaN"), "{text}");
            assert!(text.contains("receiver's policy"), "{text}");
        }
        other => panic!("{other:?}"),
    }
}
