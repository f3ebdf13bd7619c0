//! The summary of a run: what the CLI's `summary.json` and the Python package's
//! `Result.summary` hold (and the CLI's one-screen summary prints), from [`RunMetrics`].

use crate::analysis::{Outcome, RunMetrics};
use crate::model::FINGERS;
use crate::scenario::Scenario;
use crate::sim::{Report, Simulation, Termination};
use serde::Serialize;

/// The final state's estimates and pose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Final {
    /// The giver's mass estimate m̂ at the end, while it still grasps with its estimator running
    /// (null once it has opened, or when its load term is not its estimate) [kg].
    pub giver_mass_estimate: Option<f64>,
    /// The receiver's mass estimate m̂ at the end, when its estimator runs [kg].
    pub receiver_mass_estimate: Option<f64>,
    /// Object pose [x_o m, y_o m, θ_o rad].
    pub object_pose: [f64; 3],
}

/// Everything `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// `handed_over`, `giver_kept`, `dropped` or `unsettled` (analysis::outcome); null when the
    /// run failed.
    pub outcome: Option<Outcome>,
    /// Why the run failed (present only then).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// How the run ended: `end_time`, `dropped` or `failed`.
    pub termination: &'static str,
    /// Time the run ended [s].
    pub end_time: f64,
    /// Time the giver opened its hand [s].
    pub giver_release_time: Option<f64>,
    /// Time t_b of the receiver's haptic cue [s].
    pub receiver_cue_time: Option<f64>,
    /// Time t_0 the receiver touched the object [s].
    pub receiver_contact_time: Option<f64>,
    /// Time t_start the giver began the transfer (entered `following` or `ramping`) [s].
    pub transfer_start_time: Option<f64>,
    /// The instant after which every speed stays below simulation.settle_speed (the start time
    /// when the run was at rest throughout; null when it never settled or the run failed) [s].
    pub settle_time: Option<f64>,
    /// The final state.
    #[serde(rename = "final")]
    pub final_state: Final,
    /// Largest |force angle| of each finger 1–4 over the ends of the accepted steps
    /// ([`RunMetrics::max_force_angle`]), null for a finger that never touched [deg].
    pub max_force_angle_deg: [Option<f64>; FINGERS],
    /// Largest position-level constraint violation found before a projection [m].
    pub max_constraint_violation: f64,
    /// Deepest overlap of a separated fingertip with the object off its face (an end or a
    /// corner, not modelled as contacts; 0 when none) [m].
    pub max_unmodelled_overlap: f64,
    /// Fingers (1–4) that touch the object at the end with less than 1 % of the contact force
    /// on it: grazing contacts, which do not hold it ([`RunMetrics::grazing`]).
    pub grazing_fingers: Vec<usize>,
    /// Events of the run (the rows of events.csv).
    pub events: u64,
    /// Accepted integration steps.
    pub steps: u64,
    /// Evaluations of the dynamics.
    pub evaluations: u64,
    /// Accepted steps of the coasting fingers' own integration (`simulation.coast`).
    pub coast_steps: u64,
    /// Evaluations of the coasting fingers' own vector field (their kinematics, dynamics and
    /// controller only).
    pub coast_evaluations: u64,
    /// Wall time of the simulation [s].
    pub wall_time_s: f64,
    /// The scenario as it was run (after overrides).
    pub scenario: Scenario,
}

impl Summary {
    /// The summary of a finished (or failed) run of `scenario`: the run's metrics
    /// ([`RunMetrics`]) with the scenario, the counters and the wall time.
    pub fn new(
        scenario: &Scenario,
        sim: &Simulation,
        report: &Report,
        wall_time_s: f64,
    ) -> Summary {
        let m = RunMetrics::of(sim, report);
        let (termination, error) = match &report.termination {
            Termination::EndTime => ("end_time", None),
            Termination::Dropped => ("dropped", None),
            Termination::Failed(e) => (
                "failed",
                Some(format!("the simulation failed: {}", scenario.explain(e))),
            ),
        };
        Summary {
            name: scenario.name.clone(),
            outcome: m.outcome,
            error,
            termination,
            end_time: m.end_time,
            giver_release_time: m.giver_release_time,
            receiver_cue_time: m.receiver_cue_time,
            receiver_contact_time: m.receiver_contact_time,
            transfer_start_time: m.transfer_start_time,
            settle_time: m.settle_time,
            final_state: Final {
                giver_mass_estimate: m.giver_mass_estimate,
                receiver_mass_estimate: m.receiver_mass_estimate,
                object_pose: m.object_pose,
            },
            max_force_angle_deg: m.max_force_angle_deg(),
            max_constraint_violation: m.max_constraint_violation,
            max_unmodelled_overlap: m.max_unmodelled_overlap,
            grazing_fingers: (0..FINGERS)
                .filter(|&i| m.grazing[i])
                .map(|i| i + 1)
                .collect(),
            events: m.events,
            steps: m.steps,
            evaluations: m.evaluations,
            coast_steps: report.stats.coast_steps,
            coast_evaluations: report.stats.coast_evaluations,
            wall_time_s,
            scenario: scenario.clone(),
        }
    }
}
