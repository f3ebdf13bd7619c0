//! The stable-grasp controller with tangential-force and object-mass estimation, paper eqs.
//! (6)–(8) (Arimoto's grasp under rolling, the paper's reference [1]), for one two-fingered hand.
//!
//! For finger i of a hand with fingers (a, b), s_a = +1, s_b = −1:
//!
//! ```text
//! u_i = g_i − k_v q̇_i + s_i (f_d / 2r) J_viᵀ (p_tb − p_ta) − J_ωiᵀ r N̂_i + (m g / 2) J_viᵀ [0 1]ᵀ
//! N̂_i = (r / γ_i)(φ_i − φ_i(t_c))                                            (7)
//! m̂   = m̂(t_e) − g / (2 γ_M) ((p_ta + p_tb) − (p_ta + p_tb)(t_e))ᵀ [0 1]ᵀ       (8)
//! ```
//!
//! where m is the hand's load term: the estimate m̂ of (8), or a value a strategy prescribes.
//! The controller reads only what a real hand measures (joint angles and rates, time) and uses
//! only its own kinematic model ([`Finger`]): never contact forces or the object's state. Its
//! update allocates nothing, and it depends on nothing of the simulator but the finger model, so
//! a robot program can use it alone.

use super::sampled::{Actuation, Held};
use crate::model::{Finger, FingerKinematics};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Gains of the grasp controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspGains {
    /// Joint damping k_v, eq. (6) [N·m·s/rad].
    pub damping: f64,
    /// Tangential-force estimator gain γ_i, eq. (7) (both fingers) [s²/kg].
    pub tangential_gain: f64,
    /// Mass estimator gain γ_M, eq. (8) [m²/(s²·kg)].
    pub estimator_gain: f64,
}

/// At most this many knots in a piecewise-linear profile.
pub const MAX_KNOTS: usize = 48;

/// A piecewise-linear function of time through up to [`MAX_KNOTS`] knots, constant beyond them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    times: [f64; MAX_KNOTS],
    values: [f64; MAX_KNOTS],
    len: usize,
}

impl Profile {
    /// A profile through `knots` (time [s], value), at most [`MAX_KNOTS`], times increasing.
    /// Returns `None` when there are none, too many, or the times do not increase.
    pub fn new(knots: &[(f64, f64)]) -> Option<Self> {
        if knots.is_empty() || knots.len() > MAX_KNOTS {
            return None;
        }
        if knots.windows(2).any(|w| w[1].0 <= w[0].0) {
            return None;
        }
        let mut p = Profile {
            times: [0.0; MAX_KNOTS],
            values: [0.0; MAX_KNOTS],
            len: knots.len(),
        };
        for (k, &(t, v)) in knots.iter().enumerate() {
            p.times[k] = t;
            p.values[k] = v;
        }
        Some(p)
    }

    /// Value at time `t`.
    pub fn value(&self, t: f64) -> f64 {
        let (ts, vs) = (&self.times[..self.len], &self.values[..self.len]);
        if t <= ts[0] {
            return vs[0];
        }
        for k in 1..self.len {
            if t <= ts[k] {
                let s = (t - ts[k - 1]) / (ts[k] - ts[k - 1]);
                return vs[k - 1] + s * (vs[k] - vs[k - 1]);
            }
        }
        vs[self.len - 1]
    }

    /// The first knot time after `t`.
    pub fn next_knot(&self, t: f64) -> Option<f64> {
        self.times[..self.len].iter().copied().find(|&k| k > t)
    }
}

/// What the controller uses as its load term m in eq. (6) [kg].
// The profile is stored inline (no heap allocation in the control update).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoadLaw {
    /// A fixed value [kg].
    Constant(f64),
    /// The estimate m̂ of eq. (8), started at t_e with m̂(t_e) = `initial` and reference height
    /// `reference` = (y_ta + y_tb)(t_e) [m].
    Estimator {
        /// m̂(t_e) [kg].
        initial: f64,
        /// (p_ta + p_tb)(t_e)ᵀ [0 1]ᵀ [m].
        reference: f64,
    },
    /// Linear from `from` at `start` to `to` at `end`, constant outside [kg, s].
    Ramp {
        /// Start of the ramp [s].
        start: f64,
        /// End of the ramp [s].
        end: f64,
        /// Value up to `start` [kg].
        from: f64,
        /// Value from `end` on [kg].
        to: f64,
    },
    /// m = `from` + `rate` (t − `start`) from `start` on, up to `cap` (∞ for none) [kg, kg/s].
    Rate {
        /// Start of the ramp [s].
        start: f64,
        /// Value at `start` [kg].
        from: f64,
        /// Ramp rate μ_r [kg/s].
        rate: f64,
        /// Largest value [kg].
        cap: f64,
    },
    /// A piecewise-linear profile of time [kg].
    Profile(Profile),
}

impl LoadLaw {
    /// Times after `t` at which the law has a kink.
    fn next_kink(&self, t: f64) -> Option<f64> {
        match self {
            LoadLaw::Ramp { start, end, .. } => [*start, *end].into_iter().find(|&k| k > t),
            LoadLaw::Rate {
                start,
                from,
                rate,
                cap,
            } => {
                let reach = if *rate > 0.0 && cap.is_finite() {
                    start + (cap - from) / rate
                } else {
                    f64::INFINITY
                };
                [*start, reach]
                    .into_iter()
                    .find(|&k| k > t && k.is_finite())
            }
            LoadLaw::Profile(p) => p.next_knot(t),
            _ => None,
        }
    }
}

/// How the controller sets its grip force f_d [N].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripLaw {
    /// A fixed value [N].
    Constant(f64),
    /// f_d = `slope` · m + `offset`, m the current load term (Algorithms 1 and 2:
    /// f_d = ε m̂ + f_end, f_d = ε_r m_r + f_init) [m/s², N].
    AffineInLoad {
        /// ε [m/s²].
        slope: f64,
        /// Offset [N].
        offset: f64,
    },
    /// Linear from `from` at `start` to `to` at `end`, constant outside [N, s].
    Ramp {
        /// Start of the ramp [s].
        start: f64,
        /// End of the ramp [s].
        end: f64,
        /// Value up to `start` [N].
        from: f64,
        /// Value from `end` on [N].
        to: f64,
    },
}

fn ramp(t: f64, start: f64, end: f64, from: f64, to: f64) -> f64 {
    if t <= start {
        from
    } else if t >= end {
        to
    } else {
        from + (to - from) * (t - start) / (end - start)
    }
}

/// What the hand is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HandMode {
    /// Not acting: zero torques (a hand that has not reached the object yet).
    Idle,
    /// The grasp law (6).
    Grasp,
    /// Opening: each fingertip driven by a task-space spring and damper to a target
    /// `opening.distance` farther from the other tip (reachable by the hand's own inverse
    /// kinematics), its orientation held; gravity compensated, joint damping kept.
    Open {
        /// Tip-centre targets of fingers a and b [m].
        targets: [Vector2<f64>; 2],
        /// Fingertip orientations to hold [rad].
        orientations: [f64; 2],
    },
}

/// Opening parameters: how far and how stiffly the fingers are driven away from the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpeningGains {
    /// Distance each fingertip is driven outward, along the line between the two tips [m].
    pub distance: f64,
    /// Task-space stiffness towards the tip target [N/m].
    pub stiffness: f64,
    /// Task-space damping [N·s/m].
    pub damping: f64,
    /// Stiffness holding the fingertip orientation [N·m/rad].
    pub orientation_stiffness: f64,
}

impl Default for OpeningGains {
    fn default() -> Self {
        OpeningGains {
            distance: 0.01,
            stiffness: 100.0,
            damping: 1.0,
            orientation_stiffness: 0.1,
        }
    }
}

/// Joint angles and rates of a hand's two fingers: what its encoders measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandMeasurement {
    /// Time t [s].
    pub time: f64,
    /// Joint angles of fingers a and b [rad].
    pub angles: [Vector3<f64>; 2],
    /// Joint rates of fingers a and b [rad/s].
    pub rates: [Vector3<f64>; 2],
}

/// The grasp controller of one hand (eqs. 6–8) with its set-point laws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspController {
    /// The hand's model of its own fingers a and b.
    pub fingers: [Finger; 2],
    /// Gravitational acceleration the hand assumes [m/s²].
    pub gravity: f64,
    /// Gains k_v, γ_i, γ_M.
    pub gains: GraspGains,
    /// Opening parameters.
    pub opening: OpeningGains,
    /// How f_d is set.
    pub grip: GripLaw,
    /// The load term m of eq. (6).
    pub load: LoadLaw,
    /// Fingertip orientations φ_i(t_c) at the instant the hand took hold (eq. 7) [rad].
    pub tangential_reference: [f64; 2],
    /// Current mode.
    pub mode: HandMode,
    /// The motors: torque limits and lag.
    pub actuation: Actuation,
    /// While the hand is sampled: what it holds since its last control instant (None: it reads
    /// the plant at every instant, the continuous controller).
    pub held: Option<Held>,
}

/// Everything the controller derives from one measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Joint torques of fingers a and b [N·m].
    pub torques: [Vector3<f64>; 2],
    /// Grip force f_d in effect [N].
    pub grip_force: f64,
    /// Load term m in effect [kg].
    pub load: f64,
    /// Mass estimate m̂ of eq. (8), when the estimator runs [kg].
    pub mass_estimate: Option<f64>,
    /// Tangential-force estimates N̂_a, N̂_b of eq. (7) [N].
    pub tangential_estimates: [f64; 2],
    /// Tip centres p_ta, p_tb from the hand's own kinematics [m].
    pub tips: [Vector2<f64>; 2],
    /// Tip-centre velocities [m/s].
    pub tip_velocities: [Vector2<f64>; 2],
}

impl ControlOutput {
    /// An output with every field zero (no torques, no estimate), to be written by
    /// [`GraspController::update_from_into`].
    pub fn zeroed() -> Self {
        ControlOutput {
            torques: [Vector3::zeros(); 2],
            grip_force: 0.0,
            load: 0.0,
            mass_estimate: None,
            tangential_estimates: [0.0; 2],
            tips: [Vector2::zeros(); 2],
            tip_velocities: [Vector2::zeros(); 2],
        }
    }
}

impl GraspController {
    /// A controller for fingers (a, b) with the given gains, idle until told to take hold.
    pub fn new(fingers: [Finger; 2], gravity: f64, gains: GraspGains) -> Self {
        GraspController {
            fingers,
            gravity,
            gains,
            opening: OpeningGains::default(),
            grip: GripLaw::Constant(0.0),
            load: LoadLaw::Constant(0.0),
            tangential_reference: [0.0; 2],
            mode: HandMode::Idle,
            actuation: Actuation::default(),
            held: None,
        }
    }

    /// Sum of the tip heights (p_ta + p_tb)ᵀ [0 1]ᵀ [m].
    pub fn tip_height_sum(&self, angles: &[Vector3<f64>; 2]) -> f64 {
        self.fingers[0].tip_position(&angles[0]).y + self.fingers[1].tip_position(&angles[1]).y
    }

    /// Takes hold at the measured configuration: the references φ_i(t_c) of eq. (7) are set to
    /// the current fingertip orientations, and the grasp law is switched on.
    pub fn take_hold(&mut self, m: &HandMeasurement) {
        self.tangential_reference = m.angles.map(|q| Finger::orientation(&q));
        self.mode = HandMode::Grasp;
    }

    /// Starts (or restarts) the estimator (8) now with m̂(t_e) = `initial` [kg].
    pub fn start_estimator(&mut self, m: &HandMeasurement, initial: f64) {
        self.load = LoadLaw::Estimator {
            initial,
            reference: self.tip_height_sum(&m.angles),
        };
    }

    /// Holds the estimator: the load term stays at the current estimate (or load) from now on.
    pub fn hold_load(&mut self, m: &HandMeasurement) {
        self.load = LoadLaw::Constant(self.load_value(m.time, &m.angles));
    }

    /// Replaces the load term by a given value from now on [kg].
    pub fn set_load(&mut self, load: f64) {
        self.load = LoadLaw::Constant(load);
    }

    /// Opens the hand: each fingertip is driven `opening.distance` farther from the other tip,
    /// its orientation kept (the distance is halved until the hand's inverse kinematics reaches
    /// the target; at worst the tip holds where it is).
    pub fn open(&mut self, m: &HandMeasurement) {
        let tips = [0, 1].map(|k| self.fingers[k].tip_position(&m.angles[k]));
        let orientations = m.angles.map(|q| Finger::orientation(&q));
        let d = tips[0] - tips[1];
        let away = if d.norm() > 0.0 {
            d / d.norm()
        } else {
            Vector2::new(-1.0, 0.0)
        };
        let targets = [0, 1].map(|k| {
            let outward = if k == 0 { away } else { -away };
            let elbow = if m.angles[k][1] >= 0.0 {
                crate::model::Elbow::Positive
            } else {
                crate::model::Elbow::Negative
            };
            let mut s = self.opening.distance;
            for _ in 0..8 {
                let target = tips[k] + outward * s;
                if self.fingers[k]
                    .inverse_kinematics(target, orientations[k], elbow)
                    .is_ok()
                {
                    return target;
                }
                s *= 0.5;
            }
            tips[k]
        });
        self.mode = HandMode::Open {
            targets,
            orientations,
        };
    }

    /// The load term m at a measurement [kg].
    pub fn load_value(&self, t: f64, angles: &[Vector3<f64>; 2]) -> f64 {
        self.load_at(t, || self.tip_height_sum(angles))
    }

    /// The load term at time `t`, with the tip height sum computed only if the estimator needs it.
    fn load_at(&self, t: f64, height_sum: impl FnOnce() -> f64) -> f64 {
        match &self.load {
            LoadLaw::Constant(m) => *m,
            LoadLaw::Estimator { initial, reference } => {
                initial
                    - self.gravity / (2.0 * self.gains.estimator_gain) * (height_sum() - reference)
            }
            LoadLaw::Ramp {
                start,
                end,
                from,
                to,
            } => ramp(t, *start, *end, *from, *to),
            LoadLaw::Rate {
                start,
                from,
                rate,
                cap,
            } => {
                if t <= *start {
                    *from
                } else {
                    (from + rate * (t - start)).min(*cap)
                }
            }
            LoadLaw::Profile(p) => p.value(t),
        }
    }

    /// The grip force f_d for load term `load` at time `t` [N].
    pub fn grip_value(&self, t: f64, load: f64) -> f64 {
        match self.grip {
            GripLaw::Constant(f) => f,
            GripLaw::AffineInLoad { slope, offset } => slope * load + offset,
            GripLaw::Ramp {
                start,
                end,
                from,
                to,
            } => ramp(t, start, end, from, to),
        }
    }

    /// The mass estimate m̂ of eq. (8), while the estimator runs [kg].
    /// (None too while the hand is open or idle: it holds nothing to estimate.)
    pub fn mass_estimate(&self, angles: &[Vector3<f64>; 2]) -> Option<f64> {
        match (&self.load, &self.mode) {
            (LoadLaw::Estimator { .. }, HandMode::Grasp) => Some(self.load_value(0.0, angles)),
            _ => None,
        }
    }

    /// Next instant after `t` at which a set-point law has a kink (the integrator steps onto it).
    pub fn next_kink(&self, t: f64) -> Option<f64> {
        let g = match self.grip {
            GripLaw::Ramp { start, end, .. } => [start, end].into_iter().find(|&k| k > t),
            _ => None,
        };
        match (g, self.load.next_kink(t)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Power dissipated by the controller's damping: W = k_v Σ ‖q̇_i‖² of eq. (25), plus the
    /// task-space damping while opening [W].
    pub fn damping_power(&self, m: &HandMeasurement) -> f64 {
        let tip_velocities = match self.mode {
            HandMode::Open { .. } => {
                [0, 1].map(|k| self.fingers[k].tip_jacobian(&m.angles[k]) * m.rates[k])
            }
            _ => [Vector2::zeros(); 2],
        };
        self.damping_power_from(m, &tip_velocities)
    }

    /// [`damping_power`](Self::damping_power) from the fingertip velocities ṗ_t = J_v q̇ of this
    /// hand's finger models at `m` (those of its [`ControlOutput`]) [W].
    pub fn damping_power_from(
        &self,
        m: &HandMeasurement,
        tip_velocities: &[Vector2<f64>; 2],
    ) -> f64 {
        let joints = self.gains.damping * (m.rates[0].norm_squared() + m.rates[1].norm_squared());
        match self.mode {
            HandMode::Idle => 0.0,
            HandMode::Grasp => joints,
            HandMode::Open { .. } => {
                joints
                    + self.opening.damping
                        * (tip_velocities[0].norm_squared() + tip_velocities[1].norm_squared())
            }
        }
    }

    /// The control law at a measurement (a sampled hand: at the measurement it holds, its
    /// torques those its motors deliver at `m.time`).
    pub fn update(&self, m: &HandMeasurement) -> ControlOutput {
        if let Some(held) = &self.held {
            return self.held_output(held, m.time);
        }
        self.command(m)
    }

    /// The control law at `m` with the torques saturated (the command, whatever the hand
    /// holds).
    pub fn command(&self, m: &HandMeasurement) -> ControlOutput {
        let terms = |k: usize| {
            self.fingers[k].kinematics_and_gravity(&m.angles[k], &m.rates[k], self.gravity)
        };
        let (a, b) = (terms(0), terms(1));
        let mut out = ControlOutput::zeroed();
        self.law_into(m, [&a.0, &b.0], [&a.1, &b.1], &mut out);
        out
    }

    /// A sampled hand's output at time `t` [s]: the law at the held measurement, saturated; with
    /// a motor lag, the delivered torque u(t) = u_c + (u_k − u_c) e^{−(t − t_k)/τ_m}, the exact
    /// solution of τ_m u̇ = u_c − u from u(t_k) = u_k under the held command u_c.
    pub fn held_output(&self, held: &Held, t: f64) -> ControlOutput {
        let mut out = self.command(&held.measurement);
        if let Some(tau) = self.actuation.motor_time_constant {
            let decay = (-(t - held.measurement.time).max(0.0) / tau).exp();
            for k in 0..2 {
                out.torques[k] += (held.delivered[k] - out.torques[k]) * decay;
            }
        }
        out
    }

    /// The control law from the kinematics and gravity torques of the measured configuration,
    /// computed with this hand's own finger models (the first thing [`update`](Self::update)
    /// does): for callers that have them already.
    pub fn update_from(
        &self,
        m: &HandMeasurement,
        kin: [&FingerKinematics; 2],
        gravity: [&Vector3<f64>; 2],
    ) -> ControlOutput {
        let mut out = ControlOutput::zeroed();
        self.update_from_into(m, kin, gravity, &mut out);
        out
    }

    /// [`update_from`](Self::update_from) written in place into `out` (no copy of the output).
    pub fn update_from_into(
        &self,
        m: &HandMeasurement,
        kin: [&FingerKinematics; 2],
        gravity: [&Vector3<f64>; 2],
        out: &mut ControlOutput,
    ) {
        match &self.held {
            Some(held) => *out = self.held_output(held, m.time),
            None => self.law_into(m, kin, gravity, out),
        }
    }

    /// The control law from the kinematics and gravity torques at `m`, saturated, written into
    /// `out`.
    #[inline]
    fn law_into(
        &self,
        m: &HandMeasurement,
        kin: [&FingerKinematics; 2],
        gravity: [&Vector3<f64>; 2],
        out: &mut ControlOutput,
    ) {
        let t = m.time;
        let tips = [kin[0].tip, kin[1].tip];
        let tip_velocities = [kin[0].tip_velocity, kin[1].tip_velocity];
        let r = self.fingers[0].tip_radius;
        let estimate = |k: usize| {
            r / self.gains.tangential_gain * (kin[k].orientation - self.tangential_reference[k])
        };
        let tangential_estimates = [estimate(0), estimate(1)];
        let load = self.load_at(t, || tips[0].y + tips[1].y);
        let grip_force = self.grip_value(t, load);
        let mass_estimate = match (&self.load, &self.mode) {
            (LoadLaw::Estimator { .. }, HandMode::Grasp) => Some(load),
            _ => None,
        };
        let mut torques = [Vector3::zeros(); 2];
        match self.mode {
            HandMode::Idle => {}
            HandMode::Grasp => {
                let span = tips[1] - tips[0];
                for k in 0..2 {
                    let sign = if k == 0 { 1.0 } else { -1.0 };
                    let jt = kin[k].jacobian.transpose();
                    let gravity = gravity[k];
                    let force = span * (sign * grip_force / (2.0 * r))
                        + Vector2::new(0.0, 0.5 * load * self.gravity);
                    torques[k] = gravity - m.rates[k] * self.gains.damping + jt * force
                        - Vector3::repeat(r * tangential_estimates[k]);
                }
            }
            HandMode::Open {
                targets,
                orientations,
            } => {
                let o = &self.opening;
                for k in 0..2 {
                    let jt = kin[k].jacobian.transpose();
                    let force =
                        (targets[k] - tips[k]) * o.stiffness - tip_velocities[k] * o.damping;
                    let turn = -o.orientation_stiffness * (kin[k].orientation - orientations[k]);
                    torques[k] = gravity[k] - m.rates[k] * self.gains.damping
                        + jt * force
                        + Vector3::repeat(turn);
                }
            }
        }
        self.actuation.saturate(&mut torques);
        *out = ControlOutput {
            torques,
            grip_force,
            load,
            mass_estimate,
            tangential_estimates,
            tips,
            tip_velocities,
        };
    }
}
