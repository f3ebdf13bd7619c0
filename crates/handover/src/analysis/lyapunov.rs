//! The Lyapunov function V of eq. (24) and its balance along a run, dV/dt = −W − (friction
//! power) (eq. 25).

use crate::control::{GraspController, HandMode, LoadLaw};
use crate::dynamics;
use crate::model::{Hand, Model};
use crate::state::State;

/// The Lyapunov function (24), generalised to any set of hands with constant set points:
///
/// V = ½ ẋᵀ M_s ẋ + Σ_i γ_i N̂_i²/2 + Σ_hands (f_d / 4r) ‖p_ta − p_tb‖² + U_load + m_o g y_o,
///
/// with U_load = γ_M m̂²/2 for a hand whose estimator runs and −(m g / 2)(y_ta + y_tb) for a
/// constant load term m. With one estimating hand this equals the paper's (24) up to a constant
/// (γ_M (m_o − m̂)²/2 + m_o g Δy differs from γ_M m̂²/2 + m_o g y_o by a constant along (8)).
/// An opening hand contributes its task-space springs; an idle hand's fingers their gravity.
/// Along a constant-parameter phase dV/dt = −W − (friction power) (eq. 25).
pub fn lyapunov(model: &Model, state: &State, hands: &[GraspController; 2]) -> f64 {
    let mut v = dynamics::kinetic_energy(model, state)
        + model.object.mass * model.gravity * state.object_position().y;
    for which in Hand::ALL {
        let hand = &hands[which.index()];
        let m = state.hand_measurement(which);
        let fingers = which.fingers();
        let tips = [0, 1].map(|k| hand.fingers[k].tip_position(&m.angles[k]));
        match hand.mode {
            HandMode::Idle => {
                for i in fingers {
                    if !state.locked[i] {
                        v += model.fingers[i]
                            .potential_energy(&state.joint_angles(i), model.gravity);
                    }
                }
            }
            HandMode::Grasp => {
                let out = hand.update(&m);
                let r = hand.fingers[0].tip_radius;
                for n in out.tangential_estimates {
                    v += 0.5 * hand.gains.tangential_gain * n * n;
                }
                v += out.grip_force / (4.0 * r) * (tips[0] - tips[1]).norm_squared();
                v += match hand.load {
                    LoadLaw::Estimator { .. } => {
                        0.5 * hand.gains.estimator_gain * out.load * out.load
                    }
                    _ => -0.5 * out.load * model.gravity * (tips[0].y + tips[1].y),
                };
            }
            HandMode::Open {
                targets,
                orientations,
            } => {
                let o = &hand.opening;
                for k in 0..2 {
                    v += 0.5 * o.stiffness * (targets[k] - tips[k]).norm_squared();
                    let phi = crate::model::Finger::orientation(&m.angles[k]);
                    v += 0.5 * o.orientation_stiffness * (phi - orientations[k]).powi(2);
                }
            }
        }
    }
    v
}
