//! The paper's hand-overs reproduced from the simulation: Fig. 1 (robotic receiver, the
//! receiver-initiated giver), Fig. 2 (an insufficiently responsive receiver, both strategies),
//! the giver-initiated baseline with a responsive receiver, the two-hand equilibrium (16)–(23),
//! the Lyapunov balance over constant-parameter phases, and other masses and durations.

use handover::analysis::{equilibrium_check, force_angles, lyapunov, outcome, Outcome};
use handover::scenario::{BehaviourSpec, FrictionKind, Scenario};
use handover::sim::{Event, EventKind, Observer, Sample, Simulation};
use handover::state::ContactMode;
use handover::strategy::{GiverPhase, GiverStrategyKind, PhaseChange};

/// What the tests look at along a run.
#[derive(Default)]
struct Watch {
    giver_angle: f64,
    receiver_angle: f64,
    theta_min: f64,
    theta_max: f64,
    giver_estimate_at_start: Option<f64>,
    forces_before_transfer: Option<[f64; 4]>,
    transfer_start: f64,
    first_receiver_slide: Option<f64>,
    receiver_angle_over_45: Option<f64>,
    last: Option<(f64, f64, f64)>,
}

impl Observer for Watch {
    fn sample(&mut self, s: &Sample) {
        let t = s.state.time;
        let a = force_angles(s.evaluation, s.state).map(|a| a.abs().to_degrees());
        self.giver_angle = self.giver_angle.max(a[0]).max(a[1]);
        self.receiver_angle = self.receiver_angle.max(a[2]).max(a[3]);
        if self.receiver_angle_over_45.is_none() && a[2].max(a[3]) > 45.0 - 1e-9 {
            self.receiver_angle_over_45 = Some(t);
        }
        let th = s.state.object_angle().to_degrees();
        if self.last.is_none() {
            self.theta_min = th;
            self.theta_max = th;
        }
        self.theta_min = self.theta_min.min(th);
        self.theta_max = self.theta_max.max(th);
        if t <= self.transfer_start {
            self.giver_estimate_at_start = s.control[0].mass_estimate;
            self.forces_before_transfer = Some(s.evaluation.normal_force);
        }
        self.last = Some((t, s.control[0].load, s.control[1].load));
    }

    fn event(&mut self, e: &Event) {
        if let EventKind::Contact {
            finger: 2 | 3,
            to: ContactMode::Sliding(_),
            ..
        } = e.kind
        {
            self.first_receiver_slide.get_or_insert(e.time);
        }
    }
}

fn run(sc: &Scenario) -> (Simulation, handover::sim::Report, Watch) {
    let mut sim = sc.build().expect("valid scenario");
    let mut w = Watch {
        transfer_start: sc.timeline.transfer_start,
        ..Watch::default()
    };
    let report = sim.run(&mut w);
    (sim, report, w)
}

fn receiver_estimate(sim: &Simulation) -> Option<f64> {
    sim.data.hands[1].mass_estimate(&[
        sim.data.state.joint_angles(2),
        sim.data.state.joint_angles(3),
    ])
}

#[test]
fn fig1_receiver_initiated_hand_over_to_a_robotic_receiver() {
    let sc = Scenario::default();
    let (sim, report, w) = run(&sc);
    let release = sim.data.giver.release_time.expect("the giver opens");
    let cue = sim
        .data
        .receiver
        .as_ref()
        .and_then(|r| r.strategy.cue_time)
        .expect("the receiver senses the release");
    let settle = report.last_motion.expect("it moves");
    let f = w.forces_before_transfer.expect("recorded");
    println!(
        "giver m_hat(t_start) = {:.5} kg, release (m_hat = 0) at {release:.6} s, t_b = {cue:.6} s, \
         receiver m_hat = {:.6} kg, at rest from {settle:.3} s, force angles giver {:.2} deg receiver {:.2} deg, \
         theta {:.2}..{:.2} deg, forces before transfer {f:.3?} N",
        w.giver_estimate_at_start.unwrap_or(f64::NAN),
        receiver_estimate(&sim).unwrap_or(f64::NAN),
        w.giver_angle,
        w.receiver_angle,
        w.theta_min,
        w.theta_max,
    );
    assert_eq!(outcome(&sim, &report), Some(Outcome::HandedOver));
    let m0 = w.giver_estimate_at_start.expect("estimating");
    assert!(
        (m0 - 0.08).abs() < 1e-3 * 0.08,
        "giver m_hat before transfer {m0}"
    );
    assert!(release > 7.0 && release < 7.1, "release at {release}");
    assert!(
        cue > release && cue - release < 0.1,
        "t_b {cue} after release {release}"
    );
    let mr = receiver_estimate(&sim).expect("the receiver estimates after t_b");
    assert!((mr - 0.08).abs() < 0.01 * 0.08, "receiver m_hat {mr}");
    assert!(settle < 10.5, "at rest only from {settle}");
    assert!(w.giver_angle < 5.0 && w.receiver_angle < 5.0);
    // The object's inclination stays within a few degrees of its start (the paper reports 3–7°,
    // the independent implementation saw up to 7.2°).
    assert!(
        w.theta_min > 3.0 && w.theta_max < 7.5,
        "{}..{}",
        w.theta_min,
        w.theta_max
    );
    for (i, expected) in [(0, 9.0), (1, 9.0), (2, 1.0), (3, 1.0)] {
        assert!(
            (f[i] - expected).abs() < 0.05 * expected,
            "f_{} = {}",
            i + 1,
            f[i]
        );
    }
}

#[test]
fn fig2_weak_receiver_proposed_giver_never_lets_go() {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::Weak;
    let (sim, report, w) = run(&sc);
    let (_, giver_load, _) = w.last.expect("recorded");
    println!(
        "giver m_hat at the end {giver_load:.6} kg, receiver force angles up to {:.2} deg",
        w.receiver_angle
    );
    assert_eq!(outcome(&sim, &report), Some(Outcome::GiverKept));
    assert!(sim.data.giver.release_time.is_none());
    assert!((giver_load - 0.06).abs() < 0.03 * 0.06);
    assert!(w.receiver_angle < 30.0);
}

#[test]
fn fig2_weak_receiver_giver_initiated_slips_and_drops_under_coulomb() {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::Weak;
    sc.giver.strategy = GiverStrategyKind::GiverInitiated;
    let (_, _, ideal) = run(&sc);
    println!(
        "ideal friction: receiver force angles up to {:.2} deg",
        ideal.receiver_angle
    );
    assert!(ideal.receiver_angle > 45.0);
    sc.contact.friction = FrictionKind::Coulomb;
    sc.contact.mu = 1.0;
    let (sim, report, w) = run(&sc);
    println!(
        "coulomb mu = 1: receiver slides from {:?} s, ends {:?} at {:.4} s",
        w.first_receiver_slide, report.termination, report.end_time
    );
    assert_eq!(outcome(&sim, &report), Some(Outcome::Dropped));
    let slide = w
        .first_receiver_slide
        .expect("the receiver's contacts slide");
    assert!(slide > sc.timeline.transfer_start && slide < report.end_time);
}

#[test]
fn giver_initiated_hands_over_to_a_responsive_receiver() {
    // MED 2014's setting: giver grip 4 N, transfer from 6 s over 0.5 s, an estimating receiver.
    let mut sc = Scenario::default();
    sc.giver.strategy = GiverStrategyKind::GiverInitiated;
    sc.giver.grip_force = 4.0;
    sc.receiver.behaviour = BehaviourSpec::Estimating;
    sc.receiver.grip_slope = 45.0;
    sc.timeline.transfer_start = 6.0;
    let (sim, report, w) = run(&sc);
    println!(
        "receiver m_hat {:.6} kg, force angles giver {:.2} receiver {:.2} deg",
        receiver_estimate(&sim).unwrap_or(f64::NAN),
        w.giver_angle,
        w.receiver_angle
    );
    assert_eq!(outcome(&sim, &report), Some(Outcome::HandedOver));
    assert!((receiver_estimate(&sim).expect("estimating") - 0.08).abs() < 0.01 * 0.08);
}

#[test]
fn two_hand_equilibrium_holds_once_settled() {
    let stages = equilibrium_check(&Scenario::default()).expect("check runs");
    let names: Vec<_> = stages.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["giver alone", "both hands", "receiver alone"]);
    for s in &stages {
        let worst = s.relations.iter().map(|r| r.residual).fold(0.0, f64::max);
        println!(
            "{}: {} relations, worst residual {worst:.2e} at t = {:.1} s",
            s.name,
            s.relations.len(),
            s.time
        );
        assert!(worst <= 1e-6, "{}: {worst:e}", s.name);
    }
    // Per finger (16), (17), (12); (18); Newton–Euler of the object (3); (19)–(23).
    assert_eq!(stages[1].relations.len(), 12 + 1 + 3 + 5);
}

/// V and the dissipated energy at the phase boundaries of a run.
struct PhaseBalance {
    samples: Vec<(f64, f64, f64)>,
}

impl Observer for PhaseBalance {
    fn sample(&mut self, s: &Sample) {
        let v = lyapunov(s.model, s.state, s.hands);
        self.samples
            .push((s.state.time, v, s.damping_loss + s.friction_loss));
    }
}

#[test]
fn lyapunov_balance_over_the_constant_parameter_phases() {
    let mut sc = Scenario::default();
    sc.simulation.relative_tolerance = 1e-10;
    sc.simulation.position_tolerance = 1e-12;
    sc.simulation.velocity_tolerance = 1e-10;
    sc.timeline.end = sc.timeline.transfer_start;
    let mut sim = sc.build().expect("valid");
    let mut pb = PhaseBalance {
        samples: Vec::new(),
    };
    sim.run(&mut pb);
    // Phases with constant set points: the giver alone [0, t_0) and both hands [t_0, t_start).
    let t0 = sc.timeline.receiver_contact;
    for (a, b) in [
        (0.0, t0 - 1e-3),
        (t0 + 1e-3, sc.timeline.transfer_start - 1e-3),
    ] {
        let pick = |t: f64| {
            *pb.samples
                .iter()
                .min_by(|x, y| (x.0 - t).abs().total_cmp(&(y.0 - t).abs()))
                .expect("samples")
        };
        let (ta, va, da) = pick(a);
        let (tb, vb, db) = pick(b);
        let balance = ((va - vb) - (db - da)).abs();
        println!("[{ta:.3}, {tb:.3}] s: V decrease {:.6e} J, dissipated {:.6e} J, difference {balance:.2e} J", va - vb, db - da);
        assert!(
            balance <= 1e-6 * (db - da).max(1e-9),
            "phase [{ta}, {tb}]: {balance:e}"
        );
    }
}

#[test]
fn other_masses_and_durations_keep_the_right_outcomes() {
    for mass in [0.04, 0.12, 0.2] {
        for duration in [0.3, 1.0] {
            // A robotic receiver that reaches m_o over `duration`.
            let mut sc = Scenario::default();
            sc.object.mass = mass;
            sc.receiver.load_rate = mass / duration;
            sc.timeline.transfer_duration = duration;
            sc.timeline.end = 14.0;
            let (sim, report, _) = run(&sc);
            let o = outcome(&sim, &report);
            println!(
                "m_o = {mass} kg, ramp over {duration} s: {o:?}, release {:?}",
                sim.data.giver.release_time
            );
            // The proposed giver never drops the object. (A heavy object ramped fast can lift the
            // receiver's fingertips above the cue threshold before the giver lets go: the
            // receiver then switches to its estimator early and the giver keeps the rest.)
            assert!(
                matches!(o, Some(Outcome::HandedOver | Outcome::GiverKept)),
                "m_o = {mass}, {duration} s: {o:?}"
            );
            // A receiver capped at a quarter of the load: the giver keeps the rest.
            let mut capped = sc.clone();
            capped.receiver.behaviour = BehaviourSpec::Weak;
            capped.receiver.load_cap = Some(0.25 * mass);
            let (sim, report, w) = run(&capped);
            let (_, giver_load, _) = w.last.expect("recorded");
            println!(
                "  capped at {:.3} kg: {:?}, giver load {giver_load:.5} kg",
                0.25 * mass,
                outcome(&sim, &report)
            );
            assert_eq!(outcome(&sim, &report), Some(Outcome::GiverKept));
            assert!(
                (giver_load - 0.75 * mass).abs() < 0.03 * 0.75 * mass,
                "{giver_load}"
            );
        }
    }
}

#[test]
fn phase_changes_are_logged_in_order() {
    let (sim, report, _) = run(&Scenario::default());
    let phases: Vec<(f64, PhaseChange)> = report
        .events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Phase(p) => Some((e.time, p)),
            _ => None,
        })
        .collect();
    let giver: Vec<_> = phases
        .iter()
        .filter_map(|(t, p)| match p {
            PhaseChange::Giver(g) => Some((*t, *g)),
            _ => None,
        })
        .collect();
    assert_eq!(
        giver.iter().map(|g| g.1).collect::<Vec<_>>(),
        [
            GiverPhase::Grasping,
            GiverPhase::Following,
            GiverPhase::Open
        ]
    );
    assert_eq!(giver[1].0, 6.5);
    assert_eq!(Some(giver[2].0), sim.data.giver.release_time);
    assert!(phases.windows(2).all(|w| w[0].0 <= w[1].0));
}

#[test]
fn the_proposed_giver_never_drops_the_object_whatever_the_receiver_does() {
    for behaviour in [
        BehaviourSpec::Robot,
        BehaviourSpec::Estimating,
        BehaviourSpec::Weak,
        BehaviourSpec::Delayed,
        BehaviourSpec::Slow,
        BehaviourSpec::Hesitant,
        BehaviourSpec::Noisy,
    ] {
        for friction in [FrictionKind::Ideal, FrictionKind::Coulomb] {
            let mut sc = Scenario::default();
            sc.receiver.behaviour = behaviour;
            sc.contact.friction = friction;
            sc.contact.mu = 1.0;
            let (sim, report, w) = run(&sc);
            let o = outcome(&sim, &report);
            println!(
                "{behaviour:?} / {friction:?}: {o:?}, release {:?}, cue {:?}, max angles giver {:.1} receiver {:.1} deg",
                sim.data.giver.release_time,
                sim.data.receiver.and_then(|r| r.strategy.cue_time),
                w.giver_angle,
                w.receiver_angle
            );
            assert!(
                matches!(o, Some(Outcome::HandedOver | Outcome::GiverKept)),
                "{behaviour:?} / {friction:?}: {o:?}"
            );
        }
    }
}

#[test]
fn the_noisy_receiver_is_reproducible_by_its_seed() {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = BehaviourSpec::Noisy;
    sc.receiver.noise = 0.01;
    let times = |sc: &Scenario| {
        let (_, report, _) = run(sc);
        report.events.iter().map(|e| e.time).collect::<Vec<_>>()
    };
    let a = times(&sc);
    assert_eq!(a, times(&sc));
    sc.receiver.seed = 2;
    assert_ne!(a, times(&sc));
}

#[test]
fn time_events_at_the_start_time_are_applied_then() {
    // A receiver in contact from t = 0 and a transfer starting then too.
    let mut sc = Scenario::default();
    sc.timeline.receiver_contact = 0.0;
    sc.timeline.transfer_start = 0.0;
    sc.timeline.end = 0.5;
    let (_, report, _) = run(&sc);
    let first = |pick: &dyn Fn(&EventKind) -> bool| {
        report.events.iter().find(|e| pick(&e.kind)).map(|e| e.time)
    };
    assert_eq!(
        first(&|k| matches!(k, EventKind::Contact { finger: 2, .. })),
        Some(0.0)
    );
    assert_eq!(
        first(&|k| matches!(
            k,
            EventKind::Phase(PhaseChange::Giver(GiverPhase::Following))
        )),
        Some(0.0)
    );
}

/// Counts the recorded instants.
struct Instants(Vec<f64>);

impl Observer for Instants {
    fn sample(&mut self, s: &Sample) {
        self.0.push(s.state.time);
    }
}

#[test]
fn a_run_resumed_in_segments_records_each_instant_once() {
    let mut sc = Scenario::default();
    sc.timeline.end = 0.3;
    sc.simulation.record_interval = 0.01;
    let mut sim = sc.build().expect("valid");
    let mut rec = Instants(Vec::new());
    sim.run(&mut rec);
    sim.options.end_time = 0.6;
    sim.run(&mut rec);
    assert_eq!(rec.0.len(), 61, "{:?}", rec.0);
    assert!(rec.0.windows(2).all(|w| w[1] > w[0]));
}

/// The largest difference between V from the recorded evaluation and V computed afresh.
struct LyapunovFromSample {
    worst: f64,
    scale: f64,
    samples: usize,
}

impl Observer for LyapunovFromSample {
    fn sample(&mut self, s: &Sample) {
        let fresh = lyapunov(s.model, s.state, s.hands);
        let reused = handover::analysis::lyapunov_at(s);
        self.worst = self.worst.max((fresh - reused).abs());
        self.scale = self.scale.max(fresh.abs());
        self.samples += 1;
    }
}

/// `lyapunov_at` (from the recorded evaluation's mass matrices and controller outputs) is
/// `lyapunov` along the whole Fig. 1 run: the giver grasping, opening and open, the receiver
/// idle, grasping and loading.
#[test]
fn lyapunov_from_the_recorded_evaluation_is_lyapunov() {
    let mut sim = Scenario::default().build().expect("valid");
    let mut obs = LyapunovFromSample {
        worst: 0.0,
        scale: 0.0,
        samples: 0,
    };
    sim.run(&mut obs);
    println!(
        "{} samples: worst difference {:.2e} J (|V| up to {:.3e} J)",
        obs.samples, obs.worst, obs.scale
    );
    assert_eq!(obs.samples, 12_001);
    // The same mass matrices (the evaluation's closed form), controller outputs and sums: to
    // the bit.
    assert_eq!(obs.worst, 0.0, "{:e}", obs.worst);
}
