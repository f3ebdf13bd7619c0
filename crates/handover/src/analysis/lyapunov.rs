//! The Lyapunov function V of eq. (24) and its balance along a run, dV/dt = −W − (friction
//! power) (eq. 25).

use crate::control::{ControlOutput, GraspController, HandMode, LoadLaw};
use crate::dynamics;
use crate::model::{Hand, Model, FINGERS};
use crate::sim::Sample;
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
    let outputs = [
        hands[0].update(&state.hand_measurement(Hand::Giver)),
        hands[1].update(&state.hand_measurement(Hand::Receiver)),
    ];
    lyapunov_terms(
        model,
        state,
        hands,
        dynamics::kinetic_energy(model, state),
        &outputs,
    )
}

/// [`lyapunov`] at a recorded instant, from what the simulation evaluated there: the kinetic
/// energy from the evaluation's mass matrices and the set points, estimates and fingertips from
/// the controllers' outputs (no kinematics, mass matrix or controller computed again).
pub fn lyapunov_at(sample: &Sample) -> f64 {
    let state = sample.state;
    let e = sample.evaluation;
    let mut kinetic = 0.0;
    for i in 0..FINGERS {
        let qd = state.joint_rates(i);
        kinetic += 0.5 * qd.dot(&(e.finger_dynamics[i].mass * qd));
    }
    let o = &sample.model.object;
    kinetic += 0.5 * o.mass * state.object_velocity().norm_squared()
        + 0.5 * o.inertia * state.object_angular_velocity().powi(2);
    lyapunov_terms(sample.model, state, sample.hands, kinetic, sample.control)
}

/// V from the kinetic energy and the two hands' controller outputs at `state`.
fn lyapunov_terms(
    model: &Model,
    state: &State,
    hands: &[GraspController; 2],
    kinetic: f64,
    outputs: &[ControlOutput; 2],
) -> f64 {
    let mut v = kinetic + model.object.mass * model.gravity * state.object_position().y;
    for which in Hand::ALL {
        let hand = &hands[which.index()];
        let out = &outputs[which.index()];
        let fingers = which.fingers();
        let tips = out.tips;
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
                    let phi = crate::model::Finger::orientation(&state.joint_angles(fingers[k]));
                    v += 0.5 * o.orientation_stiffness * (phi - orientations[k]).powi(2);
                }
            }
        }
    }
    v
}
