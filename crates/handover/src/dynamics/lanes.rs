//! The constrained solve of eq. (5) four fingers at once, for the grasps whose contacts all roll
//! or are apart (none sliding, a locked finger apart): one lane per finger, by the operations of
//! [`super::solve`]'s finger-by-finger elimination in the same order, so that the compiler can
//! take the four fingers' arithmetic in vector instructions and the values are the same to the
//! bit (a test holds them to it).
//!
//! With every active contact rolling, each touching finger i has a 2×2 block
//! D_i = a_i M_i⁻¹ a_iᵀ of its normal and tangent rows; eliminating the blocks leaves the
//! object's 3×3 balance (M_o + Σ_i A_o,iᵀ D_i⁻¹ A_o,i) δ = −Σ_i A_o,iᵀ D_i⁻¹ rhs_i, and
//! Λ_i = D_i⁻¹ (rhs_i + A_o,i δ). The per-finger work (the inverse mass matrix, the unconstrained
//! acceleration, the rows' right sides, the block and its elimination) is done in the lanes; the
//! sums over the fingers and the 3×3 solve, finger by finger in slot order as there.

use super::contact::ContactFrame;
use super::solve::{solve3, symmetric_cofactors, Evaluation, BLOCK_CONDITION};
use crate::model::{Model, FINGERS, OBJECT};
use crate::state::{ContactMode, State};
use nalgebra::{Matrix3, Vector3};
use wide::f64x4;

/// Four lanes of a 3-vector (one lane per finger).
type Lanes3 = [f64x4; 3];

/// `m v` in the lanes: the sums of nalgebra's matrix–vector product (column by column), up to
/// the order of each addition's operands (which IEEE addition does not see).
#[inline(always)]
fn mat_vec(m: &[[f64x4; 3]; 3], v: &Lanes3) -> Lanes3 {
    std::array::from_fn(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

/// 1.0 in the lanes where `f` holds, 0.0 elsewhere.
#[inline(always)]
fn lanes_of(f: impl Fn(usize) -> bool) -> [f64; 4] {
    std::array::from_fn(|l| f64::from(u8::from(f(l))))
}

/// `a · b` in the lanes, by the order of nalgebra's dot product.
#[inline(always)]
fn dot(a: &Lanes3, b: &Lanes3) -> f64x4 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The constrained solve of [`super::solve_into`] four fingers at once, written into `e`; None
/// (and `e` left as it was) when a contact slides or a locked finger touches, or when an
/// unlocked finger's mass matrix, a rolling finger's block or the object's system is singular
/// or not finite: then the finger-by-finger solve decides (and reports the failure).
#[inline]
pub(super) fn solve_rolling(
    model: &Model,
    state: &State,
    torques: &[Vector3<f64>; FINGERS],
    e: &mut Evaluation,
) -> Option<()> {
    const { assert!(FINGERS == 4) };
    // The lanes of the rolling fingers and of the locked ones, as bits.
    let (mut rolling_bits, mut locked_bits) = (0usize, 0usize);
    for l in 0..FINGERS {
        let locked = state.locked[l];
        match state.modes[l] {
            ContactMode::Rolling if !locked => rolling_bits |= 1 << l,
            ContactMode::Separated => {}
            _ => return None,
        }
        locked_bits |= usize::from(locked) << l;
    }
    let x4 = |f: &dyn Fn(usize) -> f64| f64x4::from([f(0), f(1), f(2), f(3)]);
    let splat = f64x4::splat;
    let dynamics = &e.finger_dynamics;
    // M_i⁻¹ by cofactors, as `symmetric_inverse`.
    // (A locked finger's lane is computed too and its acceleration set to zero, as the
    // finger-by-finger solve, which does not invert its mass matrix: a singular one there is
    // not a failure.)
    let (det, cofactors) = symmetric_cofactors(std::array::from_fn(|r| {
        std::array::from_fn(|c| x4(&|l| dynamics[l].mass[(r, c)]))
    }));
    if det.simd_eq(f64x4::ZERO).to_bitmask() as usize & !locked_bits & 0xf != 0 {
        return None;
    }
    let [a11, a12, a13, a22, a23, a33] = cofactors.map(|c| c / det);
    let minv = [[a11, a12, a13], [a12, a22, a23], [a13, a23, a33]];
    // Unconstrained accelerations z_i = M_i⁻¹ (u_i − C_i q̇_i − g_i); the object's (0, −g, 0).
    let w: Lanes3 = std::array::from_fn(|j| {
        x4(&|l| torques[l][j] - dynamics[l].coriolis[j] - dynamics[l].gravity[j])
    });
    let z = mat_vec(&minv, &w);
    let free_fall = [0.0, -model.gravity, 0.0];
    let zo = free_fall.map(splat);
    // The rows (finger and object parts) and their right sides a z + bias.
    let contacts = &e.contacts;
    let part = |f: fn(&ContactFrame) -> &Vector3<f64>| -> Lanes3 {
        std::array::from_fn(|j| x4(&|l| f(&contacts[l])[j]))
    };
    let a0f = part(|c| &c.normal_row.finger);
    let a0o = part(|c| &c.normal_row.object);
    let a1f = part(|c| &c.tangent_row.finger);
    let a1o = part(|c| &c.tangent_row.object);
    let rhs0 = dot(&a0f, &z) + dot(&a0o, &zo) + x4(&|l| contacts[l].normal_bias);
    let rhs1 = dot(&a1f, &z) + dot(&a1o, &zo) + x4(&|l| contacts[l].tangent_bias);
    // Each rolling finger's block D_i and its elimination, as `solve_blocks`.
    let f0 = mat_vec(&minv, &a0f);
    let f1 = mat_vec(&minv, &a1f);
    let (d00, d01) = (dot(&a0f, &f0), dot(&a0f, &f1));
    let (d10, d11) = (dot(&a1f, &f0), dot(&a1f, &f1));
    let det = d00 * d11 - d01 * d10;
    let regular = det
        .simd_gt(splat(BLOCK_CONDITION) * (d00 * d11).abs())
        .to_bitmask();
    if regular as usize & rolling_bits != rolling_bits {
        return None;
    }
    let inv = splat(1.0) / det;
    let (e00, e01, e10, e11) = (d11 * inv, -d01 * inv, -d10 * inv, d00 * inv);
    let so0: Lanes3 = std::array::from_fn(|j| a0o[j] * e00 + a1o[j] * e01);
    let so1: Lanes3 = std::array::from_fn(|j| a0o[j] * e10 + a1o[j] * e11);
    let sr0 = e00 * rhs0 + e01 * rhs1;
    let sr1 = e10 * rhs0 + e11 * rhs1;
    let update: [[[f64; 4]; 3]; 3] = std::array::from_fn(|j| {
        std::array::from_fn(|k| (a0o[j] * so0[k] + a1o[j] * so1[k]).to_array())
    });
    let load: [[f64; 4]; 3] = std::array::from_fn(|j| (a0o[j] * sr0 + a1o[j] * sr1).to_array());
    // The object's balance, finger by finger in slot order.
    let o = &model.object;
    let minv_object = Vector3::new(1.0 / o.mass, 1.0 / o.mass, 1.0 / o.inertia);
    let mut k = Matrix3::from_diagonal(&minv_object.map(|w| 1.0 / w));
    let mut g = Vector3::zeros();
    let any = rolling_bits != 0;
    for l in (0..FINGERS).filter(|&l| rolling_bits & (1 << l) != 0) {
        for j in 0..3 {
            for c in 0..3 {
                k[(j, c)] += update[j][c][l];
            }
            g[j] -= load[j][l];
        }
    }
    let delta = if any {
        solve3(&k, &g)?
    } else {
        Vector3::zeros()
    };
    let delta4 = delta.map(splat);
    let delta4 = [delta4.x, delta4.y, delta4.z];
    let x0 = sr0 + dot(&so0, &delta4);
    let x1 = sr1 + dot(&so1, &delta4);
    let finite = (x0.is_finite() & x1.is_finite()).to_bitmask() as usize;
    if finite & rolling_bits != rolling_bits {
        return None;
    }
    // ẍ: a rolling finger's z_i − M_i⁻¹ a_iᵀ Λ_i, a separated one's z_i, a locked one's zero,
    // the object's z_o + δ; the forces, zero apart.
    let lane_mask = |b: usize| f64x4::from(lanes_of(|l| b & (1 << l) != 0)).simd_ne(f64x4::ZERO);
    let (rolling4, locked4) = (lane_mask(rolling_bits), lane_mask(locked_bits));
    let acceleration: [[f64; 4]; 3] = std::array::from_fn(|j| {
        let moved = z[j] - f0[j] * x0 - f1[j] * x1;
        let free = rolling4.bitselect(moved, z[j]);
        locked4.bitselect(f64x4::ZERO, free).to_array()
    });
    for l in 0..FINGERS {
        for j in 0..3 {
            e.acceleration[3 * l + j] = acceleration[j][l];
        }
    }
    e.normal_force = rolling4.bitselect(x0, f64x4::ZERO).to_array();
    e.tangential_force = rolling4.bitselect(x1, f64x4::ZERO).to_array();
    for j in 0..3 {
        // (With no contact active the object falls freely: z_o itself, as there.)
        e.acceleration[OBJECT + j] = if any {
            free_fall[j] + delta[j]
        } else {
            free_fall[j]
        };
    }
    e.friction_power = 0.0;
    Some(())
}
