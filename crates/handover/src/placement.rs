//! Initial placement: joint angles that put each fingertip on an edge of the object (inverse
//! kinematics).
//!
//! A finger is placed by its edge (the edge facing it unless named, [`default_edge`]), the
//! contact height Y_i along that edge, its fingertip orientation φ_i and the elbow choice. The
//! contact height is measured from the edge's midpoint along the edge, positive towards its end
//! that is higher in the object frame (of a horizontal edge, towards +x_O); the tip centre is the
//! contact point moved r along the edge's outward normal. On the box's faces Y_i is the object
//! frame's y coordinate and the tip centre p_ti = p_o + R(θ_o) [∓(l/2 + r), Y_i]ᵀ (− on the left
//! face, + on the right).

// The defaults below keep every digit of the values they were computed as.
#![allow(clippy::excessive_precision)]

use crate::model::{default_edge, Elbow, Feature, IkError, Model, Polygon, FINGERS};
use crate::state::{ContactMode, State};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Where a finger touches the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// The edge touched, by index (edge k runs from vertex k to vertex k + 1); `None` for the
    /// edge facing the finger ([`default_edge`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge: Option<usize>,
    /// Contact height Y_i along the edge from its midpoint, positive towards its higher end [m]
    /// (on the box's faces, the object frame's y coordinate).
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
        edge: None,
        contact_height: -7.334_576_040_682_362_6e-3,
        orientation: 4.868_979_920_873_619_5e-1,
        elbow: Elbow::Negative,
    },
    Placement {
        edge: None,
        contact_height: -7.454_209_648_363_531e-3,
        orientation: 2.572_234_835_662_706_9,
        elbow: Elbow::Positive,
    },
    Placement {
        edge: None,
        contact_height: 8.964_297_817_957_064_5e-3,
        orientation: -5.235_987_755_982_991_5e-1,
        elbow: Elbow::Positive,
    },
    Placement {
        edge: None,
        contact_height: 9.964_926_652_656_115_6e-3,
        orientation: -2.530_727_415_391_777_6,
        elbow: Elbow::Negative,
    },
];

/// The edge a placement of finger `i` names, or the edge facing the finger.
pub fn placement_edge(model: &Model, i: usize, placement: &Placement) -> usize {
    placement
        .edge
        .unwrap_or_else(|| default_edge(&model.object, i))
}

/// The feature a placement of finger `i` puts its contact on.
pub fn placement_feature(model: &Model, i: usize, placement: &Placement) -> Feature {
    Feature::Edge(placement_edge(model, i, placement))
}

/// The unit direction of edge k in which contact heights grow: towards its higher end (of a
/// horizontal edge, towards +x_O).
pub fn height_direction(shape: &Polygon, k: usize) -> Vector2<f64> {
    let d = shape.direction(k);
    if d.y > 0.0 || (d.y == 0.0 && d.x > 0.0) {
        d
    } else {
        -d
    }
}

/// The midpoint of edge k in the object frame [m].
pub fn edge_midpoint(shape: &Polygon, k: usize) -> Vector2<f64> {
    0.5 * (shape.vertex(k) + shape.vertex(shape.next_vertex(k)))
}

/// Tip-centre position that puts finger `i` on edge `edge` at contact height `y`.
pub fn tip_on_edge(
    model: &Model,
    i: usize,
    pose: &Vector3<f64>,
    edge: usize,
    y: f64,
) -> Vector2<f64> {
    let r = model.fingers[i].tip_radius;
    let shape = &model.object.shape;
    let local = edge_midpoint(shape, edge) + y * height_direction(shape, edge);
    let n = shape.normal(edge);
    let (x, y) = (local.x + r * n.x, local.y + r * n.y);
    let (s, c) = pose.z.sin_cos();
    Vector2::new(pose.x + c * x - s * y, pose.y + s * x + c * y)
}

/// Tip-centre position that puts finger `i` on the edge facing it at contact height `y`.
pub fn tip_on_face(model: &Model, i: usize, pose: &Vector3<f64>, y: f64) -> Vector2<f64> {
    tip_on_edge(model, i, pose, default_edge(&model.object, i), y)
}

/// Finger `i` cannot reach its placement.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("finger {finger} cannot reach contact height {contact_height} m on its edge: {source}")]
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
    let edge = placement_edge(model, i, placement);
    let tip = tip_on_edge(model, i, pose, edge, placement.contact_height);
    model.fingers[i]
        .inverse_kinematics(tip, placement.orientation, placement.elbow)
        .map_err(|source| PlacementError {
            finger: i + 1,
            contact_height: placement.contact_height,
            source,
        })
}

/// Contact height and orientation of finger `i` at joint angles `q` relative to the object at
/// `pose`, on the edge facing it, and the gap of its tip to that edge's line [m]: the inverse of
/// [`place_finger`].
pub fn read_placement(
    model: &Model,
    i: usize,
    q: &Vector3<f64>,
    pose: &Vector3<f64>,
) -> (Placement, f64) {
    read_placement_on(model, i, default_edge(&model.object, i), q, pose)
}

/// [`read_placement`] on edge `edge`.
pub fn read_placement_on(
    model: &Model,
    i: usize,
    edge: usize,
    q: &Vector3<f64>,
    pose: &Vector3<f64>,
) -> (Placement, f64) {
    let finger = &model.fingers[i];
    let shape = &model.object.shape;
    let tip = finger.tip_position(q);
    let (s, c) = pose.z.sin_cos();
    let d = tip - Vector2::new(pose.x, pose.y);
    let local = Vector2::new(c * d.x + s * d.y, -s * d.x + c * d.y);
    let gap = shape.normal(edge).dot(&local) - (shape.offset(edge) + finger.tip_radius);
    let height = height_direction(shape, edge).dot(&(local - edge_midpoint(shape, edge)));
    let placement = Placement {
        edge: (edge != default_edge(&model.object, i)).then_some(edge),
        contact_height: height,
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
        features: std::array::from_fn(|i| Feature::Edge(default_edge(&model.object, i))),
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
                state.features[i] = placement_feature(model, i, p);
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

/// Checks explicit joint angles `q` of finger `i` against the object at `pose` on edge `edge`:
/// the tip centre must be within [`EXPLICIT_TOLERANCE`] of r from the edge's line (l/2 + r from
/// the box's centre line), its contact point on the edge. Returns a description of what is
/// wrong.
pub fn check_explicit(
    model: &Model,
    i: usize,
    edge: usize,
    q: &Vector3<f64>,
    pose: &Vector3<f64>,
) -> Result<(), String> {
    let (p, gap) = read_placement_on(model, i, edge, q, pose);
    let half = 0.5 * model.object.shape.length(edge);
    // On the box's faces, r from the face's line is l/2 + r from the object's centre line.
    let line = format!(
        "r from the line of edge {edge} (on the box's faces, l/2 + r from its centre line)"
    );
    if gap.is_nan() || gap.abs() > EXPLICIT_TOLERANCE {
        return Err(format!(
            "joint angles that put finger {}'s tip centre at {line} (within \
             {EXPLICIT_TOLERANCE:e} m; these leave it {:.3e} m {})",
            i + 1,
            gap.abs(),
            if gap > 0.0 {
                "off the face"
            } else {
                "inside the face"
            }
        ));
    }
    if p.contact_height.is_nan() || p.contact_height.abs() > half {
        return Err(format!(
            "joint angles that put finger {}'s contact point on its edge {edge} (|Y| ≤ {} m; \
             these give Y = {} m)",
            i + 1,
            half,
            p.contact_height
        ));
    }
    Ok(())
}

/// Sets each rolling contact's constant C_i to its current value of Φ_A,i.
pub fn engage_rolling_references(model: &Model, state: &mut State) {
    let (_, _, contacts) = crate::dynamics::state_stage(model, state);
    for i in 0..FINGERS {
        state.rolling_reference[i] = contacts[i].rolling_coordinate;
    }
}

/// Table II's joint angles in radians.
pub fn table_ii_joints() -> [Vector3<f64>; FINGERS] {
    TABLE_II_JOINTS_DEG
        .map(|q| Vector3::new(q[0].to_radians(), q[1].to_radians(), q[2].to_radians()))
}
