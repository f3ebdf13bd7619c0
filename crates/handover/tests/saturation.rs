//! Saturated motors under Coulomb friction: a torque limit too small to hold the object ends in a
//! slip or a drop, with the contact law holding all along, never in a failed run.

use handover::analysis::{outcome, Outcome};
use handover::closed_loop::ClosedLoop;
use handover::dynamics::Evaluation;
use handover::model::FINGERS;
use handover::scenario::load::{load, Origin, Source};
use handover::scenario::presets;
use handover::sim::{EventKind, Observer, Report, Sample, SimError, Simulation, Termination};
use handover::state::{ContactMode, State};

/// Normal forces and cone margins may lie this far on the wrong side (the law's tolerance) [N].
const FORCE: f64 = 1e-9;
/// A touching contact's gap may be this far from zero [m].
const GAP: f64 = 1e-9;

/// The first breach of the contact law at a state: a touching contact pulling, outside the
/// friction cone μ = `mu` (None: ideal friction), or off its face's plane.
fn breach(state: &State, e: &Evaluation, mu: Option<f64>) -> Option<String> {
    (0..FINGERS).find_map(|i| {
        if !state.modes[i].touching() || state.locked[i] {
            return None;
        }
        let (f, lambda, gap) = (e.normal_force[i], e.tangential_force[i], e.contacts[i].gap);
        let t = state.time;
        let mode = state.modes[i].name();
        if f < -FORCE {
            return Some(format!("t = {t}: finger {} {mode} pulls, f = {f} N", i + 1));
        }
        if let Some(mu) = mu {
            if lambda.abs() > mu * f + FORCE {
                return Some(format!(
                    "t = {t}: finger {} {mode} outside the cone, |λ| = {} N > μ f = {} N",
                    i + 1,
                    lambda.abs(),
                    mu * f
                ));
            }
        }
        (gap.abs() > GAP).then(|| format!("t = {t}: finger {} {mode} gap {gap} m", i + 1))
    })
}

/// Checks the contact law at every recorded instant; keeps the first breach.
struct LawWatch {
    mu: Option<f64>,
    samples: usize,
    breach: Option<String>,
}

impl Observer for LawWatch {
    fn sample(&mut self, s: &Sample) {
        self.samples += 1;
        if self.breach.is_none() {
            self.breach = breach(s.state, s.evaluation, self.mu);
        }
    }
}

/// A preset under Coulomb friction μ = 1 with every joint's torque limited to `limit` [N·m].
fn saturated(preset: &str, friction: &str, limit: f64) -> Simulation {
    let p = presets::find(preset).expect("the preset exists");
    let source = Source {
        origin: Origin::Preset(preset.into()),
        text: p.text.into(),
    };
    let sets = [
        format!("contact.friction={friction}"),
        "contact.mu=1.0".to_string(),
        format!("actuation.torque_limit={limit}"),
    ];
    load(source, &sets)
        .expect("the scenario loads")
        .scenario
        .build()
        .expect("the scenario builds")
}

/// Runs `sim` watching the law; also checks the law at the final state.
fn run(sim: &mut Simulation, mu: Option<f64>) -> (Report, LawWatch) {
    let mut watch = LawWatch {
        mu,
        samples: 0,
        breach: None,
    };
    let report = sim.run(&mut watch);
    let s = ClosedLoop::at(&sim.model, &sim.data.hands, &sim.data.state)
        .expect("the final state evaluates");
    if watch.breach.is_none() {
        watch.breach = breach(&sim.data.state, &s.evaluation, mu);
    }
    (report, watch)
}

/// The most mode changes any one contact made at one instant.
fn most_changes_at_an_instant(report: &Report) -> usize {
    let mut most = 0;
    for (k, e) in report.events.iter().enumerate() {
        if let EventKind::Contact { finger, .. } = e.kind {
            let same = report.events[k..]
                .iter()
                .take_while(|o| o.time == e.time)
                .filter(|o| matches!(o.kind, EventKind::Contact { finger: j, .. } if j == finger))
                .count();
            most = most.max(same);
        }
    }
    most
}

/// Asserts a saturated run ended in an outcome with the law held at every recorded instant, at
/// every step's end (the largest force angles) and at the final state.
fn assert_lawful(preset: &str, limit: f64, sim: &Simulation, report: &Report, watch: &LawWatch) {
    let case = format!("{preset}, limit {limit} N·m");
    assert!(
        !matches!(report.termination, Termination::Failed(_)),
        "{case}: {:?}",
        report.termination
    );
    assert!(outcome(sim, report).is_some(), "{case}: no outcome");
    assert!(watch.samples > 0, "{case}: nothing recorded");
    assert_eq!(watch.breach, None, "{case}");
    for (i, angle) in report.stats.max_force_angle.iter().enumerate() {
        if let Some(a) = angle {
            // |λ| ≤ μ f at every accepted step's end: atan|λ/f| ≤ atan μ = 45° (to 1e-9 N at 1 N).
            assert!(
                *a <= 1f64.atan() + 1e-9,
                "{case}: finger {} force angle {}° beyond the cone",
                i + 1,
                a.to_degrees()
            );
        }
    }
    // The repair no longer goes round a contact's modes at one instant: a contact changes at
    // most three times then (an impact's rolling and sliding, then separated, say).
    let most = most_changes_at_an_instant(report);
    assert!(
        most <= 3,
        "{case}: a contact changed {most} times at one instant"
    );
    // The events logged are the events counted (the undone repairs leave neither).
    assert_eq!(report.stats.events as usize, report.events.len(), "{case}");
    assert!(
        report.stats.max_constraint_violation <= GAP,
        "{case}: constraint violation {} m",
        report.stats.max_constraint_violation
    );
}

#[test]
fn the_reported_limit_ends_in_a_drop_with_the_contact_law_held() {
    // One hand, μ = 1, every joint limited to 0.09 N·m: the saturated grip's contacts reach
    // their cone where sliding would decelerate; the run used to go round rolling ↔ sliding
    // until its event budget ran out.
    let mut sim = saturated("one-hand", "coulomb", 0.09);
    let (report, watch) = run(&mut sim, Some(1.0));
    assert_lawful("one-hand", 0.09, &sim, &report, &watch);
    assert_eq!(outcome(&sim, &report), Some(Outcome::Dropped));
    // The object went by the contacts letting go: a slip or a separation before the drop.
    assert!(report.events.iter().any(|e| matches!(
        e.kind,
        EventKind::Contact {
            to: ContactMode::Sliding(_) | ContactMode::Separated,
            ..
        }
    )));
}

#[test]
fn no_torque_limit_from_2_mnm_to_0_2_nm_fails_one_hand_or_fig1_under_coulomb_friction() {
    let limits = [0.002, 0.005, 0.01, 0.02, 0.05, 0.08, 0.09, 0.1, 0.15, 0.2];
    for preset in ["one-hand", "fig1"] {
        for limit in limits {
            let mut sim = saturated(preset, "coulomb", limit);
            let (report, watch) = run(&mut sim, Some(1.0));
            assert_lawful(preset, limit, &sim, &report, &watch);
            // None of these limits holds the 0.08 kg object against its 4.5 N grasp.
            assert_eq!(
                outcome(&sim, &report),
                Some(Outcome::Dropped),
                "{preset} {limit}"
            );
        }
    }
    // A limit that holds it: Fig. 1's hand-over, every contact's law held with all four fingers.
    let mut sim = saturated("fig1", "coulomb", 0.6);
    let (report, watch) = run(&mut sim, Some(1.0));
    assert_lawful("fig1", 0.6, &sim, &report, &watch);
    assert_eq!(outcome(&sim, &report), Some(Outcome::HandedOver));
}

#[test]
fn under_ideal_friction_a_saturated_grip_drops_or_stops_at_an_unresolvable_impact() {
    // Ideal friction takes any tangential impulse, so a striking tip whose rows couple strongly
    // may need a pulling normal impulse to stop: the rigid model has no solution there, and the
    // run says so; it never runs out of a budget.
    for limit in [0.002, 0.05, 0.085, 0.2] {
        let mut sim = saturated("one-hand", "ideal", limit);
        let (report, watch) = run(&mut sim, None);
        assert_eq!(watch.breach, None, "limit {limit}");
        match &report.termination {
            Termination::Failed(SimError::UnresolvableImpact {
                approach_velocity, ..
            }) => {
                assert!(*approach_velocity > 0.0, "limit {limit}");
            }
            Termination::Failed(e) => panic!("limit {limit}: {e}"),
            _ => assert!(outcome(&sim, &report).is_some(), "limit {limit}"),
        }
    }
}
