//! A real hand: sampled control with a zero-order hold, sensors (quantisation, noise, rates,
//! delay), torque limits and motor lag, and a controller whose finger model is off.

mod common;
use common::preset;
use handover::analysis::{outcome, Outcome};
use handover::model::{Finger, Hand, FINGERS};
use handover::scenario::load::{load, Origin, Source};
use handover::scenario::{BehaviourSpec, FrictionKind, Scenario, TorqueLimitSpec};
use handover::sim::{Observer, Report, Sample, Simulation, Termination};
use nalgebra::{Matrix3, Vector3};

/// One recorded instant: time, torques by finger, the hands' mass estimates.
type Row = (f64, [Vector3<f64>; FINGERS], [Option<f64>; 2]);

/// Keeps the time, the torques and the mass estimates of every recorded instant.
#[derive(Default)]
struct Torques {
    rows: Vec<Row>,
}

impl Observer for Torques {
    fn sample(&mut self, s: &Sample) {
        let c = s.control;
        self.rows.push((
            s.state.time,
            [
                c[0].torques[0],
                c[0].torques[1],
                c[1].torques[0],
                c[1].torques[1],
            ],
            [c[0].mass_estimate, c[1].mass_estimate],
        ));
    }
}

fn run(sc: &Scenario, record: Option<f64>) -> (Simulation, Report, Torques) {
    let mut sim = sc.build().expect("the scenario builds");
    sim.options.record_interval = record;
    let mut obs = Torques::default();
    let report = sim.run(&mut obs);
    (sim, report, obs)
}

fn release(sim: &Simulation) -> f64 {
    sim.data.giver.release_time.expect("the giver releases")
}

#[test]
fn a_1ms_controller_hands_over_as_fig1_with_torques_held_between_instants() {
    let (sim0, r0, _) = run(&Scenario::default(), None);
    let mut sc = Scenario::default();
    let period = 1e-3;
    sc.controller.period = Some(period);
    let (sim, r, obs) = run(&sc, Some(2e-4));
    assert_eq!(outcome(&sim, &r), Some(Outcome::HandedOver));
    assert_eq!(outcome(&sim0, &r0), Some(Outcome::HandedOver));
    let (t0, t1) = (release(&sim0), release(&sim));
    assert!((t1 - t0).abs() < period, "release {t1} vs {t0}");
    // The release is a control instant of the giver (whose clock starts at t = 0).
    let k = (t1 / period).round();
    assert!((t1 - k * period).abs() < 1e-9, "release {t1} off the grid");
    // Torques constant between control instants (a recorded instant on an instant shows the
    // torque held up to it), and changing from one interval to the next.
    let mut intervals = 0;
    let mut changes = 0;
    let interval = |t: f64, origin: f64| ((t - origin) / period - 1e-7).ceil() as i64;
    let t_contact = sc.timeline.receiver_contact;
    for w in obs.rows.windows(2) {
        let ((ta, ua, _), (tb, ub, _)) = (&w[0], &w[1]);
        for i in 0..FINGERS {
            let origin = if i < 2 { 0.0 } else { t_contact };
            if *ta <= origin + 1e-9 {
                continue;
            }
            if interval(*ta, origin) == interval(*tb, origin) {
                intervals += 1;
                assert_eq!(
                    ua[i],
                    ub[i],
                    "finger {} torque changes within ({ta}, {tb}]",
                    i + 1
                );
            } else if ua[i] != ub[i] {
                changes += 1;
            }
        }
    }
    assert!(
        intervals > 10_000 && changes > 1_000,
        "{intervals} pairs, {changes} changes"
    );
}

#[test]
fn ideal_sensors_given_explicitly_change_nothing() {
    let mut sc = Scenario::default();
    sc.controller.period = Some(2e-3);
    let (_, _, plain) = run(&sc, Some(1e-2));
    // Zero noise, zero resolution, no delay, another seed: the same run, bit for bit.
    sc.sensing.encoder_resolution = 0.0;
    sc.sensing.angle_noise = 0.0;
    sc.sensing.rate_noise = 0.0;
    sc.sensing.delay = 0.0;
    sc.sensing.seed = 77;
    let (_, _, explicit) = run(&sc, Some(1e-2));
    assert_eq!(plain.rows, explicit.rows);
    // A torque limit above every torque of the run: the same run too.
    let largest = plain
        .rows
        .iter()
        .flat_map(|(_, u, _)| u.iter().flat_map(|v| v.iter()))
        .fold(0.0f64, |m, v| m.max(v.abs()));
    sc.actuation.torque_limit = Some(TorqueLimitSpec::All(2.0 * largest));
    let (_, _, limited) = run(&sc, Some(1e-2));
    assert_eq!(plain.rows, limited.rows);
    // And the continuous run with a limit above its torques is the baseline continuous run.
    let (_, _, cont) = run(&Scenario::default(), Some(1e-2));
    let mut sc = Scenario::default();
    sc.actuation.torque_limit = Some(TorqueLimitSpec::All(2.0 * largest));
    let (_, _, cont_limited) = run(&sc, Some(1e-2));
    assert_eq!(cont.rows, cont_limited.rows);
}

#[test]
fn a_sampled_run_converges_to_the_continuous_one_as_the_period_shrinks() {
    let (sim0, _, _) = run(&Scenario::default(), None);
    let t0 = release(&sim0);
    let mut last = f64::INFINITY;
    for period in [4e-3, 1e-3, 2.5e-4] {
        let mut sc = Scenario::default();
        sc.controller.period = Some(period);
        let (sim, _, _) = run(&sc, None);
        let d = (release(&sim) - t0).abs();
        println!("period {period} s: release moves {d} s");
        assert!(d < last, "period {period}: {d} after {last}");
        last = d;
    }
    assert!(last < 2.5e-4, "{last}");
}

#[test]
fn torques_never_exceed_their_limits() {
    let mut sc = Scenario::default();
    sc.contact.friction = FrictionKind::Coulomb;
    sc.controller.period = Some(1e-3);
    let (_, _, free) = run(&sc, Some(5e-4));
    // Limits at 80 % of each joint's largest torque of the unlimited run.
    let mut limit = [0.0f64; 3];
    for (_, u, _) in &free.rows {
        for v in u {
            for j in 0..3 {
                limit[j] = limit[j].max(0.8 * v[j].abs());
            }
        }
    }
    sc.actuation.torque_limit = Some(TorqueLimitSpec::PerJoint(limit));
    sc.actuation.motor_time_constant = Some(5e-3);
    let (sim, r, obs) = run(&sc, Some(5e-4));
    assert!(
        !matches!(r.termination, Termination::Failed(_)),
        "{:?}",
        r.termination
    );
    let mut saturated = 0;
    for (t, u, _) in &obs.rows {
        for (i, v) in u.iter().enumerate() {
            for j in 0..3 {
                assert!(
                    v[j].abs() <= limit[j],
                    "t = {t}: finger {} joint {} torque {} beyond {}",
                    i + 1,
                    j + 1,
                    v[j],
                    limit[j]
                );
                saturated += usize::from(v[j].abs() >= 0.999 * limit[j]);
            }
        }
    }
    assert!(saturated > 0, "the limits never bind");
    assert!(outcome(&sim, &r).is_some());
}

#[test]
fn a_limit_too_small_to_hold_the_object_ends_in_a_drop_not_a_failure() {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::None;
    sc.contact.friction = FrictionKind::Coulomb;
    sc.contact.mu = 0.5;
    sc.timeline.end = 3.0;
    sc.actuation.torque_limit = Some(TorqueLimitSpec::All(2e-3));
    let (sim, r, _) = run(&sc, None);
    assert!(
        matches!(r.termination, Termination::Dropped),
        "{:?}",
        r.termination
    );
    assert_eq!(outcome(&sim, &r), Some(Outcome::Dropped));
    // Under the same limit the contacts slid before the object fell.
    assert!(r.events.iter().any(|e| matches!(
        e.kind,
        handover::sim::EventKind::Contact {
            to: handover::state::ContactMode::Sliding(_),
            ..
        }
    )));
}

/// The joint torques a finger needs at `q` to hold its own links' weight, as a vertical force
/// at its tip with its orientation held: w = g(q)ᵀ J(q)⁻¹ [0 1 0]ᵀ, J = [J_v; 1 1 1] [N].
fn weight_at_tip(finger: &Finger, q: &Vector3<f64>, gravity: f64) -> f64 {
    let jv = finger.tip_jacobian(q);
    let j = Matrix3::from_rows(&[
        jv.row(0).into(),
        jv.row(1).into(),
        Vector3::repeat(1.0).transpose(),
    ]);
    let g = finger.gravity_torques(q, gravity);
    let up = j
        .transpose()
        .lu()
        .solve(&g)
        .expect("a finger away from a singular configuration");
    up[1]
}

#[test]
fn a_heavier_controller_model_biases_the_estimate_as_virtual_work_predicts() {
    // m̂ = m_o − e Σ_i w_i(q) / g (docs/model.md, "Model error"): the giver alone, its links 5 %
    // heavier in its model.
    let e = 0.05;
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::None;
    sc.timeline.end = 60.0;
    sc.controller.model_error.link_mass = e;
    let (sim, r, obs) = run(&sc, Some(0.5));
    assert_eq!(outcome(&sim, &r), Some(Outcome::GiverKept));
    let estimate = obs.rows.last().and_then(|r| r.2[0]).expect("an estimate");
    let model = &sim.model;
    let state = &sim.data.state;
    let w: f64 = Hand::Giver
        .fingers()
        .iter()
        .map(|&i| weight_at_tip(&model.fingers[i], &state.joint_angles(i), model.gravity))
        .sum();
    let predicted = model.object.mass - e * w / model.gravity;
    let rel = (estimate - predicted).abs() / predicted;
    println!("estimate {estimate} kg, predicted {predicted} kg, relative error {rel:.2e}");
    assert!(
        rel < 1e-3,
        "estimate {estimate}, predicted {predicted}: {rel}"
    );
    // The bias is far larger than the tolerance: the test can tell a wrong prediction.
    assert!((model.object.mass - predicted) / predicted > 1e-2);
}

fn messages(text: &str) -> String {
    let source = Source {
        origin: Origin::File("real.toml".into()),
        text: text.into(),
    };
    match load(source, &[]) {
        Ok(_) => String::new(),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_real_hand_keys_are_named_with_their_value_and_expectation() {
    let m = messages("[sensing]\nangle_noise = 0.001\n");
    assert!(
        m.contains("sensing.angle_noise") && m.contains("unless controller.period is set"),
        "{m}"
    );
    let m = messages("[controller]\nperiod = 0.001\n[sensing]\ndelay = 0.0015\n");
    assert!(
        m.contains("sensing.delay") && m.contains("whole number of control periods"),
        "{m}"
    );
    let m = messages("[controller]\nperiod = -1.0\n");
    assert!(
        m.contains("controller.period") && m.contains("positive"),
        "{m}"
    );
    let m = messages("[actuation]\ntorque_limit = [0.01, 0.0, 0.01]\n");
    assert!(m.contains("actuation.torque_limit[1]"), "{m}");
    let m = messages("[actuation]\nmotor_time_constant = 0.01\n");
    assert!(
        m.contains("actuation.motor_time_constant") && m.contains("controller.period"),
        "{m}"
    );
    let m = messages("[controller.model_error]\nlink_mass = -1.5\n");
    assert!(m.contains("controller.model_error.link_mass"), "{m}");
    assert_eq!(
        messages(
            "[controller]\nperiod = 0.001\n[sensing]\ndelay = 0.003\nrate = \"differentiated\"\n"
        ),
        ""
    );
    assert_eq!(messages("[actuation]\ntorque_limit = 0.05\n"), "");
    // Values that could never finish within the step budget: more control instants, or more
    // cue samples, than simulation.max_steps (1e6) up to timeline.end (12 s).
    let m = messages("[controller]\nperiod = 1e-5\n");
    assert!(
        m.contains("controller.period = 1e-5") && m.contains("at least 1.2e-5 s"),
        "{m}"
    );
    let m = messages("[receiver]\ncue = \"ramp-relative\"\ncue_window = 1e-4\n");
    assert!(
        m.contains("receiver.cue_window = 0.0001") && m.contains("at least 0.000275 s"),
        "{m}"
    );
    assert_eq!(messages("[controller]\nperiod = 2e-5\n"), "");
    assert_eq!(
        messages("[receiver]\ncue = \"ramp-relative\"\ncue_window = 0.01\n"),
        ""
    );
}

#[test]
fn noisy_sensors_are_reproducible_by_seed() {
    let mut sc = Scenario::default();
    sc.controller.period = Some(1e-3);
    sc.sensing.angle_noise = 2e-4;
    sc.sensing.encoder_resolution = 1e-4;
    sc.sensing.rate = handover::scenario::RateSpec::Differentiated;
    sc.sensing.delay = 2e-3;
    sc.timeline.end = 7.5;
    let (_, _, a) = run(&sc, Some(0.05));
    let (_, _, b) = run(&sc, Some(0.05));
    assert_eq!(a.rows, b.rows);
    sc.sensing.seed = 2;
    let (_, _, c) = run(&sc, Some(0.05));
    assert_ne!(a.rows, c.rows);
}

fn truth(t: f64, q: f64, rate: f64) -> handover::control::HandMeasurement {
    handover::control::HandMeasurement {
        time: t,
        angles: [Vector3::new(q, -q, 2.0 * q), Vector3::repeat(q)],
        rates: [Vector3::repeat(rate); 2],
    }
}

#[test]
fn the_sensors_quantise_delay_and_differentiate_as_stated() {
    use handover::control::{RateSensing, Sampler, Sensing};
    let period = 1e-3;
    let omega = 0.3; // a joint turning at 0.3 rad/s
    let cutoff = 20.0;
    let sensing = Sensing {
        encoder_resolution: 0.0,
        angle_noise: 0.0,
        rate: RateSensing::Differentiated { cutoff },
        delay_samples: 3,
        seed: 1,
    };
    let mut s = Sampler::new(period, sensing, 0);
    let alpha = period / (period + 1.0 / (std::f64::consts::TAU * cutoff));
    for k in 0..40usize {
        let t = 1.0 + k as f64 * period;
        let m = s.sample(&truth(t, omega * t, omega));
        assert_eq!(m.time, t);
        // The sample of three instants ago (the first one until there are three).
        let k_seen = k.saturating_sub(3);
        let t_seen = 1.0 + k_seen as f64 * period;
        assert_eq!(m.angles[1][0], omega * t_seen, "k = {k}");
        // The filtered backward difference of a ramp: ω (1 − (1 − α)^k) at its k-th sample.
        let expected = omega * (1.0 - (1.0 - alpha).powi(k_seen as i32));
        assert!(
            (m.rates[1][0] - expected).abs() < 1e-9,
            "k = {k}: {} vs {expected}",
            m.rates[1][0]
        );
        // The next instant is on the grid.
        assert!((s.next_instant(t).unwrap() - (t + period)).abs() < 1e-12);
    }
    // Quantisation: multiples of the resolution, within half of it of the truth.
    let res = 2.0 * std::f64::consts::PI / 4096.0;
    let mut q = Sampler::new(
        period,
        Sensing {
            encoder_resolution: res,
            ..Sensing::default()
        },
        0,
    );
    for k in 0..50 {
        let a = 0.0137 * k as f64 - 0.3;
        let m = q.sample(&truth(k as f64 * period, a, 0.0));
        for v in m.angles.iter().flat_map(|v| v.iter()) {
            let n = v / res;
            assert!(
                (n - n.round()).abs() < 1e-9,
                "{v} is not a multiple of {res}"
            );
        }
        assert!((m.angles[0][0] - a).abs() <= 0.5 * res + 1e-15);
        assert!((m.angles[0][2] - 2.0 * a).abs() <= 0.5 * res + 1e-15);
    }
}

#[test]
fn the_motor_lag_is_the_exact_first_order_response_between_instants() {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::None;
    sc.timeline.end = 1.0;
    let period = 2e-3;
    let tau = 1e-3;
    sc.controller.period = Some(period);
    sc.actuation.motor_time_constant = Some(tau);
    let (_, r, obs) = run(&sc, Some(period / 4.0));
    assert!(!matches!(r.termination, Termination::Failed(_)));
    // Three recorded instants inside one interval, h apart: under a held command u_c,
    // (u3 − u2) / (u2 − u1) = e^(−h/τ).
    let h = period / 4.0;
    let ratio = (-h / tau).exp();
    let mut checked = 0;
    for w in obs.rows.windows(3) {
        let [a, b, c] = [&w[0], &w[1], &w[2]];
        let k = |t: f64| ((t / period) - 1e-6).floor() as i64;
        let inside = |t: f64| (t / period - (t / period).round()).abs() > 1e-6;
        if !(inside(a.0) && inside(b.0) && inside(c.0) && k(a.0) == k(c.0)) {
            continue;
        }
        for i in 0..2 {
            for j in 0..3 {
                let (d1, d2) = (b.1[i][j] - a.1[i][j], c.1[i][j] - b.1[i][j]);
                if d1.abs() > 1e-9 {
                    assert!(
                        (d2 / d1 - ratio).abs() < 1e-6,
                        "t = {}: finger {} joint {}: {} vs {ratio}",
                        a.0,
                        i + 1,
                        j + 1,
                        d2 / d1
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn a_1ms_controller_hands_over_the_wedge_and_the_hexagon_with_torques_held() {
    // The sampled hands on objects whose contacts pass between edges and vertices: the same
    // outcome as the continuous run, the release on one of the giver's control instants and
    // within a few periods of the continuous release, torques constant between instants.
    let period = 1e-3;
    for name in ["wedge", "hexagon"] {
        let continuous = preset(name);
        let (sim0, r0, _) = run(&continuous, None);
        let mut sc = continuous.clone();
        sc.controller.period = Some(period);
        let (sim, r, obs) = run(&sc, Some(2.5e-4));
        assert_eq!(outcome(&sim0, &r0), Some(Outcome::HandedOver), "{name}");
        assert_eq!(outcome(&sim, &r), Some(Outcome::HandedOver), "{name}");
        let (t0, t1) = (release(&sim0), release(&sim));
        assert!(
            (t1 - t0).abs() < 3.0 * period,
            "{name}: release {t1} vs {t0}"
        );
        let k = (t1 / period).round();
        assert!(
            (t1 - k * period).abs() < 1e-9,
            "{name}: release {t1} off the grid"
        );
        let interval = |t: f64| ((t / period) - 1e-7).ceil() as i64;
        let mut held = 0;
        for w in obs.rows.windows(2) {
            let ((ta, ua, _), (tb, ub, _)) = (&w[0], &w[1]);
            if *ta > 1e-9 && interval(*ta) == interval(*tb) {
                held += 1;
                for i in 0..2 {
                    assert_eq!(
                        ua[i],
                        ub[i],
                        "{name}: giver finger {} within ({ta}, {tb}]",
                        i + 1
                    );
                }
            }
        }
        assert!(
            held > 1000,
            "{name}: {held} recorded pairs within an interval"
        );
    }
}
