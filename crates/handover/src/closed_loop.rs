//! The closed-loop vector field: both hands' controllers read their measurements and return
//! torques, then the constrained dynamics (eq. 5) give ẍ and the contact forces. This is the one
//! function the simulation integrates; the analysis, the benchmarks and the tests call it too.
//!
//! The integrated vector is y = [x, ẋ, ∫u·q̇ dt, ∫friction power dt, ∫W dt] ∈ R³³: the
//! generalised coordinates and velocities and three energy quadratures (the actuators' work, the
//! energy sliding dissipates, and the damping dissipation W of eq. 25).

use crate::control::{ControlOutput, GraspController};
use crate::dynamics::{self, DynamicsError, Evaluation, Frames};
use crate::model::{Hand, Model, DOF, FINGERS};
use crate::state::{Coordinates, State};
use nalgebra::{SVector, Vector3};

/// Dimension of the integrated vector: x, ẋ and three energy quadratures.
pub const N: usize = 2 * DOF + 3;
/// Index of ∫ Σ u_i·q̇_i dt in the integrated vector.
pub const WORK: usize = 2 * DOF;
/// Index of ∫ friction power dt.
pub const FRICTION: usize = 2 * DOF + 1;
/// Index of ∫ W dt (eq. 25).
pub const DAMPING: usize = 2 * DOF + 2;

/// The integrated vector y = [x, ẋ, ∫u·q̇ dt, ∫friction power dt, ∫W dt].
pub type Vector = SVector<f64, N>;

/// Everything one evaluation of the closed loop derives at a state: the dynamics (forces,
/// contact frames, kinematics), both controllers' outputs, the torques by finger and the damping
/// power. Reused across evaluations as a workspace (a locked finger's kinematics are computed
/// once).
#[derive(Debug, Clone, Copy)]
pub struct ClosedLoop {
    /// The constrained dynamics at the state.
    pub evaluation: Evaluation,
    /// The two hands' controller outputs (giver, receiver).
    pub control: [ControlOutput; 2],
    /// Joint torques u_i by finger [N·m].
    pub torques: [Vector3<f64>; FINGERS],
    /// Σ_hands k_v ‖q̇‖²: the damping dissipation W of eq. (25) [W].
    pub damping_power: f64,
    /// Per hand: whether its finger models and gravity are the plant's (found once: neither
    /// changes during a run).
    shares_kinematics: [Option<bool>; 2],
}

impl ClosedLoop {
    /// An empty workspace.
    pub fn zeroed() -> Self {
        ClosedLoop {
            evaluation: Evaluation::zeroed(),
            control: [ControlOutput::zeroed(); 2],
            torques: [Vector3::zeros(); FINGERS],
            damping_power: 0.0,
            shares_kinematics: [None; 2],
        }
    }

    /// Forgets whether `hand`'s finger models and gravity are the plant's, to be found again at
    /// the next evaluation (its controller was replaced).
    pub(crate) fn forget_kinematics_sharing(&mut self, hand: Hand) {
        self.shares_kinematics[hand.index()] = None;
    }

    /// The closed loop evaluated at `state`.
    pub fn at(
        model: &Model,
        hands: &[GraspController; 2],
        state: &State,
    ) -> Result<Self, DynamicsError> {
        let mut s = ClosedLoop::zeroed();
        s.evaluate(model, hands, state)?;
        Ok(s)
    }

    /// Kinematics, controllers, then the constrained dynamics, written into `self`. A controller
    /// whose finger models and gravity are the plant's gets the plant's kinematics of its
    /// fingers (the same function of the same measured angles and rates, so bit for bit what it
    /// would compute).
    pub fn evaluate(
        &mut self,
        model: &Model,
        hands: &[GraspController; 2],
        state: &State,
    ) -> Result<(), DynamicsError> {
        self.evaluate_frames(model, hands, state, Frames::All)
    }

    /// [`evaluate`](Self::evaluate) with the contact frames of `frames` only.
    pub fn evaluate_frames(
        &mut self,
        model: &Model,
        hands: &[GraspController; 2],
        state: &State,
        frames: Frames,
    ) -> Result<(), DynamicsError> {
        dynamics::state_frames_into(model, state, frames, &mut self.evaluation);
        let m = [
            state.hand_measurement(Hand::Giver),
            state.hand_measurement(Hand::Receiver),
        ];
        for (h, hand) in Hand::ALL.into_iter().enumerate() {
            let [a, b] = hand.fingers();
            let controller = &hands[h];
            if self.shares_kinematics[h].is_none() {
                self.shares_kinematics[h] = Some(
                    controller.fingers == [model.fingers[a], model.fingers[b]]
                        && controller.gravity == model.gravity,
                );
            }
            if self.shares_kinematics[h] == Some(true) {
                let e = &self.evaluation;
                controller.update_from_into(
                    &m[h],
                    [&e.kinematics[a], &e.kinematics[b]],
                    [&e.finger_dynamics[a].gravity, &e.finger_dynamics[b].gravity],
                    &mut self.control[h],
                );
            } else {
                self.control[h] = controller.update(&m[h]);
            }
        }
        self.torques = [
            self.control[0].torques[0],
            self.control[0].torques[1],
            self.control[1].torques[0],
            self.control[1].torques[1],
        ];
        dynamics::solve_into(model, state, &self.torques, &mut self.evaluation)?;
        self.damping_power = hands[0].damping_power_from(&m[0], &self.control[0].tip_velocities)
            + hands[1].damping_power_from(&m[1], &self.control[1].tip_velocities);
        Ok(())
    }

    /// ẏ at `state` from this evaluation: [ẋ, ẍ, Σ u_i·q̇_i, friction power, W].
    #[inline]
    pub fn derivative(&self, state: &State) -> Vector {
        let mut dy = Vector::zeros();
        self.derivative_into(state, &mut dy);
        dy
    }

    /// [`derivative`](Self::derivative) written into `dy`.
    #[inline]
    pub fn derivative_into(&self, state: &State, dy: &mut Vector) {
        dy.fixed_rows_mut::<DOF>(0).copy_from(&state.velocity);
        dy.fixed_rows_mut::<DOF>(DOF)
            .copy_from(&self.evaluation.acceleration);
        let mut work = 0.0;
        for i in 0..FINGERS {
            if !state.locked[i] {
                work += self.torques[i].dot(&state.joint_rates(i));
            }
        }
        dy[WORK] = work;
        dy[FRICTION] = self.evaluation.friction_power;
        dy[DAMPING] = self.damping_power;
    }
}

/// The vector field ẏ = F(t, y) of the closed loop, with the discrete state (contact modes,
/// rolling constants, locked fingers) of `base`; the evaluation is written into `workspace`.
pub fn vector_field(
    model: &Model,
    hands: &[GraspController; 2],
    base: &State,
    t: f64,
    y: &Vector,
    workspace: &mut ClosedLoop,
) -> Result<Vector, DynamicsError> {
    let mut dy = Vector::zeros();
    vector_field_into(model, hands, base, t, y, Frames::All, workspace, &mut dy)?;
    Ok(dy)
}

/// [`vector_field`] writing ẏ into `dy`, with the contact frames of `frames` only in the
/// evaluation (an integrator's inner stages need the touching fingers' only).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn vector_field_into(
    model: &Model,
    hands: &[GraspController; 2],
    base: &State,
    t: f64,
    y: &Vector,
    frames: Frames,
    workspace: &mut ClosedLoop,
    dy: &mut Vector,
) -> Result<(), DynamicsError> {
    let s = state_at(base, t, y);
    workspace.evaluate_frames(model, hands, &s, frames)?;
    workspace.derivative_into(&s, dy);
    Ok(())
}

/// The integrated vector of `state` with the quadratures `quadrature`.
#[inline]
pub fn vector_of(state: &State, quadrature: &[f64; 3]) -> Vector {
    let mut y = Vector::zeros();
    y.fixed_rows_mut::<DOF>(0).copy_from(&state.position);
    y.fixed_rows_mut::<DOF>(DOF).copy_from(&state.velocity);
    y[WORK] = quadrature[0];
    y[FRICTION] = quadrature[1];
    y[DAMPING] = quadrature[2];
    y
}

/// `base` with time `t` and the coordinates and velocities of `y`.
#[inline]
pub fn state_at(base: &State, t: f64, y: &Vector) -> State {
    // Built field by field: the coordinates and velocities of `base` are not copied only to be
    // overwritten.
    State {
        time: t,
        position: Coordinates::from_fn(|k, _| y[k]),
        velocity: Coordinates::from_fn(|k, _| y[DOF + k]),
        modes: base.modes,
        features: base.features,
        rolling_reference: base.rolling_reference,
        locked: base.locked,
    }
}

/// The quadratures [∫u·q̇ dt, ∫friction power dt, ∫W dt] of `y` [J].
#[inline]
pub fn quadrature_of(y: &Vector) -> [f64; 3] {
    [y[WORK], y[FRICTION], y[DAMPING]]
}
