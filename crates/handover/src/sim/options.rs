//! Numerical and termination options of a run.

use crate::closed_loop::{Vector, DAMPING, N, WORK};
use crate::integrate::Tolerance;
use crate::model::DOF;

/// Numerical and termination options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Relative tolerance of the integrator [-].
    pub relative_tolerance: f64,
    /// Absolute tolerance on positions [rad, m].
    pub position_tolerance: f64,
    /// Absolute tolerance on velocities [rad/s, m/s].
    pub velocity_tolerance: f64,
    /// Largest step of the Dormand–Prince 5(4) pair; the 8(5,3) pair's is 1.5 times it, the pair
    /// of extended stability's twice it (the coasting fingers' own steps: `max_step` by either
    /// pair) [s].
    pub max_step: f64,
    /// Whether the stepper takes its steps by the Dormand–Prince 8(5,3) pair where accuracy
    /// bounds them below half of `max_step` (elsewhere, and always when false, by the 5(4)
    /// pair); see [`super::integrate`].
    pub high_order: bool,
    /// Whether the stepper takes the seven-stage 5(4) pair of extended stability, with steps up
    /// to twice `max_step`, where `max_step` and not accuracy bounds the Dormand–Prince 5(4)
    /// pair's steps (see [`super::integrate`]), and for the coasting fingers' own steps (see
    /// [`super::coast`]); when false, the Dormand–Prince pairs alone.
    pub extended_stability: bool,
    /// Width of the bracket within which events are located [s].
    pub event_tolerance: f64,
    /// End of the simulation [s].
    pub end_time: f64,
    /// Recording interval for observers' samples [s] (None: no samples).
    pub record_interval: Option<f64>,
    /// Speed below which the object and every joint count as at rest [m/s, rad/s].
    pub settle_speed: f64,
    /// The object counts as dropped when no contact holds it and it is this far below the
    /// lowest fingertip centre [m].
    pub drop_distance: f64,
    /// A position-level constraint violation beyond this stops the run as diverged [m].
    pub violation_limit: f64,
    /// The budgets that keep a run finite.
    pub budgets: Budgets,
    /// Whether fingers at rest under an opened hand, separated and clear of the object, sleep
    /// (see [`super::RunState::sleeping`]).
    pub sleep: bool,
    /// Whether the fingers of an opened hand clear of the object coast: integrated apart, by
    /// steps of their own, while the main step goes on at the pace of the rest (see
    /// [`super::coast`]).
    pub coast: bool,
}

/// Limits that keep every run finite: when one is exceeded the run stops with
/// [`super::SimError::Budget`], keeping what it recorded so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budgets {
    /// Most events (mode changes, impacts, phases) in one run.
    pub max_events: f64,
    /// Most events per second of simulated time, over any window of [`RATE_WINDOW`] [1/s].
    pub max_events_per_second: f64,
    /// Most integration steps (accepted and rejected, the coasting fingers' own included) in one
    /// run.
    pub max_steps: f64,
    /// Most recorded instants (trajectory rows) in one run.
    pub max_rows: f64,
}

/// The window of simulated time over which [`Budgets::max_events_per_second`] is counted [s].
pub const RATE_WINDOW: f64 = 0.1;

impl Default for Budgets {
    fn default() -> Self {
        Budgets {
            max_events: 10_000.0,
            max_events_per_second: 2_000.0,
            max_steps: 1_000_000.0,
            max_rows: 1_000_000.0,
        }
    }
}

impl Budgets {
    /// The most events allowed within one [`RATE_WINDOW`].
    pub fn events_per_window(&self) -> f64 {
        (self.max_events_per_second * RATE_WINDOW).floor().max(1.0)
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            relative_tolerance: 1e-8,
            position_tolerance: 1e-10,
            velocity_tolerance: 1e-8,
            max_step: 0.016,
            high_order: true,
            extended_stability: true,
            event_tolerance: 1e-10,
            end_time: 12.0,
            record_interval: Some(1e-3),
            settle_speed: 1e-3,
            drop_distance: 0.03,
            violation_limit: 1e-6,
            budgets: Budgets::default(),
            sleep: true,
            coast: true,
        }
    }
}

impl Options {
    /// The integrator's tolerance on y = [x, ẋ, quadratures]: positions and velocities by
    /// their options, the energy quadratures to 1e-9 J.
    pub fn tolerance(&self) -> Tolerance<N> {
        let mut absolute = Vector::repeat(self.position_tolerance);
        for k in DOF..2 * DOF {
            absolute[k] = self.velocity_tolerance;
        }
        for k in WORK..=DAMPING {
            absolute[k] = 1e-9;
        }
        Tolerance {
            relative: self.relative_tolerance,
            absolute,
        }
    }
}

/// Stops the run when one of its budgets is exceeded: the error names the budget's key, the
/// instant and the contact of the last contact event.
pub(super) fn check_budgets(sim: &super::Simulation) -> Result<(), super::SimError> {
    let b = &sim.options.budgets;
    let d = &sim.data;
    let st = &d.stats;
    let events = d.events.len();
    let per_window = b.events_per_window();
    let exceeded = if events as f64 > b.max_events {
        Some(("simulation.max_events", b.max_events))
    } else if events as f64 > per_window
        && d.events[events - 1 - per_window as usize].time > d.state.time - RATE_WINDOW
    {
        Some(("simulation.max_events_per_second", b.max_events_per_second))
    } else if (st.steps + st.rejected + st.coast_steps + st.coast_rejected) as f64 > b.max_steps {
        Some(("simulation.max_steps", b.max_steps))
    } else if st.samples as f64 > b.max_rows {
        Some(("simulation.max_rows", b.max_rows))
    } else {
        None
    };
    match exceeded {
        None => Ok(()),
        Some((key, limit)) => Err(super::SimError::Budget {
            key,
            limit,
            time: d.state.time,
            contact: d.events.iter().rev().find_map(contact_text),
        }),
    }
}

/// An event as a budget's message names its contact.
fn contact_text(e: &super::Event) -> Option<String> {
    use super::EventKind;
    match e.kind {
        EventKind::Contact {
            finger,
            from,
            to,
            reason,
        } => Some(format!(
            "last contact event: finger {} {} → {} ({}) at t = {:.9} s",
            finger + 1,
            from.name(),
            to.name(),
            reason.name(),
            e.time
        )),
        EventKind::Impact {
            finger,
            normal_impulse,
            ..
        } => Some(format!(
            "last contact event: an impact of finger {} (normal impulse {} N·s) at t = {:.9} s",
            finger + 1,
            crate::scenario::short_number(normal_impulse),
            e.time
        )),
        _ => None,
    }
}
