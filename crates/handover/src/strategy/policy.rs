//! Pluggable hand policies: the interface every strategy offers the simulation
//! ([`HandStrategy`]), and sampled policies of one's own ([`ControlPolicy`], driven by a
//! [`PolicyDriver`]) that act on their hand's set points at control instants they choose.
//!
//! A [`HandStrategy`] has four entry points: `next_time_event(t)` (when it next acts on its
//! own: an exact time event of the integrator), `on_time` (what it does then), `guard` (its
//! state guard from its hand's control output, located on the dense output when it becomes
//! negative) and `on_guard` (what it does then). The built-in [`Giver`](super::Giver) and
//! [`Receiver`](super::Receiver) implement it, and so does [`PolicyDriver`], which calls a
//! [`ControlPolicy`] at its control instants with an [`Observation`] (what the built-ins see)
//! and applies the [`Command`] it returns to the hand's set points (grip law, load law,
//! estimator, opening).

use super::{GiverPhase, PhaseChange, ReceiverPhase};
use crate::control::{
    ControlClock, ControlOutput, GraspController, GripLaw, HandMeasurement, HandMode, LoadLaw,
};
use crate::model::Hand;
use nalgebra::{Vector2, Vector3};
use std::fmt;

/// What a strategy does to its hand's set points, as the simulation calls it.
pub trait HandStrategy: fmt::Debug {
    /// The next time at which the strategy acts on its own, after `t` [s].
    fn next_time_event(&self, t: f64) -> Option<f64>;

    /// Acts on reaching a time event at `m.time` (its own or another's); `out` is its hand's
    /// control output there.
    fn on_time(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Result<Option<PhaseChange>, PolicyError>;

    /// The state guard from its hand's control output: an event when it becomes negative.
    fn guard(&self, out: &ControlOutput) -> Option<f64>;

    /// Acts on its guard becoming negative.
    fn on_guard(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Option<PhaseChange>;
}

impl HandStrategy for super::Giver {
    fn next_time_event(&self, t: f64) -> Option<f64> {
        super::Giver::next_time_event(self, t)
    }
    fn on_time(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Result<Option<PhaseChange>, PolicyError> {
        Ok(super::Giver::on_time(self, hand, m, out))
    }
    fn guard(&self, out: &ControlOutput) -> Option<f64> {
        super::Giver::guard(self, out)
    }
    fn on_guard(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        _out: &ControlOutput,
    ) -> Option<PhaseChange> {
        super::Giver::on_guard(self, hand, m)
    }
}

impl HandStrategy for super::Receiver {
    fn next_time_event(&self, t: f64) -> Option<f64> {
        super::Receiver::next_time_event(self, t)
    }
    fn on_time(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        _out: &ControlOutput,
    ) -> Result<Option<PhaseChange>, PolicyError> {
        Ok(super::Receiver::on_time(self, hand, m))
    }
    fn guard(&self, out: &ControlOutput) -> Option<f64> {
        super::Receiver::guard(self, out)
    }
    fn on_guard(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Option<PhaseChange> {
        super::Receiver::on_guard(self, hand, m, out)
    }
}

/// A policy's failure: it stops the run (the simulation reports it with its time and hand).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PolicyError(pub String);

/// What a policy sees at a control instant: its hand's measurement and its controller's
/// outputs, as the built-in strategies see them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Time t [s].
    pub time: f64,
    /// Which hand the policy drives.
    pub hand: Hand,
    /// Whether the hand is grasping (false before the receiver's contact at t_0 and once open).
    pub grasping: bool,
    /// Joint angles q of the hand's two fingers [rad].
    pub joint_angles: [Vector3<f64>; 2],
    /// Joint rates q̇ [rad/s].
    pub joint_rates: [Vector3<f64>; 2],
    /// Fingertip centres p_t from the hand's own kinematics [m].
    pub tip_positions: [Vector2<f64>; 2],
    /// Fingertip velocities ṗ_t [m/s].
    pub tip_velocities: [Vector2<f64>; 2],
    /// Grip force f_d of eq. (6) [N].
    pub grip_force: f64,
    /// Load term m of eq. (6) [kg].
    pub load: f64,
    /// Mass estimate m̂ of eq. (8), while the estimator runs [kg].
    pub mass_estimate: Option<f64>,
    /// Tangential force estimates N̂_i of eq. (7) [N].
    pub tangential_estimates: [f64; 2],
}

impl Observation {
    /// The observation of `hand` from its measurement, controller and control output.
    pub fn of(
        hand: Hand,
        controller: &GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Self {
        Observation {
            time: m.time,
            hand,
            grasping: controller.mode == HandMode::Grasp,
            joint_angles: m.angles,
            joint_rates: m.rates,
            tip_positions: out.tips,
            tip_velocities: out.tip_velocities,
            grip_force: out.grip_force,
            load: out.load,
            mass_estimate: out.mass_estimate,
            tangential_estimates: out.tangential_estimates,
        }
    }
}

/// How a policy sets the grip force f_d [N].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripCommand {
    /// f_d held at a value [N].
    Constant(f64),
    /// f_d = `slope` · m + `offset` with m the load term, followed continuously (Algorithms 1
    /// and 2) [m/s², N].
    AffineInLoad {
        /// Slope ε [m/s²].
        slope: f64,
        /// Offset [N].
        offset: f64,
    },
}

/// How a policy sets the load term m [kg].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoadCommand {
    /// m held at a value [kg].
    Constant(f64),
    /// m rising from its present value at `rate` up to `cap` (∞: none), continuously from now
    /// (Algorithm 2's ramp) [kg/s, kg].
    Rate {
        /// Rate μ_r [kg/s].
        rate: f64,
        /// Largest value [kg].
        cap: f64,
    },
}

/// What a policy does to its hand's estimator (8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EstimatorCommand {
    /// Start (or restart) it now from m̂ = `initial` (None: the present load term) [kg].
    Start {
        /// m̂ at the start [kg].
        initial: Option<f64>,
    },
    /// Hold the load term at its present value.
    Hold,
}

/// What a policy sets at a control instant; `None` fields leave the set point as it is.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// The grip law.
    pub grip: Option<GripCommand>,
    /// The load law (applied before the estimator command).
    pub load: Option<LoadCommand>,
    /// The estimator.
    pub estimator: Option<EstimatorCommand>,
    /// Open the hand (for good).
    pub open: bool,
    /// The phase the policy enters now, for the event log and the summary (the receiver's
    /// `estimating` gives the cue time t_b, the giver's `open` the release time).
    pub phase: Option<PhaseChange>,
    /// The next control instant (None: now plus the policy's control period; ∞: never again)
    /// [s].
    pub next_update: Option<f64>,
}

/// A sampled hand policy of one's own: called at its control instants with what its hand
/// senses, it returns what to do to the hand's set points.
pub trait ControlPolicy: Send + Sync {
    /// The interval between control instants [s] (positive, finite).
    fn control_period(&self) -> f64;

    /// The command at a control instant.
    fn update(&mut self, obs: &Observation) -> Result<Command, PolicyError>;

    /// A copy (a saved run keeps its own policy; a policy that cannot be copied may share).
    fn boxed_clone(&self) -> Box<dyn ControlPolicy>;

    /// A name for messages.
    fn name(&self) -> String {
        "policy".into()
    }
}

/// Drives a [`ControlPolicy`] as a [`HandStrategy`]: its control instants are time events (the
/// first at the first time event at which its hand grasps: t = 0 for the giver, t_0 for the
/// receiver), its command applied to the hand's set points there.
pub struct PolicyDriver {
    /// The hand it drives.
    pub hand: Hand,
    policy: Box<dyn ControlPolicy>,
    /// The next control instant (None: at the next time event at which the hand grasps).
    next: Option<f64>,
    /// The periodic instants (`origin + k · period`, no drift).
    clock: ControlClock,
    /// Calls made.
    pub calls: u64,
    /// Whether the hand was opened by the policy (nothing more is called then).
    opened: bool,
}

impl PolicyDriver {
    /// A driver of `policy` on `hand`.
    pub fn new(hand: Hand, policy: Box<dyn ControlPolicy>) -> Self {
        PolicyDriver {
            hand,
            policy,
            next: None,
            clock: ControlClock::default(),
            calls: 0,
            opened: false,
        }
    }

    /// The policy.
    pub fn policy(&self) -> &dyn ControlPolicy {
        self.policy.as_ref()
    }

    fn apply(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
        c: &Command,
    ) -> Result<(), PolicyError> {
        let bad = |what: &str, v: f64| {
            PolicyError(format!(
                "{} returned {what} = {v} at t = {:.6} s (expected a finite number)",
                self.policy.name(),
                m.time
            ))
        };
        let finite = |what: &str, v: f64| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(bad(what, v))
            }
        };
        if let Some(g) = c.grip {
            hand.grip = match g {
                GripCommand::Constant(f) => GripLaw::Constant(finite("grip_force", f)?),
                GripCommand::AffineInLoad { slope, offset } => GripLaw::AffineInLoad {
                    slope: finite("grip_slope", slope)?,
                    offset: finite("grip_offset", offset)?,
                },
            };
        }
        if let Some(l) = c.load {
            hand.load = match l {
                LoadCommand::Constant(v) => LoadLaw::Constant(finite("load", v)?),
                LoadCommand::Rate { rate, cap } => {
                    if cap.is_nan() {
                        return Err(bad("load_cap", cap));
                    }
                    LoadLaw::Rate {
                        start: m.time,
                        from: out.load,
                        rate: finite("load_rate", rate)?,
                        cap,
                    }
                }
            };
        }
        match c.estimator {
            Some(EstimatorCommand::Start { initial }) => {
                let initial = match initial {
                    Some(v) => finite("estimate", v)?,
                    None => hand.load_value(m.time, &m.angles),
                };
                hand.start_estimator(m, initial);
            }
            Some(EstimatorCommand::Hold) => hand.hold_load(m),
            None => {}
        }
        if c.open {
            hand.open(m);
            self.opened = true;
        }
        Ok(())
    }
}

impl HandStrategy for PolicyDriver {
    fn next_time_event(&self, t: f64) -> Option<f64> {
        self.next.filter(|&n| n > t && !self.opened)
    }

    fn on_time(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Result<Option<PhaseChange>, PolicyError> {
        let due = match self.next {
            None => hand.mode == HandMode::Grasp,
            Some(n) => m.time >= n,
        };
        if !due || self.opened {
            return Ok(None);
        }
        let obs = Observation::of(self.hand, hand, m, out);
        let c = self.policy.update(&obs)?;
        self.calls += 1;
        self.apply(hand, m, out, &c)?;
        let next = match c.next_update {
            Some(n) if n > m.time => {
                self.clock.restart(n);
                n
            }
            Some(n) => {
                return Err(PolicyError(format!(
                    "{} returned next_update = {n} at t = {:.6} s (expected a time after now)",
                    self.policy.name(),
                    m.time
                )))
            }
            None => {
                let p = self.policy.control_period();
                if !(p.is_finite() && p > 0.0) {
                    return Err(PolicyError(format!(
                        "{} has control_period = {p} (expected a positive number of seconds)",
                        self.policy.name()
                    )));
                }
                if self.next.is_none() {
                    self.clock.restart(m.time);
                }
                self.clock.next_after(m.time, p)
            }
        };
        self.next = Some(next);
        let phase = match (c.phase, c.open, self.hand) {
            (Some(p), _, _) => Some(p),
            (None, true, Hand::Giver) => Some(PhaseChange::Giver(GiverPhase::Open)),
            _ => None,
        };
        Ok(phase)
    }

    fn guard(&self, _out: &ControlOutput) -> Option<f64> {
        None
    }

    fn on_guard(
        &mut self,
        _hand: &mut GraspController,
        _m: &HandMeasurement,
        _out: &ControlOutput,
    ) -> Option<PhaseChange> {
        None
    }
}

impl Clone for PolicyDriver {
    fn clone(&self) -> Self {
        PolicyDriver {
            hand: self.hand,
            policy: self.policy.boxed_clone(),
            next: self.next,
            clock: self.clock,
            calls: self.calls,
            opened: self.opened,
        }
    }
}

impl fmt::Debug for PolicyDriver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PolicyDriver")
            .field("hand", &self.hand)
            .field("policy", &self.policy.name())
            .field("next", &self.next)
            .field("calls", &self.calls)
            .finish()
    }
}

/// Records a policy's phase change in the built-in machine's books (phase, release and cue
/// times), so that the summary reads them as for a built-in strategy.
pub(crate) fn note_phase(
    giver: &mut super::Giver,
    receiver: Option<&mut super::Receiver>,
    change: PhaseChange,
    time: f64,
) {
    match change {
        PhaseChange::Giver(p) => {
            giver.phase = p;
            if p == GiverPhase::Open && giver.release_time.is_none() {
                giver.release_time = Some(time);
            }
        }
        PhaseChange::Receiver(p) => {
            if let Some(r) = receiver {
                r.phase = p;
                if p == ReceiverPhase::Estimating && r.cue_time.is_none() {
                    r.cue_time = Some(time);
                }
            }
        }
    }
}
