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
//!
//! Those are the rows of a contact on an edge of the object (n_ci the edge's inward normal, l/2
//! the edge line's distance from the centre of mass). On a vertex v (docs/model.md, "Object
//! shapes"), n_ci = (p_v − p_ti)/ρ along the tip centre → vertex line (ρ = |p_v − p_ti|), the gap
//! is ρ − r, and the rows have the same form with the vertex's offset p_v − p_o in place of
//! p̂_oci: D ẋ = −ρ̇ and A ẋ = t_ciᵀ(ṗ_ti − ṗ_v) + r φ̇_i, the tip's material point at the
//! contact moving with the vertex when A ẋ = 0.

use crate::model::{default_edge, Feature, FingerKinematics, Model, Polygon};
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

/// Contact quantities of one finger with a feature (edge or vertex) of the object.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactFrame {
    /// The edge or vertex the frame is taken at.
    pub feature: Feature,
    /// Tip centre in the object frame, R(θ_o)ᵀ(p_ti − p_o) [m].
    pub tip_in_object: Vector2<f64>,
    /// Inward normal n_ci in {P}.
    pub normal: Vector2<f64>,
    /// Tangent t_ci = R(π/2) n_ci in {P}.
    pub tangent: Vector2<f64>,
    /// Contact point in the object frame, ^o p_oci = [X_i, Y_i] [m] (on a vertex: the vertex).
    pub point_in_object: Vector2<f64>,
    /// Contact point p_ci = p_ti + r n_ci in {P} [m].
    pub point: Vector2<f64>,
    /// Gap g_i = −n_ciᵀ(p_ti − p_o) − (l/2 + r) [m] (on a vertex ρ − r): zero in contact,
    /// positive apart.
    pub gap: f64,
    /// Rolling function Φ_A,i = t_ciᵀ(p_ti − p_o) + r(φ_i − θ_o) [m] (on a vertex
    /// r(φ_i − θ_o − β_i), β_i the angle of n_ci in the object frame from the vertex's inward
    /// bisector).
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

#[inline]
fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Contact frame of finger `i` on the edge facing it ([`default_edge`]), given its kinematics
/// and the object's pose and twist.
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
    let feature = Feature::Edge(default_edge(&model.object, i));
    contact_frame_on(model, i, feature, kin, qd, object_pose, object_twist)
}

/// Contact frame of finger `i` on `feature`.
pub fn contact_frame_on(
    model: &Model,
    i: usize,
    feature: Feature,
    kin: &FingerKinematics,
    qd: &Vector3<f64>,
    object_pose: &Vector3<f64>,
    object_twist: &Vector3<f64>,
) -> ContactFrame {
    let sc = crate::model::finger::sin_cos(object_pose.z);
    contact_frame_with(
        model,
        i,
        Some(feature),
        kin,
        qd,
        object_pose,
        object_twist,
        sc,
    )
}

/// [`contact_frame_on`] with (sin θ_o, cos θ_o) given; `None` takes the feature nearest the
/// tip centre ([`Polygon::nearest`]).
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn contact_frame_with(
    model: &Model,
    i: usize,
    feature: Option<Feature>,
    kin: &FingerKinematics,
    qd: &Vector3<f64>,
    object_pose: &Vector3<f64>,
    object_twist: &Vector3<f64>,
    sc: (f64, f64),
) -> ContactFrame {
    let shape = &model.object.shape;
    let p_o = Vector2::new(object_pose.x, object_pose.y);
    let rel = kin.tip - p_o; // p_ti − p_o
    let tip_in_object = rot((-sc.0, sc.1), rel);
    let feature = feature.unwrap_or_else(|| shape.nearest(&tip_in_object).0);
    let inputs = FrameInputs {
        model,
        i,
        kin,
        pose: object_pose,
        twist: object_twist,
        sc,
        rel,
    };
    let at = match feature {
        Feature::Edge(k) => edge_geometry(&inputs, k),
        Feature::Vertex(k) => vertex_geometry(&inputs, k),
    };
    let r = model.fingers[i].tip_radius;
    let (n, t) = (at.normal, at.tangent);
    let (normal_row, tangent_row) = rows(kin, r, n, t, at.arm);
    ContactFrame {
        feature,
        tip_in_object,
        normal: n,
        tangent: t,
        point_in_object: at.point_in_object,
        point: kin.tip + r * n,
        gap: at.gap,
        rolling_coordinate: at.rolling_coordinate,
        normal_row,
        tangent_row,
        normal_bias: at.normal_bias,
        tangent_bias: at.tangent_bias,
        approach_velocity: normal_row.dot(qd, object_twist),
        slip_velocity: tangent_row.dot(qd, object_twist),
    }
}

/// [`contact_frame_with`] on a known feature, writing into `frame` only what the constrained
/// solve reads: the feature, the normal and tangent, both rows, their velocity products and the
/// slip velocity (by the same arithmetic, so to the same bits); the gap, the rolling
/// coordinate, the contact points and the approach velocity are left as they were. On a vertex
/// the whole frame is computed.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn contact_rows_into(
    model: &Model,
    i: usize,
    feature: Feature,
    kin: &FingerKinematics,
    qd: &Vector3<f64>,
    object_pose: &Vector3<f64>,
    object_twist: &Vector3<f64>,
    sc: (f64, f64),
    frame: &mut ContactFrame,
) {
    let Feature::Edge(k) = feature else {
        *frame = contact_frame_with(
            model,
            i,
            Some(feature),
            kin,
            qd,
            object_pose,
            object_twist,
            sc,
        );
        return;
    };
    let p_o = Vector2::new(object_pose.x, object_pose.y);
    let at = FrameInputs {
        model,
        i,
        kin,
        pose: object_pose,
        twist: object_twist,
        sc,
        rel: kin.tip - p_o,
    };
    let (n, t, rel_v, p_oc) = edge_frame(&at, k);
    let r = model.fingers[i].tip_radius;
    let (normal_row, tangent_row) = rows(kin, r, n, t, p_oc);
    (frame.normal_bias, frame.tangent_bias) =
        edge_biases(kin, (n, t), at.rel, rel_v, object_twist.z);
    frame.feature = feature;
    frame.normal = n;
    frame.tangent = t;
    frame.normal_row = normal_row;
    frame.tangent_row = tangent_row;
    frame.slip_velocity = tangent_row.dot(qd, object_twist);
}

/// The normal and rolling rows of a contact with normal `n`, tangent `t` and lever arm `arm`
/// (the contact point's offset p − p_o in {P}) for a fingertip of radius `r`.
#[inline]
fn rows(
    kin: &FingerKinematics,
    r: f64,
    n: Vector2<f64>,
    t: Vector2<f64>,
    arm: Vector2<f64>,
) -> (Row, Row) {
    // p̂ = [b, −a] for p = [a, b]; n·p̂ = n × p = t·p and t·p̂ = −n·p.
    let p_hat = Vector2::new(arm.y, -arm.x);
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
    (normal_row, tangent_row)
}

/// On edge k: the inward normal and the tangent in {P}, the relative velocity ṗ_t − ṗ_o and the
/// lever arm p_ci − p_o = p_ti + r n_ci − p_o.
#[inline]
fn edge_frame(
    at: &FrameInputs,
    k: usize,
) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>, Vector2<f64>) {
    let r = at.model.fingers[at.i].tip_radius;
    let p_o = Vector2::new(at.pose.x, at.pose.y);
    let v_o = Vector2::new(at.twist.x, at.twist.y);
    let n = rot(at.sc, -at.model.object.shape.normal(k));
    let t = Vector2::new(-n.y, n.x);
    (n, t, at.kin.tip_velocity - v_o, at.kin.tip + r * n - p_o)
}

/// The velocity products Ḋ_i ẋ and Ȧ_i ẋ of a contact on an edge (normal `n`, tangent `t`,
/// `rel` = p_t − p_o, `rel_v` = ṗ_t − ṗ_o, θ̇_o = `thetad`).
#[inline]
fn edge_biases(
    kin: &FingerKinematics,
    (n, t): (Vector2<f64>, Vector2<f64>),
    rel: Vector2<f64>,
    rel_v: Vector2<f64>,
    thetad: f64,
) -> (f64, f64) {
    (
        n.dot(&kin.tip_bias) + 2.0 * thetad * t.dot(&rel_v) - thetad * thetad * n.dot(&rel),
        t.dot(&kin.tip_bias) - 2.0 * thetad * n.dot(&rel_v) - thetad * thetad * t.dot(&rel),
    )
}

/// What a feature gives a contact frame: the normal and tangent, the object's contact point in
/// {O} and its offset p − p_o in {P} (the rows' lever arm), the gap, the rolling coordinate and
/// the velocity products.
struct FeatureGeometry {
    normal: Vector2<f64>,
    tangent: Vector2<f64>,
    point_in_object: Vector2<f64>,
    arm: Vector2<f64>,
    gap: f64,
    rolling_coordinate: f64,
    normal_bias: f64,
    tangent_bias: f64,
}

/// What both features' geometry reads: finger `i`'s kinematics, the object's pose and twist,
/// (sin θ_o, cos θ_o) and p_ti − p_o.
struct FrameInputs<'a> {
    model: &'a Model,
    i: usize,
    kin: &'a FingerKinematics,
    pose: &'a Vector3<f64>,
    twist: &'a Vector3<f64>,
    sc: (f64, f64),
    rel: Vector2<f64>,
}

/// On edge k: the paper's frame with that edge's inward normal and tangent, the contact point
/// p_ti + r n_ci.
#[inline]
fn edge_geometry(at: &FrameInputs, k: usize) -> FeatureGeometry {
    let (kin, sc, rel) = (at.kin, at.sc, at.rel);
    let r = at.model.fingers[at.i].tip_radius;
    let half = at.model.object.shape.offset(k);
    let (theta, thetad) = (at.pose.z, at.twist.z);
    let (n, t, rel_v, p_oc) = edge_frame(at, k);
    let (normal_bias, tangent_bias) = edge_biases(kin, (n, t), rel, rel_v, thetad);
    FeatureGeometry {
        normal: n,
        tangent: t,
        point_in_object: rot((-sc.0, sc.1), p_oc),
        arm: p_oc,
        gap: -n.dot(&rel) - (half + r),
        rolling_coordinate: t.dot(&rel) + r * (kin.orientation - theta),
        normal_bias,
        tangent_bias,
    }
}

/// On vertex k: the normal along the tip centre → vertex line, the object's contact point the
/// vertex itself (a material point of the object).
#[inline]
fn vertex_geometry(at: &FrameInputs, k: usize) -> FeatureGeometry {
    let (kin, sc, rel) = (at.kin, at.sc, at.rel);
    let shape = &at.model.object.shape;
    let r = at.model.fingers[at.i].tip_radius;
    let (theta, thetad) = (at.pose.z, at.twist.z);
    let v_o = Vector2::new(at.twist.x, at.twist.y);
    let vertex = shape.vertex(k);
    let p_v = rot(sc, vertex); // p_v − p_o
    let d = p_v - rel; // p_v − p_ti
    let rho = d.norm();
    let n = d / rho;
    let t = Vector2::new(-n.y, n.x);
    // ḋ = ṗ_v − ṗ_ti with ṗ_v = ṗ_o + θ̇ ẑ × (p_v − p_o).
    let d_dot = v_o + thetad * Vector2::new(-p_v.y, p_v.x) - kin.tip_velocity;
    let (nd, td) = (n.dot(&d_dot), t.dot(&d_dot));
    // d/dt (−ρ̇) and d/dt (t·(ṗ_t − ṗ_v) + r φ̇) less the rows times ẍ; ṅ = t (t·ḋ)/ρ.
    let w2 = thetad * thetad;
    // β: the angle of n in the object frame from the vertex's inward bisector (continuous
    // within the vertex's region, which spans less than π).
    let n_body = rot((-sc.0, sc.1), n);
    let bisector = shape.normal(shape.previous_edge(k)) + shape.normal(k);
    let beta = cross(&-bisector, &n_body).atan2(-bisector.dot(&n_body));
    FeatureGeometry {
        normal: n,
        tangent: t,
        point_in_object: vertex,
        arm: p_v,
        gap: rho - r,
        rolling_coordinate: r * (kin.orientation - theta - beta),
        normal_bias: n.dot(&kin.tip_bias) + w2 * n.dot(&p_v) - td * td / rho,
        tangent_bias: t.dot(&kin.tip_bias) + w2 * t.dot(&p_v) + nd * td / rho,
    }
}

/// How far a contact is from leaving its feature [m]: on edge k, the distance of the tip
/// centre's projection from the nearer end of the edge; on vertex k, r sin of the angle of the
/// vertex → tip-centre direction from the nearer of the two adjacent edges' outward normals
/// (for |vertex → tip| = r). Negative once the contact has passed onto the neighbouring feature
/// ([`next_feature`]); the switch is geometrically continuous (at zero margin both features
/// give the same normal, gap and rows).
pub fn feature_margin(shape: &Polygon, feature: Feature, tip_in_object: &Vector2<f64>) -> f64 {
    match feature {
        Feature::Edge(k) => {
            let s = shape.direction(k).dot(&(tip_in_object - shape.vertex(k)));
            s.min(shape.length(k) - s)
        }
        Feature::Vertex(k) => {
            let (before, after) = vertex_margins(shape, k, tip_in_object);
            before.min(after)
        }
    }
}

/// The two margins of vertex k: from the outward normal of the edge before it and of the edge
/// after it, scaled by |vertex → tip| (positive inside the vertex's region) [m].
fn vertex_margins(shape: &Polygon, k: usize, tip_in_object: &Vector2<f64>) -> (f64, f64) {
    let u = tip_in_object - shape.vertex(k);
    (
        cross(&shape.normal(shape.previous_edge(k)), &u),
        cross(&u, &shape.normal(k)),
    )
}

/// The feature a contact whose [`feature_margin`] went negative passes onto: from an edge to the
/// vertex at its nearer end, from a vertex to the adjacent edge whose normal the vertex → tip
/// direction crossed.
pub fn next_feature(shape: &Polygon, feature: Feature, tip_in_object: &Vector2<f64>) -> Feature {
    match feature {
        Feature::Edge(k) => {
            let s = shape.direction(k).dot(&(tip_in_object - shape.vertex(k)));
            if s < 0.5 * shape.length(k) {
                Feature::Vertex(k)
            } else {
                Feature::Vertex(shape.next_vertex(k))
            }
        }
        Feature::Vertex(k) => {
            let (before, after) = vertex_margins(shape, k, tip_in_object);
            if before < after {
                Feature::Edge(shape.previous_edge(k))
            } else {
                Feature::Edge(k)
            }
        }
    }
}

/// Distance from finger `i`'s tip surface to the object's outline: positive apart, negative
/// overlapping (the distance to the nearest edge or vertex, less r) [m].
pub fn clearance(model: &Model, i: usize, c: &ContactFrame) -> f64 {
    model.object.shape.distance(&c.tip_in_object) - model.fingers[i].tip_radius
}
