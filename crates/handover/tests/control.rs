//! The grasp controller of eqs. (6)–(8) driving the simulated giver alone: the mass estimate
//! converges to the object's mass, the object comes to rest, the one-hand equilibrium (9)–(15)
//! holds, and the Lyapunov function (24) decreases by exactly the dissipated energy (25).

use handover::analysis::{lyapunov, one_hand_relations, settle};
use handover::control::{HandMeasurement, LoadLaw};
use handover::model::Hand;
use handover::scenario::{BehaviourSpec, Scenario};
use handover::sim::{Observer, Sample, Simulation, Termination};
use proptest::prelude::*;

fn giver_alone(end: f64) -> Scenario {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::None;
    sc.timeline.end = end;
    sc
}

/// Records the last instant at which the giver's estimate was outside a band around `target`.
struct Convergence {
    target: f64,
    band: f64,
    last_outside: f64,
    last_estimate: f64,
}

impl Observer for Convergence {
    fn sample(&mut self, s: &Sample) {
        let m = s.control[0]
            .mass_estimate
            .expect("the giver's estimator runs");
        if (m - self.target).abs() > self.band * self.target {
            self.last_outside = s.state.time;
        }
        self.last_estimate = m;
    }
}

fn worst_residual(sim: &Simulation, hand: Hand) -> f64 {
    one_hand_relations(&sim.model, &sim.data.state, &sim.data.hands, hand)
        .expect("evaluation")
        .iter()
        .map(|r| r.residual)
        .fold(0.0, f64::max)
}

#[test]
fn giver_estimate_converges_to_object_mass_and_one_hand_equilibrium_holds() {
    let mut sim = giver_alone(3.0).build().expect("valid scenario");
    let mut obs = Convergence {
        target: 0.08,
        band: 1e-3,
        last_outside: 0.0,
        last_estimate: 0.0,
    };
    let report = sim.run(&mut obs);
    assert_eq!(report.termination, Termination::EndTime);
    println!(
        "m_hat within 0.1% of m_o from t = {:.3} s, m_hat(3 s) = {:.6} kg",
        obs.last_outside, obs.last_estimate
    );
    assert!(
        obs.last_outside < 3.0,
        "converged only at {}",
        obs.last_outside
    );
    settle(&mut sim, 1e-11, 100.0, "giver alone").expect("settles");
    let worst = worst_residual(&sim, Hand::Giver);
    println!(
        "(9)-(15) worst residual {worst:.2e} at t = {:.1} s",
        sim.data.state.time
    );
    assert!(worst <= 1e-6, "worst residual {worst:e}");
    assert!(sim.data.state.max_speed() < 1e-9);
}

#[test]
fn normal_forces_at_equilibrium_carry_the_grip_of_eq_9() {
    let mut sim = giver_alone(1.0).build().expect("valid scenario");
    settle(&mut sim, 1e-11, 100.0, "giver alone").expect("settles");
    let e =
        handover::analysis::closed_loop_evaluation(&sim.model, &sim.data.hands, &sim.data.state)
            .expect("evaluation");
    let (f_d, l, r) = (4.5, 0.02, 0.01);
    let balanced = f_d * (l + 2.0 * r) / (2.0 * r);
    println!(
        "f_1 = {:.6} N, f_2 = {:.6} N",
        e.normal_force[0], e.normal_force[1]
    );
    // The weight's share along the tilted normals cancels in the sum.
    let sum = e.normal_force[0] + e.normal_force[1];
    assert!((sum - 2.0 * balanced).abs() <= 1e-9 * balanced, "sum {sum}");
    for f in &e.normal_force[..2] {
        assert!((f - balanced).abs() < 0.05, "{f} vs {balanced}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, ..ProptestConfig::default() })]

    /// Masses 0.02–0.3 kg, widths 0.01–0.04 m (placed by inverse kinematics), initial estimates
    /// 0–2 m_o: the estimate converges and the equilibrium (9)–(15) holds.
    #[test]
    fn estimate_converges_over_masses_widths_and_initial_guesses(
        mass in 0.02f64..0.3,
        width in 0.01f64..0.04,
        factor in 0.0f64..2.0,
    ) {
        let mut sc = giver_alone(6.0);
        sc.object.mass = mass;
        sc.object.width = width;
        sc.giver.initial_estimate = factor * mass;
        let mut sim = sc.build().expect("reachable placements");
        let mut obs = Convergence { target: mass, band: 1e-3, last_outside: 0.0, last_estimate: 0.0 };
        let report = sim.run(&mut obs);
        prop_assert_eq!(report.termination, Termination::EndTime);
        // Heavier objects converge more slowly (about 3.5 s at 0.3 kg); all within 6 s.
        prop_assert!(obs.last_outside < 6.0, "m = {mass}: converged at {}", obs.last_outside);
        settle(&mut sim, 1e-10, 100.0, "giver alone").expect("settles");
        let worst = worst_residual(&sim, Hand::Giver);
        prop_assert!(worst <= 1e-6, "m = {mass}, l = {width}: worst residual {worst:e}");
    }
}

/// Samples V (24) along the run.
struct LyapunovTrace {
    samples: Vec<(f64, f64, f64)>,
}

impl Observer for LyapunovTrace {
    fn sample(&mut self, s: &Sample) {
        let v = lyapunov(s.model, s.state, s.hands);
        self.samples
            .push((s.state.time, v, s.damping_loss + s.friction_loss));
    }
}

#[test]
fn lyapunov_function_decreases_by_the_dissipated_energy() {
    let mut sc = giver_alone(3.0);
    sc.simulation.relative_tolerance = 1e-10;
    sc.simulation.position_tolerance = 1e-12;
    sc.simulation.velocity_tolerance = 1e-10;
    let mut sim = sc.build().expect("valid scenario");
    let mut trace = LyapunovTrace {
        samples: Vec::new(),
    };
    sim.run(&mut trace);
    let s = &trace.samples;
    let mut rises = 0.0f64;
    for w in s.windows(2) {
        rises = rises.max(w[1].1 - w[0].1);
    }
    let (t1, v1, d1) = s[0];
    let (t2, v2, d2) = s[s.len() - 1];
    let decrease = v1 - v2;
    let dissipated = d2 - d1;
    let balance = (decrease - dissipated).abs() / dissipated;
    println!(
        "V({t1}) - V({t2}) = {decrease:.9e} J, integral of W = {dissipated:.9e} J, relative {balance:.2e}, largest rise {rises:.2e} J"
    );
    assert!(rises <= 1e-12, "V rose by {rises:e} J");
    assert!(balance <= 1e-6, "balance {balance:e}");
}

#[test]
fn estimator_starts_holds_and_is_replaced() {
    let sim = giver_alone(1.0).build().expect("valid scenario");
    let mut hand = sim.data.hands[0];
    let m = HandMeasurement {
        time: 0.0,
        angles: [
            sim.data.state.joint_angles(0),
            sim.data.state.joint_angles(1),
        ],
        rates: [sim.data.state.joint_rates(0), sim.data.state.joint_rates(1)],
    };
    hand.take_hold(&m);
    hand.start_estimator(&m, 0.05);
    assert!((hand.mass_estimate(&m.angles).expect("running") - 0.05).abs() < 1e-15);
    // Both tips 1 mm lower: the estimate rises by g / (2 γ_M) · 2 mm.
    let mut lower = m;
    lower.angles[0][0] += 1e-3;
    let dy = hand.tip_height_sum(&lower.angles) - hand.tip_height_sum(&m.angles);
    let expected = 0.05 - 9.81 / (2.0 * hand.gains.estimator_gain) * dy;
    let got = hand.mass_estimate(&lower.angles).expect("running");
    assert!((got - expected).abs() < 1e-12, "{got} vs {expected}");
    hand.hold_load(&lower);
    assert_eq!(hand.load, LoadLaw::Constant(got));
    assert!(hand.mass_estimate(&m.angles).is_none());
    hand.set_load(0.01);
    assert_eq!(hand.update(&m).load, 0.01);
}
