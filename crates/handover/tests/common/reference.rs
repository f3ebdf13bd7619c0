//! Independent references for the physics tests: central differences, the links' centres of
//! mass written from the link geometry alone, the faces' normals from the object's geometry, and
//! the proptest strategies and configuration shared by the tests.

use handover::dynamics::{contact_frame, ContactFrame, Row};
use handover::model::{face_of, Face, Finger, Model, FINGERS, JOINTS};
use handover::placement::table_ii_joints;
use nalgebra::{Vector2, Vector3, Vector6};
use proptest::prelude::*;
use std::f64::consts::{PI, TAU};

/// Central-difference step for angles [rad] and object positions [m] (both functions are smooth
/// on the scale of 1 rad and 1 m, so truncation ~h² ≈ 1e-10 and round-off ~ε/h ≈ 1e-11).
pub const H: f64 = 1e-5;

pub fn dir(a: f64) -> Vector2<f64> {
    Vector2::new(a.cos(), a.sin())
}

pub fn rot(theta: f64, v: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// ‖a − b‖ / max(‖b‖, floor).
pub fn rel_err<const R: usize, const C: usize>(
    a: &nalgebra::SMatrix<f64, R, C>,
    b: &nalgebra::SMatrix<f64, R, C>,
    floor: f64,
) -> f64 {
    (a - b).norm() / b.norm().max(floor)
}

/// |a − b| / max(|b|, floor).
pub fn rel_err_scalar(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / b.abs().max(floor)
}

/// Difference of two angles wrapped into (−π, π].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    if d > PI {
        d - TAU
    } else {
        d
    }
}

/// A model with gravity switched off.
pub fn weightless() -> Model {
    let mut m = Model::paper();
    m.gravity = 0.0;
    m
}

/// The contact frame of finger `i` at x = [q_i, x_o, y_o, θ_o] with velocity ẋ.
pub fn frame(model: &Model, i: usize, x: &Vector6<f64>, v: &Vector6<f64>) -> ContactFrame {
    let q = x.fixed_rows::<3>(0).into_owned();
    let qd = v.fixed_rows::<3>(0).into_owned();
    let pose = x.fixed_rows::<3>(3).into_owned();
    let twist = v.fixed_rows::<3>(3).into_owned();
    let kin = model.fingers[i].kinematics(&q, &qd);
    contact_frame(model, i, &kin, &qd, &pose, &twist)
}

pub fn row6(r: &Row) -> Vector6<f64> {
    let mut v = Vector6::zeros();
    v.fixed_rows_mut::<3>(0).copy_from(&r.finger);
    v.fixed_rows_mut::<3>(3).copy_from(&r.object);
    v
}

/// Central-difference gradient of a scalar function of x ∈ R⁶.
pub fn gradient6(f: impl Fn(&Vector6<f64>) -> f64, x: &Vector6<f64>) -> Vector6<f64> {
    Vector6::from_fn(|k, _| {
        let mut xp = *x;
        let mut xm = *x;
        xp[k] += H;
        xm[k] -= H;
        (f(&xp) - f(&xm)) / (2.0 * H)
    })
}

/// Central-difference gradient of a scalar function of q ∈ R³.
pub fn gradient3(f: impl Fn(&Vector3<f64>) -> f64, q: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|k, _| {
        let mut qp = *q;
        let mut qm = *q;
        qp[k] += H;
        qm[k] -= H;
        (f(&qp) - f(&qm)) / (2.0 * H)
    })
}

/// Positions of the links' centres of mass, written here from the link geometry alone.
pub fn link_coms(finger: &Finger, q: &Vector3<f64>) -> [Vector2<f64>; JOINTS] {
    let mut joint = finger.base;
    let mut angle = 0.0;
    let mut out = [Vector2::zeros(); JOINTS];
    for j in 0..JOINTS {
        angle += q[j];
        out[j] = joint + finger.links[j].com_offset * dir(angle);
        joint += finger.links[j].length * dir(angle);
    }
    out
}

/// Kinetic energy Σ ½ m_j |v_cj|² + ½ I_j ω_j², with v_cj by central differences of the link
/// centres of mass along q̇ and ω_j = q̇_1 + … + q̇_j.
pub fn kinetic_energy_from_links(finger: &Finger, q: &Vector3<f64>, qd: &Vector3<f64>) -> f64 {
    let plus = link_coms(finger, &(q + qd * H));
    let minus = link_coms(finger, &(q - qd * H));
    let mut e = 0.0;
    let mut omega = 0.0;
    for j in 0..JOINTS {
        let v = (plus[j] - minus[j]) / (2.0 * H);
        omega += qd[j];
        e += 0.5 * finger.links[j].mass * v.norm_squared()
            + 0.5 * finger.links[j].inertia * omega * omega;
    }
    e
}

/// Potential energy Σ m_j g y_cj from the independent link kinematics.
pub fn potential_from_links(finger: &Finger, q: &Vector3<f64>, gravity: f64) -> f64 {
    link_coms(finger, q)
        .iter()
        .zip(finger.links.iter())
        .map(|(c, l)| l.mass * gravity * c.y)
        .sum()
}

/// Inward normal of finger `i`'s face at object angle θ, from the geometry (docs/model.md, "Object and contact rows").
pub fn inward_normal(i: usize, theta: f64) -> Vector2<f64> {
    match face_of(i) {
        Face::Left => rot(theta, Vector2::new(1.0, 0.0)),
        Face::Right => rot(theta, Vector2::new(-1.0, 0.0)),
    }
}

pub fn pose_vector(p: [f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

/// Fingers parked (locked) out of the way when they are not placed.
pub fn parked() -> [Vector3<f64>; FINGERS] {
    table_ii_joints()
}

pub fn small_config(cases: u32) -> ProptestConfig {
    // No regression file: an integration test has no lib.rs beside it for proptest to find;
    // a failure prints its minimal input instead.
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

pub fn joint_angles() -> impl Strategy<Value = Vector3<f64>> {
    prop::array::uniform3(-PI..PI).prop_map(Vector3::from)
}

pub fn joint_rates() -> impl Strategy<Value = Vector3<f64>> {
    prop::array::uniform3(-3.0..3.0f64).prop_map(Vector3::from)
}

/// [a; b] ∈ R⁶.
pub fn stack(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    let mut v = Vector6::zeros();
    v.fixed_rows_mut::<3>(0).copy_from(a);
    v.fixed_rows_mut::<3>(3).copy_from(b);
    v
}
