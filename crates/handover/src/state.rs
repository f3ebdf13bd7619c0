//! The dynamic state (MuJoCo's `mjData` minus the derived quantities): time, generalised
//! coordinates and velocities, and the discrete contact state.
//!
//! Layout of x ∈ R¹⁵ (and of ẋ): `[q_1 (0..3), q_2 (3..6), q_3 (6..9), q_4 (9..12), x_o (12),
//! y_o (13), θ_o (14)]`; joint angles in rad, object position in m, θ_o in rad.

use crate::model::{Feature, Hand, FINGERS, OBJECT};
use nalgebra::{SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Generalised coordinates or velocities x, ẋ ∈ R¹⁵.
pub type Coordinates = SVector<f64, { crate::model::DOF }>;

/// Direction of slip along the contact tangent t_ci: the sign of the slip velocity A_i ẋ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SlipDirection {
    /// The fingertip's contact point moves along +t_ci relative to the object's.
    Positive,
    /// Along −t_ci.
    Negative,
}

impl SlipDirection {
    /// +1 or −1.
    pub fn sign(self) -> f64 {
        match self {
            SlipDirection::Positive => 1.0,
            SlipDirection::Negative => -1.0,
        }
    }

    /// The direction of the sign of `v` (positive for v ≥ 0).
    pub fn of(v: f64) -> Self {
        if v >= 0.0 {
            SlipDirection::Positive
        } else {
            SlipDirection::Negative
        }
    }

    /// The other direction.
    pub fn reversed(self) -> Self {
        match self {
            SlipDirection::Positive => SlipDirection::Negative,
            SlipDirection::Negative => SlipDirection::Positive,
        }
    }
}

/// The mode of one contact (docs/model.md, "Contact modes").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactMode {
    /// Normal and rolling constraints active (paper eq. 1).
    Rolling,
    /// Normal constraint active; kinetic Coulomb force opposing slip in the given direction.
    Sliding(SlipDirection),
    /// No constraint rows: the fingertip is apart from its face.
    Separated,
}

impl ContactMode {
    /// Whether the normal row is active.
    pub fn touching(self) -> bool {
        !matches!(self, ContactMode::Separated)
    }

    /// Short lower-case name, as in event logs.
    pub fn name(self) -> &'static str {
        match self {
            ContactMode::Rolling => "rolling",
            ContactMode::Sliding(SlipDirection::Positive) => "sliding+",
            ContactMode::Sliding(SlipDirection::Negative) => "sliding-",
            ContactMode::Separated => "separated",
        }
    }
}

/// The plant's dynamic state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Time t [s].
    pub time: f64,
    /// Generalised coordinates x [rad, m].
    pub position: Coordinates,
    /// Generalised velocities ẋ [rad/s, m/s].
    pub velocity: Coordinates,
    /// Mode of each finger's contact.
    pub modes: [ContactMode; FINGERS],
    /// The edge or vertex each touching contact is on (docs/model.md, "Object shapes"); a
    /// separated contact's frame is taken at the feature nearest its tip instead.
    pub features: [Feature; FINGERS],
    /// Rolling constant C_i = t_ciᵀ(p_ti − p_o) + r(φ_i − θ_o) fixed when the rolling contact
    /// was made [m] (position-level form of eq. 3).
    pub rolling_reference: [f64; FINGERS],
    /// Fingers held still and out of the dynamics (a receiver before its contact at t_0).
    pub locked: [bool; FINGERS],
}

impl State {
    /// Joint angles q_i of finger `i` [rad].
    pub fn joint_angles(&self, i: usize) -> Vector3<f64> {
        self.position.fixed_rows::<3>(3 * i).into_owned()
    }

    /// Joint rates q̇_i of finger `i` [rad/s].
    pub fn joint_rates(&self, i: usize) -> Vector3<f64> {
        self.velocity.fixed_rows::<3>(3 * i).into_owned()
    }

    /// Sets the joint angles of finger `i`.
    pub fn set_joint_angles(&mut self, i: usize, q: &Vector3<f64>) {
        self.position.fixed_rows_mut::<3>(3 * i).copy_from(q);
    }

    /// Sets the joint rates of finger `i`.
    pub fn set_joint_rates(&mut self, i: usize, qd: &Vector3<f64>) {
        self.velocity.fixed_rows_mut::<3>(3 * i).copy_from(qd);
    }

    /// What `hand` measures: its joint angles and rates, and time.
    pub fn hand_measurement(&self, hand: Hand) -> crate::control::HandMeasurement {
        let [a, b] = hand.fingers();
        crate::control::HandMeasurement {
            time: self.time,
            angles: [self.joint_angles(a), self.joint_angles(b)],
            rates: [self.joint_rates(a), self.joint_rates(b)],
        }
    }

    /// Object centre of mass p_o [m].
    pub fn object_position(&self) -> Vector2<f64> {
        Vector2::new(self.position[OBJECT], self.position[OBJECT + 1])
    }

    /// Object orientation θ_o [rad].
    pub fn object_angle(&self) -> f64 {
        self.position[OBJECT + 2]
    }

    /// Object velocity ṗ_o [m/s].
    pub fn object_velocity(&self) -> Vector2<f64> {
        Vector2::new(self.velocity[OBJECT], self.velocity[OBJECT + 1])
    }

    /// Object angular velocity θ̇_o [rad/s].
    pub fn object_angular_velocity(&self) -> f64 {
        self.velocity[OBJECT + 2]
    }

    /// Largest joint rate of an unlocked finger or object speed [rad/s, m/s].
    pub fn max_speed(&self) -> f64 {
        let mut v: f64 = self
            .object_velocity()
            .amax()
            .max(self.object_angular_velocity().abs());
        for i in 0..FINGERS {
            if !self.locked[i] {
                v = v.max(self.joint_rates(i).amax());
            }
        }
        v
    }

    /// Sets the object pose (p_o, θ_o).
    pub fn set_object_pose(&mut self, p: Vector2<f64>, theta: f64) {
        self.position[OBJECT] = p.x;
        self.position[OBJECT + 1] = p.y;
        self.position[OBJECT + 2] = theta;
    }
}
