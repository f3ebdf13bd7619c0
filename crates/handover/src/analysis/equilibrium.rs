//! The paper's equilibrium relations: (9)–(15) for one hand holding the object, (16)–(23) for
//! both. Forces f_i, λ_i are the multipliers the dynamics computed at the state; N̂_i and m̂ are
//! the controllers' estimates; Y_i are the contact heights. Eq. (14) is read with f_d / r, like
//! (20) (the printed 2r is a misprint, docs/model.md, "The paper's misprints").
//!
//! For an object of any shape (docs/model.md, "Equilibria of any shape") the relations that hold
//! are the object's Newton–Euler balance with the simulated contact forces, (9)/(10) and
//! (16)/(17) per finger, (12) per finger and (13)/(18); (11), (14), (15) and (19)–(23) are
//! evaluated only where the hands touch the box's parallel faces (edges whose outward normals
//! are ∓x_O).

use crate::closed_loop::ClosedLoop;
use crate::control::GraspController;
use crate::dynamics::{DynamicsError, Evaluation};
use crate::model::{face_of, Feature, Hand, Model, FINGERS, OBJECT};
use crate::state::State;
use nalgebra::Vector2;
use serde::Serialize;

/// One equilibrium relation evaluated at a state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Relation {
    /// The paper's equation, e.g. `(9) i=1`.
    pub equation: String,
    /// What it says.
    pub meaning: &'static str,
    /// Left side.
    pub lhs: f64,
    /// Right side.
    pub rhs: f64,
    /// |lhs − rhs| relative to the largest term of the relation.
    pub residual: f64,
}

impl Relation {
    fn new(equation: String, meaning: &'static str, lhs: f64, rhs: f64, scale: f64) -> Self {
        let scale = scale.max(lhs.abs()).max(rhs.abs()).max(f64::MIN_POSITIVE);
        Relation {
            equation,
            meaning,
            lhs,
            rhs,
            residual: (lhs - rhs).abs() / scale,
        }
    }

    /// Whether the residual is within `tolerance`.
    pub fn holds(&self, tolerance: f64) -> bool {
        self.residual <= tolerance
    }
}

/// The dynamics of the closed loop (both controllers, then the constrained solve) at `state`.
pub fn closed_loop_evaluation(
    model: &Model,
    hands: &[GraspController; 2],
    state: &State,
) -> Result<Evaluation, DynamicsError> {
    Ok(ClosedLoop::at(model, hands, state)?.evaluation)
}

/// The per-finger relations (9)/(16) and (10)/(17) and (12) for the fingers (a, b) of one hand
/// that carries `load_share` of the weight in its equilibrium (1: the whole weight, 0: none).
#[allow(clippy::too_many_arguments)]
fn finger_relations(
    out: &mut Vec<Relation>,
    model: &Model,
    state: &State,
    e: &Evaluation,
    hand: &GraspController,
    fingers: [usize; 2],
    grip: f64,
    load_share: f64,
    numbers: (&str, &str),
) {
    let r = model.fingers[fingers[0]].tip_radius;
    let tips = fingers.map(|i| e.kinematics[i].tip);
    let span = tips[1] - tips[0];
    let weight = model.object.mass * model.gravity;
    let up = Vector2::new(0.0, 1.0);
    let est = hand
        .update(&state.hand_measurement(crate::model::hand_of(fingers[0])))
        .tangential_estimates;
    for (k, &i) in fingers.iter().enumerate() {
        let sign = if k == 0 { 1.0 } else { -1.0 };
        let c = &e.contacts[i];
        // (9)/(16) along the normal, (10)/(17) along the tangent.
        for (number, direction, force, meaning) in [
            (
                numbers.0,
                c.normal,
                e.normal_force[i],
                "normal force: grip plus share of the weight",
            ),
            (
                numbers.1,
                c.tangent,
                e.tangential_force[i],
                "tangential force: grip plus share of the weight",
            ),
        ] {
            let grip_part = sign * grip / (2.0 * r) * direction.dot(&span);
            let load_part = load_share * 0.5 * weight * direction.dot(&up);
            out.push(Relation::new(
                format!("{number} i={}", i + 1),
                meaning,
                force,
                grip_part + load_part,
                grip_part.abs().max(load_part.abs()),
            ));
        }
        out.push(Relation::new(
            format!("(12) i={}", i + 1),
            "tangential estimate equals minus the tangential force",
            est[k],
            -e.tangential_force[i],
            weight,
        ));
    }
}

/// Whether the fingers touch parallel faces as the box's: each on an edge whose outward normal
/// is −x_O for fingers 1, 3 and +x_O for fingers 2, 4 (the contact heights Y_i are then the
/// object frame's y coordinates, as (11), (14), (15), (19)–(23) read them).
fn on_parallel_faces(model: &Model, state: &State, fingers: &[usize]) -> bool {
    fingers.iter().all(|&i| {
        state.modes[i].touching()
            && matches!(state.features[i], Feature::Edge(k)
                if model.object.shape.normal(k) == -face_of(i).normal_in_object())
    })
}

/// The object's Newton–Euler balance (the object rows of eq. 5) with the simulated contact
/// forces: m_o ẍ_o, m_o ÿ_o and I_o θ̈_o against the sum of the contact forces f_i n_ci + λ_i t_ci
/// and the weight, and the sum of their moments about the centre of mass, each force applied at
/// the object's material point of its contact (the contact point on an edge, the vertex).
fn newton_euler(out: &mut Vec<Relation>, model: &Model, state: &State, e: &Evaluation) {
    let o = &model.object;
    let weight = o.mass * model.gravity;
    let (s, c) = state.object_angle().sin_cos();
    let mut force = Vector2::new(0.0, -weight);
    let mut moment = 0.0;
    let mut size = weight;
    for i in 0..FINGERS {
        if !state.modes[i].touching() {
            continue;
        }
        let k = &e.contacts[i];
        let f = k.normal * e.normal_force[i] + k.tangent * e.tangential_force[i];
        let p = k.point_in_object;
        let arm = Vector2::new(c * p.x - s * p.y, s * p.x + c * p.y);
        force += f;
        moment += arm.x * f.y - arm.y * f.x;
        size = size.max(f.norm());
    }
    let a = &e.acceleration;
    let arm_scale = 0.5 * o.width.max(o.height);
    for (equation, lhs, rhs, scale) in [
        ("(5) x", o.mass * a[OBJECT], force.x, size),
        ("(5) y", o.mass * a[OBJECT + 1], force.y, size),
        ("(5) θ", o.inertia * a[OBJECT + 2], moment, size * arm_scale),
    ] {
        out.push(Relation::new(
            equation.into(),
            "Newton–Euler of the object with the contact forces",
            lhs,
            rhs,
            scale,
        ));
    }
}

fn grip_now(controller: &GraspController, state: &State, hand: Hand) -> f64 {
    controller.update(&state.hand_measurement(hand)).grip_force
}

/// Relations (9)–(15) for `which` hand holding the object alone.
pub fn one_hand_relations(
    model: &Model,
    state: &State,
    hands: &[GraspController; 2],
    which: Hand,
) -> Result<Vec<Relation>, DynamicsError> {
    let e = closed_loop_evaluation(model, hands, state)?;
    let hand = &hands[which.index()];
    let fingers = which.fingers();
    let m = state.hand_measurement(which);
    let grip = grip_now(hand, state, which);
    let r = model.fingers[fingers[0]].tip_radius;
    let weight = model.object.mass * model.gravity;
    let theta = state.object_angle();
    let y = fingers.map(|i| e.contacts[i].point_in_object.y);
    let est = hand.update(&m).tangential_estimates;
    let mut out = Vec::new();
    finger_relations(
        &mut out,
        model,
        state,
        &e,
        hand,
        fingers,
        grip,
        1.0,
        ("(9)", "(10)"),
    );
    newton_euler(&mut out, model, state, &e);
    if let Some(mhat) = hand.mass_estimate(&m.angles) {
        out.push(Relation::new(
            "(13)".into(),
            "mass estimate equals the object's mass",
            mhat,
            model.object.mass,
            model.object.mass,
        ));
    }
    if !on_parallel_faces(model, state, &fingers) {
        return Ok(out);
    }
    let t1 = grip * (y[0] - y[1]);
    let t2 = 0.5 * weight * theta.sin() * (y[0] + y[1]);
    out.push(Relation::new(
        "(11)".into(),
        "moment balance of the object",
        t1 + t2,
        0.0,
        t1.abs().max(t2.abs()),
    ));
    out.push(Relation::new(
        "(14)".into(),
        "sum of tangential estimates (read with f_d / r)",
        est[0] + est[1],
        grip / r * (y[0] - y[1]),
        weight,
    ));
    out.push(Relation::new(
        "(15)".into(),
        "difference of tangential estimates carries the weight",
        est[1] - est[0],
        weight * theta.cos(),
        weight,
    ));
    Ok(out)
}

/// Relations (16)–(23) with both hands in contact: the receiver (fingers 3, 4) with grip
/// f_init and no load term, the giver (fingers 1, 2) with f_d and its estimator.
pub fn two_hand_relations(
    model: &Model,
    state: &State,
    hands: &[GraspController; 2],
) -> Result<Vec<Relation>, DynamicsError> {
    let e = closed_loop_evaluation(model, hands, state)?;
    let m = Hand::ALL.map(|h| state.hand_measurement(h));
    let f_d = grip_now(&hands[0], state, Hand::Giver);
    let f_init = grip_now(&hands[1], state, Hand::Receiver);
    let r = model.fingers[0].tip_radius;
    let weight = model.object.mass * model.gravity;
    let theta = state.object_angle();
    let y: [f64; FINGERS] = std::array::from_fn(|i| e.contacts[i].point_in_object.y);
    let est = [hands[0].update(&m[0]), hands[1].update(&m[1])].map(|o| o.tangential_estimates);
    let mut out = Vec::new();
    finger_relations(
        &mut out,
        model,
        state,
        &e,
        &hands[1],
        Hand::Receiver.fingers(),
        f_init,
        0.0,
        ("(16)", "(17)"),
    );
    finger_relations(
        &mut out,
        model,
        state,
        &e,
        &hands[0],
        Hand::Giver.fingers(),
        f_d,
        1.0,
        ("(16)", "(17)"),
    );
    if let Some(mhat) = hands[0].mass_estimate(&m[0].angles) {
        out.push(Relation::new(
            "(18)".into(),
            "giver's mass estimate equals the object's mass",
            mhat,
            model.object.mass,
            model.object.mass,
        ));
    }
    newton_euler(&mut out, model, state, &e);
    if !on_parallel_faces(model, state, &[0, 1, 2, 3]) {
        return Ok(out);
    }
    let a = f_d * (y[0] - y[1]);
    let b = f_init * (y[2] - y[3]);
    let c = 0.5 * weight * theta.sin() * (y[0] + y[1]);
    out.push(Relation::new(
        "(19)".into(),
        "moment balance of the object with both hands",
        a + b + c,
        0.0,
        a.abs().max(b.abs()).max(c.abs()),
    ));
    out.push(Relation::new(
        "(20)".into(),
        "sum of the giver's tangential estimates",
        est[0][0] + est[0][1],
        f_d / r * (y[0] - y[1]),
        weight,
    ));
    out.push(Relation::new(
        "(21)".into(),
        "the giver's tangential estimates carry the weight",
        est[0][1] - est[0][0],
        weight * theta.cos(),
        weight,
    ));
    out.push(Relation::new(
        "(22)".into(),
        "the receiver's tangential estimates are equal",
        est[1][0],
        est[1][1],
        weight,
    ));
    out.push(Relation::new(
        "(23)".into(),
        "the receiver's tangential estimates balance its grip offset",
        2.0 * est[1][0],
        f_init / r * (y[2] - y[3]),
        weight,
    ));
    Ok(out)
}
