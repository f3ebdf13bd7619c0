//! The constrained dynamics of paper eq. (5), solved exactly for ẍ and the multipliers together.
//!
//! ```text
//! M_s ẍ + h(x, ẋ) + Σ_k c_k Λ_k = u        (c_k: force column of multiplier k)
//!          a_k ẍ + ȧ_k ẋ = 0                (a_k: active constraint row k)
//! ```
//!
//! with M_s = diag(M_1, …, M_4, m_o, m_o, I_o) and h = [C_i q̇_i + g_i; 0; m_o g; 0]. For a rolling
//! contact both rows are active and each multiplier's column is its own row: f_i on D_i, λ_i on
//! A_i. For a sliding contact only D_i is a row, and the Coulomb force rides on the normal
//! multiplier: its column is D_i + μ σ_i A_i, so that λ_i = μ σ_i f_i with σ_i the sign of the
//! slip velocity (docs/model.md, "Constrained dynamics"). Because M_s is block-diagonal, the Schur complement
//! S = [a_k M_s⁻¹ c_lᵀ] (at most 8×8) is assembled from 3×3 finger blocks and the object's
//! diagonal, and solved by LU in fixed-size storage: no allocation.
//!
//! Sign: f_i > 0 is compressive (the finger pushes the object along n_ci, eq. 5).

use super::contact::{contact_frame_with, ContactFrame, Row};
use crate::model::{FingerDynamics, FingerKinematics, Model, FINGERS, OBJECT};
use crate::state::{ContactMode, Coordinates, State};
use nalgebra::{Matrix2x3, Matrix3, SVector, Vector2, Vector3};

/// Number of constraint slots: a normal and a tangential one per finger.
pub const SLOTS: usize = 2 * FINGERS;

/// A numerical failure of the constrained solve.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// The active constraint rows are (numerically) dependent, or a mass matrix is singular.
    #[error("the constraint system is singular at t = {time:.9} s")]
    SingularConstraintSystem {
        /// Time of the evaluation [s].
        time: f64,
    },
}

/// Everything one evaluation of the dynamics derives from (t, x, ẋ, modes, u), grouped by the
/// stage that writes it: kinematics, then contacts, then the constrained solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// Kinematics of each finger (stage 1).
    pub kinematics: [FingerKinematics; FINGERS],
    /// Mass matrix, Coriolis and gravity torques of each finger (stage 1).
    pub finger_dynamics: [FingerDynamics; FINGERS],
    /// Contact frames, gaps and rows of each finger (stage 2), evaluated whatever the mode.
    pub contacts: [ContactFrame; FINGERS],
    /// Generalised accelerations ẍ (stage 3).
    pub acceleration: Coordinates,
    /// Normal contact forces f_i [N] (zero for separated contacts); f_i > 0 compresses.
    pub normal_force: [f64; FINGERS],
    /// Tangential contact forces λ_i along t_ci [N] (the force on the finger is −λ_i t_ci).
    pub tangential_force: [f64; FINGERS],
    /// Power dissipated by sliding friction, Σ μ f_i |A_i ẋ| [W].
    pub friction_power: f64,
    /// Joint angles at which a locked finger's kinematics and dynamics were last computed
    /// (they do not change while it stays locked there).
    locked_at: [Option<Vector3<f64>>; FINGERS],
}

impl Evaluation {
    /// An evaluation with every field zero, to be written by [`evaluate_into`].
    pub fn zeroed() -> Self {
        let kin = FingerKinematics {
            tip: Vector2::zeros(),
            orientation: 0.0,
            jacobian: Matrix2x3::zeros(),
            tip_velocity: Vector2::zeros(),
            angular_velocity: 0.0,
            tip_bias: Vector2::zeros(),
        };
        let dynm = FingerDynamics {
            mass: Matrix3::zeros(),
            coriolis: Vector3::zeros(),
            gravity: Vector3::zeros(),
        };
        Evaluation {
            kinematics: [kin; FINGERS],
            finger_dynamics: [dynm; FINGERS],
            contacts: [ContactFrame::default(); FINGERS],
            acceleration: Coordinates::zeros(),
            normal_force: [0.0; FINGERS],
            tangential_force: [0.0; FINGERS],
            friction_power: 0.0,
            locked_at: [None; FINGERS],
        }
    }
}

/// The stage-1 and stage-2 quantities: kinematics, finger dynamics and contact frames.
pub fn kinematics_stage(
    model: &Model,
    x: &Coordinates,
    v: &Coordinates,
) -> (
    [FingerKinematics; FINGERS],
    [FingerDynamics; FINGERS],
    [ContactFrame; FINGERS],
) {
    let mut e = Evaluation::zeroed();
    kinematics_stage_into(model, x, v, &mut e);
    (e.kinematics, e.finger_dynamics, e.contacts)
}

/// Writes the stage-1 and stage-2 quantities into `e`, every contact frame on the edge facing
/// its finger ([`crate::model::default_edge`]).
pub fn kinematics_stage_into(model: &Model, x: &Coordinates, v: &Coordinates, e: &mut Evaluation) {
    let features = std::array::from_fn(|i| {
        Some(crate::model::Feature::Edge(crate::model::default_edge(
            &model.object,
            i,
        )))
    });
    stage_into(model, x, v, &[false; FINGERS], &features, e);
}

/// The stage-1 and stage-2 quantities of `state`: each touching contact's frame on its feature,
/// each separated one's on the feature nearest its tip (a locked finger's on its last feature).
pub fn state_stage(
    model: &Model,
    state: &State,
) -> (
    [FingerKinematics; FINGERS],
    [FingerDynamics; FINGERS],
    [ContactFrame; FINGERS],
) {
    let mut e = Evaluation::zeroed();
    state_kinematics_into(model, state, &mut e);
    (e.kinematics, e.finger_dynamics, e.contacts)
}

/// The stages 1 and 2 of `state` into `e`, as [`state_stage`]: a locked finger's kinematics and
/// dynamics are kept from the last evaluation into `e` when it is still at the same joint angles.
pub fn state_kinematics_into(model: &Model, state: &State, e: &mut Evaluation) {
    // A locked finger cannot strike the object: its frame stays on its last feature.
    let features = std::array::from_fn(|i| {
        (state.modes[i].touching() || state.locked[i]).then_some(state.features[i])
    });
    stage_into(
        model,
        &state.position,
        &state.velocity,
        &state.locked,
        &features,
        e,
    );
}

fn stage_into(
    model: &Model,
    x: &Coordinates,
    v: &Coordinates,
    locked: &[bool; FINGERS],
    features: &[Option<crate::model::Feature>; FINGERS],
    e: &mut Evaluation,
) {
    let pose = x.fixed_rows::<3>(OBJECT).into_owned();
    let twist = v.fixed_rows::<3>(OBJECT).into_owned();
    let sc = pose.z.sin_cos();
    for i in 0..FINGERS {
        let q = x.fixed_rows::<3>(3 * i).into_owned();
        let qd = v.fixed_rows::<3>(3 * i).into_owned();
        let cached = locked[i] && qd == Vector3::zeros() && e.locked_at[i] == Some(q);
        if !cached {
            let (k, d) = model.fingers[i].evaluate(&q, &qd, model.gravity);
            e.kinematics[i] = k;
            e.finger_dynamics[i] = d;
            e.locked_at[i] = (locked[i] && qd == Vector3::zeros()).then_some(q);
        }
        e.contacts[i] = contact_frame_with(
            model,
            i,
            features[i],
            &e.kinematics[i],
            &qd,
            &pose,
            &twist,
            sc,
        );
    }
}

/// Inverse mass blocks of the fingers (zero for locked fingers) and of the object.
fn inverse_masses(
    model: &Model,
    state: &State,
    dynm: &[FingerDynamics; FINGERS],
) -> Option<([Matrix3<f64>; FINGERS], Vector3<f64>)> {
    let mut minv = [Matrix3::zeros(); FINGERS];
    for i in 0..FINGERS {
        if !state.locked[i] {
            minv[i] = dynm[i].mass.try_inverse()?;
        }
    }
    let o = &model.object;
    Some((
        minv,
        Vector3::new(1.0 / o.mass, 1.0 / o.mass, 1.0 / o.inertia),
    ))
}

/// Rows and force columns of the active constraints, by slot (2i normal, 2i+1 rolling).
#[inline]
fn active_rows(
    model: &Model,
    state: &State,
    contacts: &[ContactFrame; FINGERS],
) -> ([Option<Row>; SLOTS], [Option<Row>; SLOTS]) {
    let mut rows = [None; SLOTS];
    let mut cols = [None; SLOTS];
    for i in 0..FINGERS {
        let c = &contacts[i];
        match state.modes[i] {
            ContactMode::Rolling => {
                rows[2 * i] = Some(c.normal_row);
                cols[2 * i] = Some(c.normal_row);
                rows[2 * i + 1] = Some(c.tangent_row);
                cols[2 * i + 1] = Some(c.tangent_row);
            }
            ContactMode::Sliding(dir) => {
                let kappa = model.friction.mu() * dir.sign();
                rows[2 * i] = Some(c.normal_row);
                cols[2 * i] = Some(c.normal_row.plus(&c.tangent_row.scaled(kappa)));
            }
            ContactMode::Separated => {}
        }
    }
    (rows, cols)
}

/// The Schur complement S_kl = a_k M_s⁻¹ c_lᵀ (identity on inactive slots) and the columns
/// M_s⁻¹ c_l split into finger and object parts.
struct Schur {
    matrix: [[f64; SLOTS]; SLOTS],
    active: [bool; SLOTS],
    symmetric: bool,
    finger_cols: [Vector3<f64>; SLOTS],
    object_cols: [Vector3<f64>; SLOTS],
}

#[inline]
fn schur(
    minv: &[Matrix3<f64>; FINGERS],
    minv_object: &Vector3<f64>,
    rows: &[Option<Row>; SLOTS],
    cols: &[Option<Row>; SLOTS],
) -> Schur {
    let mut finger_cols = [Vector3::zeros(); SLOTS];
    let mut object_cols = [Vector3::zeros(); SLOTS];
    let mut active = [false; SLOTS];
    let mut symmetric = true;
    for l in 0..SLOTS {
        if let (Some(c), Some(r)) = (&cols[l], &rows[l]) {
            finger_cols[l] = minv[l / 2] * c.finger;
            object_cols[l] = minv_object.component_mul(&c.object);
            active[l] = true;
            symmetric &= c == r;
        }
    }
    let mut matrix = [[0.0; SLOTS]; SLOTS];
    for k in 0..SLOTS {
        let Some(a) = &rows[k] else {
            matrix[k][k] = 1.0;
            continue;
        };
        let first = if symmetric { k } else { 0 };
        for l in first..SLOTS {
            if !active[l] {
                continue;
            }
            let mut v = a.object.dot(&object_cols[l]);
            if k / 2 == l / 2 {
                v += a.finger.dot(&finger_cols[l]);
            }
            matrix[k][l] = v;
            if symmetric {
                matrix[l][k] = v;
            }
        }
    }
    Schur {
        matrix,
        active,
        symmetric,
        finger_cols,
        object_cols,
    }
}

/// Solves `S Λ = rhs` (Λ = 0 on the inactive slots, where S is the identity and the right side
/// is ignored), failing when a pivot vanishes relative to S's largest diagonal entry. A symmetric
/// S (no sliding contact: every force column is its row, and S = a M_s⁻¹ aᵀ is positive definite
/// for independent rows) is solved by Cholesky; otherwise by Gaussian elimination with partial
/// pivoting.
#[inline]
fn solve_schur(
    schur: &Schur,
    rhs: &SVector<f64, SLOTS>,
    time: f64,
) -> Result<SVector<f64, SLOTS>, DynamicsError> {
    // The active slots, compacted: the inactive ones are identity rows and columns with a zero
    // right side, which add exact zeros to every operation of the full solve.
    let mut slot = [0usize; SLOTS];
    let mut n = 0;
    for k in 0..SLOTS {
        if schur.active[k] {
            slot[n] = k;
            n += 1;
        }
    }
    let x = match n {
        0 => Some([0.0; SLOTS]),
        1 => solve_active::<1>(schur, &slot, rhs),
        2 => solve_active::<2>(schur, &slot, rhs),
        3 => solve_active::<3>(schur, &slot, rhs),
        4 => solve_active::<4>(schur, &slot, rhs),
        5 => solve_active::<5>(schur, &slot, rhs),
        6 => solve_active::<6>(schur, &slot, rhs),
        7 => solve_active::<7>(schur, &slot, rhs),
        _ => solve_active::<SLOTS>(schur, &slot, rhs),
    }
    .ok_or(DynamicsError::SingularConstraintSystem { time })?;
    let mut sol = SVector::<f64, SLOTS>::zeros();
    for r in 0..n {
        sol[slot[r]] = x[r];
    }
    Ok(sol)
}

/// The solve of [`solve_schur`] over its `M` active slots `slot[..M]` (their Λ, by position),
/// or None when a pivot vanishes or Λ is not finite.
#[inline]
fn solve_active<const M: usize>(
    schur: &Schur,
    slot: &[usize; SLOTS],
    rhs: &SVector<f64, SLOTS>,
) -> Option<[f64; SLOTS]> {
    let mut a = [[0.0f64; M]; M];
    let mut b = [0.0f64; M];
    let mut scale = 0.0f64;
    // Every slot active: the slots in order (known at compile time).
    let at = |r: usize| if M == SLOTS { r } else { slot[r] };
    for r in 0..M {
        for c in 0..M {
            a[r][c] = schur.matrix[at(r)][at(c)];
        }
        b[r] = rhs[at(r)];
        scale = scale.max(a[r][r].abs());
    }
    let tiny = 1e-13 * scale;
    let mut x = [0.0f64; SLOTS];
    if schur.symmetric {
        // a ← L (lower triangle), S = L Lᵀ.
        for j in 0..M {
            let mut d = a[j][j];
            for k in 0..j {
                d -= a[j][k] * a[j][k];
            }
            if d.is_nan() || d <= tiny {
                return None;
            }
            let l = d.sqrt();
            a[j][j] = l;
            let inv = 1.0 / l;
            for i in j + 1..M {
                let mut v = a[i][j];
                for k in 0..j {
                    v -= a[i][k] * a[j][k];
                }
                a[i][j] = v * inv;
            }
        }
        for i in 0..M {
            let mut v = b[i];
            for k in 0..i {
                v -= a[i][k] * b[k];
            }
            b[i] = v / a[i][i];
        }
        for i in (0..M).rev() {
            let mut v = b[i];
            for k in i + 1..M {
                v -= a[k][i] * x[k];
            }
            x[i] = v / a[i][i];
        }
    } else {
        for col in 0..M {
            let mut p = col;
            for r in col + 1..M {
                if a[r][col].abs() > a[p][col].abs() {
                    p = r;
                }
            }
            if a[p][col].is_nan() || a[p][col].abs() <= tiny {
                return None;
            }
            a.swap(col, p);
            b.swap(col, p);
            let inv = 1.0 / a[col][col];
            for r in col + 1..M {
                let f = a[r][col] * inv;
                for c in col..M {
                    a[r][c] -= f * a[col][c];
                }
                b[r] -= f * b[col];
            }
        }
        for r in (0..M).rev() {
            let mut v = b[r];
            for c in r + 1..M {
                v -= a[r][c] * x[c];
            }
            x[r] = v / a[r][r];
        }
    }
    x[..M].iter().all(|v| v.is_finite()).then_some(x)
}

/// Applies Δẋ = −M_s⁻¹ Σ_l c_l Λ_l to `target` (finger parts for unlocked fingers only).
fn apply_columns(
    target: &mut Coordinates,
    schur: &Schur,
    lambda: &SVector<f64, SLOTS>,
    scale: f64,
) {
    for l in 0..SLOTS {
        let m = lambda[l] * scale;
        if m == 0.0 {
            continue;
        }
        let i = l / 2;
        for r in 0..3 {
            target[3 * i + r] -= schur.finger_cols[l][r] * m;
            target[OBJECT + r] -= schur.object_cols[l][r] * m;
        }
    }
}

/// One evaluation of the constrained dynamics at `state` under joint torques `torques`.
pub fn evaluate(
    model: &Model,
    state: &State,
    torques: &[Vector3<f64>; FINGERS],
) -> Result<Evaluation, DynamicsError> {
    let mut e = Evaluation::zeroed();
    evaluate_into(model, state, torques, &mut e)?;
    Ok(e)
}

/// [`evaluate`], writing into `e` (no copies of the evaluation).
pub fn evaluate_into(
    model: &Model,
    state: &State,
    torques: &[Vector3<f64>; FINGERS],
    e: &mut Evaluation,
) -> Result<(), DynamicsError> {
    state_kinematics_into(model, state, e);
    solve_into(model, state, torques, e)
}

/// Stage 3 of [`evaluate_into`]: the constrained solve, from the kinematics and contacts already
/// in `e` (written by [`kinematics_stage_into`] for this state).
pub fn solve_into(
    model: &Model,
    state: &State,
    torques: &[Vector3<f64>; FINGERS],
    e: &mut Evaluation,
) -> Result<(), DynamicsError> {
    let time = state.time;
    let (minv, minv_object) = inverse_masses(model, state, &e.finger_dynamics)
        .ok_or(DynamicsError::SingularConstraintSystem { time })?;

    // Unconstrained accelerations z = M_s⁻¹ (u − h).
    let mut z = Coordinates::zeros();
    for i in 0..FINGERS {
        if state.locked[i] {
            continue;
        }
        let d = &e.finger_dynamics[i];
        let zi = minv[i] * (torques[i] - d.coriolis - d.gravity);
        z.fixed_rows_mut::<3>(3 * i).copy_from(&zi);
    }
    z[OBJECT + 1] = -model.gravity;

    let contacts = &e.contacts;
    let (rows, cols) = active_rows(model, state, contacts);
    let schur = schur(&minv, &minv_object, &rows, &cols);
    let mut rhs = SVector::<f64, SLOTS>::zeros();
    let zo = z.fixed_rows::<3>(OBJECT).into_owned();
    for k in 0..SLOTS {
        let Some(a) = &rows[k] else { continue };
        let i = k / 2;
        let zi = z.fixed_rows::<3>(3 * i).into_owned();
        let bias = if k % 2 == 0 {
            contacts[i].normal_bias
        } else {
            contacts[i].tangent_bias
        };
        rhs[k] = a.dot(&zi, &zo) + bias;
    }
    let lambda = solve_schur(&schur, &rhs, time)?;
    e.acceleration = z;
    apply_columns(&mut e.acceleration, &schur, &lambda, 1.0);

    e.friction_power = 0.0;
    for i in 0..FINGERS {
        let (f, l) = match state.modes[i] {
            ContactMode::Rolling => (lambda[2 * i], lambda[2 * i + 1]),
            ContactMode::Sliding(dir) => {
                let f = lambda[2 * i];
                let l = model.friction.mu() * dir.sign() * f;
                e.friction_power += l * e.contacts[i].slip_velocity;
                (f, l)
            }
            ContactMode::Separated => (0.0, 0.0),
        };
        e.normal_force[i] = f;
        e.tangential_force[i] = l;
    }
    Ok(())
}

/// Largest violation of the active position-level constraints at `state` [m]: |g_i| for
/// touching contacts and |Φ_A,i − C_i| for rolling ones.
pub fn constraint_violation(model: &Model, state: &State) -> f64 {
    let (_, _, contacts) = state_stage(model, state);
    let mut worst: f64 = 0.0;
    for i in 0..FINGERS {
        match state.modes[i] {
            ContactMode::Rolling => {
                worst = worst
                    .max(contacts[i].gap.abs())
                    .max((contacts[i].rolling_coordinate - state.rolling_reference[i]).abs());
            }
            ContactMode::Sliding(_) => worst = worst.max(contacts[i].gap.abs()),
            ContactMode::Separated => {}
        }
    }
    worst
}

/// Projects `state` onto its active constraints: positions by Gauss–Newton steps of least
/// kinetic-energy-metric change (Δx = −M_s⁻¹ aᵀ (a M_s⁻¹ aᵀ)⁻¹ Φ), then velocities onto a ẋ = 0
/// the same way. Returns the largest position violation found before projecting [m].
pub fn project(model: &Model, state: &mut State) -> Result<f64, DynamicsError> {
    let before = project_position(model, state)?;
    project_velocity(model, state)?;
    Ok(before)
}

/// The position part of [`project`]: returns the largest violation before projecting [m].
pub fn project_position(model: &Model, state: &mut State) -> Result<f64, DynamicsError> {
    let time = state.time;
    let mut before = None;
    for _ in 0..4 {
        let (_, dynm, contacts) = state_stage(model, state);
        let (minv, minv_object) = inverse_masses(model, state, &dynm)
            .ok_or(DynamicsError::SingularConstraintSystem { time })?;
        let mut residual = SVector::<f64, SLOTS>::zeros();
        let mut rows = [None; SLOTS];
        for i in 0..FINGERS {
            if state.modes[i].touching() {
                rows[2 * i] = Some(contacts[i].normal_row);
                residual[2 * i] = -contacts[i].gap;
            }
            if state.modes[i] == ContactMode::Rolling {
                rows[2 * i + 1] = Some(contacts[i].tangent_row);
                residual[2 * i + 1] = contacts[i].rolling_coordinate - state.rolling_reference[i];
            }
        }
        let worst = residual.amax();
        before.get_or_insert(worst);
        if worst < 1e-15 {
            break;
        }
        let s = schur(&minv, &minv_object, &rows, &rows);
        let lambda = solve_schur(&s, &residual, time)?;
        apply_columns(&mut state.position, &s, &lambda, 1.0);
    }
    Ok(before.unwrap_or(0.0))
}

/// Projects the velocities onto the active velocity constraints a ẋ = 0 by impulses along the
/// contacts' force columns: least change in the kinetic-energy metric for rolling contacts (this
/// removes energy, never adds it), and for a sliding contact a normal impulse P carrying its
/// Coulomb impulse μ σ P along the tangent. Returns the normal and tangential impulse of each
/// contact [N·s] (the tangential one along t_ci; the impulse on the finger is its negative).
pub fn project_velocity(
    model: &Model,
    state: &mut State,
) -> Result<([f64; FINGERS], [f64; FINGERS]), DynamicsError> {
    let time = state.time;
    let (_, dynm, contacts) = state_stage(model, state);
    let (minv, minv_object) = inverse_masses(model, state, &dynm)
        .ok_or(DynamicsError::SingularConstraintSystem { time })?;
    let (rows, cols) = active_rows(model, state, &contacts);
    let mut rhs = SVector::<f64, SLOTS>::zeros();
    for i in 0..FINGERS {
        rhs[2 * i] = contacts[i].approach_velocity;
        rhs[2 * i + 1] = contacts[i].slip_velocity;
    }
    let s = schur(&minv, &minv_object, &rows, &cols);
    let impulse = solve_schur(&s, &rhs, time)?;
    apply_columns(&mut state.velocity, &s, &impulse, 1.0);
    let mut normal = [0.0; FINGERS];
    let mut tangential = [0.0; FINGERS];
    for i in 0..FINGERS {
        normal[i] = impulse[2 * i];
        tangential[i] = match state.modes[i] {
            ContactMode::Rolling => impulse[2 * i + 1],
            ContactMode::Sliding(dir) => model.friction.mu() * dir.sign() * impulse[2 * i],
            ContactMode::Separated => 0.0,
        };
    }
    Ok((normal, tangential))
}

/// Kinetic energy ½ ẋᵀ M_s ẋ of fingers (locked ones included) and object [J].
pub fn kinetic_energy(model: &Model, state: &State) -> f64 {
    let mut e = 0.0;
    for i in 0..FINGERS {
        e += model.fingers[i].kinetic_energy(&state.joint_angles(i), &state.joint_rates(i));
    }
    let o = &model.object;
    e + 0.5 * o.mass * state.object_velocity().norm_squared()
        + 0.5 * o.inertia * state.object_angular_velocity().powi(2)
}

/// Gravitational potential energy of fingers and object, measured from y = 0 [J].
pub fn potential_energy(model: &Model, state: &State) -> f64 {
    let mut e = 0.0;
    for i in 0..FINGERS {
        e += model.fingers[i].potential_energy(&state.joint_angles(i), model.gravity);
    }
    e + model.object.mass * model.gravity * state.object_position().y
}
