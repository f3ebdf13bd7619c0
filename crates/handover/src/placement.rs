//! Initial placement: joint angles that put each fingertip on its face (inverse kinematics).
//!
//! A finger is placed by the contact height Y_i on its face (object frame), its fingertip
//! orientation φ_i and the elbow choice; the tip centre is then
//! p_ti = p_o + R(θ_o) [∓(l/2 + r), Y_i]ᵀ (− on the left face, + on the right).

// The defaults below keep every digit of the values they were computed as.
#![allow(clippy::excessive_precision)]

use crate::model::{face_of, Elbow, Face, IkError, Model, FINGERS};
use crate::state::{ContactMode, State};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Where a finger touches its face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Contact height Y_i on the face, in the object frame [m].
    pub contact_height: f64,
    /// Fingertip orientation φ_i = q_i1 + q_i2 + q_i3 [rad].
    pub orientation: f64,
    /// Sign of the middle joint angle q_i2.
    pub elbow: Elbow,
}

/// Joint angles of the paper's Table II at t_0, in degrees (fingers 1 to 4).
pub const TABLE_II_JOINTS_DEG: [[f64; 3]; FINGERS] = [
    [150.725, -92.1141, -30.7137],
    [25.1163, 66.9701, 55.2918],
    [-131.626, 53.7521, 47.8739],
    [-35.8743, -52.597, -56.5287],
];

/// Object pose of the paper's Table II at t_0 as printed: x_o, y_o [m], θ_o [rad] (printed as
/// 0.0834 "degrees"; only radians put the four tip centres at l/2 + r from the centre line).
pub const TABLE_II_OBJECT: [f64; 3] = [0.0177, 0.0635, 0.0834];

/// Table II's object pose made consistent with its joint angles: the printed x_o, y_o moved
/// 29.3 µm along the object's x axis, the least-squares shift that puts the four tip centres of
/// Table II's joint angles at l/2 + r from the centre line (residual gaps ≤ 0.17 µm).
pub const DEFAULT_OBJECT_POSE: [f64; 3] =
    [1.772_921_298_983_007_7e-2, 6.350_244_202_786_946e-2, 0.0834];

/// The default placements: fingertip orientations and contact heights read off Table II's joint
/// angles at [`DEFAULT_OBJECT_POSE`]; inverse kinematics from them reproduces Table II's joint
/// angles within 3e-4°.
pub const TABLE_II_PLACEMENTS: [Placement; FINGERS] = [
    Placement {
        contact_height: -7.334_576_040_682_362_6e-3,
        orientation: 4.868_979_920_873_619_5e-1,
        elbow: Elbow::Negative,
    },
    Placement {
        contact_height: -7.454_209_648_363_531e-3,
        orientation: 2.572_234_835_662_706_9,
        elbow: Elbow::Positive,
    },
    Placement {
        contact_height: 8.964_297_817_957_064_5e-3,
        orientation: -5.235_987_755_982_991_5e-1,
        elbow: Elbow::Positive,
    },
    Placement {
        contact_height: 9.964_926_652_656_115_6e-3,
        orientation: -2.530_727_415_391_777_6,
        elbow: Elbow::Negative,
    },
];

/// Tip-centre position that puts finger `i` on its face at contact height `y`.
pub fn tip_on_face(model: &Model, i: usize, pose: &Vector3<f64>, y: f64) -> Vector2<f64> {
    let r = model.fingers[i].tip_radius;
    let x = match face_of(i) {
        Face::Left => -(0.5 * model.object.width + r),
        Face::Right => 0.5 * model.object.width + r,
    };
    let (s, c) = pose.z.sin_cos();
    Vector2::new(pose.x + c * x - s * y, pose.y + s * x + c * y)
}

/// Finger `i` cannot reach its placement.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("finger {finger} cannot reach contact height {contact_height} m on its face: {source}")]
pub struct PlacementError {
    /// The paper's finger number (1 to 4).
    pub finger: usize,
    /// The requested contact height [m].
    pub contact_height: f64,
    /// Why inverse kinematics failed.
    pub source: IkError,
}

/// Joint angles of finger `i` for `placement` on the object at `pose` = [x_o, y_o, θ_o].
pub fn place_finger(
    model: &Model,
    i: usize,
    pose: &Vector3<f64>,
    placement: &Placement,
) -> Result<Vector3<f64>, PlacementError> {
    let tip = tip_on_face(model, i, pose, placement.contact_height);
    model.fingers[i]
        .inverse_kinematics(tip, placement.orientation, placement.elbow)
        .map_err(|source| PlacementError {
            finger: i + 1,
            contact_height: placement.contact_height,
            source,
        })
}

/// Contact height and orientation of finger `i` at joint angles `q` relative to the object at
/// `pose`, and the gap of its tip to the face [m]: the inverse of [`place_finger`].
pub fn read_placement(
    model: &Model,
    i: usize,
    q: &Vector3<f64>,
    pose: &Vector3<f64>,
) -> (Placement, f64) {
    let finger = &model.fingers[i];
    let tip = finger.tip_position(q);
    let (s, c) = pose.z.sin_cos();
    let d = tip - Vector2::new(pose.x, pose.y);
    let local = Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y);
    let gap = match face_of(i) {
        Face::Left => -local.x - (0.5 * model.object.width + finger.tip_radius),
        Face::Right => local.x - (0.5 * model.object.width + finger.tip_radius),
    };
    let placement = Placement {
        contact_height: local.y,
        orientation: q.sum(),
        elbow: if q[1] >= 0.0 {
            Elbow::Positive
        } else {
            Elbow::Negative
        },
    };
    (placement, gap)
}

/// A state at rest with the given fingers placed on the object at `pose` in rolling contact,
/// the others locked where `parked` puts them.
pub fn placed_state(
    model: &Model,
    pose: &Vector3<f64>,
    placements: &[Option<Placement>; FINGERS],
    parked: &[Vector3<f64>; FINGERS],
) -> Result<State, PlacementError> {
    let mut state = State {
        time: 0.0,
        position: Default::default(),
        velocity: Default::default(),
        modes: [ContactMode::Separated; FINGERS],
        rolling_reference: [0.0; FINGERS],
        locked: [false; FINGERS],
    };
    state.set_object_pose(Vector2::new(pose.x, pose.y), pose.z);
    for i in 0..FINGERS {
        match &placements[i] {
            Some(p) => {
                let q = place_finger(model, i, pose, p)?;
                state.set_joint_angles(i, &q);
                state.modes[i] = ContactMode::Rolling;
            }
            None => {
                state.set_joint_angles(i, &parked[i]);
                state.locked[i] = true;
            }
        }
    }
    engage_rolling_references(model, &mut state);
    Ok(state)
}

/// How far an explicitly given fingertip centre may be from l/2 + r off the object's centre
/// line [m] (Table II's joint angles at [`DEFAULT_OBJECT_POSE`] are 0.17 µm off; at the printed
/// pose, 29 µm).
pub const EXPLICIT_TOLERANCE: f64 = 1e-6;

/// Checks explicit joint angles `q` of finger `i` against the object at `pose`: the tip centre
/// must be within [`EXPLICIT_TOLERANCE`] of l/2 + r from the centre line, its contact point on
/// the face. Returns a description of what is wrong.
pub fn check_explicit(
    model: &Model,
    i: usize,
    q: &Vector3<f64>,
    pose: &Vector3<f64>,
) -> Result<(), String> {
    let (p, gap) = read_placement(model, i, q, pose);
    if gap.is_nan() || gap.abs() > EXPLICIT_TOLERANCE {
        return Err(format!(
            "joint angles that put finger {}'s tip centre at l/2 + r from the object's centre line \
             (within {EXPLICIT_TOLERANCE:e} m; these leave it {:.3e} m {})",
            i + 1,
            gap.abs(),
            if gap > 0.0 { "off the face" } else { "inside the face" }
        ));
    }
    if p.contact_height.is_nan() || p.contact_height.abs() > 0.5 * model.object.height {
        return Err(format!(
            "joint angles that put finger {}'s contact point on its face (|Y| ≤ {} m; these give \
             Y = {} m)",
            i + 1,
            0.5 * model.object.height,
            p.contact_height
        ));
    }
    Ok(())
}

/// Sets each rolling contact's constant C_i to its current value of Φ_A,i.
pub fn engage_rolling_references(model: &Model, state: &mut State) {
    let (_, _, contacts) =
        crate::dynamics::kinematics_stage(model, &state.position, &state.velocity);
    for i in 0..FINGERS {
        state.rolling_reference[i] = contacts[i].rolling_coordinate;
    }
}

/// Table II's joint angles in radians.
pub fn table_ii_joints() -> [Vector3<f64>; FINGERS] {
    TABLE_II_JOINTS_DEG
        .map(|q| Vector3::new(q[0].to_radians(), q[1].to_radians(), q[2].to_radians()))
}
