//! Stage 4, project: positions and velocities back onto the active constraints (gap and
//! rolling rows) when the step drifted off them by more than round-off.

use super::event::SimError;
use super::integrate::last_stage;
use super::locate::StepEnd;
use super::Simulation;
use crate::dynamics::{self, Evaluation};
use crate::model::FINGERS;
use crate::state::{ContactMode, State};

/// Position drift [m] above which the state is projected: a tenth of the 1e-12 m the runs are
/// held to. (At 1e-14 m, Fig. 1 projected after 70 of its 661 steps, 3.6 % of its work; at
/// 1e-13 m after 18, its largest drift before a projection 1.3e-13 m against 1.2e-13 m.)
const POSITION_DRIFT: f64 = 1e-13;
/// Velocity drift [m/s] above which the state is projected.
const VELOCITY_DRIFT: f64 = 1e-12;
/// A projection that moved the state by less than this [m] (and [`MOVED_SPEED`]) keeps the
/// step's last derivative (first same as last).
const MOVED_DISTANCE: f64 = 1e-12;
/// See [`MOVED_DISTANCE`] [m/s].
const MOVED_SPEED: f64 = 1e-10;

/// What the projection did.
#[derive(Debug, Clone, Copy)]
pub(super) struct Projection {
    /// Whether it moved the state by more than round-off.
    pub moved: bool,
}

/// Projects the state after an accepted step when it drifted (always after a located event),
/// keeps the largest violation and stops the run when it exceeds the options' limit.
pub(super) fn onto_constraints(
    sim: &mut Simulation,
    end: &StepEnd,
) -> Result<Projection, SimError> {
    // After a located event the state is projected anyway (and the step's end not visited).
    let (position_drift, velocity_drift) = match end.event_time {
        Some(_) => (0.0, 0.0),
        None => drift(&end.end_state, &last_stage(sim).evaluation),
    };
    let projected = end.event_time.is_some()
        || position_drift > POSITION_DRIFT
        || velocity_drift > VELOCITY_DRIFT;
    let violation = if projected {
        dynamics::project(&sim.model, &mut sim.data.state)?
    } else {
        position_drift
    };
    let stats = &mut sim.data.stats;
    stats.max_constraint_violation = stats.max_constraint_violation.max(violation);
    if violation > sim.options.violation_limit {
        return Err(SimError::Diverged {
            time: sim.data.state.time,
            quantity: "constraint violation [m]".into(),
            value: violation,
        });
    }
    Ok(Projection {
        moved: projected && (violation > MOVED_DISTANCE || velocity_drift > MOVED_SPEED),
    })
}

/// Largest position-level (gap, rolling) and velocity-level violation of the active
/// constraints at a state whose contacts were evaluated in `e` [m, m/s].
fn drift(state: &State, e: &Evaluation) -> (f64, f64) {
    let (mut p, mut v) = (0.0f64, 0.0f64);
    for i in 0..FINGERS {
        let c = &e.contacts[i];
        match state.modes[i] {
            ContactMode::Rolling => {
                p = p
                    .max(c.gap.abs())
                    .max((c.rolling_coordinate - state.rolling_reference[i]).abs());
                v = v.max(c.approach_velocity.abs()).max(c.slip_velocity.abs());
            }
            ContactMode::Sliding(_) => {
                p = p.max(c.gap.abs());
                v = v.max(c.approach_velocity.abs());
            }
            ContactMode::Separated => {}
        }
    }
    (p, v)
}
