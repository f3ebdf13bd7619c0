//! Constrained dynamics: contact geometry and rows (eqs. 1–3), the exact solve of eq. (5), and
//! the projection that keeps the state on its constraints.

pub mod contact;
mod lanes;
pub mod solve;

pub use contact::{
    clearance, contact_frame, contact_frame_on, feature_margin, next_feature, ContactFrame, Row,
};
pub(crate) use solve::free_acceleration;
pub use solve::{
    constraint_violation, evaluate, evaluate_into, kinematics_stage, kinematics_stage_into,
    kinetic_energy, potential_energy, project, project_position, project_velocity, solve_into,
    state_frames_into, state_kinematics_into, state_stage, DynamicsError, Evaluation, Frames,
    SLOTS,
};
