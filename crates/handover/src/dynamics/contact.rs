//! Contact geometry: the contact frame, gap and contact coordinate Y_i, and the normal and
//! rolling constraint rows D and A of paper eqs. (1)–(3) with their velocity-product terms.
//!
//! Both constraints are holonomic in the plane, and the rows are the gradients of
//!
//! - the contact function Φ_D,i = n_ciᵀ(p_ti − p_o) + l/2 + r (= −gap, zero in contact), and
//! - the rolling function Φ_A,i = t_ciᵀ(p_ti − p_o) + r(φ_i − θ_o), constant (C_i) while rolling,
//!
//! with respect to x. With p̂ = [b −a]ᵀ for p = [a b]ᵀ this gives exactly the paper's
//! D_ii = n_ciᵀ J_vi, D_i5 = [−n_ciᵀ, n_ciᵀ p̂_oci], A_ii = t_ciᵀ J_vi + r J_ωi,
//! A_i5 = [−t_ciᵀ, t_ciᵀ p̂_oci] (docs/model.md, "The paper's misprints": the paper's prose calls p̂ᵀk the cross product
//! p × k, which is its negative; the sign here follows from differentiating Φ, and the tests
//! check it against finite differences).
//!
//! A ẋ is the velocity of the fingertip's material point at the contact relative to the
//! object's, along t_ci: the slip velocity. D ẋ = −ġ_i is the approach velocity.

use crate::model::{face_of, FingerKinematics, Model};
use nalgebra::{Vector2, Vector3};

/// One constraint row (or force column) split into its finger and object parts; its entries for
/// the other fingers are zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// Entries multiplying q̇_i of the contact's own finger.
    pub finger: Vector3<f64>,
    /// Entries multiplying [ṗ_o; θ̇_o].
    pub object: Vector3<f64>,
}

impl Row {
    /// The row scaled by `s`.
    pub fn scaled(&self, s: f64) -> Row {
        Row {
            finger: self.finger * s,
            object: self.object * s,
        }
    }

    /// Sum of two rows of the same contact.
    pub fn plus(&self, other: &Row) -> Row {
        Row {
            finger: self.finger + other.finger,
            object: self.object + other.object,
        }
    }

    /// The row times a velocity (q̇_i, [ṗ_o; θ̇_o]).
    pub fn dot(&self, finger: &Vector3<f64>, object: &Vector3<f64>) -> f64 {
        self.finger.dot(finger) + self.object.dot(object)
    }
}

/// Contact quantities of one finger with its face.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactFrame {
    /// Inward normal n_ci in {P}.
    pub normal: Vector2<f64>,
    /// Tangent t_ci = R(π/2) n_ci in {P}.
    pub tangent: Vector2<f64>,
    /// Contact point in the object frame, ^o p_oci = [X_i, Y_i] [m].
    pub point_in_object: Vector2<f64>,
    /// Contact point p_ci = p_ti + r n_ci in {P} [m].
    pub point: Vector2<f64>,
    /// Gap g_i = −n_ciᵀ(p_ti − p_o) − (l/2 + r) [m]: zero in contact, positive apart.
    pub gap: f64,
    /// Rolling function Φ_A,i = t_ciᵀ(p_ti − p_o) + r(φ_i − θ_o) [m].
    pub rolling_coordinate: f64,
    /// Normal row [D_ii D_i5] (eq. 2), the gradient of −g_i.
    pub normal_row: Row,
    /// Rolling row [A_ii A_i5] (eq. 3), the gradient of Φ_A,i.
    pub tangent_row: Row,
    /// Velocity-product term of the normal row, Ḋ_i ẋ [m/s²].
    pub normal_bias: f64,
    /// Velocity-product term of the rolling row, Ȧ_i ẋ [m/s²].
    pub tangent_bias: f64,
    /// D_i ẋ = −ġ_i: positive while the fingertip approaches the face [m/s].
    pub approach_velocity: f64,
    /// A_i ẋ: slip velocity of the fingertip against the face along t_ci [m/s].
    pub slip_velocity: f64,
}

#[inline]
fn rot((s, c): (f64, f64), v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Contact frame of finger `i`, given its kinematics and the object's pose and twist.
///
/// `object_pose` and `object_twist` are [x_o, y_o, θ_o] and their rates.
pub fn contact_frame(
    model: &Model,
    i: usize,
    kin: &FingerKinematics,
    qd: &Vector3<f64>,
    object_pose: &Vector3<f64>,
    object_twist: &Vector3<f64>,
) -> ContactFrame {
    contact_frame_with(
        model,
        i,
        kin,
        qd,
        object_pose,
        object_twist,
        object_pose.z.sin_cos(),
    )
}

/// [`contact_frame`] with (sin θ_o, cos θ_o) given.
#[inline]
pub(crate) fn contact_frame_with(
    model: &Model,
    i: usize,
    kin: &FingerKinematics,
    qd: &Vector3<f64>,
    object_pose: &Vector3<f64>,
    object_twist: &Vector3<f64>,
    sc: (f64, f64),
) -> ContactFrame {
    let r = model.fingers[i].tip_radius;
    let half = 0.5 * model.object.width;
    let theta = object_pose.z;
    let thetad = object_twist.z;
    let p_o = Vector2::new(object_pose.x, object_pose.y);
    let v_o = Vector2::new(object_twist.x, object_twist.y);
    let n = rot(sc, face_of(i).normal_in_object());
    let t = Vector2::new(-n.y, n.x);

    let rel = kin.tip - p_o; // p_ti − p_o
    let rel_v = kin.tip_velocity - v_o;
    let point = kin.tip + r * n;
    let p_oc = point - p_o;
    let point_in_object = rot((-sc.0, sc.1), p_oc);

    // p̂ = [b, −a] for p = [a, b]; n·p̂ = n × p = t·p and t·p̂ = −n·p.
    let p_hat = Vector2::new(p_oc.y, -p_oc.x);
    let n_jv = kin.jacobian.transpose() * n;
    let t_jv = kin.jacobian.transpose() * t;
    let normal_row = Row {
        finger: n_jv,
        object: Vector3::new(-n.x, -n.y, n.dot(&p_hat)),
    };
    let tangent_row = Row {
        finger: t_jv + Vector3::repeat(r),
        object: Vector3::new(-t.x, -t.y, t.dot(&p_hat)),
    };
    let normal_bias =
        n.dot(&kin.tip_bias) + 2.0 * thetad * t.dot(&rel_v) - thetad * thetad * n.dot(&rel);
    let tangent_bias =
        t.dot(&kin.tip_bias) - 2.0 * thetad * n.dot(&rel_v) - thetad * thetad * t.dot(&rel);
    ContactFrame {
        normal: n,
        tangent: t,
        point_in_object,
        point,
        gap: -n.dot(&rel) - (half + r),
        rolling_coordinate: t.dot(&rel) + r * (kin.orientation - theta),
        normal_row,
        tangent_row,
        normal_bias,
        tangent_bias,
        approach_velocity: normal_row.dot(qd, object_twist),
        slip_velocity: tangent_row.dot(qd, object_twist),
    }
}

/// Distance from finger `i`'s tip surface to the object's rectangular outline: positive apart,
/// negative overlapping; in front of the face (|Y| ≤ h_o/2, tip outside) it is the gap g_i [m].
pub fn clearance(model: &Model, i: usize, c: &ContactFrame) -> f64 {
    let r = model.fingers[i].tip_radius;
    let half_width = 0.5 * model.object.width;
    let half_height = 0.5 * model.object.height;
    // Tip centre in the object frame: the contact point minus r along the inward normal.
    let x = c.point_in_object.x - r * crate::model::face_of(i).normal_in_object().x;
    let y = c.point_in_object.y;
    let dx = x.abs() - half_width;
    let dy = y.abs() - half_height;
    let distance = if dx > 0.0 || dy > 0.0 {
        dx.max(0.0).hypot(dy.max(0.0))
    } else {
        dx.max(dy)
    };
    distance - r
}
