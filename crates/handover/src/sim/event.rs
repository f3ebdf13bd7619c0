//! What a run tells the outside: events, recorded instants (samples) and their observers, the
//! counters, the report and the errors that stop a run.

use crate::contact::ModeReason;
use crate::control::{ControlOutput, GraspController};
use crate::dynamics::{DynamicsError, Evaluation};
use crate::model::{Feature, Model, DOF, FINGERS, OBJECT};
use crate::state::{ContactMode, State};
use crate::strategy::PhaseChange;

/// What happened at an event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// A strategy entered a phase.
    Phase(PhaseChange),
    /// A contact changed mode.
    Contact {
        /// Finger index (0..4; the paper's finger is one more).
        finger: usize,
        /// Mode before.
        from: ContactMode,
        /// Mode after.
        to: ContactMode,
        /// Why.
        reason: ModeReason,
    },
    /// A touching contact passed from one feature of the object to the next (the end of an edge
    /// onto its vertex, a vertex onto the adjacent edge), in the same mode.
    Feature {
        /// Finger index.
        finger: usize,
        /// The feature before.
        from: Feature,
        /// The feature after.
        to: Feature,
        /// The contact's mode (unchanged).
        mode: ContactMode,
    },
    /// An inelastic impact: the normal impulse on a contact [N·s].
    Impact {
        /// Finger index.
        finger: usize,
        /// Normal impulse [N·s].
        normal_impulse: f64,
        /// Tangential impulse [N·s].
        tangential_impulse: f64,
    },
    /// A separated fingertip found inside the object's outline (deeper than an impact is
    /// resolved from): reported, not resolved. Every edge and vertex being a contact, it does
    /// not happen on the presets.
    Overlap {
        /// Finger index.
        finger: usize,
    },
    /// A finger fell asleep or woke (see [`crate::sim::RunState::sleeping`]).
    Sleep {
        /// Finger index.
        finger: usize,
        /// What happened.
        change: SleepChange,
    },
    /// The object left the hands.
    Dropped,
}

impl EventKind {
    /// The event's kind as events.csv names it: `phase`, `contact`, `feature`, `impact`,
    /// `overlap`, `sleep` or `dropped`.
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::Phase(_) => "phase",
            EventKind::Contact { .. } => "contact",
            EventKind::Feature { .. } => "feature",
            EventKind::Impact { .. } => "impact",
            EventKind::Overlap { .. } => "overlap",
            EventKind::Sleep { .. } => "sleep",
            EventKind::Dropped => "dropped",
        }
    }

    /// What happened, in words (events.csv's `detail`, e.g.
    /// `finger 3: rolling -> sliding+ (cone-exceeded)`), with impulses [N·s] written by `number`.
    pub fn detail(&self, number: impl Fn(f64) -> String) -> String {
        match self {
            EventKind::Phase(PhaseChange::Giver(p)) => format!("giver: {}", phase_name(p)),
            EventKind::Phase(PhaseChange::Receiver(p)) => format!("receiver: {}", phase_name(p)),
            EventKind::Contact {
                finger,
                from,
                to,
                reason,
            } => format!(
                "finger {}: {} -> {} ({})",
                finger + 1,
                from.name(),
                to.name(),
                reason.name()
            ),
            EventKind::Feature {
                finger,
                from,
                to,
                mode,
            } => format!(
                "finger {}: {} -> {} ({})",
                finger + 1,
                from.name(),
                to.name(),
                mode.name()
            ),
            EventKind::Impact {
                finger,
                normal_impulse,
                tangential_impulse,
            } => format!(
                "finger {}: normal impulse {} N s, tangential impulse {} N s",
                finger + 1,
                number(*normal_impulse),
                number(*tangential_impulse)
            ),
            EventKind::Overlap { finger } => format!(
                "finger {}: the tip is inside the object's outline (not resolved as a contact)",
                finger + 1
            ),
            EventKind::Sleep { finger, change } => {
                format!("finger {}: {}", finger + 1, change.name())
            }
            EventKind::Dropped => "the object left the hands".into(),
        }
    }
}

/// A phase's kebab-case name, from its serde form.
fn phase_name<T: serde::Serialize + std::fmt::Debug>(p: &T) -> String {
    toml::Value::try_from(p)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{p:?}").to_lowercase())
}

/// A finger's sleep event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SleepChange {
    /// It fell asleep: separated, clear of the object and at rest under an opened hand.
    Asleep,
    /// It woke: its tip came within the wake clearance of the object.
    WokenByClearance,
    /// It woke: its hand's set points changed.
    WokenBySetPoints,
    /// It woke: a run segment started with sleeping turned off.
    WokenBySleepOff,
}

impl SleepChange {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            SleepChange::Asleep => "asleep",
            SleepChange::WokenByClearance => "woken (clearance)",
            SleepChange::WokenBySetPoints => "woken (set points changed)",
            SleepChange::WokenBySleepOff => "woken (sleep turned off)",
        }
    }
}

/// An event with its time and the contact forces at that instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Time [s].
    pub time: f64,
    /// What happened.
    pub kind: EventKind,
    /// Normal forces f_i right after the event [N].
    pub normal_force: [f64; FINGERS],
    /// Tangential forces λ_i right after the event [N].
    pub tangential_force: [f64; FINGERS],
}

/// One recorded instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// The static model.
    pub model: &'a Model,
    /// The plant state.
    pub state: &'a State,
    /// The dynamics evaluated there (forces, contacts, kinematics).
    pub evaluation: &'a Evaluation,
    /// The two hands' controller outputs (giver, receiver).
    pub control: &'a [ControlOutput; 2],
    /// The controllers.
    pub hands: &'a [GraspController; 2],
    /// ∫ Σ u_i·q̇_i dt: work done by the joint torques [J].
    pub actuator_work: f64,
    /// ∫ friction power dt: energy dissipated by sliding [J].
    pub friction_loss: f64,
    /// ∫ W dt with W = Σ k_v ‖q̇_i‖² (eq. 25) [J].
    pub damping_loss: f64,
}

/// Receives recorded instants and events.
pub trait Observer {
    /// A recorded instant.
    fn sample(&mut self, sample: &Sample);
    /// An event.
    fn event(&mut self, _event: &Event) {}
}

/// An observer that records nothing.
pub struct NoObserver;

impl Observer for NoObserver {
    fn sample(&mut self, _sample: &Sample) {}
}

/// A failure that stops the simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The constrained solve failed.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A quantity became non-finite or left its bound.
    #[error("the simulation diverged at t = {time:.6} s: {quantity} = {value:e}")]
    Diverged {
        /// Time [s].
        time: f64,
        /// Which quantity.
        quantity: String,
        /// Its value.
        value: f64,
    },
    /// The receiver's fingers cannot be placed on the object as it is at t_0.
    /// ([`crate::scenario::Scenario::explain`] phrases it in the scenario's keys.)
    #[error("at t = {time:.6} s: finger {} cannot be placed on the object: {reason}", .finger + 1)]
    Placement {
        /// Time [s].
        time: f64,
        /// Finger index (2 or 3).
        finger: usize,
        /// Whether explicit joint angles were given (otherwise a placement by inverse
        /// kinematics failed).
        explicit: bool,
        /// What is wrong.
        reason: String,
    },
    /// A hand policy failed (an error of its own, or a command out of range).
    #[error("at t = {time:.6} s: the {hand}'s policy failed: {message}")]
    Policy {
        /// Time [s].
        time: f64,
        /// Which hand (`giver` or `receiver`).
        hand: &'static str,
        /// What it said.
        message: String,
    },
    /// A budget that keeps the run finite ([`super::options::Budgets`]) was exceeded.
    #[error(
        "the run exceeded its budget {key} = {} at t = {time:.9} s{} (raise {key} to go \
         further)",
        crate::scenario::short_number(*.limit),
        .contact.as_ref().map(|c| format!(" ({c})")).unwrap_or_default()
    )]
    Budget {
        /// The scenario key of the budget (`simulation.max_events`, ...).
        key: &'static str,
        /// Its value.
        limit: f64,
        /// Time [s].
        time: f64,
        /// The contact involved: the last contact event's finger, mode change and reason, or
        /// None when no contact event happened.
        contact: Option<String>,
    },
    /// A fingertip strikes its face but no impact with non-negative normal impulses stops it
    /// (every active set would pull), and no combination of contact modes is consistent.
    #[error(
        "at t = {time:.9} s finger {} strikes its face at {} m/s but no plastic impact with \
         non-negative normal impulses stops it (every set of active contacts would pull) and no \
         set of contact modes is consistent: the rigid contact model has no solution here",
        .finger + 1,
        format!("{:.3e}", .approach_velocity)
    )]
    UnresolvableImpact {
        /// Time [s].
        time: f64,
        /// Finger index.
        finger: usize,
        /// Its approach velocity before the impact [m/s].
        approach_velocity: f64,
    },
    /// No consistent set of contact modes exists.
    #[error("no consistent set of contact modes at t = {time:.9} s")]
    InconsistentModes {
        /// Time [s].
        time: f64,
    },
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// The end time was reached.
    EndTime,
    /// The object left the hands.
    Dropped,
    /// A failure stopped it.
    Failed(SimError),
}

/// Counters of the integration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Evaluations of the dynamics.
    pub evaluations: u64,
    /// Accepted steps of the coasting fingers' own integration ([`crate::sim`]'s coasting:
    /// an opened hand clear of the object, integrated apart).
    pub coast_steps: u64,
    /// Rejected steps of the coasting fingers' own integration.
    pub coast_rejected: u64,
    /// Evaluations of the coasting fingers' own vector field (their kinematics, dynamics and
    /// controller only).
    pub coast_evaluations: u64,
    /// Events applied.
    pub events: u64,
    /// Largest position-level constraint violation found before each projection [m].
    pub max_constraint_violation: f64,
    /// Largest |atan(λ_i / f_i)| of each contact at the ends of the accepted steps at which it
    /// touched with f_i > 0 (None: it never did) [rad].
    pub max_force_angle: [Option<f64>; FINGERS],
    /// Deepest overlap of a separated fingertip with the object (inside its outline, deeper than
    /// an impact is resolved from), at the ends of the accepted steps [m]: 0 on the presets.
    pub max_unmodelled_overlap: f64,
    /// Instants recorded (handed to the observers as samples).
    pub samples: u64,
    /// The largest ratio |λ_i|/f_i kept of each contact, whose arctangent is its
    /// `max_force_angle`: the ratios of later steps are compared with it, and an angle is
    /// computed only for a larger one [-].
    max_force_ratio: [Option<f64>; FINGERS],
}

impl Stats {
    /// Keeps the force angle atan(`ratio`) as finger i's largest when `ratio` is larger than the
    /// largest kept (the arctangent is increasing, so that the angle kept is the largest one
    /// of the ratios seen) [-].
    pub(crate) fn keep_force_ratio(&mut self, i: usize, ratio: f64) {
        // (Incomparable ratios, a NaN on either side, are left to the angle's own max.)
        use std::cmp::Ordering::{Equal, Less};
        let larger = |m: f64| !matches!(ratio.partial_cmp(&m), Some(Less | Equal));
        if self.max_force_ratio[i].is_none_or(larger) {
            self.max_force_ratio[i] = Some(ratio);
            let angle = ratio.atan();
            let m = &mut self.max_force_angle[i];
            *m = Some(m.map_or(angle, |m| m.max(angle)));
        }
    }

    /// The largest ratio |λ_i|/f_i of finger i kept so far ([`Self::keep_force_ratio`]) [-].
    pub(crate) fn max_force_ratio(&self, i: usize) -> Option<f64> {
        self.max_force_ratio[i]
    }
}

/// What a run produced besides the observers' records.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// How it ended.
    pub termination: Termination,
    /// Time the run started [s].
    pub start_time: f64,
    /// Final time [s].
    pub end_time: f64,
    /// Integration counters.
    pub stats: Stats,
    /// Every event, in order.
    pub events: Vec<Event>,
    /// The last instant at which a speed was at or above the settle threshold [s] (None: never).
    pub last_motion: Option<f64>,
}

/// Name of component `k` of [x, ẋ], for error messages.
pub fn component_name(k: usize) -> String {
    let base = |k: usize| -> String {
        if k < OBJECT {
            format!("q_{}{}", k / 3 + 1, k % 3 + 1)
        } else {
            ["x_o", "y_o", "theta_o"][k - OBJECT].to_string()
        }
    };
    if k < DOF {
        base(k)
    } else if k < 2 * DOF {
        format!("d/dt {}", base(k - DOF))
    } else {
        "energy quadrature".to_string()
    }
}
