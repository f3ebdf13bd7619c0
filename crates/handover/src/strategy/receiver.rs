//! The receiver's behaviours: the robotic Algorithm 2, MED 2014's estimating receiver, the
//! insufficiently responsive one, human-like variants, and a recorded person's load and grip
//! ([`Recording`]). A state machine over
//! [`ReceiverPhase`]: approaching → touching (t_0) → loading (t_start) → estimating (the haptic
//! cue, for the behaviours that respond to it).

use super::cue::{self, RampRelative};
use super::recording::Recording;
use super::rng::SplitMix64;
use super::PhaseChange;
use crate::control::{ControlOutput, GraspController, GripLaw, HandMeasurement, LoadLaw, Profile};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Phases of the receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReceiverPhase {
    /// Not yet in contact (before t_0).
    Approaching,
    /// In contact with f_init and no load term.
    Touching,
    /// Taking the load by its behaviour's profile.
    Loading,
    /// After the haptic cue: its own estimator running, f_d = ε_r m̂.
    Estimating,
}

/// How a receiver takes the load (docs/model.md, "Strategies"): a function of time and of what it senses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReceiverBehaviour {
    /// Algorithm 2: linear load ramp from t_start, estimator after the haptic cue.
    Robot,
    /// MED 2014's receiver: estimator from its contact, f_d = f_init + ε m̂, no cue.
    Estimating,
    /// Insufficiently responsive: a step load of `load_cap` and a weak constant grip from
    /// t_start, never switching to its estimator.
    Weak,
    /// Like the robot, but starts its ramp `delay` after t_start.
    Delayed,
    /// Like the robot, but ramps at `slow_factor` times the rate.
    Slow,
    /// Ramps to `pause_load`, pauses for `pause_duration`, then goes on; responds to the cue.
    Hesitant,
    /// The robot's ramp with seeded noise on its knots; responds to the cue.
    Noisy,
    /// A recorded person: load and grip interpolated linearly in a [`Recording`] from its
    /// contact on, whatever it senses (the recording is its response).
    Recorded,
}

impl ReceiverBehaviour {
    /// All behaviours, with their names.
    pub const ALL: [ReceiverBehaviour; 8] = [
        ReceiverBehaviour::Robot,
        ReceiverBehaviour::Estimating,
        ReceiverBehaviour::Weak,
        ReceiverBehaviour::Delayed,
        ReceiverBehaviour::Slow,
        ReceiverBehaviour::Hesitant,
        ReceiverBehaviour::Noisy,
        ReceiverBehaviour::Recorded,
    ];

    /// Whether the behaviour switches to its estimator on the haptic cue.
    pub fn responds_to_cue(self) -> bool {
        !matches!(
            self,
            ReceiverBehaviour::Weak | ReceiverBehaviour::Estimating | ReceiverBehaviour::Recorded
        )
    }
}

/// How the receiver detects the giver's release (its haptic cue t_b).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HapticCue {
    /// Algorithm 2: the first instant both fingertips rise faster than the threshold.
    Paper,
    /// Both fingertips rising faster than the threshold above the fastest rise the receiver's
    /// own ramp produced up to `window` ago ([`super::cue`]).
    RampRelative {
        /// Window w [s].
        window: f64,
    },
}

/// Parameters of the receiver.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceiverParams {
    /// Behaviour.
    pub behaviour: ReceiverBehaviour,
    /// Initial grip f_init [N].
    pub initial_grip: f64,
    /// Grip slope ε_r [m/s²].
    pub grip_slope: f64,
    /// Load ramp rate μ_r [kg/s].
    pub load_rate: f64,
    /// Largest load term the receiver takes [kg] (∞: no cap); the weak receiver's step load.
    pub load_cap: f64,
    /// Constant grip of the weak receiver f_dr [N].
    pub weak_grip: f64,
    /// Haptic cue: upward fingertip velocity threshold [m/s].
    pub cue_threshold: f64,
    /// How the cue is detected.
    pub cue: HapticCue,
    /// Start of the transfer t_start [s].
    pub transfer_start: f64,
    /// Initial estimate of the estimating receiver m̂(t_0) [kg].
    pub initial_estimate: f64,
    /// Delay of the delayed receiver [s].
    pub delay: f64,
    /// Rate factor of the slow receiver [-].
    pub slow_factor: f64,
    /// Load at which the hesitant receiver pauses [kg].
    pub pause_load: f64,
    /// Pause of the hesitant receiver [s].
    pub pause_duration: f64,
    /// Standard deviation of the noisy receiver's load knots [kg].
    pub noise: f64,
    /// Interval between the noisy receiver's knots [s].
    pub noise_interval: f64,
    /// Seed of the noisy receiver.
    pub seed: u64,
    /// The recorded receiver's load and grip, in simulation time (shared, never copied in a run).
    pub recording: Option<Arc<Recording>>,
}

impl ReceiverParams {
    /// The start of the transfer t_start [s] when a receiver with these parameters does nothing
    /// between its contact and t_start but hold the object with f_init: a behaviour that takes
    /// the load from t_start (every one but the estimating and the recorded receiver, which act
    /// from their contact on). Its other parameters (the load rate and cap, the cue, the weak
    /// grip, the delay, the slow factor, the pause, the noise, the grip slope and the initial
    /// estimate, the behaviour among those) are read first at t_start ([`Receiver::on_time`]);
    /// before it, [`Receiver::touch`], [`Receiver::next_time_event`] and [`Receiver::guard`]
    /// read only f_init and t_start.
    pub fn holds_until_transfer(&self) -> Option<f64> {
        match self.behaviour {
            ReceiverBehaviour::Estimating | ReceiverBehaviour::Recorded => None,
            _ => Some(self.transfer_start),
        }
    }

    /// Whether a receiver with these parameters and one with `other` act the same until the
    /// start of the transfer, and t_start then: both hold until it
    /// ([`holds_until_transfer`](Self::holds_until_transfer)) with the same f_init.
    pub fn same_until_transfer(&self, other: &ReceiverParams) -> Option<f64> {
        let t = self.holds_until_transfer()?;
        (other.holds_until_transfer() == Some(t) && self.initial_grip == other.initial_grip)
            .then_some(t)
    }
}

/// The receiver's state machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Receiver {
    /// Parameters.
    pub params: ReceiverParams,
    /// Current phase.
    pub phase: ReceiverPhase,
    /// Time of the haptic cue t_b [s].
    pub cue_time: Option<f64>,
    /// The ramp-relative cue's detector, from the start of the ramp.
    pub detector: Option<RampRelative>,
}

impl Receiver {
    /// A receiver not yet in contact.
    pub fn new(params: ReceiverParams) -> Self {
        Receiver {
            params,
            phase: ReceiverPhase::Approaching,
            cue_time: None,
            detector: None,
        }
    }

    /// Comes into contact at t_0: f_init, no load term, N̂ references taken now.
    pub fn touch(&mut self, hand: &mut GraspController, m: &HandMeasurement) -> PhaseChange {
        let p = &self.params;
        hand.take_hold(m);
        hand.grip = GripLaw::Constant(p.initial_grip);
        hand.load = LoadLaw::Constant(0.0);
        if let Some(r) = self.recording() {
            follow(hand, r, m.time);
        }
        if p.behaviour == ReceiverBehaviour::Estimating {
            hand.start_estimator(m, p.initial_estimate);
            hand.grip = GripLaw::AffineInLoad {
                slope: p.grip_slope,
                offset: p.initial_grip,
            };
        }
        self.phase = ReceiverPhase::Touching;
        PhaseChange::Receiver(self.phase)
    }

    /// The next time at which the receiver acts on its own, after `t`.
    pub fn next_time_event(&self, t: f64) -> Option<f64> {
        let p = &self.params;
        if let Some(r) = self.recording() {
            return match self.phase {
                ReceiverPhase::Touching | ReceiverPhase::Loading => r.next_time(t),
                _ => None,
            };
        }
        match self.phase {
            ReceiverPhase::Touching
                if p.behaviour != ReceiverBehaviour::Estimating && p.transfer_start > t =>
            {
                Some(p.transfer_start)
            }
            ReceiverPhase::Loading => self.detector.and_then(|d| d.next_instant(t)),
            _ => None,
        }
    }

    /// The load law a behaviour follows from t_start.
    fn load_law(&self, t: f64) -> LoadLaw {
        let p = &self.params;
        let rate = |start: f64, rate: f64| LoadLaw::Rate {
            start,
            from: 0.0,
            rate,
            cap: p.load_cap,
        };
        match p.behaviour {
            ReceiverBehaviour::Robot | ReceiverBehaviour::Estimating => rate(t, p.load_rate),
            ReceiverBehaviour::Weak => LoadLaw::Constant(if p.load_cap.is_finite() {
                p.load_cap
            } else {
                0.0
            }),
            ReceiverBehaviour::Delayed => rate(t + p.delay, p.load_rate),
            ReceiverBehaviour::Slow => rate(t, p.load_rate * p.slow_factor),
            ReceiverBehaviour::Hesitant => {
                let t1 = t + p.pause_load / p.load_rate;
                let t2 = t1 + p.pause_duration;
                let t3 = t2 + 10.0;
                let knots = [
                    (t, 0.0),
                    (t1, p.pause_load),
                    (t2, p.pause_load),
                    (t3, (p.pause_load + p.load_rate * 10.0).min(p.load_cap)),
                ];
                Profile::new(&knots).map_or(rate(t, p.load_rate), LoadLaw::Profile)
            }
            // Followed segment by segment in `on_time` instead.
            ReceiverBehaviour::Recorded => LoadLaw::Constant(0.0),
            ReceiverBehaviour::Noisy => {
                let mut rng = SplitMix64::new(p.seed);
                let mut knots = [(0.0, 0.0); crate::control::MAX_KNOTS];
                for (k, knot) in knots.iter_mut().enumerate() {
                    let tk = t + k as f64 * p.noise_interval;
                    let noise = if k == 0 { 0.0 } else { p.noise * rng.normal() };
                    *knot = (tk, (p.load_rate * (tk - t) + noise).clamp(0.0, p.load_cap));
                }
                Profile::new(&knots).map_or(rate(t, p.load_rate), LoadLaw::Profile)
            }
        }
    }

    /// Acts on reaching time `t`: the start of the transfer.
    pub fn on_time(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
    ) -> Option<PhaseChange> {
        if let Some(r) = self.recording() {
            if !matches!(self.phase, ReceiverPhase::Touching | ReceiverPhase::Loading) {
                return None;
            }
            let (load, _) = follow(hand, r, m.time);
            if self.phase == ReceiverPhase::Touching && load > 0.0 {
                self.phase = ReceiverPhase::Loading;
                return Some(PhaseChange::Receiver(self.phase));
            }
            return None;
        }
        if self.phase == ReceiverPhase::Loading {
            if let Some(d) = self.detector.as_mut() {
                d.sample(m.time, cue::rise(hand, m));
            }
            return None;
        }
        let p = &self.params;
        if self.phase != ReceiverPhase::Touching
            || p.behaviour == ReceiverBehaviour::Estimating
            || m.time < p.transfer_start
        {
            return None;
        }
        hand.load = self.load_law(m.time);
        hand.grip = match p.behaviour {
            ReceiverBehaviour::Weak => GripLaw::Constant(p.weak_grip),
            _ => GripLaw::AffineInLoad {
                slope: p.grip_slope,
                offset: p.initial_grip,
            },
        };
        self.phase = ReceiverPhase::Loading;
        if let (HapticCue::RampRelative { window }, true) = (p.cue, p.behaviour.responds_to_cue()) {
            let mut d = RampRelative::new(window);
            d.start(m.time);
            d.sample(m.time, cue::rise(hand, m));
            self.detector = Some(d);
        }
        Some(PhaseChange::Receiver(self.phase))
    }

    /// The recording the receiver follows (the recorded behaviour's).
    pub fn recording(&self) -> Option<&Recording> {
        match self.params.behaviour {
            ReceiverBehaviour::Recorded => self.params.recording.as_deref(),
            _ => None,
        }
    }

    /// The haptic-cue guard: threshold − min(ẏ_t3, ẏ_t4), negative once both fingertips move up
    /// faster than the threshold; for the persistent cue, once they do, its opposite (negative
    /// when the rise breaks off).
    pub fn guard(&self, out: &ControlOutput) -> Option<f64> {
        match self.phase {
            ReceiverPhase::Loading if self.params.behaviour.responds_to_cue() => {
                let v = out.tip_velocities[0].y.min(out.tip_velocities[1].y);
                match (self.params.cue, &self.detector) {
                    (HapticCue::RampRelative { .. }, Some(d)) => {
                        d.guard(v, self.params.cue_threshold)
                    }
                    (HapticCue::RampRelative { .. }, None) => None,
                    (HapticCue::Paper, _) => Some(self.params.cue_threshold - v),
                }
            }
            _ => None,
        }
    }

    /// Acts on the cue: starts its estimator from m̂(t_b) = m_r(t_b), f_d = ε_r m̂.
    pub fn on_guard(
        &mut self,
        hand: &mut GraspController,
        m: &HandMeasurement,
        out: &ControlOutput,
    ) -> Option<PhaseChange> {
        if self.phase != ReceiverPhase::Loading {
            return None;
        }
        Some(self.cue(hand, m, out.load))
    }

    /// The cue: the estimator from m̂(t_b) = m_r(t_b) = `load`, f_d = ε_r m̂.
    fn cue(&mut self, hand: &mut GraspController, m: &HandMeasurement, load: f64) -> PhaseChange {
        hand.start_estimator(m, load);
        hand.grip = GripLaw::AffineInLoad {
            slope: self.params.grip_slope,
            offset: 0.0,
        };
        self.phase = ReceiverPhase::Estimating;
        self.cue_time = Some(m.time);
        self.detector = None;
        PhaseChange::Receiver(self.phase)
    }
}

/// Sets `hand`'s load and grip laws to the recording's segment at `t`: a linear ramp to the next
/// row, or the last row's values held (a ramp of zero length, whose kink at the row's time
/// restarts the integrator there); returns the (load [kg], grip [N]) at `t`.
fn follow(hand: &mut GraspController, recording: &Recording, t: f64) -> (f64, f64) {
    let (a, b) = recording.segment(t);
    let b = b.unwrap_or(a);
    hand.load = LoadLaw::Ramp {
        start: a.time,
        end: b.time,
        from: a.load,
        to: b.load,
    };
    hand.grip = GripLaw::Ramp {
        start: a.time,
        end: b.time,
        from: a.grip_force,
        to: b.grip_force,
    };
    recording.value(t)
}
