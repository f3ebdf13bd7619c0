//! The settled-state check: a scenario simulated to its settled states, and the paper's
//! equilibrium relations evaluated there.

use super::equilibrium::{one_hand_relations, two_hand_relations, Relation};
use super::metrics::{outcome, Outcome};
use crate::dynamics::DynamicsError;
use crate::model::Hand;
use crate::sim::{Simulation, Termination};
use serde::Serialize;

/// One settled state of a scenario and the equilibrium relations evaluated there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckStage {
    /// Which state: `giver alone`, `both hands`, `receiver alone`.
    pub name: String,
    /// Time at which the state was taken [s].
    pub time: f64,
    /// Largest joint or object speed there [rad/s, m/s].
    pub speed: f64,
    /// Whether the speeds fell below the check's threshold (otherwise the state is the one at
    /// its time limit, and the residuals include the remaining motion).
    pub settled: bool,
    /// Why the stage's relations were not evaluated, if they were not.
    pub note: Option<String>,
    /// The relations.
    pub relations: Vec<Relation>,
}

/// Why an equilibrium check could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckError {
    /// The scenario is invalid.
    #[error("invalid scenario: {}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<crate::scenario::InvalidValue>),
    /// The object dropped while a stage settled: there is no equilibrium to check.
    #[error(
        "{stage}: the object dropped at t = {time:.6} s while the stage settled: there is no \
         settled state whose equilibrium could be checked"
    )]
    Dropped {
        /// The stage.
        stage: String,
        /// Time of the drop [s].
        time: f64,
    },
    /// A simulation failed.
    #[error("{stage}: {error}")]
    Failed {
        /// The stage.
        stage: String,
        /// The failure.
        error: crate::sim::SimError,
    },
}

/// Runs `sim` on from its current time in one-second pieces until every speed is below
/// `speed` (or `limit` seconds of simulated time, the stage's settling budget, have passed);
/// returns whether it got below. A drop or a failure (a budget of the run among them) ends the
/// stage with an error.
pub fn settle(
    sim: &mut Simulation,
    speed: f64,
    limit: f64,
    stage: &str,
) -> Result<bool, CheckError> {
    let start = sim.data.state.time;
    sim.options.record_interval = None;
    loop {
        let report = sim.run(&mut crate::sim::NoObserver);
        match report.termination {
            Termination::Failed(error) => {
                return Err(CheckError::Failed {
                    stage: stage.into(),
                    error,
                })
            }
            Termination::Dropped => {
                return Err(CheckError::Dropped {
                    stage: stage.into(),
                    time: report.end_time,
                })
            }
            Termination::EndTime => {}
        }
        if sim.data.state.max_speed() < speed {
            return Ok(true);
        }
        if sim.data.state.time >= start + limit {
            return Ok(false);
        }
        sim.options.end_time = sim.data.state.time + 1.0;
    }
}

/// Simulates a scenario to its settled states and evaluates the paper's equilibrium relations
/// there: the giver alone before t_0 ((9)–(15)); with a receiver, both hands with the transfer
/// postponed until they have settled ((16)–(23)); and, when the hand-over succeeds, the receiver
/// alone at its final rest ((9)–(15) for fingers 3, 4 with its final grip).
pub fn equilibrium_check(
    scenario: &crate::scenario::Scenario,
) -> Result<Vec<CheckStage>, CheckError> {
    const SPEED: f64 = 1e-11;
    const LIMIT: f64 = 300.0;
    // Speeds of 1e-11 are below the default tolerances: settle with tighter ones, and a step
    // limit well inside the explicit integrator's stability bound for free fingers.
    let mut scenario = scenario.clone();
    let s = &mut scenario.simulation;
    s.relative_tolerance = s.relative_tolerance.min(1e-10);
    s.position_tolerance = s.position_tolerance.min(1e-12);
    s.velocity_tolerance = s.velocity_tolerance.min(1e-11);
    s.max_step = s.max_step.min(5e-3);
    let scenario = &scenario;
    let mut stages = Vec::new();
    let stage = |name: &str, sim: &Simulation, settled, relations| CheckStage {
        name: name.into(),
        time: sim.data.state.time,
        speed: sim.data.state.max_speed(),
        settled,
        note: None,
        relations,
    };
    let failed = |stage: &str| {
        let stage = stage.to_string();
        move |e: DynamicsError| CheckError::Failed {
            stage: stage.clone(),
            error: e.into(),
        }
    };
    // The giver alone.
    let mut alone = scenario.clone();
    alone.receiver.behaviour = crate::scenario::BehaviourSpec::None;
    alone.timeline.end = 1.0;
    let mut sim = alone.build().map_err(CheckError::Invalid)?;
    let settled = settle(&mut sim, SPEED, LIMIT, "giver alone")?;
    let rel = one_hand_relations(&sim.model, &sim.data.state, &sim.data.hands, Hand::Giver)
        .map_err(failed("giver alone"))?;
    stages.push(stage("giver alone", &sim, settled, rel));
    if !scenario.has_receiver() {
        return Ok(stages);
    }
    // Both hands, the transfer postponed.
    let mut both = scenario.clone();
    both.timeline.transfer_start = f64::MAX;
    both.timeline.end = scenario.timeline.receiver_contact + 1.0;
    let mut sim = both.build().map_err(CheckError::Invalid)?;
    let settled = settle(&mut sim, SPEED, LIMIT, "both hands")?;
    let receiver_load = sim.data.hands[1].load_value(
        sim.data.state.time,
        &Hand::Receiver
            .fingers()
            .map(|i| sim.data.state.joint_angles(i)),
    );
    if receiver_load == 0.0 {
        let rel = two_hand_relations(&sim.model, &sim.data.state, &sim.data.hands)
            .map_err(failed("both hands"))?;
        stages.push(stage("both hands", &sim, settled, rel));
    } else {
        let mut s = stage("both hands", &sim, settled, Vec::new());
        s.note = Some(format!(
            "not evaluated: (16)-(23) hold for a receiver without a load term (f_init, no \
             estimate); this receiver's load term is {receiver_load:.6} kg"
        ));
        stages.push(s);
    }
    // The receiver alone after a successful hand-over.
    let mut sim = scenario.build().map_err(CheckError::Invalid)?;
    sim.options.record_interval = None;
    let report = sim.run(&mut crate::sim::NoObserver);
    if let Termination::Failed(error) = report.termination {
        return Err(CheckError::Failed {
            stage: "hand-over".into(),
            error,
        });
    }
    if outcome(&sim, &report) == Some(Outcome::HandedOver) {
        sim.options.end_time = sim.data.state.time + 1.0;
        let settled = settle(&mut sim, SPEED, LIMIT, "receiver alone")?;
        let rel = one_hand_relations(&sim.model, &sim.data.state, &sim.data.hands, Hand::Receiver)
            .map_err(failed("receiver alone"))?;
        stages.push(stage("receiver alone", &sim, settled, rel));
    }
    Ok(stages)
}
