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
    /// Largest step [s].
    pub max_step: f64,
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
    /// Whether fingers at rest under an opened hand, separated and clear of the object, sleep
    /// (see [`super::RunState::sleeping`]).
    pub sleep: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            relative_tolerance: 1e-8,
            position_tolerance: 1e-10,
            velocity_tolerance: 1e-8,
            max_step: 0.0125,
            event_tolerance: 1e-10,
            end_time: 12.0,
            record_interval: Some(1e-3),
            settle_speed: 1e-3,
            drop_distance: 0.03,
            violation_limit: 1e-6,
            sleep: true,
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
