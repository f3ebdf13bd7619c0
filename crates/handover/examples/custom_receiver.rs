//! A receiver of one's own: the paper's Algorithm 2 written as a sampled [`ControlPolicy`] and
//! run on the Fig. 1 scenario in place of the built-in robotic receiver.
//!
//! ```sh
//! cargo run --release -p handover --example custom_receiver
//! ```
//!
//! The policy sees what the built-in receiver sees (its joint angles and rates, its fingertip
//! velocities from its own kinematics, its load term) and sets what it sets: from t_start a load
//! ramp at μ_r with f_d = ε_r m_r + f_init; once both fingertips rise faster than the cue
//! threshold (the haptic cue t_b), its own estimator from m̂(t_b) = m_r(t_b) with f_d = ε_r m̂.
//! The built-in receiver locates the cue exactly on the integrator's dense output; the policy
//! sees it at its next control instant, so its cue lags by less than its control period while
//! loading.

use handover::model::Hand;
use handover::scenario::Scenario;
use handover::sim::NoObserver;
use handover::strategy::{
    Command, ControlPolicy, EstimatorCommand, GripCommand, LoadCommand, Observation, PhaseChange,
    PolicyError, ReceiverPhase,
};

/// Algorithm 2 as a sampled policy.
#[derive(Debug, Clone)]
pub struct Algorithm2 {
    /// Start of the transfer t_start [s].
    pub transfer_start: f64,
    /// Load ramp rate μ_r [kg/s].
    pub load_rate: f64,
    /// Initial grip f_init [N].
    pub initial_grip: f64,
    /// Grip slope ε_r [m/s²].
    pub grip_slope: f64,
    /// Haptic cue threshold on both fingertips' upward speed [m/s].
    pub cue_threshold: f64,
    /// Control period while loading (watching for the cue) [s].
    pub loading_period: f64,
    /// Control period otherwise [s].
    pub period: f64,
    /// Current phase.
    pub phase: ReceiverPhase,
}

impl Algorithm2 {
    /// The policy with the scenario's receiver parameters.
    pub fn of(s: &Scenario, loading_period: f64) -> Self {
        Algorithm2 {
            transfer_start: s.timeline.transfer_start,
            load_rate: s.receiver.load_rate,
            initial_grip: s.receiver.initial_grip,
            grip_slope: s.receiver.grip_slope,
            cue_threshold: s.receiver.cue_threshold,
            loading_period,
            period: 1e-3,
            phase: ReceiverPhase::Touching,
        }
    }
}

impl ControlPolicy for Algorithm2 {
    fn control_period(&self) -> f64 {
        self.period
    }

    fn update(&mut self, obs: &Observation) -> Result<Command, PolicyError> {
        let mut c = Command::default();
        match self.phase {
            ReceiverPhase::Touching if obs.time >= self.transfer_start => {
                c.load = Some(LoadCommand::Rate {
                    rate: self.load_rate,
                    cap: f64::INFINITY,
                });
                c.grip = Some(GripCommand::AffineInLoad {
                    slope: self.grip_slope,
                    offset: self.initial_grip,
                });
                self.phase = ReceiverPhase::Loading;
                c.phase = Some(PhaseChange::Receiver(self.phase));
                c.next_update = Some(obs.time + self.loading_period);
            }
            // Touching: wake up exactly at t_start.
            ReceiverPhase::Touching => c.next_update = Some(self.transfer_start),
            ReceiverPhase::Loading => {
                let rise = obs.tip_velocities[0].y.min(obs.tip_velocities[1].y);
                if rise > self.cue_threshold {
                    c.estimator = Some(EstimatorCommand::Start { initial: None });
                    c.grip = Some(GripCommand::AffineInLoad {
                        slope: self.grip_slope,
                        offset: 0.0,
                    });
                    self.phase = ReceiverPhase::Estimating;
                    c.phase = Some(PhaseChange::Receiver(self.phase));
                } else {
                    c.next_update = Some(obs.time + self.loading_period);
                }
            }
            _ => {}
        }
        Ok(c)
    }

    fn boxed_clone(&self) -> Box<dyn ControlPolicy> {
        Box::new(self.clone())
    }

    fn name(&self) -> String {
        "Algorithm 2 (sampled)".into()
    }
}

/// Runs Fig. 1 with the built-in receiver and with the policy; returns (release, cue) of each.
pub fn compare(loading_period: f64) -> ([Option<f64>; 2], [Option<f64>; 2], [bool; 2]) {
    let scenario = Scenario::default();
    let mut built_in = scenario.build().expect("the default scenario is valid");
    let mut custom = built_in.clone();
    custom.set_policy(
        Hand::Receiver,
        Box::new(Algorithm2::of(&scenario, loading_period)),
    );
    let a = built_in.run(&mut NoObserver);
    let b = custom.run(&mut NoObserver);
    let metrics = |sim: &handover::sim::Simulation, r| handover::analysis::RunMetrics::of(sim, r);
    let (ma, mb) = (metrics(&built_in, &a), metrics(&custom, &b));
    (
        [ma.giver_release_time, mb.giver_release_time],
        [ma.receiver_cue_time, mb.receiver_cue_time],
        [
            ma.outcome == Some(handover::analysis::Outcome::HandedOver),
            mb.outcome == Some(handover::analysis::Outcome::HandedOver),
        ],
    )
}

#[allow(dead_code)]
fn main() {
    let period = 1e-6;
    let (release, cue, handed) = compare(period);
    let show = |v: Option<f64>| v.map_or("none".to_string(), |t| format!("{t:.9} s"));
    println!("Fig. 1, built-in receiver vs. Algorithm 2 as a policy (loading period {period} s)");
    println!("  handed over   {} / {}", handed[0], handed[1]);
    println!(
        "  release       {} / {}",
        show(release[0]),
        show(release[1])
    );
    println!("  haptic cue    {} / {}", show(cue[0]), show(cue[1]));
}
