//! The giver's strategies: the paper's receiver-initiated Algorithm 1, the giver-initiated
//! baseline of its reference [5], and holding (the giver alone). A state machine over
//! [`GiverPhase`]: grasping → following (Algorithm 1) or ramping ([5]) → open.

use super::PhaseChange;
use crate::control::{ControlOutput, GraspController, GripLaw, HandMeasurement, LoadLaw};
use serde::{Deserialize, Serialize};

/// The giver's strategy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GiverStrategyKind {
    /// The paper's Algorithm 1: f_d = ε_g m̂ + f_end from t_start, open when m̂ crosses zero.
    ReceiverInitiated,
    /// Reference [5]: from t_start ramp load to m_gf and grip to f_dgf over Δt, then open.
    GiverInitiated,
    /// Hold the object and never hand it over (the giver alone).
    Hold,
}

/// Parameters of the giver's strategy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GiverParams {
    /// Which strategy.
    pub kind: GiverStrategyKind,
    /// Grasping grip force f_d [N].
    pub grip_force: f64,
    /// Initial mass estimate m̂(0) [kg].
    pub initial_estimate: f64,
    /// Grip slope ε_g of Algorithm 1 [m/s²].
    pub grip_slope: f64,
    /// Grip offset f_end of Algorithm 1 [N].
    pub final_grip: f64,
    /// Start of the transfer t_start [s].
    pub transfer_start: f64,
    /// Ramp duration Δt of the giver-initiated strategy [s].
    pub transfer_duration: f64,
    /// Final load term m_gf of the giver-initiated ramp [kg].
    pub release_load: f64,
    /// Final grip f_dgf of the giver-initiated ramp [N].
    pub release_grip: f64,
}

/// Phases of the giver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GiverPhase {
    /// Grasping with constant f_d and the estimator running.
    Grasping,
    /// Algorithm 1: following the receiver, f_d = ε_g m̂ + f_end.
    Following,
    /// Reference [5]: ramping load and grip down.
    Ramping,
    /// Opened: fingers driven away from the object.
    Open,
}

/// The giver's state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Giver {
    /// Parameters.
    pub params: GiverParams,
    /// Current phase.
    pub phase: GiverPhase,
    /// Time the giver opened [s].
    pub release_time: Option<f64>,
}

impl Giver {
    /// A giver about to grasp.
    pub fn new(params: GiverParams) -> Self {
        Giver {
            params,
            phase: GiverPhase::Grasping,
            release_time: None,
        }
    }

    /// Takes hold of the object at t = 0: constant grip, estimator from m̂(0).
    pub fn start(&mut self, hand: &mut GraspController, m: &HandMeasurement) {
        hand.take_hold(m);
        hand.grip = GripLaw::Constant(self.params.grip_force);
        hand.start_estimator(m, self.params.initial_estimate);
        self.phase = GiverPhase::Grasping;
    }

    /// The next time at which the strategy acts on its own, after `t`.
    pub fn next_time_event(&self, t: f64) -> Option<f64> {
        let p = &self.params;
        match (self.phase, p.kind) {
            (GiverPhase::Grasping, GiverStrategyKind::Hold) => None,
            (GiverPhase::Grasping, _) if p.transfer_start > t => Some(p.transfer_start),
            (GiverPhase::Ramping, _) if p.transfer_start + p.transfer_duration > t => {
                Some(p.transfer_start + p.transfer_duration)
            }
            _ => None,
        }
    }

    /// Acts on reaching time `t` (a time event).
    pub fn on_time(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Option<PhaseChange> {
        let p = self.params;
        let t = m.time;
        match (self.phase, p.kind) {
            (GiverPhase::Grasping, GiverStrategyKind::ReceiverInitiated)
                if t >= p.transfer_start =>
            {
                hand.grip = GripLaw::AffineInLoad {
                    slope: p.grip_slope,
                    offset: p.final_grip,
                };
                self.phase = GiverPhase::Following;
                Some(PhaseChange::Giver(self.phase))
            }
            (GiverPhase::Grasping, GiverStrategyKind::GiverInitiated) if t >= p.transfer_start => {
                let end = p.transfer_start + p.transfer_duration;
                hand.load = LoadLaw::Ramp {
                    start: t,
                    end,
                    from: out.load,
                    to: p.release_load,
                };
                hand.grip = GripLaw::Ramp {
                    start: t,
                    end,
                    from: out.grip_force,
                    to: p.release_grip,
                };
                self.phase = GiverPhase::Ramping;
                Some(PhaseChange::Giver(self.phase))
            }
            (GiverPhase::Ramping, _) if t >= p.transfer_start + p.transfer_duration => {
                Some(self.release(hand, m))
            }
            _ => None,
        }
    }

    fn release(&mut self, hand: &mut GraspController, m: &HandMeasurement) -> PhaseChange {
        hand.open(m);
        self.phase = GiverPhase::Open;
        self.release_time = Some(m.time);
        PhaseChange::Giver(self.phase)
    }

    /// The state guard: an event when it becomes negative. Algorithm 1 opens when m̂ crosses zero
    /// from above, so while following the guard is m̂.
    pub fn guard(&self, out: &ControlOutput) -> Option<f64> {
        match self.phase {
            GiverPhase::Following => out.mass_estimate,
            _ => None,
        }
    }

    /// Acts on its guard becoming negative.
    pub fn on_guard(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
    ) -> Option<PhaseChange> {
        match self.phase {
            GiverPhase::Following => Some(self.release(hand, m)),
            _ => None,
        }
    }
}
