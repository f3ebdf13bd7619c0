//! Tests of `dynamics`: kinematics and contact rows against finite differences, conservation and
//! dissipation along integrated trajectories, the signs and values of the contact multipliers
//! at analytic static equilibria, and free fall. (The finger dynamics are in `model.rs`, the
//! initial placement in `placement.rs`.)
//!
//! Every reference value here is derived independently of the code under test: finite
//! differences of position-level functions, a forward kinematics of the link centres of mass
//! written in this file, or a closed-form static balance.
#![allow(clippy::unwrap_used)]

use handover::dynamics::{self, DynamicsError};
use handover::integrate::{dopri5_step, step_factor, Tolerance};
use handover::model::{Finger, Model, DOF, FINGERS, JOINTS, OBJECT};
use handover::placement::{placed_state, Placement, DEFAULT_OBJECT_POSE, TABLE_II_PLACEMENTS};
use handover::sim::{EventKind, Observer, Options, Sample, Simulation, Termination};
use handover::state::{ContactMode, State};
use nalgebra::{SVector, Vector2, Vector3, Vector6};
use proptest::prelude::*;
use std::f64::consts::PI;

mod common;
use common::reference::*;

// Helpers: tests/common/reference.rs (finite differences, link kinematics, strategies).

/// A rolling grasp by the fingers `which` (the others locked) at the Table II placements.
fn grasp(model: &Model, which: &[usize]) -> State {
    let placements: [Option<Placement>; FINGERS] =
        std::array::from_fn(|i| which.contains(&i).then_some(TABLE_II_PLACEMENTS[i]));
    placed_state(
        model,
        &pose_vector(DEFAULT_OBJECT_POSE),
        &placements,
        &parked(),
    )
    .unwrap()
}

// ---------------------------------------------------------------------------------------------
// A bare integration loop: the constrained dynamics with the contact modes held fixed
// (bilateral constraints), joint torques −k_v q̇, Dormand–Prince steps and projection.
//
// `Simulation` cannot express these runs: `Simulation::run` starts the giver, which switches its
// hand to the grasp law (gravity compensation, grip force, N̂ springs), and its contact-mode
// resolution separates any contact whose normal force turns tensile, which an unactuated grasp
// does within its first oscillation. Conservation is a property of the constrained vector field
// with the modes fixed, so it is tested on that field directly.
// ---------------------------------------------------------------------------------------------

/// Integrated vector: [x, ẋ, ∫ k_v |q̇|² dt].
const NY: usize = 2 * DOF + 1;
type Y = SVector<f64, NY>;

fn pack(state: &State, dissipated: f64) -> Y {
    let mut y = Y::zeros();
    y.fixed_rows_mut::<DOF>(0).copy_from(&state.position);
    y.fixed_rows_mut::<DOF>(DOF).copy_from(&state.velocity);
    y[2 * DOF] = dissipated;
    y
}

fn unpack(base: &State, t: f64, y: &Y) -> State {
    let mut s = *base;
    s.time = t;
    s.position = y.fixed_rows::<DOF>(0).into_owned();
    s.velocity = y.fixed_rows::<DOF>(DOF).into_owned();
    s
}

fn damped_field(model: &Model, state: &State, damping: f64) -> Result<Y, DynamicsError> {
    let torques: [Vector3<f64>; FINGERS] = std::array::from_fn(|i| {
        if state.locked[i] {
            Vector3::zeros()
        } else {
            -damping * state.joint_rates(i)
        }
    });
    let ev = dynamics::evaluate(model, state, &torques)?;
    let mut dy = Y::zeros();
    dy.fixed_rows_mut::<DOF>(0).copy_from(&state.velocity);
    dy.fixed_rows_mut::<DOF>(DOF).copy_from(&ev.acceleration);
    let mut power = 0.0;
    for i in 0..FINGERS {
        if !state.locked[i] {
            power += damping * state.joint_rates(i).norm_squared();
        }
    }
    dy[2 * DOF] = power;
    Ok(dy)
}

/// What the loop saw after each accepted (and projected) step.
struct StepRecord {
    time: f64,
    energy: f64,
    dissipated: f64,
    /// Position-level violation just before the projection [m].
    violation_before: f64,
    /// Position-level violation after the projection [m].
    violation_after: f64,
}

fn mechanical_energy(model: &Model, state: &State) -> f64 {
    dynamics::kinetic_energy(model, state) + dynamics::potential_energy(model, state)
}

/// Integrates from `state` to `t_end` with torques −k_v q̇ (k_v = `damping`), tight tolerances
/// and projection after each step; the contact modes never change.
fn integrate_fixed_modes(
    model: &Model,
    state: &mut State,
    damping: f64,
    t_end: f64,
) -> Vec<StepRecord> {
    let mut absolute = Y::zeros();
    for k in 0..DOF {
        absolute[k] = 1e-13;
        absolute[DOF + k] = 1e-11;
    }
    absolute[2 * DOF] = 1e-15;
    let tol = Tolerance {
        relative: 1e-11,
        absolute,
    };
    let mut dissipated = 0.0;
    let mut h: f64 = 1e-4;
    let mut records = Vec::new();
    let mut dy = damped_field(model, state, damping).unwrap();
    while state.time < t_end {
        let t = state.time;
        let size = h.min(t_end - t).min(5e-3);
        let y = pack(state, dissipated);
        let base = *state;
        let mut f = |t: f64, y: &Y| damped_field(model, &unpack(&base, t, y), damping);
        let step = dopri5_step(&mut f, t, &y, &dy, size, &tol).unwrap();
        if step.error > 1.0 {
            h = size * step_factor(step.error).min(0.9);
            assert!(h > 1e-10, "step size collapsed at t = {t}");
            continue;
        }
        *state = unpack(&base, step.t1(), &step.y1);
        dissipated = step.y1[2 * DOF];
        let violation_before = dynamics::project(model, state).unwrap();
        records.push(StepRecord {
            time: state.time,
            energy: mechanical_energy(model, state),
            dissipated,
            violation_before,
            violation_after: dynamics::constraint_violation(model, state),
        });
        h = size * step_factor(step.error);
        dy = damped_field(model, state, damping).unwrap();
    }
    records
}

/// A random velocity of the unlocked fingers and the object (`seed` ∈ [−1, 1]¹⁵, joint rates
/// scaled by `joint_scale` rad/s, object velocity by `object_scale` m/s and rad/s), projected
/// onto the contact constraints.
fn consistent_velocity(
    model: &Model,
    state: &mut State,
    seed: &[f64],
    joint_scale: f64,
    object_scale: f64,
) {
    for k in 0..DOF {
        let i = k / 3;
        state.velocity[k] = if k >= OBJECT {
            object_scale * seed[k]
        } else if state.locked[i] {
            0.0
        } else {
            joint_scale * seed[k]
        };
    }
    dynamics::project_velocity(model, state).unwrap();
    // The projected velocity satisfies every active row.
    let (_, _, contacts) = dynamics::kinematics_stage(model, &state.position, &state.velocity);
    for i in 0..FINGERS {
        if state.modes[i] == ContactMode::Rolling {
            assert!(contacts[i].approach_velocity.abs() < 1e-14);
            assert!(contacts[i].slip_velocity.abs() < 1e-14);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 1. Kinematics and contact rows against finite differences
// ---------------------------------------------------------------------------------------------

fn object_pose() -> impl Strategy<Value = Vector3<f64>> {
    (-0.03..0.06f64, 0.0..0.14f64, -PI..PI).prop_map(|(x, y, t)| Vector3::new(x, y, t))
}

fn object_twist() -> impl Strategy<Value = Vector3<f64>> {
    (-0.3..0.3f64, -0.3..0.3f64, -3.0..3.0f64).prop_map(|(x, y, t)| Vector3::new(x, y, t))
}

proptest! {
    #![proptest_config(small_config(512))]

    /// J_v, J_ω, the tip velocity and J̇_v q̇ of a finger at a random configuration and motion.
    #[test]
    fn fingertip_jacobians_are_derivatives_of_the_forward_kinematics(
        i in 0..FINGERS,
        q in joint_angles(),
        qd in joint_rates(),
    ) {
        let model = Model::paper();
        let finger = &model.fingers[i];
        let kin = finger.kinematics(&q, &qd);

        // J_v against ∂p_t/∂q.
        let mut jv_fd = nalgebra::Matrix2x3::zeros();
        for k in 0..JOINTS {
            let mut qp = q;
            let mut qm = q;
            qp[k] += H;
            qm[k] -= H;
            jv_fd.set_column(k, &((finger.tip_position(&qp) - finger.tip_position(&qm)) / (2.0 * H)));
        }
        let jv = finger.tip_jacobian(&q);
        prop_assert!(rel_err(&jv_fd, &jv, 0.0) <= 1e-6, "J_v: {}", rel_err(&jv_fd, &jv, 0.0));
        prop_assert!(rel_err(&kin.jacobian, &jv, 0.0) <= 1e-15);
        prop_assert!((kin.tip - finger.tip_position(&q)).norm() <= 1e-15);

        // J_ω against ∂φ/∂q.
        let jw_fd = gradient3(Finger::orientation, &q);
        let jw = Vector3::from(Finger::ANGULAR_JACOBIAN);
        prop_assert!(rel_err(&jw_fd, &jw, 0.0) <= 1e-6, "J_w: {}", rel_err(&jw_fd, &jw, 0.0));
        prop_assert!(rel_err_scalar(kin.orientation, Finger::orientation(&q), 1.0) <= 1e-15);

        // Tip velocity and angular velocity against d/dt along q(t) = q + t q̇.
        let speed_floor = 1e-2 * 0.09 * qd.norm();
        let v_fd = (finger.tip_position(&(q + qd * H)) - finger.tip_position(&(q - qd * H))) / (2.0 * H);
        prop_assert!(rel_err(&kin.tip_velocity, &v_fd, speed_floor) <= 1e-6);
        let w_fd = (Finger::orientation(&(q + qd * H)) - Finger::orientation(&(q - qd * H))) / (2.0 * H);
        prop_assert!(rel_err_scalar(kin.angular_velocity, w_fd, 1e-2 * qd.norm()) <= 1e-6);

        // J̇_v q̇ against (J_v(q + h q̇) − J_v(q − h q̇)) q̇ / 2h.
        let bias_fd = (finger.tip_jacobian(&(q + qd * H)) - finger.tip_jacobian(&(q - qd * H)))
            * qd / (2.0 * H);
        let bias_floor = 1e-2 * 0.09 * qd.norm_squared();
        let e = rel_err(&kin.tip_bias, &bias_fd, bias_floor);
        prop_assert!(e <= 1e-6, "J̇_v q̇: {e}");
    }

    /// The normal row is ∇(−gap), the rolling row ∇Φ_A with respect to [q_i, x_o, y_o, θ_o],
    /// and the approach and slip velocities are the rates of −gap and Φ_A along the motion.
    #[test]
    fn contact_rows_are_gradients_of_gap_and_rolling_coordinate(
        i in 0..FINGERS,
        q in joint_angles(),
        qd in joint_rates(),
        pose in object_pose(),
        twist in object_twist(),
    ) {
        let model = Model::paper();
        let x = stack(&q, &pose);
        let v = stack(&qd, &twist);
        let c = frame(&model, i, &x, &v);
        let zero = Vector6::zeros();

        let d_fd = gradient6(|x| -frame(&model, i, x, &zero).gap, &x);
        let d = row6(&c.normal_row);
        let e = rel_err(&d, &d_fd, 0.0);
        prop_assert!(e <= 1e-6, "normal row {d} vs FD {d_fd}: {e}");

        let a_fd = gradient6(|x| frame(&model, i, x, &zero).rolling_coordinate, &x);
        let a = row6(&c.tangent_row);
        let e = rel_err(&a, &a_fd, 0.0);
        prop_assert!(e <= 1e-6, "rolling row {a} vs FD {a_fd}: {e}");

        // Rates along x(t) = x + t ẋ.
        let floor = 1e-2 * 0.1 * v.norm();
        let gap_rate = (frame(&model, i, &(x + v * H), &zero).gap
            - frame(&model, i, &(x - v * H), &zero).gap) / (2.0 * H);
        let e = rel_err_scalar(c.approach_velocity, -gap_rate, floor);
        prop_assert!(e <= 1e-6, "approach velocity: {e}");
        let roll_rate = (frame(&model, i, &(x + v * H), &zero).rolling_coordinate
            - frame(&model, i, &(x - v * H), &zero).rolling_coordinate) / (2.0 * H);
        let e = rel_err_scalar(c.slip_velocity, roll_rate, floor);
        prop_assert!(e <= 1e-6, "slip velocity: {e}");

        // The contact point is p_t + r n on the face, with Y its height in the object frame.
        let tip = model.fingers[i].tip_position(&q);
        let n = inward_normal(i, pose.z);
        prop_assert!((c.normal - n).norm() <= 1e-15);
        prop_assert!((c.point - (tip + n * model.fingers[i].tip_radius)).norm() <= 1e-15);
        let local = rot(-pose.z, c.point - Vector2::new(pose.x, pose.y));
        prop_assert!((c.point_in_object - local).norm() <= 1e-15);

        // The evaluation pipeline builds the same frame for the same finger and object.
        let mut state = grasp(&model, &[]);
        state.set_joint_angles(i, &q);
        state.set_joint_rates(i, &qd);
        state.position.fixed_rows_mut::<3>(OBJECT).copy_from(&pose);
        state.velocity.fixed_rows_mut::<3>(OBJECT).copy_from(&twist);
        let (_, _, contacts) = dynamics::kinematics_stage(&model, &state.position, &state.velocity);
        let p = &contacts[i];
        prop_assert!((row6(&p.normal_row) - d).norm() <= 1e-14 * d.norm());
        prop_assert!((row6(&p.tangent_row) - a).norm() <= 1e-14 * a.norm());
        prop_assert!((p.gap - c.gap).abs() <= 1e-15 && (p.rolling_coordinate - c.rolling_coordinate).abs() <= 1e-15);
        prop_assert!((p.normal_bias - c.normal_bias).abs() <= 1e-14 * (1.0 + c.normal_bias.abs()));
        prop_assert!((p.tangent_bias - c.tangent_bias).abs() <= 1e-14 * (1.0 + c.tangent_bias.abs()));
    }

    /// Ḋ ẋ and Ȧ ẋ are the rates of the rows along the motion, times ẋ.
    #[test]
    fn contact_velocity_products_are_row_rates_along_the_motion(
        i in 0..FINGERS,
        q in joint_angles(),
        qd in joint_rates(),
        pose in object_pose(),
        twist in object_twist(),
    ) {
        let model = Model::paper();
        let x = stack(&q, &pose);
        let v = stack(&qd, &twist);
        let c = frame(&model, i, &x, &v);
        let zero = Vector6::zeros();
        let plus = frame(&model, i, &(x + v * H), &zero);
        let minus = frame(&model, i, &(x - v * H), &zero);
        let floor = 1e-2 * 0.1 * v.norm_squared();

        let d_rate = (row6(&plus.normal_row) - row6(&minus.normal_row)) / (2.0 * H);
        let e = rel_err_scalar(c.normal_bias, d_rate.dot(&v), floor);
        prop_assert!(e <= 1e-6, "normal bias {} vs FD {}: {e}", c.normal_bias, d_rate.dot(&v));

        let a_rate = (row6(&plus.tangent_row) - row6(&minus.tangent_row)) / (2.0 * H);
        let e = rel_err_scalar(c.tangent_bias, a_rate.dot(&v), floor);
        prop_assert!(e <= 1e-6, "tangent bias {} vs FD {}: {e}", c.tangent_bias, a_rate.dot(&v));

        // Equivalently the second derivatives of −gap and Φ_A along x + t ẋ (a coarse check: a
        // second difference, along the unit direction with step 1e-4 to keep round-off small).
        let speed = v.norm();
        let (h2, w) = (1e-4, v / speed);
        let at = |s: f64| frame(&model, i, &(x + w * s), &zero);
        let (p2, m2, g0) = (at(h2), at(-h2), at(0.0));
        let gap_acc = -(p2.gap - 2.0 * g0.gap + m2.gap) / (h2 * h2) * speed * speed;
        prop_assert!(rel_err_scalar(c.normal_bias, gap_acc, floor) <= 1e-4);
        let roll_acc = (p2.rolling_coordinate - 2.0 * g0.rolling_coordinate
            + m2.rolling_coordinate) / (h2 * h2) * speed * speed;
        prop_assert!(rel_err_scalar(c.tangent_bias, roll_acc, floor) <= 1e-4);
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Passive grasp: energy and constraints conserved
// ---------------------------------------------------------------------------------------------

/// Largest relative energy drift and largest constraint violations over `t_end` of a passive
/// (weightless, undamped, unactuated) grasp by `which` started with a random consistent velocity.
fn passive_grasp_run(which: &[usize], seed: &[f64], t_end: f64) -> (f64, f64, f64, usize) {
    let model = weightless();
    let mut state = grasp(&model, which);
    consistent_velocity(&model, &mut state, seed, 1.0, 0.1);
    let e0 = mechanical_energy(&model, &state);
    assert!(e0 > 0.0);
    let records = integrate_fixed_modes(&model, &mut state, 0.0, t_end);
    assert!((state.time - t_end).abs() < 1e-12);
    let drift = records
        .iter()
        .map(|r| (r.energy - e0).abs() / e0)
        .fold(0.0, f64::max);
    let before = records
        .iter()
        .map(|r| r.violation_before)
        .fold(0.0, f64::max);
    let after = records
        .iter()
        .map(|r| r.violation_after)
        .fold(0.0, f64::max);
    (drift, before, after, records.len())
}

proptest! {
    #![proptest_config(small_config(6))]

    /// Four fingers rolling on the object, no gravity, no damping, no torques: 5 s of free
    /// motion of the closed chain conserve its kinetic energy and its contacts.
    #[test]
    fn passive_four_finger_grasp_conserves_energy_and_contacts(
        seed in prop::collection::vec(-1.0..1.0f64, DOF),
    ) {
        let (drift, before, after, steps) = passive_grasp_run(&[0, 1, 2, 3], &seed, 5.0);
        eprintln!("four fingers: energy drift {drift:e}, violation before projection {before:e}, after {after:e}, {steps} steps");
        prop_assert!(drift <= 1e-8, "relative energy drift {drift:e}");
        prop_assert!(before <= 1e-9, "constraint violation {before:e} m");
        prop_assert!(after <= 1e-9, "constraint violation after projection {after:e} m");
    }

    /// The giver's two fingers alone (receiver locked away), same passive motion.
    #[test]
    fn passive_two_finger_grasp_conserves_energy_and_contacts(
        seed in prop::collection::vec(-1.0..1.0f64, DOF),
    ) {
        let (drift, before, after, steps) = passive_grasp_run(&[0, 1], &seed, 5.0);
        eprintln!("two fingers: energy drift {drift:e}, violation before projection {before:e}, after {after:e}, {steps} steps");
        prop_assert!(drift <= 1e-8, "relative energy drift {drift:e}");
        prop_assert!(before <= 1e-9, "constraint violation {before:e} m");
        prop_assert!(after <= 1e-9, "constraint violation after projection {after:e} m");
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Damped grasp under gravity: energy balance
// ---------------------------------------------------------------------------------------------

/// Returns (largest energy increase between steps, largest |E0 − E − D|, D at the end, E0 − E at the end).
fn damped_grasp_run(which: &[usize], seed: &[f64], t_end: f64) -> (f64, f64, f64, f64) {
    let model = Model::paper();
    let k_v = 0.001;
    let mut state = grasp(&model, which);
    consistent_velocity(&model, &mut state, seed, 1.0, 0.1);
    let e0 = mechanical_energy(&model, &state);
    let records = integrate_fixed_modes(&model, &mut state, k_v, t_end);
    let mut rise: f64 = 0.0;
    let mut previous = e0;
    let mut imbalance: f64 = 0.0;
    for r in &records {
        rise = rise.max(r.energy - previous);
        previous = r.energy;
        imbalance = imbalance.max((e0 - r.energy - r.dissipated).abs());
        assert!(
            r.violation_before <= 1e-9,
            "violation {:e} at {}",
            r.violation_before,
            r.time
        );
    }
    let last = records.last().unwrap();
    (rise, imbalance, last.dissipated, e0 - last.energy)
}

proptest! {
    #![proptest_config(small_config(4))]

    /// Four fingers rolling on the object under gravity with only joint damping (u = −k_v q̇):
    /// the grasp collapses, and the mechanical energy lost equals ∫ k_v |q̇|² dt.
    #[test]
    fn damped_four_finger_grasp_loses_exactly_the_damping_work(
        seed in prop::collection::vec(-1.0..1.0f64, DOF),
    ) {
        let (rise, imbalance, dissipated, lost) = damped_grasp_run(&[0, 1, 2, 3], &seed, 3.0);
        eprintln!("four fingers, damped: largest step rise {rise:e} J, |E0 − E − D| ≤ {imbalance:e} J, D = {dissipated:e} J, E0 − E = {lost:e} J");
        prop_assert!(dissipated > 1e-3, "the grasp should collapse and dissipate: D = {dissipated:e} J");
        prop_assert!(rise <= 1e-12, "energy rose by {rise:e} J in one step");
        prop_assert!(imbalance <= 1e-9 * dissipated, "energy balance off by {imbalance:e} J of {dissipated:e} J");
    }

    /// The giver's two fingers alone, same law.
    #[test]
    fn damped_two_finger_grasp_loses_exactly_the_damping_work(
        seed in prop::collection::vec(-1.0..1.0f64, DOF),
    ) {
        let (rise, imbalance, dissipated, lost) = damped_grasp_run(&[0, 1], &seed, 3.0);
        eprintln!("two fingers, damped: largest step rise {rise:e} J, |E0 − E − D| ≤ {imbalance:e} J, D = {dissipated:e} J, E0 − E = {lost:e} J");
        prop_assert!(dissipated > 1e-3, "the grasp should collapse and dissipate: D = {dissipated:e} J");
        prop_assert!(rise <= 1e-12, "energy rose by {rise:e} J in one step");
        prop_assert!(imbalance <= 1e-9 * dissipated, "energy balance off by {imbalance:e} J of {dissipated:e} J");
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Contact multipliers at analytic static equilibria
// ---------------------------------------------------------------------------------------------

/// Finger torques that press finger `i`'s contact point on the object with force
/// F n_i + λ t_i (n_i the inward normal, t_i = R(π/2) n_i), from the geometry alone:
/// τ = J_vᵀ (F n + λ t) + r λ [1 1 1]ᵀ (a tangential force at the contact point, a distance r
/// along n from the tip centre, has moment r λ about it).
fn pressing_torques(
    model: &Model,
    i: usize,
    q: &Vector3<f64>,
    theta: f64,
    f: f64,
    lambda: f64,
) -> Vector3<f64> {
    let n = inward_normal(i, theta);
    let t = Vector2::new(-n.y, n.x);
    let r = model.fingers[i].tip_radius;
    model.fingers[i].tip_jacobian(q).transpose() * (n * f + t * lambda)
        + Vector3::repeat(r * lambda)
}

/// Static check: the fingers in `hands` at contact heights `heights` (object frame) on an
/// object at `pose`, pressed by grip forces `forces` (one per hand), at rest and weightless.
/// With the object in equilibrium, each hand's pair of forces is equal and opposite:
/// f_a = f_b = F, and the torque balance (p_oca − p_ocb) × (F n_a + λ t_a) = 0 gives
/// λ_a = λ_b = F (Y_b − Y_a) / l. Returns the largest relative force error and the largest
/// acceleration relative to what the torques alone would produce.
fn static_press(pose: Vector3<f64>, hands: &[([usize; 2], [f64; 2], f64)]) -> (f64, f64) {
    let model = weightless();
    let mut placements: [Option<Placement>; FINGERS] = [None; FINGERS];
    for (fingers, heights, _) in hands {
        for k in 0..2 {
            let i = fingers[k];
            placements[i] = Some(Placement {
                contact_height: heights[k],
                ..TABLE_II_PLACEMENTS[i]
            });
        }
    }
    let state = placed_state(&model, &pose, &placements, &parked()).unwrap();
    let mut torques = [Vector3::zeros(); FINGERS];
    let mut expected = [(0.0, 0.0); FINGERS];
    let l = model.object.width;
    for (fingers, heights, f) in hands {
        let lambda = f * (heights[1] - heights[0]) / l;
        for &i in fingers {
            torques[i] = pressing_torques(&model, i, &state.joint_angles(i), pose.z, *f, lambda);
            expected[i] = (*f, lambda);
        }
    }
    let ev = dynamics::evaluate(&model, &state, &torques).unwrap();
    let mut force_err: f64 = 0.0;
    let mut accel_err: f64 = 0.0;
    let mut max_force: f64 = 0.0;
    for (fingers, heights, f) in hands {
        for (k, &i) in fingers.iter().enumerate() {
            let (fe, le) = expected[i];
            assert!(
                ev.normal_force[i] > 0.0,
                "finger {} pushes but f = {}",
                i + 1,
                ev.normal_force[i]
            );
            force_err = force_err
                .max((ev.normal_force[i] - fe).abs() / fe)
                .max((ev.tangential_force[i] - le).abs() / fe);
            // The contact really is at the requested height.
            assert!((ev.contacts[i].point_in_object.y - heights[k]).abs() < 1e-12);
            // What the same torques would do to the free finger.
            let m = ev.finger_dynamics[i].mass;
            let free = m.cholesky().unwrap().solve(&torques[i]);
            accel_err = accel_err.max(ev.acceleration.fixed_rows::<3>(3 * i).norm() / free.norm());
        }
        max_force = max_force.max(*f);
    }
    // Object: relative to one finger's force acting alone on it.
    let o = &model.object;
    let a_o = ev.acceleration.fixed_rows::<3>(OBJECT);
    let scale = Vector3::new(
        max_force / o.mass,
        max_force / o.mass,
        max_force * 0.01 / o.inertia,
    );
    for k in 0..3 {
        accel_err = accel_err.max(a_o[k].abs() / scale[k]);
    }
    for i in 0..FINGERS {
        if placements[i].is_none() {
            assert_eq!(ev.normal_force[i], 0.0);
            assert_eq!(ev.acceleration.fixed_rows::<3>(3 * i).norm(), 0.0);
        }
    }
    (force_err, accel_err)
}

#[test]
fn two_fingers_pressing_at_equal_heights_hold_the_object_with_normal_force_only() {
    let pose = pose_vector(DEFAULT_OBJECT_POSE);
    let y = TABLE_II_PLACEMENTS[0].contact_height;
    let (force_err, accel_err) = static_press(pose, &[([0, 1], [y, y], 4.5)]);
    eprintln!("equal heights: force error {force_err:e}, acceleration {accel_err:e}");
    assert!(force_err <= 1e-9, "force error {force_err:e}");
    assert!(accel_err <= 1e-9, "acceleration {accel_err:e}");
}

proptest! {
    #![proptest_config(small_config(64))]

    /// Two fingers of the giver pressing at different heights: f = F and λ = F (Y_b − Y_a)/l.
    #[test]
    fn two_fingers_pressing_at_unequal_heights_need_tangential_force_f_dy_over_l(
        grip in 0.2..10.0f64,
        heights in prop::array::uniform2(-0.012..0.0f64),
        theta in -0.15..0.15f64,
    ) {
        let pose = Vector3::new(DEFAULT_OBJECT_POSE[0], DEFAULT_OBJECT_POSE[1], theta);
        let (force_err, accel_err) = static_press(pose, &[([0, 1], heights, grip)]);
        prop_assert!(force_err <= 1e-9, "force error {force_err:e}");
        prop_assert!(accel_err <= 1e-9, "acceleration {accel_err:e}");
    }

    /// Both hands pressing, each pair balanced on its own, at the Table II contact heights
    /// shifted at random: all eight multipliers are the analytic ones.
    #[test]
    fn four_fingers_pressing_in_two_balanced_pairs_have_analytic_multipliers(
        giver_grip in 0.2..10.0f64,
        receiver_grip in 0.2..10.0f64,
        shifts in prop::array::uniform4(-0.002..0.002f64),
    ) {
        let pose = pose_vector(DEFAULT_OBJECT_POSE);
        let y = |i: usize| TABLE_II_PLACEMENTS[i].contact_height + shifts[i];
        let (force_err, accel_err) = static_press(
            pose,
            &[([0, 1], [y(0), y(1)], giver_grip), ([2, 3], [y(2), y(3)], receiver_grip)],
        );
        prop_assert!(force_err <= 1e-9, "force error {force_err:e}");
        prop_assert!(accel_err <= 1e-9, "acceleration {accel_err:e}");
    }
}

/// Pulling the fingertips away with the same torques reversed gives negative (tensile)
/// multipliers: f > 0 really means compression.
#[test]
fn fingers_pulling_away_from_the_faces_give_tensile_multipliers() {
    let model = weightless();
    let pose = pose_vector(DEFAULT_OBJECT_POSE);
    let state = grasp(&model, &[0, 1]);
    let y = [0, 1].map(|i| TABLE_II_PLACEMENTS[i].contact_height);
    let f = 2.0;
    let lambda = f * (y[1] - y[0]) / model.object.width;
    let mut torques = [Vector3::zeros(); FINGERS];
    for i in 0..2 {
        torques[i] = -pressing_torques(&model, i, &state.joint_angles(i), pose.z, f, lambda);
    }
    let ev = dynamics::evaluate(&model, &state, &torques).unwrap();
    for i in 0..2 {
        assert!(ev.normal_force[i] < 0.0);
        assert!(
            (ev.normal_force[i] + f).abs() <= 1e-9 * f,
            "f_{} = {}",
            i + 1,
            ev.normal_force[i]
        );
        assert!((ev.tangential_force[i] + lambda).abs() <= 1e-9 * f);
    }
}

// ---------------------------------------------------------------------------------------------
// 6. Free fall
// ---------------------------------------------------------------------------------------------

/// Fingers 1 and 2 spread wide apart (tips about 0.1 m apart, 0.079 m up), clear of an upright
/// object between them.
fn spread_giver() -> [Vector3<f64>; 2] {
    [
        Vector3::new(PI / 2.0 + 0.5, 0.0, 0.0),
        Vector3::new(PI / 2.0 - 0.5, 0.0, 0.0),
    ]
}

/// A state with every contact separated: fingers 1, 2 unlocked at `giver` (at rest), 3, 4
/// locked, the object at `pose` moving with `twist`.
fn free_object_state(pose: Vector3<f64>, twist: Vector3<f64>, giver: [Vector3<f64>; 2]) -> State {
    let mut parked = parked();
    parked[0] = giver[0];
    parked[1] = giver[1];
    let mut state = placed_state(&Model::paper(), &pose, &[None; FINGERS], &parked).unwrap();
    state.locked = [false, false, true, true];
    state.velocity[OBJECT] = twist.x;
    state.velocity[OBJECT + 1] = twist.y;
    state.velocity[OBJECT + 2] = twist.z;
    state
}

proptest! {
    #![proptest_config(small_config(64))]

    /// With every contact open the object's acceleration is exactly (0, −g, 0), whatever the
    /// fingers do and however the object moves.
    #[test]
    fn object_accelerates_at_minus_g_when_all_contacts_open(
        pose in object_pose(),
        twist in object_twist(),
        q in prop::array::uniform2(joint_angles()),
        qd in prop::array::uniform2(joint_rates()),
        torques in prop::array::uniform2(prop::array::uniform3(-0.1..0.1f64).prop_map(Vector3::from)),
    ) {
        let model = Model::paper();
        let mut state = free_object_state(pose, twist, q);
        state.set_joint_rates(0, &qd[0]);
        state.set_joint_rates(1, &qd[1]);
        let u = [torques[0], torques[1], Vector3::zeros(), Vector3::zeros()];
        let ev = dynamics::evaluate(&model, &state, &u).unwrap();
        let a = ev.acceleration.fixed_rows::<3>(OBJECT).into_owned();
        let g = model.gravity;
        prop_assert!(a.x.abs() <= 1e-12 * g && (a.y + g).abs() <= 1e-12 * g && a.z.abs() <= 1e-12 * g,
            "object acceleration {a}");
        prop_assert!(ev.normal_force.iter().chain(ev.tangential_force.iter()).all(|&f| f == 0.0));
        // The free fingers obey their own unconstrained dynamics M q̈ = u − C q̇ − g.
        for i in 0..2 {
            let d = model.fingers[i].dynamics(&q[i], &qd[i], g);
            let residual = d.mass * ev.acceleration.fixed_rows::<3>(3 * i) + d.coriolis + d.gravity - u[i];
            let scale = u[i].norm() + d.coriolis.norm() + d.gravity.norm();
            prop_assert!(residual.norm() <= 1e-12 * scale, "finger {} residual {residual}", i + 1);
        }
        // Locked fingers do not move.
        prop_assert!(ev.acceleration.fixed_rows::<6>(6).norm() == 0.0);
    }
}

struct Trajectory(Vec<(f64, Vector3<f64>, Vector3<f64>)>);

impl Observer for Trajectory {
    fn sample(&mut self, s: &Sample) {
        let st = s.state;
        self.0.push((
            st.time,
            st.position.fixed_rows::<3>(OBJECT).into_owned(),
            st.velocity.fixed_rows::<3>(OBJECT).into_owned(),
        ));
    }
}

/// A full `Simulation` of an object released well above the giver's spread, gravity-compensated
/// fingers: the object's trajectory is the exact parabola.
#[test]
fn object_falls_freely_when_all_contacts_open() {
    let model = Model::paper();
    let (p0, v0) = (
        Vector3::new(0.01, 0.3, 0.0),
        Vector3::new(0.004, 0.05, 0.02),
    );
    let state = free_object_state(p0, v0, spread_giver());
    let hands = common::paper_hands(&model);
    // Holding with no grip and no load term: the giver's fingers only compensate their weight.
    let giver = common::holding_giver();
    let options = Options {
        end_time: 0.2,
        record_interval: Some(1e-3),
        ..Options::default()
    };
    let mut sim = Simulation::new(model, state, hands, giver, None, options);
    let mut obs = Trajectory(Vec::new());
    let report = sim.run(&mut obs);
    assert_eq!(report.termination, Termination::EndTime);
    assert!(
        report
            .events
            .iter()
            .all(|e| matches!(e.kind, EventKind::Phase(_))),
        "no contact event expected: {:?}",
        report.events
    );
    assert!(sim
        .data
        .state
        .modes
        .iter()
        .all(|m| *m == ContactMode::Separated));
    assert!(obs.0.len() >= 200);
    let g = model.gravity;
    let mut worst_p: f64 = 0.0;
    let mut worst_v: f64 = 0.0;
    let mut check = |t: f64, p: &Vector3<f64>, v: &Vector3<f64>| {
        let p_exact = p0 + v0 * t - Vector3::new(0.0, 0.5 * g * t * t, 0.0);
        let v_exact = v0 - Vector3::new(0.0, g * t, 0.0);
        worst_p = worst_p.max((p - p_exact).amax());
        worst_v = worst_v.max((v - v_exact).amax());
    };
    for (t, p, v) in &obs.0 {
        check(*t, p, v);
    }
    let s = sim.data.state;
    check(
        s.time,
        &s.position.fixed_rows::<3>(OBJECT).into_owned(),
        &s.velocity.fixed_rows::<3>(OBJECT).into_owned(),
    );
    eprintln!("free fall over 0.2 s: position error {worst_p:e} m, velocity error {worst_v:e} m/s, {} steps", report.stats.steps);
    // ÿ = −g to 1e-12 relative: over T = 0.2 s that is 1e-12 g T²/2 ≈ 2e-13 m and 2e-12 m/s,
    // plus round-off of the 0.1 m coordinates.
    assert!(
        worst_p <= 1e-13 + 1e-12 * 0.5 * g * 0.04,
        "position error {worst_p:e} m"
    );
    assert!(
        worst_v <= 1e-14 + 1e-12 * g * 0.2,
        "velocity error {worst_v:e} m/s"
    );
    // The fingers, gravity-compensated and at rest, stayed where they were.
    for i in 0..2 {
        assert!((s.joint_angles(i) - spread_giver()[i]).amax() <= 1e-12);
    }
}
