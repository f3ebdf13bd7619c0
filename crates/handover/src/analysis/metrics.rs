//! The numbers a run is judged by: its outcome, force angles, the settle time, the instants of
//! its key events and the final estimates. The one source of every number in `summary.json`,
//! `results.csv` and the screen summary, so that a run and its sweep row agree by construction.

use crate::dynamics::Evaluation;
use crate::model::FINGERS;
use crate::sim::{Report, Simulation, Termination};
use crate::state::State;
use serde::Serialize;

/// The outcome of a hand-over run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The giver's fingers no longer touch the object and the receiver holds it at rest at the
    /// end.
    HandedOver,
    /// A giver finger still holds the object at the end: it touches and carries at least
    /// [`HOLDING_SHARE`] of the contact force on the object.
    GiverKept,
    /// The object left the hands.
    Dropped,
    /// The giver let go; the object is touched but not held at rest by the receiver.
    Unsettled,
}

impl Outcome {
    /// snake_case name, as in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::HandedOver => "handed_over",
            Outcome::GiverKept => "giver_kept",
            Outcome::Dropped => "dropped",
            Outcome::Unsettled => "unsettled",
        }
    }
}

/// A touching finger holds the object when the magnitude of its contact force √(f_i² + λ_i²) is
/// at least this share of the sum of the magnitudes of every contact's force on the object; a
/// touching finger below it grazes [-].
pub const HOLDING_SHARE: f64 = 0.01;

/// Per finger, at the end of the run: whether it touches and carries less than
/// [`HOLDING_SHARE`] of the contact force on the object (a grazing contact).
pub fn grazing(sim: &Simulation) -> [bool; FINGERS] {
    let s = &sim.data.state;
    let Ok(c) = crate::closed_loop::ClosedLoop::at(&sim.model, &sim.data.hands, s) else {
        return [false; FINGERS];
    };
    let e = &c.evaluation;
    let force = |i: usize| e.normal_force[i].hypot(e.tangential_force[i]);
    let total: f64 = (0..FINGERS)
        .filter(|&i| s.modes[i].touching())
        .map(force)
        .sum();
    std::array::from_fn(|i| s.modes[i].touching() && force(i) < HOLDING_SHARE * total)
}

/// Classifies a finished run from its simulated state (None when the run failed): the contacts
/// and their forces at the end (a grazing giver finger does not keep the object).
pub fn outcome(sim: &Simulation, report: &Report) -> Option<Outcome> {
    match report.termination {
        Termination::Failed(_) => return None,
        Termination::Dropped => return Some(Outcome::Dropped),
        Termination::EndTime => {}
    }
    let s = &sim.data.state;
    let touching = |i: usize| s.modes[i].touching();
    let at_rest = s.object_velocity().norm() < sim.options.settle_speed
        && s.object_angular_velocity().abs() < sim.options.settle_speed;
    let grazes = grazing(sim);
    let giver_holds = (0..2).any(|i| touching(i) && !grazes[i]);
    let receiver_holds = touching(2) && touching(3);
    // From the simulated contacts and forces; the strategy's phase names nothing here.
    Some(if giver_holds {
        Outcome::GiverKept
    } else if receiver_holds && at_rest {
        Outcome::HandedOver
    } else if (0..FINGERS).any(touching) {
        Outcome::Unsettled
    } else {
        Outcome::Dropped
    })
}

/// Force angle atan(λ_i / f_i) of each touching contact [rad] (0 for separated ones).
pub fn force_angles(e: &Evaluation, state: &State) -> [f64; FINGERS] {
    std::array::from_fn(|i| {
        if state.modes[i].touching() && e.normal_force[i] != 0.0 {
            (e.tangential_force[i] / e.normal_force[i]).atan()
        } else {
            0.0
        }
    })
}

/// Every number that judges a finished (or failed) run, from the simulation and its report.
///
/// Definitions (one each):
/// - `max_force_angle`: the largest |atan(λ_i / f_i)| over the ends of the accepted steps at
///   which the contact touched with f_i > 0 (kept by the simulation itself, so it does not depend
///   on whether or how often the run records; None for a finger that never touched there) [rad];
/// - `settle_time`: the instant after which every speed stays below the settle speed: within
///   the last accepted step at whose start some speed was at or above it, the instant it fell
///   below, located on the step's dense output to the event tolerance; the start time when the
///   run was at rest throughout; None when the run ended moving or failed [s];
/// - the key instants are those of the run's events; the mass estimates are the hands' m̂ at the
///   end, while their estimators run and they grasp.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// The outcome (None when the run failed).
    pub outcome: Option<Outcome>,
    /// Time the giver opened its hand [s].
    pub giver_release_time: Option<f64>,
    /// Time t_b of the receiver's haptic cue [s].
    pub receiver_cue_time: Option<f64>,
    /// Time t_0 the receiver touched the object [s].
    pub receiver_contact_time: Option<f64>,
    /// Time the giver began the transfer (entered `following` or `ramping`) [s].
    pub transfer_start_time: Option<f64>,
    /// See the definitions above [s].
    pub settle_time: Option<f64>,
    /// The giver's m̂ at the end [kg].
    pub giver_mass_estimate: Option<f64>,
    /// The receiver's m̂ at the end [kg].
    pub receiver_mass_estimate: Option<f64>,
    /// Object pose at the end [x_o m, y_o m, θ_o rad].
    pub object_pose: [f64; 3],
    /// See the definitions above, per finger 1–4 [rad].
    pub max_force_angle: [Option<f64>; FINGERS],
    /// Largest position-level constraint violation found before a projection [m].
    pub max_constraint_violation: f64,
    /// Deepest overlap of a separated fingertip with the object off its face [m].
    pub max_unmodelled_overlap: f64,
    /// Per finger 1–4: touching at the end with less than [`HOLDING_SHARE`] of the contact force
    /// (false when the run failed).
    pub grazing: [bool; FINGERS],
    /// Events of the run.
    pub events: u64,
    /// Accepted steps.
    pub steps: u64,
    /// Evaluations of the dynamics.
    pub evaluations: u64,
    /// Time the run ended [s].
    pub end_time: f64,
}

/// The time of the first event that `pick` accepts.
pub fn first_event(
    events: &[crate::sim::Event],
    pick: impl Fn(&crate::sim::EventKind) -> bool,
) -> Option<f64> {
    events.iter().find(|e| pick(&e.kind)).map(|e| e.time)
}

impl RunMetrics {
    /// The metrics of `sim` after the run that returned `report`.
    pub fn of(sim: &Simulation, report: &Report) -> Self {
        use crate::contact::ModeReason;
        use crate::model::Hand;
        use crate::sim::EventKind;
        use crate::strategy::{GiverPhase, PhaseChange};
        let d = &sim.data;
        let failed = matches!(report.termination, Termination::Failed(_));
        let estimate =
            |h: Hand| d.hands[h.index()].mass_estimate(&d.state.hand_measurement(h).angles);
        let p = d.state.object_position();
        RunMetrics {
            outcome: outcome(sim, report),
            giver_release_time: d.giver.release_time,
            receiver_cue_time: d.receiver.as_ref().and_then(|r| r.strategy.cue_time),
            receiver_contact_time: first_event(&report.events, |k| {
                matches!(
                    k,
                    EventKind::Contact {
                        reason: ModeReason::Placed,
                        ..
                    }
                )
            }),
            transfer_start_time: first_event(&report.events, |k| {
                matches!(
                    k,
                    EventKind::Phase(PhaseChange::Giver(
                        GiverPhase::Following | GiverPhase::Ramping
                    ))
                )
            }),
            settle_time: match report.last_motion {
                _ if failed => None,
                None => Some(report.start_time),
                Some(t) if t < report.end_time => Some(t),
                Some(_) => None,
            },
            giver_mass_estimate: estimate(Hand::Giver),
            receiver_mass_estimate: d.receiver.as_ref().and(estimate(Hand::Receiver)),
            object_pose: [p.x, p.y, d.state.object_angle()],
            max_force_angle: report.stats.max_force_angle,
            max_constraint_violation: report.stats.max_constraint_violation,
            max_unmodelled_overlap: report.stats.max_unmodelled_overlap,
            grazing: if failed {
                [false; FINGERS]
            } else {
                grazing(sim)
            },
            events: report.events.len() as u64,
            steps: report.stats.steps,
            evaluations: report.stats.evaluations,
            end_time: report.end_time,
        }
    }

    /// The largest force angles in degrees.
    pub fn max_force_angle_deg(&self) -> [Option<f64>; FINGERS] {
        self.max_force_angle.map(|a| a.map(f64::to_degrees))
    }
}
