//! Tests of `model`: a finger's mass matrix, Coriolis matrix and gravity torques against an
//! independent energy formulation of its links (written in tests/common/reference.rs).

use handover::model::{Model, FINGERS};
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

mod common;
use common::reference::*;

// ---------------------------------------------------------------------------------------------
// 2. Finger dynamics
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(small_config(512))]

    /// M(q) is symmetric positive definite, equals the Hessian of the kinetic energy computed
    /// from the links' centre-of-mass velocities, and `dynamics` agrees with `mass_matrix`.
    #[test]
    fn finger_mass_matrix_is_the_kinetic_energy_metric_of_its_links(
        i in 0..FINGERS,
        q in joint_angles(),
        qd in joint_rates(),
    ) {
        let model = Model::paper();
        let finger = &model.fingers[i];
        let m = finger.mass_matrix(&q);
        prop_assert!((m - m.transpose()).norm() <= 1e-15 * m.norm());
        let eig = m.symmetric_eigenvalues();
        prop_assert!(eig.min() > 0.0, "eigenvalues {eig}");
        prop_assert!(m.cholesky().is_some());

        // Polarisation: M_kk = 2T(e_k), M_kl = T(e_k + e_l) − T(e_k) − T(e_l).
        let t = |w: Vector3<f64>| kinetic_energy_from_links(finger, &q, &w);
        let e = |k: usize| Vector3::from_fn(|r, _| if r == k { 1.0 } else { 0.0 });
        let m_links = Matrix3::from_fn(|k, l| {
            if k == l {
                2.0 * t(e(k))
            } else {
                t(e(k) + e(l)) - t(e(k)) - t(e(l))
            }
        });
        let err = rel_err(&m_links, &m, 0.0);
        prop_assert!(err <= 1e-6, "M vs link kinetic energy: {err}");
        let ke = finger.kinetic_energy(&q, &qd);
        prop_assert!(rel_err_scalar(ke, t(qd), 0.0) <= 1e-6);

        let d = finger.dynamics(&q, &qd, model.gravity);
        prop_assert!(rel_err(&d.mass, &m, 0.0) <= 1e-14);
    }

    /// Ṁ − 2C is skew-symmetric, C(q, q̇) q̇ is the Christoffel form of M, and equals the
    /// Coriolis vector of `dynamics`.
    #[test]
    fn finger_coriolis_matrix_makes_mdot_minus_2c_skew_symmetric(
        i in 0..FINGERS,
        q in joint_angles(),
        qd in joint_rates(),
        w in prop::array::uniform3(-1.0..1.0f64).prop_map(Vector3::from),
    ) {
        let model = Model::paper();
        let finger = &model.fingers[i];
        // Ṁ along q̇ by the fourth-order central stencil: Ṁ is small next to M (‖Ṁ‖ ~ ‖M‖|q̇|),
        // so the second-order stencil's round-off ε‖M‖/h would be ~1e-9 of it.
        let hm = 1e-3;
        let m_at = |s: f64| finger.mass_matrix(&(q + qd * s));
        let m_dot = (8.0 * (m_at(hm) - m_at(-hm)) - (m_at(2.0 * hm) - m_at(-2.0 * hm))) / (12.0 * hm);
        let c = finger.coriolis_matrix(&q, &qd);
        let n = m_dot - 2.0 * c;
        let scale = (m_dot.norm() + 2.0 * c.norm()).max(1e-30);
        let quad = w.dot(&(n * w)) / (scale * w.norm_squared().max(1e-30));
        prop_assert!(quad.abs() <= 1e-9, "wᵀ(Ṁ − 2C)w / scale = {quad}");
        prop_assert!((n + n.transpose()).norm() <= 1e-9 * scale);

        // C q̇ from the Christoffel symbols of M: c_k = Σ (∂M_kj/∂q_l − ½ ∂M_lj/∂q_k) q̇_l q̇_j.
        let dm: [Matrix3<f64>; 3] = std::array::from_fn(|l| {
            let mut qp = q;
            let mut qm = q;
            qp[l] += H;
            qm[l] -= H;
            (finger.mass_matrix(&qp) - finger.mass_matrix(&qm)) / (2.0 * H)
        });
        let christoffel = Vector3::from_fn(|k, _| {
            let mut s = 0.0;
            for l in 0..3 {
                for j in 0..3 {
                    s += (dm[l][(k, j)] - 0.5 * dm[k][(l, j)]) * qd[l] * qd[j];
                }
            }
            s
        });
        let cv = finger.dynamics(&q, &qd, model.gravity).coriolis;
        let floor = 1e-2 * finger.mass_matrix(&q).norm() * qd.norm_squared();
        let e = rel_err(&cv, &christoffel, floor);
        prop_assert!(e <= 1e-6, "C q̇ vs Christoffel: {e}");
        let e = rel_err(&(c * qd), &cv, floor);
        prop_assert!(e <= 1e-12, "C(q, q̇) q̇ vs dynamics().coriolis: {e}");
    }

    /// g(q) is the gradient of the potential energy, which is Σ m_j g y_cj of the links.
    #[test]
    fn finger_gravity_torques_are_the_gradient_of_potential_energy(
        i in 0..FINGERS,
        q in joint_angles(),
        gravity in 0.5..20.0f64,
    ) {
        let model = Model::paper();
        let finger = &model.fingers[i];
        let p = finger.potential_energy(&q, gravity);
        let p_links = potential_from_links(finger, &q, gravity);
        prop_assert!(rel_err_scalar(p, p_links, 1e-6) <= 1e-12, "{p} vs {p_links}");
        let grad = gradient3(|q| potential_from_links(finger, q, gravity), &q);
        let g = finger.gravity_torques(&q, gravity);
        let floor = 1e-2 * gravity * 0.09 * 0.09;
        let e = rel_err(&g, &grad, floor);
        prop_assert!(e <= 1e-6, "g(q) vs ∇P: {e}");
        let grad_code = gradient3(|q| finger.potential_energy(q, gravity), &q);
        prop_assert!(rel_err(&g, &grad_code, floor) <= 1e-6);
        let d = finger.dynamics(&q, &Vector3::zeros(), gravity);
        prop_assert!(rel_err(&d.gravity, &g, floor) <= 1e-14);
    }
}
