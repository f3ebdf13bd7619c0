//! A planar finger: a serial chain of three revolute joints ending in a rigid hemispherical tip.
//!
//! ```text
//!            tip centre p_t (end of link 3), orientation φ = α_3
//!                  o
//!                 /  link 3 (L_3)
//!                o
//!                 \  link 2 (L_2)
//!                  o
//!                 /  link 1 (L_1)
//!   base b  -----o            α_j = q_1 + … + q_j, counter-clockwise about +z
//! ```
//!
//! Everything here is analytic: the tip position and its Jacobians (paper eq. 4), the mass matrix
//! M(q), the Coriolis/centripetal vector C(q, q̇) q̇ and the gravity vector g(q) of eq. (5).
//! The finger knows nothing of objects or contacts: it is the kinematic and dynamic model that a
//! hand controller carries of itself.

use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use wide::f64x4;

/// Number of joints of a finger.
pub const JOINTS: usize = 3;

/// One rigid link of a finger.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Link {
    /// Link length L_j [m] (joint to joint, or joint to tip centre for the last link).
    pub length: f64,
    /// Link mass m_j [kg].
    pub mass: f64,
    /// Distance c_j from the link's joint to its centre of mass, along the link [m].
    pub com_offset: f64,
    /// Moment of inertia I_j about the link's centre of mass, about z [kg·m²].
    pub inertia: f64,
}

/// A planar finger with three revolute joints and a hemispherical tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finger {
    /// Position b of the first joint in {P} [m].
    pub base: Vector2<f64>,
    /// The three links, from the base outwards.
    pub links: [Link; JOINTS],
    /// Fingertip radius r [m]; the tip centre is the end of the last link.
    pub tip_radius: f64,
}

/// Kinematic quantities of a finger at (q, q̇) (paper eq. 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerKinematics {
    /// Tip centre p_t in {P} [m].
    pub tip: Vector2<f64>,
    /// Fingertip orientation φ = q_1 + q_2 + q_3 [rad].
    pub orientation: f64,
    /// Translational Jacobian J_v = ∂p_t/∂q [m/rad].
    pub jacobian: Matrix2x3<f64>,
    /// Tip-centre velocity ṗ_t = J_v q̇ [m/s].
    pub tip_velocity: Vector2<f64>,
    /// Fingertip angular velocity φ̇ = J_ω q̇ [rad/s].
    pub angular_velocity: f64,
    /// Velocity-product part of the tip acceleration, J̇_v q̇ [m/s²].
    pub tip_bias: Vector2<f64>,
}

/// Dynamic quantities of a finger at (q, q̇) (paper eq. 5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerDynamics {
    /// Joint-space mass matrix M(q) [kg·m²].
    pub mass: Matrix3<f64>,
    /// Coriolis and centripetal torques C(q, q̇) q̇ [N·m].
    pub coriolis: Vector3<f64>,
    /// Gravity torques g(q) (the torques that hold the finger against gravity) [N·m].
    pub gravity: Vector3<f64>,
}

impl FingerKinematics {
    /// Every quantity zero, to be written by an evaluation.
    pub fn zeroed() -> Self {
        FingerKinematics {
            tip: Vector2::zeros(),
            orientation: 0.0,
            jacobian: Matrix2x3::zeros(),
            tip_velocity: Vector2::zeros(),
            angular_velocity: 0.0,
            tip_bias: Vector2::zeros(),
        }
    }
}

impl FingerDynamics {
    /// Every quantity zero, to be written by an evaluation.
    pub fn zeroed() -> Self {
        FingerDynamics {
            mass: Matrix3::zeros(),
            coriolis: Vector3::zeros(),
            gravity: Vector3::zeros(),
        }
    }
}

#[inline]
fn dir(a: f64) -> Vector2<f64> {
    let (s, c) = sin_cos(a);
    Vector2::new(c, s)
}

/// (sin a, cos a) of an angle a [rad], each within one unit in the last place: the `libm`
/// crate's `sincos` (the algorithm of FreeBSD's and musl's), which the finger kinematics and the
/// contact frames call without the C library's dispatch (about half the instructions of the
/// standard library's `sin_cos` here).
#[inline(always)]
pub fn sin_cos(a: f64) -> (f64, f64) {
    libm::sincos(a)
}

/// Link angles α_j [rad] of an evaluation and their unit vectors [cos α_j, sin α_j], from which an
/// evaluation at nearby angles rotates its own ([`Finger::evaluate_near_into`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkDirections {
    /// α_j [rad].
    pub angles: [f64; JOINTS],
    /// [cos α_j, sin α_j].
    pub dirs: [Vector2<f64>; JOINTS],
}

impl LinkDirections {
    /// The directions at α = 0.
    pub fn zero() -> Self {
        LinkDirections {
            angles: [0.0; JOINTS],
            dirs: [Vector2::new(1.0, 0.0); JOINTS],
        }
    }
}

/// Where [`Finger::evaluate_near_into`] takes its link directions from.
#[derive(Debug)]
pub enum Directions<'a> {
    /// Evaluated afresh, and kept here.
    Fresh(&'a mut LinkDirections),
    /// Rotated from these.
    Near(&'a LinkDirections),
}

/// Largest angle [rad] by which a direction is rotated from a reference instead of evaluated
/// afresh: there the series of [`rotated`] are exact to far below a unit in the last place
/// (their first omitted terms are δ⁹/9! and δ¹⁰/10!, below 5e-18).
pub const NEAR_ANGLE: f64 = 0.05;

/// (sin δ, cos δ − 1) of a small angle δ (|δ| ≤ [`NEAR_ANGLE`]) by their Taylor series.
#[inline(always)]
fn small_sin_cosm1(d: f64) -> (f64, f64) {
    small_sin_cosm1_of(d, |c| c)
}

/// [`small_sin_cosm1`] of a number or of four lanes at once (the same operations in each lane),
/// the coefficients made by `c`.
#[inline(always)]
fn small_sin_cosm1_of<T>(d: T, c: impl Fn(f64) -> T) -> (T, T)
where
    T: Copy + std::ops::Mul<Output = T> + std::ops::Sub<Output = T> + std::ops::Neg<Output = T>,
{
    let z = d * d;
    let one = c(1.0);
    let s = d
        * (one
            - z * c(1.0 / 6.0)
                * (one
                    - z * c(1.0 / 20.0) * (one - z * c(1.0 / 42.0) * (one - z * c(1.0 / 72.0)))));
    let cm1 = -z
        * c(0.5)
        * (one - z * c(1.0 / 12.0) * (one - z * c(1.0 / 30.0) * (one - z * c(1.0 / 56.0))));
    (s, cm1)
}

/// The unit vector of angle `angle` from the unit vector `u` of angle `reference`: rotated by
/// the difference when it is within [`NEAR_ANGLE`], evaluated afresh otherwise.
#[inline(always)]
pub(crate) fn rotated(u: &Vector2<f64>, reference: f64, angle: f64) -> Vector2<f64> {
    let d = angle - reference;
    if d.abs() > NEAR_ANGLE {
        return dir(angle);
    }
    let (s, cm1) = small_sin_cosm1(d);
    rotated_by(u, s, cm1)
}

/// R(δ) u = u + (cos δ − 1) u + sin δ u⊥ from (sin δ, cos δ − 1), the small terms summed before u.
#[inline(always)]
fn rotated_by(u: &Vector2<f64>, s: f64, cm1: f64) -> Vector2<f64> {
    Vector2::new(u.x + (cm1 * u.x - s * u.y), u.y + (cm1 * u.y + s * u.x))
}

#[inline]
fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// Unit vectors [cos α_j, sin α_j] of the three links (the only trigonometry a finger needs).
#[inline]
fn dirs(q: &Vector3<f64>) -> [Vector2<f64>; JOINTS] {
    let a = absolute(q);
    [dir(a[0]), dir(a[1]), dir(a[2])]
}

/// Absolute link angles α_j and their rates.
#[inline]
fn absolute(q: &Vector3<f64>) -> [f64; JOINTS] {
    [q[0], q[0] + q[1], q[0] + q[1] + q[2]]
}

impl Finger {
    /// Angular Jacobian J_ω = [1 1 1] (paper eq. 4).
    pub const ANGULAR_JACOBIAN: [f64; JOINTS] = [1.0; JOINTS];

    /// Tip-centre position p_t(q) [m].
    pub fn tip_position(&self, q: &Vector3<f64>) -> Vector2<f64> {
        let u = dirs(q);
        let mut p = self.base;
        for j in 0..JOINTS {
            p += self.links[j].length * u[j];
        }
        p
    }

    /// Fingertip orientation φ = α_3 [rad].
    pub fn orientation(q: &Vector3<f64>) -> f64 {
        q[0] + q[1] + q[2]
    }

    /// Translational Jacobian of the tip centre J_v(q) (paper eq. 4) [m/rad].
    pub fn tip_jacobian(&self, q: &Vector3<f64>) -> Matrix2x3<f64> {
        self.jacobian_with(&dirs(q))
    }

    /// Kinematics of the tip at (q, q̇).
    pub fn kinematics(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> FingerKinematics {
        self.kinematics_with(&dirs(q), q, qd)
    }

    fn jacobian_with(&self, u: &[Vector2<f64>; JOINTS]) -> Matrix2x3<f64> {
        let mut jac = Matrix2x3::zeros();
        let mut acc = Vector2::zeros();
        for j in (0..JOINTS).rev() {
            acc += self.links[j].length * perp(u[j]);
            jac.set_column(j, &acc);
        }
        jac
    }

    #[inline]
    fn kinematics_with(
        &self,
        u: &[Vector2<f64>; JOINTS],
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
    ) -> FingerKinematics {
        let ad = absolute(qd);
        let jacobian = self.jacobian_with(u);
        let mut tip = self.base;
        let mut tip_bias = Vector2::zeros();
        for j in 0..JOINTS {
            tip += self.links[j].length * u[j];
            tip_bias -= self.links[j].length * ad[j] * ad[j] * u[j];
        }
        FingerKinematics {
            tip,
            orientation: Self::orientation(q),
            jacobian,
            tip_velocity: jacobian * qd,
            angular_velocity: ad[2],
            tip_bias,
        }
    }

    /// Jacobian of the centre of mass of link `j` (zero columns beyond j) [m/rad].
    fn com_jacobian(&self, u: &[Vector2<f64>; JOINTS], j: usize) -> Matrix2x3<f64> {
        let mut jac = Matrix2x3::zeros();
        let mut acc = self.links[j].com_offset * perp(u[j]);
        jac.set_column(j, &acc);
        for k in (0..j).rev() {
            acc += self.links[k].length * perp(u[k]);
            jac.set_column(k, &acc);
        }
        jac
    }

    /// Time derivative of the centre-of-mass Jacobian of link `j` along q̇.
    fn com_jacobian_rate(
        &self,
        u: &[Vector2<f64>; JOINTS],
        ad: &[f64; JOINTS],
        j: usize,
    ) -> Matrix2x3<f64> {
        let mut jac = Matrix2x3::zeros();
        let mut acc = -self.links[j].com_offset * ad[j] * u[j];
        jac.set_column(j, &acc);
        for k in (0..j).rev() {
            acc -= self.links[k].length * ad[k] * u[k];
            jac.set_column(k, &acc);
        }
        jac
    }

    /// Angular Jacobian of link `j`: ones up to j.
    #[inline]
    fn link_angular_jacobian(j: usize) -> Vector3<f64> {
        Vector3::from_fn(|k, _| if k <= j { 1.0 } else { 0.0 })
    }

    /// Mass matrix M(q) = Σ_j (m_j J_cjᵀ J_cj + I_j J_ωjᵀ J_ωj) [kg·m²].
    pub fn mass_matrix(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let u = dirs(q);
        let mut m = Matrix3::zeros();
        for j in 0..JOINTS {
            let jc = self.com_jacobian(&u, j);
            let jw = Self::link_angular_jacobian(j);
            m += self.links[j].mass * jc.transpose() * jc
                + self.links[j].inertia * jw * jw.transpose();
        }
        m
    }

    /// The Coriolis matrix C(q, q̇) = Σ_j m_j J_cjᵀ J̇_cj, a factorisation for which Ṁ − 2C is
    /// skew-symmetric (the link rotations contribute nothing: J_ωj is constant).
    pub fn coriolis_matrix(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Matrix3<f64> {
        let u = dirs(q);
        let ad = absolute(qd);
        let mut c = Matrix3::zeros();
        for j in 0..JOINTS {
            let jc = self.com_jacobian(&u, j);
            let jcd = self.com_jacobian_rate(&u, &ad, j);
            c += self.links[j].mass * jc.transpose() * jcd;
        }
        c
    }

    /// Gravity torques g(q) = Σ_j m_j g J_cjᵀ [0 1]ᵀ for gravitational acceleration `gravity`
    /// (positive, along −y) [N·m].
    pub fn gravity_torques(&self, q: &Vector3<f64>, gravity: f64) -> Vector3<f64> {
        self.gravity_with(&dirs(q), gravity)
    }

    /// g(q) in closed form from the link directions ([`gravity_from`] with this finger's
    /// gravity moments).
    #[inline]
    fn gravity_with(&self, u: &[Vector2<f64>; JOINTS], gravity: f64) -> Vector3<f64> {
        gravity_from(&self.gravity_moments(), u, gravity)
    }

    /// The coefficients of cos α_j in g(q) / g: the mass moments about joint j of the links
    /// beyond it [kg·m].
    #[inline]
    fn gravity_moments(&self) -> [f64; JOINTS] {
        let [l0, l1, l2] = &self.links;
        [
            l0.mass * l0.com_offset + (l1.mass + l2.mass) * l0.length,
            l1.mass * l1.com_offset + l2.mass * l1.length,
            l2.mass * l2.com_offset,
        ]
    }

    /// The configuration-independent terms of the closed-form dynamics
    /// ([`Self::evaluate_near_with`]): they depend on the link parameters only, so that an
    /// integrator computes them once a step rather than at every stage.
    pub fn inertia_terms(&self) -> InertiaTerms {
        let [l0, l1, l2] = &self.links;
        let (m1, m2) = (l1.mass, l2.mass);
        let (r0, r1, r2) = (l0.com_offset, l1.com_offset, l2.com_offset);
        let a2 = m2 * r2 * r2 + l2.inertia;
        let a1 = m1 * r1 * r1 + l1.inertia + m2 * l1.length * l1.length + a2;
        let a0 = l0.mass * r0 * r0 + l0.inertia + (m1 + m2) * l0.length * l0.length + a1;
        InertiaTerms {
            diagonal: [a0, a1, a2],
            coupling: [
                (m1 * r1 + m2 * l1.length) * l0.length,
                m2 * r2 * l0.length,
                m2 * r2 * l1.length,
            ],
            gravity_moments: self.gravity_moments(),
        }
    }

    /// Mass matrix, Coriolis/centripetal vector and gravity torques at (q, q̇) in one pass.
    pub fn dynamics(&self, q: &Vector3<f64>, qd: &Vector3<f64>, gravity: f64) -> FingerDynamics {
        self.dynamics_with(&dirs(q), qd, gravity)
    }

    /// Kinematics and dynamics at (q, q̇) from one evaluation of the link directions.
    #[inline]
    pub fn evaluate(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        gravity: f64,
    ) -> (FingerKinematics, FingerDynamics) {
        let u = dirs(q);
        (
            self.kinematics_with(&u, q, qd),
            self.dynamics_with(&u, qd, gravity),
        )
    }

    /// [`evaluate`](Self::evaluate) written in place into `kinematics` and `dynamics` (no
    /// copies of the returned structs).
    #[inline]
    pub fn evaluate_into(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        gravity: f64,
        kinematics: &mut FingerKinematics,
        dynamics: &mut FingerDynamics,
    ) {
        let mut kept = LinkDirections::zero();
        let fresh = Directions::Fresh(&mut kept);
        self.evaluate_near_into(q, qd, gravity, fresh, kinematics, dynamics);
    }

    /// [`evaluate_into`](Self::evaluate_into) with the link directions evaluated afresh and kept
    /// ([`Directions::Fresh`]), or rotated from a reference by the small differences of the link
    /// angles ([`Directions::Near`]: within [`NEAR_ANGLE`], afresh beyond it): the same
    /// quantities to a unit in the last place, for a few operations per link in place of a sine
    /// and a cosine.
    #[inline]
    pub fn evaluate_near_into(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        gravity: f64,
        directions: Directions,
        kinematics: &mut FingerKinematics,
        dynamics: &mut FingerDynamics,
    ) {
        let terms = self.inertia_terms();
        self.evaluate_near_with(&terms, q, qd, gravity, directions, kinematics, dynamics);
    }

    /// Kinematics and gravity torques at (q, q̇): what a hand controller needs.
    pub fn kinematics_and_gravity(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        gravity: f64,
    ) -> (FingerKinematics, Vector3<f64>) {
        let u = dirs(q);
        (
            self.kinematics_with(&u, q, qd),
            self.gravity_with(&u, gravity),
        )
    }

    /// M(q), C(q, q̇) q̇ and g(q) in closed form from the link directions ([`dynamics_from`]
    /// with this finger's inertia terms).
    #[inline]
    fn dynamics_with(
        &self,
        u: &[Vector2<f64>; JOINTS],
        qd: &Vector3<f64>,
        gravity: f64,
    ) -> FingerDynamics {
        dynamics_from(&self.inertia_terms(), u, qd, gravity)
    }

    /// [`Self::evaluate_near_into`] with the finger's [`InertiaTerms`] given (computed by
    /// [`Self::inertia_terms`] from its present link parameters): the same values to the bit.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_near_with(
        &self,
        terms: &InertiaTerms,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        gravity: f64,
        directions: Directions,
        kinematics: &mut FingerKinematics,
        dynamics: &mut FingerDynamics,
    ) {
        let a = absolute(q);
        let u = match directions {
            Directions::Fresh(kept) => {
                let u = [dir(a[0]), dir(a[1]), dir(a[2])];
                *kept = LinkDirections { angles: a, dirs: u };
                u
            }
            Directions::Near(reference) => {
                // The three rotations' series at once (the same bits as `rotated` of each).
                let d = [0, 1, 2, 0].map(|j| a[j] - reference.angles[j]);
                let (s, cm1) = small_sin_cosm1_of(f64x4::from(d), f64x4::splat);
                let (s, cm1) = (s.to_array(), cm1.to_array());
                std::array::from_fn(|j| match d[j].abs() > NEAR_ANGLE {
                    true => dir(a[j]),
                    false => rotated_by(&reference.dirs[j], s[j], cm1[j]),
                })
            }
        };
        *kinematics = self.kinematics_with(&u, q, qd);
        *dynamics = dynamics_from(terms, &u, qd, gravity);
    }

    /// Kinetic energy ½ q̇ᵀ M(q) q̇ [J], with the closed-form M(q) of the evaluation (so that
    /// the energy computed from a state and the one from its evaluation agree to the bit).
    pub fn kinetic_energy(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> f64 {
        let mass = self.dynamics_with(&dirs(q), qd, 0.0).mass;
        0.5 * qd.dot(&(mass * qd))
    }

    /// Gravitational potential energy Σ_j m_j g y_cj, measured from y = 0 [J].
    pub fn potential_energy(&self, q: &Vector3<f64>, gravity: f64) -> f64 {
        let u = dirs(q);
        let mut p = self.base;
        let mut e = 0.0;
        for j in 0..JOINTS {
            let link = &self.links[j];
            let com = p + link.com_offset * u[j];
            e += link.mass * gravity * com.y;
            p += link.length * u[j];
        }
        e
    }

    /// Distance from the base to the farthest reachable tip centre [m].
    pub fn reach(&self) -> f64 {
        self.links.iter().map(|l| l.length).sum()
    }

    /// Joint angles that put the tip centre at `tip` with orientation `orientation` (inverse
    /// kinematics of the planar 3R chain), with the elbow (the sign of q_2) as chosen.
    pub fn inverse_kinematics(
        &self,
        tip: Vector2<f64>,
        orientation: f64,
        elbow: Elbow,
    ) -> Result<Vector3<f64>, IkError> {
        let wrist = tip - self.links[2].length * dir(orientation);
        let d = wrist - self.base;
        let (l1, l2) = (self.links[0].length, self.links[1].length);
        let r2 = d.norm_squared();
        let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(-1.0..=1.0).contains(&c2) || !c2.is_finite() {
            return Err(IkError {
                distance: r2.sqrt(),
                min: (l1 - l2).abs(),
                max: l1 + l2,
            });
        }
        let s2 = elbow.sign() * (1.0 - c2 * c2).max(0.0).sqrt();
        let q2 = s2.atan2(c2);
        let q1 = wrap(d.y.atan2(d.x) - (l2 * s2).atan2(l1 + l2 * c2));
        let q3 = orientation - q1 - q2;
        Ok(Vector3::new(q1, q2, q3))
    }
}

/// Wraps an angle into (−π, π].
fn wrap(a: f64) -> f64 {
    let mut w = a % std::f64::consts::TAU;
    if w > std::f64::consts::PI {
        w -= std::f64::consts::TAU;
    } else if w <= -std::f64::consts::PI {
        w += std::f64::consts::TAU;
    }
    w
}

/// Which way the middle joint bends in inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Elbow {
    /// q_2 > 0: the chain bends counter-clockwise.
    Positive,
    /// q_2 < 0: the chain bends clockwise.
    Negative,
}

impl Elbow {
    fn sign(self) -> f64 {
        match self {
            Elbow::Positive => 1.0,
            Elbow::Negative => -1.0,
        }
    }
}

/// The wrist point requested from inverse kinematics is out of the first two links' reach.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the wrist point is {distance:.6} m from the base; links 1 and 2 reach from {min:.6} m to {max:.6} m")]
pub struct IkError {
    /// Distance from base to the required wrist point [m].
    pub distance: f64,
    /// Nearest reachable distance [m].
    pub min: f64,
    /// Farthest reachable distance [m].
    pub max: f64,
}

/// The configuration-independent terms of a finger's closed-form dynamics
/// ([`Finger::inertia_terms`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaTerms {
    /// a_0, a_1, a_2: the configuration-independent parts of M(q)'s diagonal entries, M_jj =
    /// a_j + 2 Σ of the couplings b_kl c_kl with j ≤ k (the inertias about joint j of the links
    /// beyond it, their cross terms aside) [kg·m²].
    pub diagonal: [f64; JOINTS],
    /// The couplings b_01, b_02, b_12, the coefficients of cos(α_b − α_a) in M(q) and of
    /// sin(α_b − α_a) in C(q, q̇) q̇ [kg·m²].
    pub coupling: [f64; 3],
    /// The coefficients of cos α_j in g(q) / g [kg·m].
    pub gravity_moments: [f64; JOINTS],
}

/// g(q) in closed form from the gravity moments and the link directions (docs/model.md,
/// "Fingers"): the one computation of the gravity torques, for the evaluation and the
/// controllers alike [N·m].
#[inline]
fn gravity_from(moments: &[f64; JOINTS], u: &[Vector2<f64>; JOINTS], gravity: f64) -> Vector3<f64> {
    let g2 = moments[2] * u[2].x;
    let g1 = moments[1] * u[1].x + g2;
    let g0 = moments[0] * u[0].x + g1;
    Vector3::new(gravity * g0, gravity * g1, gravity * g2)
}

/// M(q), C(q, q̇) q̇ and g(q) in closed form from a finger's [`InertiaTerms`] and its link
/// directions: the entries of Σ_j (m_j J_cjᵀ J_cj + I_j J_ωjᵀ J_ωj), Σ_j m_j J_cjᵀ J̇_cj q̇ and
/// Σ_j m_j g J_cjᵀ [0 1]ᵀ written out in the cosines c_ab = u_a·u_b and sines s_ab = u_a × u_b
/// of the differences of the link angles (docs/model.md, "Fingers"), about a third of the
/// operations of the Jacobian products ([`Finger::mass_matrix`], [`Finger::coriolis_matrix`],
/// to which the tests hold M and C q̇; g they hold to the gradient of the potential energy).
#[inline]
fn dynamics_from(
    terms: &InertiaTerms,
    u: &[Vector2<f64>; JOINTS],
    qd: &Vector3<f64>,
    gravity: f64,
) -> FingerDynamics {
    let [a0, a1, a2] = terms.diagonal;
    let [b01, b02, b12] = terms.coupling;
    // cos and sin of α_b − α_a.
    let cross = |a: &Vector2<f64>, b: &Vector2<f64>| a.x * b.y - a.y * b.x;
    let (c01, c02, c12) = (u[0].dot(&u[1]), u[0].dot(&u[2]), u[1].dot(&u[2]));
    let (s01, s02, s12) = (
        cross(&u[0], &u[1]),
        cross(&u[0], &u[2]),
        cross(&u[1], &u[2]),
    );
    let (k01, k02, k12) = (b01 * c01, b02 * c02, b12 * c12);
    let m22 = a2;
    let m12 = a2 + k12;
    let m11 = a1 + 2.0 * k12;
    let m02 = m12 + k02;
    let m01 = m11 + k01 + k02;
    let m00 = a0 + 2.0 * (k01 + k02 + k12);
    let mass = Matrix3::new(
        m00, m01, m02, //
        m01, m11, m12, //
        m02, m12, m22,
    );
    // Squared absolute link rates.
    let ad = absolute(qd);
    let w = [ad[0] * ad[0], ad[1] * ad[1], ad[2] * ad[2]];
    let (t01, t02, t12) = (b01 * s01, b02 * s02, b12 * s12);
    let coriolis = Vector3::new(
        -(t01 * (w[1] - w[0]) + t02 * (w[2] - w[0]) + t12 * (w[2] - w[1])),
        (t01 + t02) * w[0] - t12 * (w[2] - w[1]),
        t02 * w[0] + t12 * w[1],
    );
    FingerDynamics {
        mass,
        coriolis,
        gravity: gravity_from(&terms.gravity_moments, u, gravity),
    }
}

/// Four lanes, one per finger: the layout in which [`evaluate_four_near`] computes.
type Lanes = [f64; 4];

/// Four fingers' [`LinkDirections`] lane by lane (one lane per finger), as
/// [`evaluate_four_near`] reads them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkLanes {
    /// α_j of each finger [rad].
    pub angles: [Lanes; JOINTS],
    /// cos α_j of each finger.
    pub cos: [Lanes; JOINTS],
    /// sin α_j of each finger.
    pub sin: [Lanes; JOINTS],
}

impl LinkLanes {
    /// The four fingers' directions, lane by lane.
    pub fn of(directions: &[LinkDirections; 4]) -> Self {
        LinkLanes {
            angles: std::array::from_fn(|j| lanes(|l| directions[l].angles[j])),
            cos: std::array::from_fn(|j| lanes(|l| directions[l].dirs[j].x)),
            sin: std::array::from_fn(|j| lanes(|l| directions[l].dirs[j].y)),
        }
    }
}

/// The four lanes `f(0)`, …, `f(3)`.
#[inline(always)]
fn lanes(f: impl Fn(usize) -> f64) -> Lanes {
    [f(0), f(1), f(2), f(3)]
}

/// [`Finger::evaluate_near_with`] of four fingers at once, their link directions rotated from
/// `references` ([`Directions::Near`]): every quantity is computed lane by lane, one lane per
/// finger, by the operations of the finger-by-finger evaluation in the same order, so that the
/// compiler can take the four fingers' arithmetic in one vector instruction and the values are
/// the same to the bit (a test holds them to it). Only the fingers of `write` are written.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn evaluate_four_near(
    fingers: &[Finger; 4],
    terms: &[InertiaTerms; 4],
    q: &[Vector3<f64>; 4],
    qd: &[Vector3<f64>; 4],
    gravity: f64,
    references: &LinkLanes,
    write: &[bool; 4],
    kinematics: &mut [FingerKinematics; 4],
    dynamics: &mut [FingerDynamics; 4],
) {
    let x4 = |f: &dyn Fn(usize) -> f64| f64x4::from(lanes(f));
    let splat = f64x4::splat;
    // Absolute link angles and rates, as `absolute`.
    let (q0, q1, q2) = (x4(&|l| q[l][0]), x4(&|l| q[l][1]), x4(&|l| q[l][2]));
    let a = [q0, q0 + q1, q0 + q1 + q2];
    let (r0, r1, r2) = (x4(&|l| qd[l][0]), x4(&|l| qd[l][1]), x4(&|l| qd[l][2]));
    let ad = [r0, r0 + r1, r0 + r1 + r2];
    // The link directions, as `rotated`: by the series in every lane, then afresh in the lanes
    // beyond NEAR_ANGLE (of the fingers to be written: a locked finger's reference may be far).
    let mut ux = [f64x4::ZERO; JOINTS];
    let mut uy = [f64x4::ZERO; JOINTS];
    for j in 0..JOINTS {
        let d = a[j] - f64x4::from(references.angles[j]);
        let (s, cm1) = small_sin_cosm1_of(d, splat);
        let (rx, ry) = (
            f64x4::from(references.cos[j]),
            f64x4::from(references.sin[j]),
        );
        ux[j] = rx + (cm1 * rx - s * ry);
        uy[j] = ry + (cm1 * ry + s * rx);
        let far = d.abs().simd_gt(splat(NEAR_ANGLE)).to_bitmask();
        if far != 0 {
            let (mut x, mut y) = (ux[j].to_array(), uy[j].to_array());
            let angles = a[j].to_array();
            for l in (0..4).filter(|&l| far & (1 << l) != 0 && write[l]) {
                let u = dir(angles[l]);
                (x[l], y[l]) = (u.x, u.y);
            }
            (ux[j], uy[j]) = (f64x4::from(x), f64x4::from(y));
        }
    }
    // The tip Jacobian's columns, as `jacobian_with`; the tip and J̇_v q̇, as `kinematics_with`.
    let length: [f64x4; JOINTS] = std::array::from_fn(|j| x4(&|l| fingers[l].links[j].length));
    let mut jx = [f64x4::ZERO; JOINTS];
    let mut jy = [f64x4::ZERO; JOINTS];
    let (mut accx, mut accy) = (f64x4::ZERO, f64x4::ZERO);
    for j in (0..JOINTS).rev() {
        accx += length[j] * -uy[j];
        accy += length[j] * ux[j];
        jx[j] = accx;
        jy[j] = accy;
    }
    let mut tipx = x4(&|l| fingers[l].base.x);
    let mut tipy = x4(&|l| fingers[l].base.y);
    let (mut biasx, mut biasy) = (f64x4::ZERO, f64x4::ZERO);
    for j in 0..JOINTS {
        tipx += length[j] * ux[j];
        tipy += length[j] * uy[j];
        let k = length[j] * ad[j] * ad[j];
        biasx -= k * ux[j];
        biasy -= k * uy[j];
    }
    // M(q), C(q, q̇) q̇ and g(q), as `dynamics_from` and `gravity_from`.
    let dot = |a: usize, b: usize| ux[a] * ux[b] + uy[a] * uy[b];
    let cross = |a: usize, b: usize| ux[a] * uy[b] - uy[a] * ux[b];
    let (c01, c02, c12) = (dot(0, 1), dot(0, 2), dot(1, 2));
    let (s01, s02, s12) = (cross(0, 1), cross(0, 2), cross(1, 2));
    let diagonal: [f64x4; JOINTS] = std::array::from_fn(|j| x4(&|l| terms[l].diagonal[j]));
    let coupling: [f64x4; 3] = std::array::from_fn(|j| x4(&|l| terms[l].coupling[j]));
    let moments: [f64x4; JOINTS] = std::array::from_fn(|j| x4(&|l| terms[l].gravity_moments[j]));
    let [a0, a1, a2] = diagonal;
    let [b01, b02, b12] = coupling;
    let (k01, k02, k12) = (b01 * c01, b02 * c02, b12 * c12);
    let m22 = a2;
    let m12 = a2 + k12;
    let m11 = a1 + splat(2.0) * k12;
    let m02 = m12 + k02;
    let m01 = m11 + k01 + k02;
    let m00 = a0 + splat(2.0) * (k01 + k02 + k12);
    let w = [ad[0] * ad[0], ad[1] * ad[1], ad[2] * ad[2]];
    let (t01, t02, t12) = (b01 * s01, b02 * s02, b12 * s12);
    let coriolis = [
        -(t01 * (w[1] - w[0]) + t02 * (w[2] - w[0]) + t12 * (w[2] - w[1])),
        (t01 + t02) * w[0] - t12 * (w[2] - w[1]),
        t02 * w[0] + t12 * w[1],
    ];
    let g2 = moments[2] * ux[2];
    let g1 = moments[1] * ux[1] + g2;
    let g0 = moments[0] * ux[0] + g1;
    let weight = [
        splat(gravity) * g0,
        splat(gravity) * g1,
        splat(gravity) * g2,
    ];
    // Back to one finger at a time.
    let arrays = |v: &[f64x4; JOINTS]| v.map(|v| v.to_array());
    let (jx, jy) = (arrays(&jx), arrays(&jy));
    let (tipx, tipy, biasx, biasy) = (
        tipx.to_array(),
        tipy.to_array(),
        biasx.to_array(),
        biasy.to_array(),
    );
    let rates = ad[2].to_array();
    let mass = [m00, m01, m02, m11, m12, m22].map(|m| m.to_array());
    let (coriolis, weight) = (arrays(&coriolis), arrays(&weight));
    for l in 0..4 {
        if !write[l] {
            continue;
        }
        let jacobian = Matrix2x3::new(
            jx[0][l], jx[1][l], jx[2][l], //
            jy[0][l], jy[1][l], jy[2][l],
        );
        kinematics[l] = FingerKinematics {
            tip: Vector2::new(tipx[l], tipy[l]),
            orientation: Finger::orientation(&q[l]),
            jacobian,
            tip_velocity: jacobian * qd[l],
            angular_velocity: rates[l],
            tip_bias: Vector2::new(biasx[l], biasy[l]),
        };
        let [m00, m01, m02, m11, m12, m22] = mass.map(|m| m[l]);
        dynamics[l] = FingerDynamics {
            mass: Matrix3::new(
                m00, m01, m02, //
                m01, m11, m12, //
                m02, m12, m22,
            ),
            coriolis: Vector3::new(coriolis[0][l], coriolis[1][l], coriolis[2][l]),
            gravity: Vector3::new(weight[0][l], weight[1][l], weight[2][l]),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::{dir, rotated, sin_cos, NEAR_ANGLE};
    use super::{
        evaluate_four_near, Directions, Finger, FingerDynamics, FingerKinematics, Link,
        LinkDirections, LinkLanes,
    };
    use nalgebra::{Vector2, Vector3};

    /// The four-lane evaluation gives each finger's kinematics and dynamics to the bit of the
    /// finger-by-finger one, its directions rotated from references near and beyond
    /// [`NEAR_ANGLE`] (some lanes then evaluated afresh), rates zero or not, and leaves the
    /// fingers it is not to write as they were.
    #[test]
    fn the_four_lane_evaluation_is_the_finger_by_finger_one_to_the_bit() {
        let mut rng = crate::strategy::rng::SplitMix64::new(0x2545_f491_4f6c_dd1d);
        let mut next = move || rng.uniform();
        for trial in 0..2_000 {
            let fingers: [Finger; 4] = std::array::from_fn(|_| Finger {
                base: Vector2::new(0.1 * next() - 0.05, 0.1 * next() - 0.05),
                links: std::array::from_fn(|_| Link {
                    length: 0.02 + 0.04 * next(),
                    mass: 0.01 + 0.05 * next(),
                    com_offset: 0.01 + 0.02 * next(),
                    inertia: 1e-6 + 1e-5 * next(),
                }),
                tip_radius: 0.01,
            });
            let q: [Vector3<f64>; 4] =
                std::array::from_fn(|_| Vector3::from_fn(|_, _| 6.0 * next() - 3.0));
            let qd: [Vector3<f64>; 4] = std::array::from_fn(|l| {
                if trial % 5 == 0 && l == 1 {
                    Vector3::zeros()
                } else {
                    Vector3::from_fn(|_, _| 4.0 * next() - 2.0)
                }
            });
            let references: [LinkDirections; 4] = std::array::from_fn(|l| {
                let a = [q[l][0], q[l][0] + q[l][1], q[l][0] + q[l][1] + q[l][2]];
                let angles = a.map(|a| a + 0.2 * next() - 0.1);
                LinkDirections {
                    angles,
                    dirs: angles.map(dir),
                }
            });
            let terms = fingers.map(|f| f.inertia_terms());
            let write = [true, trial % 3 != 0, true, trial % 2 == 0];
            let mut kinematics = [FingerKinematics::zeroed(); 4];
            let mut dynamics = [FingerDynamics::zeroed(); 4];
            evaluate_four_near(
                &fingers,
                &terms,
                &q,
                &qd,
                9.81,
                &LinkLanes::of(&references),
                &write,
                &mut kinematics,
                &mut dynamics,
            );
            for l in 0..4 {
                let (mut k, mut d) = (FingerKinematics::zeroed(), FingerDynamics::zeroed());
                if write[l] {
                    fingers[l].evaluate_near_with(
                        &terms[l],
                        &q[l],
                        &qd[l],
                        9.81,
                        Directions::Near(&references[l]),
                        &mut k,
                        &mut d,
                    );
                }
                let bits = |k: &FingerKinematics, d: &FingerDynamics| {
                    let mut v = vec![k.orientation, k.angular_velocity];
                    v.extend(k.tip.iter().chain(k.jacobian.iter()));
                    v.extend(k.tip_velocity.iter().chain(k.tip_bias.iter()));
                    v.extend(
                        d.mass
                            .iter()
                            .chain(d.coriolis.iter())
                            .chain(d.gravity.iter()),
                    );
                    v.into_iter().map(f64::to_bits).collect::<Vec<_>>()
                };
                assert_eq!(
                    bits(&kinematics[l], &dynamics[l]),
                    bits(&k, &d),
                    "trial {trial}, finger {l}"
                );
            }
        }
    }

    /// Distance in units of the last place between two finite doubles of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        if a.signum() != b.signum() {
            return u64::MAX;
        }
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn sin_cos_is_within_one_ulp_of_the_standard_library() {
        // Angles across several turns (every quadrant and reduction path), near the multiples
        // of π/2 (where the reduction cancels), tiny ones and large ones.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut angles = Vec::new();
        for _ in 0..200_000 {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            angles.push(40.0 * u - 20.0);
        }
        for k in -40..=40 {
            let m = f64::from(k) * std::f64::consts::FRAC_PI_2;
            for d in [0.0, 1e-300, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3] {
                angles.extend([m + d, m - d]);
            }
            let mut x = m;
            for _ in 0..4 {
                x = f64::from_bits(x.to_bits() + 1);
                angles.push(x);
            }
        }
        angles.extend([0.0, -0.0, 1e-10, -1e-8, 0.785, 1e6, -3e7, 1e12]);
        let mut differ = 0usize;
        for &a in &angles {
            let (s, c) = sin_cos(a);
            let (s0, c0) = a.sin_cos();
            // Near zero the ulp distance says nothing: compare absolutely there.
            let close = |x: f64, y: f64| ulps(x, y) <= 1 || (x - y).abs() <= 1e-16 * f64::EPSILON;
            assert!(
                close(s, s0),
                "sin({a:e}) = {s:e}, the standard library's {s0:e}"
            );
            assert!(
                close(c, c0),
                "cos({a:e}) = {c:e}, the standard library's {c0:e}"
            );
            differ += usize::from(s != s0) + usize::from(c != c0);
        }
        // Both are (nearly) correctly rounded: they disagree on few angles.
        assert!(
            differ * 20 < 2 * angles.len(),
            "{differ} of {} differ",
            angles.len()
        );
        for a in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(a);
            assert!(s.is_nan() && c.is_nan());
        }
    }

    /// A direction rotated from a reference by up to [`NEAR_ANGLE`] is the direction evaluated
    /// afresh to within two units in the last place (absolutely, 2.3e-16: each component is at
    /// most 1), of unit length to the same; beyond [`NEAR_ANGLE`] it is evaluated afresh, bit
    /// for bit; a zero difference returns the reference itself.
    #[test]
    fn rotated_directions_are_the_directions_to_round_off() {
        let mut seed = 0x5851_f42d_4c95_7f2du64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut worst = 0.0f64;
        for _ in 0..200_000 {
            let reference = 20.0 * next() - 10.0;
            let d = NEAR_ANGLE * (2.0 * next() - 1.0);
            let u = dir(reference);
            let r = rotated(&u, reference, reference + d);
            let exact = dir(reference + d);
            let error = (r - exact).amax();
            worst = worst.max(error);
            assert!(
                error <= 2.0 * f64::EPSILON,
                "α = {reference}, δ = {d:e}: {r} against {exact}"
            );
            assert!((r.norm() - 1.0).abs() <= 2.0 * f64::EPSILON);
            assert_eq!(rotated(&u, reference, reference), u);
        }
        assert!(
            worst > 0.0,
            "the two differ somewhere: the comparison is live"
        );
        for d in [0.0501, -0.06, 1.0, -3.0] {
            let r = rotated(&dir(0.3), 0.3, 0.3 + d);
            assert_eq!(r, dir(0.3 + d), "δ = {d}: evaluated afresh");
        }
    }
}
