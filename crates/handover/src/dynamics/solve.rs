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
//! slip velocity (docs/model.md, "Constrained dynamics"). The Schur complement
//! S = [a_k M_s⁻¹ c_lᵀ] (at most 8×8) couples the contacts only through the object, because M_s
//! is block-diagonal: each finger's block of one or two rows is eliminated on its own, leaving
//! one 3×3 system for the object's acceleration; when a finger's block is (nearly) singular, S is
//! assembled from 3×3 finger blocks and the object's diagonal and factored whole (Cholesky when
//! symmetric, LU otherwise). Fixed-size storage throughout: no allocation.
//!
//! Sign: f_i > 0 is compressive (the finger pushes the object along n_ci, eq. 5).

use super::contact::{contact_frame_with, contact_rows_into, ContactFrame, Row};
use crate::model::finger::{evaluate_four_near, InertiaTerms, LinkLanes};
use crate::model::{
    Directions, FingerDynamics, FingerKinematics, LinkDirections, Model, FINGERS, OBJECT,
};
use crate::state::{ContactMode, Coordinates, State};
use nalgebra::{Matrix3, SVector, Vector2, Vector3};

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
    /// Each finger's link directions at its last evaluation with every frame
    /// ([`Frames::All`]), from which the inner stages ([`Frames::Touching`]) rotate theirs.
    link_reference: [LinkDirections; FINGERS],
    /// The same, lane by lane (one lane per finger), as the inner stages read them.
    link_lanes: LinkLanes,
    /// The object's angle θ_o [rad] at that evaluation and [cos θ_o, sin θ_o].
    object_reference: (f64, Vector2<f64>),
    /// The active constraint slots of the last solve, kept while the contact modes stay.
    active: Kept<KeptSlots>,
    /// The fingers' inertia terms while an integrator holds them for a step's stages
    /// ([`Self::hold_inertia_terms`]; None: each evaluation computes them).
    inertia: Kept<Option<[InertiaTerms; FINGERS]>>,
}

/// What an [`Evaluation`] keeps to save work, not a result of it: any two compare equal.
#[derive(Debug, Clone, Copy)]
struct Kept<T>(T);

impl<T> PartialEq for Kept<T> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// The active constraint slots of the last solve and the contact modes and μ they are of: the
/// modes change only at events, so that the steps between them find the slots here.
#[derive(Debug, Clone, Copy)]
struct KeptSlots {
    key: Option<([ContactMode; FINGERS], u64)>,
    active: Active,
}

impl Evaluation {
    /// |λ_i| / f_i of contact i while it presses (f_i > 0): the tangent of its force angle, the
    /// share of the friction cone it uses times μ [-]; None otherwise.
    #[inline]
    pub fn force_ratio(&self, i: usize) -> Option<f64> {
        let normal = self.normal_force[i];
        (normal > 0.0).then(|| (self.tangential_force[i] / normal).abs())
    }

    /// Keeps the fingers' [`InertiaTerms`] of `model` for the evaluations that follow, until
    /// [`Self::release_inertia_terms`]: an integrator holds them over a step, whose stages
    /// then take them from here instead of from the link parameters (to the same bits).
    pub fn hold_inertia_terms(&mut self, model: &Model) {
        self.inertia = Kept(Some(std::array::from_fn(|i| {
            model.fingers[i].inertia_terms()
        })));
    }

    /// Ends [`Self::hold_inertia_terms`]: each evaluation computes the terms again.
    pub fn release_inertia_terms(&mut self) {
        self.inertia = Kept(None);
    }

    /// An evaluation with every field zero, to be written by [`evaluate_into`].
    pub fn zeroed() -> Self {
        Evaluation {
            kinematics: [FingerKinematics::zeroed(); FINGERS],
            finger_dynamics: [FingerDynamics::zeroed(); FINGERS],
            contacts: [ContactFrame::default(); FINGERS],
            acceleration: Coordinates::zeros(),
            normal_force: [0.0; FINGERS],
            tangential_force: [0.0; FINGERS],
            friction_power: 0.0,
            locked_at: [None; FINGERS],
            link_reference: [LinkDirections::zero(); FINGERS],
            link_lanes: LinkLanes::of(&[LinkDirections::zero(); FINGERS]),
            object_reference: (0.0, Vector2::new(1.0, 0.0)),
            active: Kept(KeptSlots {
                key: None,
                active: Active::none(),
            }),
            inertia: Kept(None),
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
    stage_into(
        model,
        x,
        v,
        &[false; FINGERS],
        &features,
        (Frames::All, &[true; FINGERS]),
        e,
    );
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
    state_frames_into(model, state, Frames::All, e);
}

/// Which contact frames an evaluation computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frames {
    /// Every finger's (what the guards, the clearances and the records read).
    All,
    /// The touching fingers' only, and of those what the constrained solve reads: the feature,
    /// the normal and tangent, the rows, their velocity products and the slip velocity. The
    /// rest of their frames (gap, rolling coordinate, contact points, approach velocity) and the
    /// separated fingers' frames are left as they were (an integrator's inner stages, whose
    /// guards and clearances nobody reads). The link and object directions are rotated from
    /// those of the last evaluation with every frame by the small differences of angle
    /// ([`crate::model::finger::NEAR_ANGLE`]; afresh beyond it), to a unit in the last place.
    Touching,
}

/// [`state_kinematics_into`] with the contact frames of `frames` only.
pub fn state_frames_into(model: &Model, state: &State, frames: Frames, e: &mut Evaluation) {
    // A locked finger cannot strike the object: its frame stays on its last feature.
    let features = std::array::from_fn(|i| {
        (state.modes[i].touching() || state.locked[i]).then_some(state.features[i])
    });
    let touching = state.modes.map(|m| m.touching());
    stage_into(
        model,
        &state.position,
        &state.velocity,
        &state.locked,
        &features,
        (frames, &touching),
        e,
    );
}

fn stage_into(
    model: &Model,
    x: &Coordinates,
    v: &Coordinates,
    locked: &[bool; FINGERS],
    features: &[Option<crate::model::Feature>; FINGERS],
    (frames, touching): (Frames, &[bool; FINGERS]),
    e: &mut Evaluation,
) {
    // One function for each kind of evaluation, each compiled for its own path.
    match frames {
        Frames::All => stage_frames_into::<true>(model, x, v, locked, features, touching, e),
        Frames::Touching => stage_frames_into::<false>(model, x, v, locked, features, touching, e),
    }
}

/// [`stage_into`] with every frame (`EXACT`), or the touching fingers' parts that the solve
/// reads ([`Frames::Touching`]).
#[inline(never)]
fn stage_frames_into<const EXACT: bool>(
    model: &Model,
    x: &Coordinates,
    v: &Coordinates,
    locked: &[bool; FINGERS],
    features: &[Option<crate::model::Feature>; FINGERS],
    touching: &[bool; FINGERS],
    e: &mut Evaluation,
) {
    let pose = x.fixed_rows::<3>(OBJECT).into_owned();
    let twist = v.fixed_rows::<3>(OBJECT).into_owned();
    // An evaluation with every frame takes its sines and cosines afresh and keeps them as the
    // reference; an inner stage rotates the reference's by its small differences of angle.
    let exact = EXACT;
    let sc = if exact {
        let sc = crate::model::finger::sin_cos(pose.z);
        e.object_reference = (pose.z, Vector2::new(sc.1, sc.0));
        sc
    } else {
        let (angle, u) = e.object_reference;
        let u = crate::model::finger::rotated(&u, angle, pose.z);
        (u.y, u.x)
    };
    let q: [Vector3<f64>; FINGERS] = std::array::from_fn(|i| x.fixed_rows::<3>(3 * i).into_owned());
    let qd: [Vector3<f64>; FINGERS] =
        std::array::from_fn(|i| v.fixed_rows::<3>(3 * i).into_owned());
    // A locked finger at rest (its rates exactly zero) at the joint angles of its last
    // evaluation keeps the terms it had (checked finger by finger, only where one is locked:
    // in a grasp none is, and every finger is written).
    let mut resting = [false; FINGERS];
    let mut write = [true; FINGERS];
    for i in (0..FINGERS).filter(|&i| locked[i]) {
        resting[i] = qd[i].x == 0.0 && qd[i].y == 0.0 && qd[i].z == 0.0;
        if let (true, Some(p)) = (resting[i], &e.locked_at[i]) {
            write[i] = !(p.x == q[i].x && p.y == q[i].y && p.z == q[i].z);
        }
    }
    let computed;
    let terms = match &e.inertia.0 {
        Some(terms) => terms,
        None => {
            computed = model.fingers.map(|f| f.inertia_terms());
            &computed
        }
    };
    // An inner stage's fingers four at once (the same values to the bit as finger by finger),
    // unless most of them are locked at rest and keep theirs.
    if !exact && write.iter().filter(|w| **w).count() > FINGERS / 2 {
        evaluate_four_near(
            &model.fingers,
            terms,
            &q,
            &qd,
            model.gravity,
            &e.link_lanes,
            &write,
            &mut e.kinematics,
            &mut e.finger_dynamics,
        );
    } else {
        for i in (0..FINGERS).filter(|&i| write[i]) {
            model.fingers[i].evaluate_near_with(
                &terms[i],
                &q[i],
                &qd[i],
                model.gravity,
                if exact {
                    Directions::Fresh(&mut e.link_reference[i])
                } else {
                    Directions::Near(&e.link_reference[i])
                },
                &mut e.kinematics[i],
                &mut e.finger_dynamics[i],
            );
        }
    }
    for i in 0..FINGERS {
        if write[i] {
            e.locked_at[i] = resting[i].then_some(q[i]);
        }
        if exact {
            e.contacts[i] = contact_frame_with(
                model,
                i,
                features[i],
                &e.kinematics[i],
                &qd[i],
                &pose,
                &twist,
                sc,
            );
        } else if let (true, Some(feature)) = (touching[i], features[i]) {
            contact_rows_into(
                model,
                i,
                feature,
                &e.kinematics[i],
                &qd[i],
                &pose,
                &twist,
                sc,
                &mut e.contacts[i],
            );
        }
    }
    if exact {
        e.link_lanes = LinkLanes::of(&e.link_reference);
    }
}

/// Inverse mass blocks of the fingers into `minv` (zero for locked fingers), and the object's.
fn inverse_masses(
    model: &Model,
    state: &State,
    dynm: &[FingerDynamics; FINGERS],
    minv: &mut [Matrix3<f64>; FINGERS],
) -> Option<Vector3<f64>> {
    for i in 0..FINGERS {
        minv[i] = if state.locked[i] {
            Matrix3::zeros()
        } else {
            symmetric_inverse(&dynm[i].mass)?
        };
    }
    let o = &model.object;
    Some(Vector3::new(1.0 / o.mass, 1.0 / o.mass, 1.0 / o.inertia))
}

/// The acceleration of a finger that touches nothing, q̈ = M⁻¹ (u − C q̇ − g), from its
/// dynamics and joint torques `torque` (the same arithmetic as the constrained solve's for a
/// separated finger); None when its mass matrix is singular [rad/s²].
pub(crate) fn free_acceleration(
    dynamics: &FingerDynamics,
    torque: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let minv = symmetric_inverse(&dynamics.mass)?;
    Some(minv * (torque - dynamics.coriolis - dynamics.gravity))
}

/// The inverse of a symmetric 3×3 matrix (a finger's mass matrix) by cofactors over the
/// determinant, None when the determinant is zero: the upper triangle is computed and mirrored
/// (the entries of the general cofactor formula, six divisions instead of nine).
#[inline]
fn symmetric_inverse(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    // (The entries row by row from nalgebra's columns.)
    let [c0, c1, c2] = m.data.0;
    let (det, cofactors) = symmetric_cofactors([
        [c0[0], c1[0], c2[0]],
        [c0[1], c1[1], c2[1]],
        [c0[2], c1[2], c2[2]],
    ]);
    if det == 0.0 {
        return None;
    }
    let [a11, a12, a13, a22, a23, a33] = cofactors.map(|c| c / det);
    Some(Matrix3::new(
        a11, a12, a13, //
        a12, a22, a23, //
        a13, a23, a33,
    ))
}

/// The determinant of the 3×3 matrix of entries `m` (row by row) and, of a symmetric one, the
/// upper triangle of its cofactor matrix (row by row: 11, 12, 13, 22, 23, 33), whose quotients by
/// the determinant are the inverse's entries; for one matrix (`f64`) or four in vector lanes
/// ([`super::lanes`]) by the same operations.
#[inline(always)]
pub(super) fn symmetric_cofactors<T>(m: [[T; 3]; 3]) -> (T, [T; 6])
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>,
{
    let [[m11, m12, m13], [m21, m22, m23], [m31, m32, m33]] = m;
    let minor_22_33 = m22 * m33 - m32 * m23;
    let minor_21_33 = m21 * m33 - m31 * m23;
    let minor_21_32 = m21 * m32 - m31 * m22;
    let det = m11 * minor_22_33 - m12 * minor_21_33 + m13 * minor_21_32;
    (
        det,
        [
            minor_22_33,
            m13 * m32 - m33 * m12,
            m12 * m23 - m22 * m13,
            m11 * m33 - m31 * m13,
            m13 * m21 - m23 * m11,
            m11 * m22 - m21 * m12,
        ],
    )
}

/// The active constraint slots (2i normal, 2i+1 rolling), compacted in slot order; a slot's
/// row is its contact's normal or tangent row, and its force column the same row, or for a
/// sliding contact's normal slot that row plus κ = μ σ_i times the tangent row.
#[derive(Debug, Clone, Copy)]
struct Active {
    /// How many slots are active.
    n: usize,
    slot: [usize; SLOTS],
    /// κ of a slot whose force column is not its row.
    kappa: [Option<f64>; SLOTS],
}

impl Active {
    #[inline]
    fn none() -> Self {
        Active {
            n: 0,
            slot: [0; SLOTS],
            kappa: [None; SLOTS],
        }
    }

    #[inline]
    fn push(&mut self, slot: usize, kappa: Option<f64>) {
        self.slot[self.n] = slot;
        self.kappa[self.n] = kappa;
        self.n += 1;
    }

    /// The row of the r-th active slot.
    #[inline]
    fn row<'a>(&self, contacts: &'a [ContactFrame; FINGERS], r: usize) -> &'a Row {
        let k = self.slot[r];
        if k % 2 == 0 {
            &contacts[k / 2].normal_row
        } else {
            &contacts[k / 2].tangent_row
        }
    }

    /// The force column of the r-th active slot: its row, or for a sliding contact's normal
    /// slot the normal row plus κ times the tangent row.
    #[inline]
    fn column(&self, contacts: &[ContactFrame; FINGERS], r: usize) -> Row {
        match self.kappa[r] {
            Some(kappa) => {
                let contact = &contacts[self.slot[r] / 2];
                contact.normal_row.plus(&contact.tangent_row.scaled(kappa))
            }
            None => *self.row(contacts, r),
        }
    }

    /// A compacted solution written back by slot (zero on the inactive ones).
    #[inline]
    fn by_slot(&self, x: &[f64; SLOTS]) -> SVector<f64, SLOTS> {
        let mut v = SVector::<f64, SLOTS>::zeros();
        for r in 0..self.n {
            v[self.slot[r]] = x[r];
        }
        v
    }
}

/// The active constraints of the contact modes of `state`.
#[inline]
fn active_rows(model: &Model, state: &State) -> Active {
    let mut a = Active::none();
    for i in 0..FINGERS {
        match state.modes[i] {
            ContactMode::Rolling => {
                a.push(2 * i, None);
                a.push(2 * i + 1, None);
            }
            ContactMode::Sliding(dir) => a.push(2 * i, Some(model.friction.mu() * dir.sign())),
            ContactMode::Separated => {}
        }
    }
    a
}

/// The Schur complement S_rc = a_r M_s⁻¹ c_cᵀ over `M` active slots (compacted: entry [r][c]
/// for the r-th and c-th active slot; of a symmetric S only the lower triangle) and the columns
/// M_s⁻¹ c_c split into finger and object parts. Sized by the active count, so that building it
/// writes only the entries the solve reads.
struct Schur<const M: usize> {
    matrix: [[f64; M]; M],
    symmetric: bool,
    finger_cols: [Vector3<f64>; M],
    object_cols: [Vector3<f64>; M],
}

/// Solves the constrained system over the active slots, `S Λ = rhs` with
/// S_rc = a_r M_s⁻¹ c_cᵀ, and applies Δ = −M_s⁻¹ Σ_c c_c Λ_c to `target`; returns Λ by position.
/// The fingers' blocks are eliminated first ([`solve_blocks`]); when one of them is (nearly)
/// singular, the full Schur complement is solved instead ([`solve_schur`]). Fails when a pivot of
/// S vanishes relative to its largest diagonal entry (then `target` is left as it was).
#[inline]
fn solve_constraints(
    minv: &[Matrix3<f64>; FINGERS],
    minv_object: &Vector3<f64>,
    contacts: &[ContactFrame; FINGERS],
    active: &Active,
    rhs: &[f64; SLOTS],
    time: f64,
    target: &mut Coordinates,
) -> Result<[f64; SLOTS], DynamicsError> {
    if active.n == 0 {
        return Ok([0.0; SLOTS]);
    }
    let inputs = (minv, minv_object, contacts, active, rhs);
    solve_blocks(inputs, target)
        .or_else(|| solve_schur(inputs, target))
        .ok_or(DynamicsError::SingularConstraintSystem { time })
}

/// The full Schur complement S over the active slots: built ([`schur_of`]), solved
/// ([`solve_active`]: Cholesky when symmetric, LU otherwise) and applied ([`apply_columns`]).
fn solve_schur(inputs: SolveInputs, target: &mut Coordinates) -> Option<[f64; SLOTS]> {
    // The active count known at compile time, so that every loop below has a fixed length.
    match inputs.3.n {
        0 => Some([0.0; SLOTS]),
        1 => solve_slots::<1>(inputs, target),
        2 => solve_slots::<2>(inputs, target),
        3 => solve_slots::<3>(inputs, target),
        4 => solve_slots::<4>(inputs, target),
        5 => solve_slots::<5>(inputs, target),
        6 => solve_slots::<6>(inputs, target),
        7 => solve_slots::<7>(inputs, target),
        _ => solve_slots::<SLOTS>(inputs, target),
    }
}

/// A finger's block is taken as singular, and the full Schur complement solved instead, when
/// its determinant is below this fraction of the product of its diagonal entries (the squared
/// correlation of its two rows in the finger's inverse-mass metric above 1 − 10⁻⁶), or a 1×1
/// block's entry below this fraction of its row's own metric norm; and likewise the object's
/// 3×3 system.
pub(super) const BLOCK_CONDITION: f64 = 1e-6;

/// [`solve_constraints`] by elimination of the fingers' blocks, None when one of them, or the
/// object's system left, is (nearly) singular: then the caller solves the full Schur complement.
///
/// Only the object couples the contacts, so S = D + A_o W C_oᵀ with D block-diagonal (a block
/// D_i = a_i M_i⁻¹ c_iᵀ of one or two rows per touching finger), A_o and C_o the object parts of
/// the rows and force columns and W = M_o⁻¹. With δ the change of the object's part of `target`,
/// each block gives Λ_i = D_i⁻¹ (rhs_i + A_o,i δ) and the object's balance
/// (M_o + Σ_i C_o,iᵀ D_i⁻¹ A_o,i) δ = −Σ_i C_o,iᵀ D_i⁻¹ rhs_i: the fingers' small solves are
/// independent of each other and one 3×3 system is left, in place of an LU or Cholesky
/// factorisation of S whose pivots depend on each other in sequence.
#[inline]
fn solve_blocks(
    (minv, minv_object, contacts, active, rhs): SolveInputs,
    target: &mut Coordinates,
) -> Option<[f64; SLOTS]> {
    // Per active slot: M_i⁻¹ c_c (finger part of its force column) and, after the block solve,
    // the rows of D_i⁻¹ A_o,i and D_i⁻¹ rhs_i.
    let mut finger_cols = [Vector3::zeros(); SLOTS];
    let mut solved_object = [Vector3::zeros(); SLOTS];
    let mut solved_rhs = [0.0; SLOTS];
    let mut k = Matrix3::from_diagonal(&minv_object.map(|w| 1.0 / w));
    let mut g = Vector3::zeros();
    let mut r = 0;
    while r < active.n {
        let i = active.slot[r] / 2;
        let two = r + 1 < active.n && active.slot[r + 1] / 2 == i;
        let a0 = active.row(contacts, r);
        if two {
            // A rolling contact: both force columns are their rows.
            debug_assert!(active.kappa[r].is_none() && active.kappa[r + 1].is_none());
            let a1 = active.row(contacts, r + 1);
            let (c0, c1) = (a0, a1);
            let f0 = minv[i] * c0.finger;
            finger_cols[r] = f0;
            let f1 = minv[i] * c1.finger;
            finger_cols[r + 1] = f1;
            let (d00, d01) = (a0.finger.dot(&f0), a0.finger.dot(&f1));
            let (d10, d11) = (a1.finger.dot(&f0), a1.finger.dot(&f1));
            let det = d00 * d11 - d01 * d10;
            if det.is_nan() || det <= BLOCK_CONDITION * (d00 * d11).abs() {
                return None;
            }
            let inv = 1.0 / det;
            let (e00, e01, e10, e11) = (d11 * inv, -d01 * inv, -d10 * inv, d00 * inv);
            solved_object[r] = a0.object * e00 + a1.object * e01;
            solved_object[r + 1] = a0.object * e10 + a1.object * e11;
            solved_rhs[r] = e00 * rhs[r] + e01 * rhs[r + 1];
            solved_rhs[r + 1] = e10 * rhs[r] + e11 * rhs[r + 1];
            k += c0.object * solved_object[r].transpose()
                + c1.object * solved_object[r + 1].transpose();
            g -= c0.object * solved_rhs[r] + c1.object * solved_rhs[r + 1];
            r += 2;
        } else {
            let c0 = active.column(contacts, r);
            let f0 = minv[i] * c0.finger;
            finger_cols[r] = f0;
            let d = a0.finger.dot(&f0);
            let norm = a0.finger.dot(&(minv[i] * a0.finger));
            if d.is_nan() || d.abs() <= BLOCK_CONDITION * norm {
                return None;
            }
            let inv = 1.0 / d;
            solved_object[r] = a0.object * inv;
            solved_rhs[r] = rhs[r] * inv;
            k += c0.object * solved_object[r].transpose();
            g -= c0.object * solved_rhs[r];
            r += 1;
        }
    }
    let delta = solve3(&k, &g)?;
    let mut x = [0.0; SLOTS];
    for r in 0..active.n {
        x[r] = solved_rhs[r] + solved_object[r].dot(&delta);
    }
    if !x[..active.n].iter().all(|v| v.is_finite()) {
        return None;
    }
    for r in 0..active.n {
        let i = active.slot[r] / 2;
        let change = finger_cols[r] * x[r];
        for j in 0..3 {
            target[3 * i + j] -= change[j];
        }
    }
    for j in 0..3 {
        target[OBJECT + j] += delta[j];
    }
    Some(x)
}

/// The solution of the 3×3 system `k δ = g` by cofactors, None when its determinant is below
/// [`BLOCK_CONDITION`] times the product of its diagonal entries or δ is not finite.
#[inline]
pub(super) fn solve3(k: &Matrix3<f64>, g: &Vector3<f64>) -> Option<Vector3<f64>> {
    let c0 = k.column(1).cross(&k.column(2));
    let c1 = k.column(2).cross(&k.column(0));
    let c2 = k.column(0).cross(&k.column(1));
    let det = k.column(0).dot(&c0);
    if det.is_nan() || det.abs() <= BLOCK_CONDITION * (k[(0, 0)] * k[(1, 1)] * k[(2, 2)]).abs() {
        return None;
    }
    // The rows of k⁻¹ are the cross products over the determinant.
    let delta = Vector3::new(c0.dot(g), c1.dot(g), c2.dot(g)) / det;
    (delta.x.is_finite() && delta.y.is_finite() && delta.z.is_finite()).then_some(delta)
}

/// What [`solve_constraints`] reads: inverse mass blocks, contacts, active slots, right side.
type SolveInputs<'a> = (
    &'a [Matrix3<f64>; FINGERS],
    &'a Vector3<f64>,
    &'a [ContactFrame; FINGERS],
    &'a Active,
    &'a [f64; SLOTS],
);

/// [`solve_constraints`] over `M` active slots.
#[inline]
fn solve_slots<const M: usize>(
    (minv, minv_object, contacts, active, rhs): SolveInputs,
    target: &mut Coordinates,
) -> Option<[f64; SLOTS]> {
    let mut s = Schur {
        matrix: [[0.0; M]; M],
        symmetric: true,
        finger_cols: [Vector3::zeros(); M],
        object_cols: [Vector3::zeros(); M],
    };
    schur_of(minv, minv_object, contacts, active, &mut s);
    let x = solve_active(&mut s, rhs)?;
    apply_columns(target, &s, active, &x);
    Some(x)
}

/// The Schur complement over `M` active slots.
#[inline]
fn schur_of<const M: usize>(
    minv: &[Matrix3<f64>; FINGERS],
    minv_object: &Vector3<f64>,
    contacts: &[ContactFrame; FINGERS],
    active: &Active,
    s: &mut Schur<M>,
) {
    s.symmetric = true;
    // Every slot active: the slots in order (known at compile time).
    let slot = |r: usize| if M == SLOTS { r } else { active.slot[r] };
    let rows: [&Row; M] = std::array::from_fn(|c| active.row(contacts, c));
    for c in 0..M {
        let col = active.column(contacts, c);
        s.finger_cols[c] = minv[slot(c) / 2] * col.finger;
        s.object_cols[c] = minv_object.component_mul(&col.object);
        s.symmetric &= active.kappa[c].is_none() || col == *rows[c];
    }
    for r in 0..M {
        let a = rows[r];
        let finger = slot(r) / 2;
        let first = if s.symmetric { r } else { 0 };
        for c in first..M {
            let mut v = a.object.dot(&s.object_cols[c]);
            if slot(c) / 2 == finger {
                v += a.finger.dot(&s.finger_cols[c]);
            }
            // A symmetric S is solved by Cholesky, which reads the lower triangle only.
            if s.symmetric {
                s.matrix[c][r] = v;
            } else {
                s.matrix[r][c] = v;
            }
        }
    }
}

/// Solves `S Λ = rhs` over the `M` active slots (compacted; their Λ, by position), or None when
/// a pivot vanishes relative to S's largest diagonal entry or Λ is not finite. A symmetric S (no
/// sliding contact: every force column is its row, and S = a M_s⁻¹ aᵀ is positive definite for
/// independent rows) is solved by Cholesky; otherwise by Gaussian elimination with partial
/// pivoting. S is overwritten by its factors.
#[inline]
fn solve_active<const M: usize>(schur: &mut Schur<M>, rhs: &[f64; SLOTS]) -> Option<[f64; SLOTS]> {
    // Factored in place (S is not needed afterwards).
    let a = &mut schur.matrix;
    let mut b = [0.0f64; M];
    let mut scale = 0.0f64;
    for r in 0..M {
        b[r] = rhs[r];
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

/// Applies Δẋ = −M_s⁻¹ Σ_c c_c Λ_c over the active slots to `target` (finger parts for unlocked
/// fingers only).
#[inline]
fn apply_columns<const M: usize>(
    target: &mut Coordinates,
    schur: &Schur<M>,
    active: &Active,
    lambda: &[f64; SLOTS],
) {
    for c in 0..active.n {
        let m = lambda[c];
        if m == 0.0 {
            continue;
        }
        let i = active.slot[c] / 2;
        for r in 0..3 {
            target[3 * i + r] -= schur.finger_cols[c][r] * m;
            target[OBJECT + r] -= schur.object_cols[c][r] * m;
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
/// in `e` (written by [`kinematics_stage_into`] for this state). Four fingers at once where
/// every contact rolls or is apart and no locked finger touches ([`super::lanes`]: the same
/// values to the bit), finger by finger otherwise.
pub fn solve_into(
    model: &Model,
    state: &State,
    torques: &[Vector3<f64>; FINGERS],
    e: &mut Evaluation,
) -> Result<(), DynamicsError> {
    if super::lanes::solve_rolling(model, state, torques, e).is_some() {
        return Ok(());
    }
    solve_by_finger(model, state, torques, e)
}

/// [`solve_into`] finger by finger.
fn solve_by_finger(
    model: &Model,
    state: &State,
    torques: &[Vector3<f64>; FINGERS],
    e: &mut Evaluation,
) -> Result<(), DynamicsError> {
    let time = state.time;
    let mut minv = [Matrix3::zeros(); FINGERS];
    let minv_object = inverse_masses(model, state, &e.finger_dynamics, &mut minv)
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

    let key = Some((state.modes, model.friction.mu().to_bits()));
    if e.active.0.key != key {
        e.active = Kept(KeptSlots {
            key,
            active: active_rows(model, state),
        });
    }
    let contacts = &e.contacts;
    let active = &e.active.0.active;
    let mut rhs = [0.0; SLOTS];
    let zo = z.fixed_rows::<3>(OBJECT).into_owned();
    for r in 0..active.n {
        let k = active.slot[r];
        let i = k / 2;
        let zi = z.fixed_rows::<3>(3 * i).into_owned();
        let bias = if k % 2 == 0 {
            contacts[i].normal_bias
        } else {
            contacts[i].tangent_bias
        };
        rhs[r] = active.row(contacts, r).dot(&zi, &zo) + bias;
    }
    let x = solve_constraints(&minv, &minv_object, contacts, active, &rhs, time, &mut z)?;
    e.acceleration = z;
    let lambda = active.by_slot(&x);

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
        let mut minv = [Matrix3::zeros(); FINGERS];
        let minv_object = inverse_masses(model, state, &dynm, &mut minv)
            .ok_or(DynamicsError::SingularConstraintSystem { time })?;
        let mut residual = [0.0; SLOTS];
        let mut active = Active::none();
        for i in 0..FINGERS {
            if state.modes[i].touching() {
                residual[active.n] = -contacts[i].gap;
                active.push(2 * i, None);
            }
            if state.modes[i] == ContactMode::Rolling {
                residual[active.n] = contacts[i].rolling_coordinate - state.rolling_reference[i];
                active.push(2 * i + 1, None);
            }
        }
        let worst = residual.iter().fold(0.0f64, |w, r| w.max(r.abs()));
        before.get_or_insert(worst);
        if worst < 1e-15 {
            break;
        }
        solve_constraints(
            &minv,
            &minv_object,
            &contacts,
            &active,
            &residual,
            time,
            &mut state.position,
        )?;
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
    let mut minv = [Matrix3::zeros(); FINGERS];
    let minv_object = inverse_masses(model, state, &dynm, &mut minv)
        .ok_or(DynamicsError::SingularConstraintSystem { time })?;
    let active = active_rows(model, state);
    let mut rhs = [0.0; SLOTS];
    for r in 0..active.n {
        let k = active.slot[r];
        rhs[r] = if k % 2 == 0 {
            contacts[k / 2].approach_velocity
        } else {
            contacts[k / 2].slip_velocity
        };
    }
    let x = solve_constraints(
        &minv,
        &minv_object,
        &contacts,
        &active,
        &rhs,
        time,
        &mut state.velocity,
    )?;
    let impulse = active.by_slot(&x);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::placement::{
        placed_state, table_ii_joints, DEFAULT_OBJECT_POSE, TABLE_II_PLACEMENTS,
    };
    use crate::state::SlipDirection;

    /// A generator of numbers in [−0.5, 0.5) from `seed` (a linear congruential sequence).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// The model (with Coulomb friction, μ = 0.8) and the four-finger grasp of Table II with a
    /// velocity.
    fn moving_grasp() -> (Model, State) {
        let mut model = crate::scenario::Scenario::default()
            .build()
            .expect("the default scenario builds")
            .model;
        // Coulomb friction, so that sliding contacts have finite force columns.
        model.friction = crate::model::Friction::Coulomb { mu: 0.8 };
        let mut state = placed_state(
            &model,
            &Vector3::from(DEFAULT_OBJECT_POSE),
            &TABLE_II_PLACEMENTS.map(Some),
            &table_ii_joints(),
        )
        .expect("Table II's placements are reachable");
        for k in 0..crate::model::DOF {
            state.velocity[k] = 0.01 * (k as f64 - 7.0);
        }
        (model, state)
    }

    /// An inner stage's evaluation ([`Frames::Touching`]) computes, of the touching fingers'
    /// frames, the parts the solve reads by the same arithmetic as a full one: at the state of
    /// the full evaluation it rotates from, the same bits in those parts, the accelerations and
    /// the forces, in every mode combination, on edges and on vertices; and so does a full
    /// evaluation into a reused workspace with the inertia terms held and the active slots of
    /// the combination before.
    #[test]
    fn an_inner_stage_gives_the_full_evaluation_s_rows_forces_and_accelerations_to_the_bit() {
        let (model, base) = moving_grasp();
        let modes = [
            ContactMode::Rolling,
            ContactMode::Sliding(SlipDirection::Positive),
            ContactMode::Separated,
        ];
        let torques: [Vector3<f64>; FINGERS] =
            std::array::from_fn(|i| Vector3::new(0.01 * i as f64, -0.02, 0.005));
        let mut compared = 0;
        // One evaluation reused across the combinations, with the fingers' inertia terms held:
        // its active slots kept from the combination before must be found stale.
        let mut reused = Evaluation::zeroed();
        reused.hold_inertia_terms(&model);
        for on_vertex in [false, true] {
            for combination in 0..3usize.pow(FINGERS as u32) {
                let mut state = base;
                let mut c = combination;
                for i in 0..FINGERS {
                    state.modes[i] = modes[c % 3];
                    c /= 3;
                }
                if on_vertex {
                    // Finger 1 on the vertex at the lower end of its face.
                    state.features[0] = crate::model::Feature::Vertex(0);
                }
                let mut full = Evaluation::zeroed();
                evaluate_into(&model, &state, &torques, &mut full)
                    .expect("the grasp's rows are independent");
                evaluate_into(&model, &state, &torques, &mut reused)
                    .expect("the grasp's rows are independent");
                assert_eq!(full.finger_dynamics, reused.finger_dynamics);
                assert_eq!(full.acceleration, reused.acceleration, "{:?}", state.modes);
                assert_eq!(full.normal_force, reused.normal_force, "{:?}", state.modes);
                assert_eq!(full.tangential_force, reused.tangential_force);
                let mut stage = full;
                // Stale values where an inner stage writes, to see that it writes them.
                for contact in &mut stage.contacts {
                    contact.normal_row = Row::default();
                    contact.tangent_row = Row::default();
                    contact.normal_bias = f64::NAN;
                    contact.tangent_bias = f64::NAN;
                    contact.slip_velocity = f64::NAN;
                }
                stage.acceleration = Coordinates::zeros();
                state_frames_into(&model, &state, Frames::Touching, &mut stage);
                solve_into(&model, &state, &torques, &mut stage)
                    .expect("the grasp's rows are independent");
                for i in (0..FINGERS).filter(|&i| state.modes[i].touching()) {
                    let (a, b) = (&full.contacts[i], &stage.contacts[i]);
                    let what = format!("modes {:?}, finger {}", state.modes, i + 1);
                    assert_eq!(a.feature, b.feature, "{what}");
                    assert_eq!((a.normal, a.tangent), (b.normal, b.tangent), "{what}");
                    assert_eq!(a.normal_row, b.normal_row, "{what}");
                    assert_eq!(a.tangent_row, b.tangent_row, "{what}");
                    assert_eq!(a.normal_bias.to_bits(), b.normal_bias.to_bits(), "{what}");
                    assert_eq!(a.tangent_bias.to_bits(), b.tangent_bias.to_bits(), "{what}");
                    assert_eq!(
                        a.slip_velocity.to_bits(),
                        b.slip_velocity.to_bits(),
                        "{what}"
                    );
                }
                assert_eq!(full.acceleration, stage.acceleration, "{:?}", state.modes);
                assert_eq!(full.normal_force, stage.normal_force, "{:?}", state.modes);
                assert_eq!(full.tangential_force, stage.tangential_force);
                assert_eq!(
                    full.friction_power.to_bits(),
                    stage.friction_power.to_bits()
                );
                compared += 1;
            }
        }
        assert_eq!(compared, 2 * 81);
    }

    /// The finger-block elimination against the full Schur complement (Cholesky when symmetric,
    /// LU otherwise) on every combination of rolling, sliding either way and separated contacts
    /// of the four fingers, with random right sides: the same multipliers and the same change of
    /// the target, to round-off.
    #[test]
    fn finger_blocks_solve_the_full_schur_system_in_every_mode_combination() {
        let (model, base) = moving_grasp();
        let modes = [
            ContactMode::Rolling,
            ContactMode::Sliding(SlipDirection::Positive),
            ContactMode::Sliding(SlipDirection::Negative),
            ContactMode::Separated,
        ];
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
        let mut solved = 0;
        for combination in 0..4usize.pow(FINGERS as u32) {
            let mut state = base;
            for i in 0..FINGERS {
                state.modes[i] = modes[(combination >> (2 * i)) & 3];
            }
            let e = {
                let mut e = Evaluation::zeroed();
                state_kinematics_into(&model, &state, &mut e);
                e
            };
            let mut minv = [Matrix3::zeros(); FINGERS];
            let minv_object = inverse_masses(&model, &state, &e.finger_dynamics, &mut minv)
                .expect("the fingers' mass matrices are regular");
            let active = active_rows(&model, &state);
            if active.n == 0 {
                continue;
            }
            let mut rhs = [0.0; SLOTS];
            for r in rhs.iter_mut().take(active.n) {
                *r = next();
            }
            let start = Coordinates::from_fn(|_, _| next());
            let mut by_blocks = start;
            let inputs = (&minv, &minv_object, &e.contacts, &active, &rhs);
            let x_blocks = solve_blocks(inputs, &mut by_blocks)
                .unwrap_or_else(|| panic!("modes {:?}: a block is singular", state.modes));
            let mut by_schur = start;
            let x_schur =
                solve_schur(inputs, &mut by_schur).expect("the grasp's rows are independent");
            let scale = x_schur[..active.n]
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            for r in 0..active.n {
                assert!(
                    (x_blocks[r] - x_schur[r]).abs() <= 1e-11 * scale,
                    "modes {:?}: multiplier {r}: {} by blocks, {} by the Schur complement",
                    state.modes,
                    x_blocks[r],
                    x_schur[r]
                );
            }
            let change = (by_schur - start).amax();
            assert!(
                (by_blocks - by_schur).amax() <= 1e-11 * change,
                "modes {:?}: the targets differ by {:e} (change {change:e})",
                state.modes,
                (by_blocks - by_schur).amax()
            );
            solved += 1;
        }
        assert_eq!(solved, 4usize.pow(FINGERS as u32) - 1);
    }

    /// A locked finger (its inverse mass zero) whose contact is active has a singular block:
    /// the elimination declines, and the full Schur complement, regular through the object,
    /// solves the system.
    #[test]
    fn a_singular_finger_block_falls_back_to_the_full_schur_complement() {
        let (model, mut state) = moving_grasp();
        state.locked[0] = true;
        let mut e = Evaluation::zeroed();
        state_kinematics_into(&model, &state, &mut e);
        let mut minv = [Matrix3::zeros(); FINGERS];
        let minv_object = inverse_masses(&model, &state, &e.finger_dynamics, &mut minv)
            .expect("the fingers' mass matrices are regular");
        let mut active = Active::none();
        active.push(0, None);
        active.push(1, None);
        let rhs = [1.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut target = Coordinates::zeros();
        let inputs = (&minv, &minv_object, &e.contacts, &active, &rhs);
        assert!(solve_blocks(inputs, &mut target).is_none());
        assert_eq!(
            target,
            Coordinates::zeros(),
            "a declined elimination leaves the target"
        );
        let x = solve_constraints(
            &minv,
            &minv_object,
            &e.contacts,
            &active,
            &rhs,
            0.0,
            &mut target,
        )
        .expect("the object makes the system regular");
        // The object's change satisfies both rows: a_r · Δ = −rhs_r ... with the finger locked,
        // the rows see the object's part of the change only.
        let delta = target.fixed_rows::<3>(OBJECT).into_owned();
        for r in 0..2 {
            let row = active.row(&e.contacts, r);
            assert!(
                (row.object.dot(&delta) + rhs[r]).abs() < 1e-12,
                "row {r}: {x:?}"
            );
        }
    }

    #[test]
    fn symmetric_inverse_is_the_cofactor_inverse_to_the_bit() {
        let mut next = uniform(0x2545_f491_4f6c_dd1d);
        for _ in 0..10_000 {
            let a = Matrix3::from_fn(|_, _| next());
            // Symmetric positive definite, scaled like a finger's mass matrix.
            let m = (a * a.transpose() + Matrix3::identity() * 0.01) * 1e-5;
            let inv = symmetric_inverse(&m).expect("positive definite");
            let reference = m.try_inverse().expect("positive definite");
            for (x, y) in inv.iter().zip(reference.iter()) {
                assert_eq!(x.to_bits(), y.to_bits(), "{inv} against {reference}");
            }
        }
        assert!(symmetric_inverse(&Matrix3::zeros()).is_none());
    }

    /// The four-lane solve ([`super::super::lanes`]) gives the finger-by-finger solve's
    /// accelerations, forces and friction power to the bit, in every combination of rolling and
    /// separated contacts (a separated finger locked or not), at perturbed poses, velocities and
    /// torques; and declines where a contact slides or a locked finger touches.
    #[test]
    fn the_four_lane_solve_gives_the_finger_by_finger_solve_to_the_bit() {
        let (grasp, base) = moving_grasp();
        // The grasp's model; one whose object mass and inertia do not come back to the bit from
        // their reciprocals (so that the object's diagonal 1/(1/m) is seen); and one without
        // gravity (where a free object's acceleration is a signed zero).
        let mut heavier = grasp;
        heavier.object.mass = 0.11;
        assert_ne!(1.0 / (1.0 / heavier.object.mass), heavier.object.mass);
        heavier.object.inertia = (0..1000)
            .map(|k| grasp.object.inertia * (1.0 + 1e-3 * f64::from(k)))
            .find(|i| 1.0 / (1.0 / i) != *i)
            .expect("a nearby inertia that does not come back from its reciprocal");
        let mut weightless = grasp;
        weightless.gravity = 0.0;
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
        let mut compared = 0;
        for (trial, model) in (0..96).zip([&grasp, &heavier, &weightless].into_iter().cycle()) {
            let mut state = base;
            for k in 0..crate::model::DOF {
                state.position[k] += 1e-3 * next();
                state.velocity[k] = 0.2 * next();
            }
            let torques: [Vector3<f64>; FINGERS] =
                std::array::from_fn(|_| Vector3::new(0.05 * next(), 0.05 * next(), 0.02 * next()));
            // Each finger rolling, separated, or separated and locked.
            for combination in 0..3usize.pow(FINGERS as u32) {
                let mut c = combination;
                for i in 0..FINGERS {
                    (state.modes[i], state.locked[i]) = match c % 3 {
                        0 => (ContactMode::Rolling, false),
                        1 => (ContactMode::Separated, false),
                        _ => (ContactMode::Separated, true),
                    };
                    c /= 3;
                }
                let mut e = Evaluation::zeroed();
                state_kinematics_into(model, &state, &mut e);
                let mut by_finger = e;
                solve_by_finger(model, &state, &torques, &mut by_finger)
                    .expect("the grasp's rows are independent");
                let mut by_lanes = e;
                assert!(
                    super::super::lanes::solve_rolling(model, &state, &torques, &mut by_lanes)
                        .is_some(),
                    "trial {trial}: {:?} {:?}",
                    state.modes,
                    state.locked
                );
                let bits = |e: &Evaluation| {
                    let mut v: Vec<u64> = e.acceleration.iter().map(|x| x.to_bits()).collect();
                    v.extend(e.normal_force.iter().map(|x| x.to_bits()));
                    v.extend(e.tangential_force.iter().map(|x| x.to_bits()));
                    v.push(e.friction_power.to_bits());
                    v
                };
                assert_eq!(
                    bits(&by_lanes),
                    bits(&by_finger),
                    "trial {trial}: {:?} {:?}",
                    state.modes,
                    state.locked
                );
                compared += 1;
            }
        }
        assert_eq!(compared, 96 * 81);
        // A sliding contact, or a locked finger touching, is left to the finger-by-finger solve.
        let model = &grasp;
        let mut e = Evaluation::zeroed();
        state_kinematics_into(model, &base, &mut e);
        let torques = [Vector3::zeros(); FINGERS];
        let mut sliding = base;
        sliding.modes[2] = ContactMode::Sliding(SlipDirection::Negative);
        assert!(super::super::lanes::solve_rolling(model, &sliding, &torques, &mut e).is_none());
        let mut locked = base;
        locked.locked[1] = true;
        assert!(super::super::lanes::solve_rolling(model, &locked, &torques, &mut e).is_none());
        // A singular mass matrix: a locked finger apart does not have its inverted there either
        // (the same values); an unlocked finger's is the failure the finger-by-finger solve
        // reports, and the lanes leave `e` to it.
        let mut apart = base;
        apart.modes[3] = ContactMode::Separated;
        apart.locked[3] = true;
        e.finger_dynamics[3] = FingerDynamics::zeroed();
        let (mut by_lanes, mut by_finger) = (e, e);
        assert!(
            super::super::lanes::solve_rolling(model, &apart, &torques, &mut by_lanes).is_some()
        );
        solve_by_finger(model, &apart, &torques, &mut by_finger).expect("regular");
        assert_eq!(by_lanes.acceleration, by_finger.acceleration);
        assert_eq!(by_lanes.normal_force, by_finger.normal_force);
        apart.locked[3] = false;
        let mut declined = e;
        assert!(
            super::super::lanes::solve_rolling(model, &apart, &torques, &mut declined).is_none()
        );
        assert_eq!(declined.acceleration, e.acceleration, "left as it was");
        assert!(matches!(
            solve_into(model, &apart, &torques, &mut declined),
            Err(DynamicsError::SingularConstraintSystem { .. })
        ));
    }
}
