//! Stage 2, integrate: one Dormand–Prince 5(4) step of the closed loop from the current state,
//! clipped to the next time event, with step-size control; then the state advanced to the
//! step's end (or to the located event), and the stepper restarted after the step's events.

use super::coast;
use super::event::SimError;
use super::locate::StepEnd;
use super::project::Projection;
use super::run_state::Stepper;
use super::{publish, Observer, Simulation};
use crate::closed_loop::{quadrature_of, state_at, vector_field_into, vector_of, Vector, N};
use crate::contact::{GuardInputs, GuardValues};
use crate::dynamics::{DynamicsError, Frames};
use crate::integrate::{dopri5_step_into, step_factor, Step};

/// Size of the first step of a segment, and the most a step may be after the vector field
/// changed [s].
const RESTART_STEP: f64 = 1e-4;

/// Evaluations of one Dormand–Prince step (its first stage is the last one of the step before);
/// the last of them is at the step's end.
const STAGES: u64 = 6;

/// An accepted step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Accepted {
    /// The Dormand–Prince step (its dense output, error and last derivative).
    pub step: Step<N>,
    /// The size tried [s].
    pub size: f64,
    /// Whether the step was clipped to end on the next time event.
    pub lands: bool,
    /// The step's end: the time event it landed on, or t + h [s].
    pub t1: f64,
}

impl Accepted {
    /// An accepted step with every field zero, to be written by [`attempt`].
    pub fn zeroed() -> Self {
        Accepted {
            step: Step::zeroed(),
            size: 0.0,
            lands: false,
            t1: 0.0,
        }
    }

    /// The state at the step's end (with the discrete state of `sim`).
    pub fn end_state(&self, sim: &Simulation) -> crate::state::State {
        state_at(&sim.data.state, self.t1, &self.step.y1)
    }
}

/// Starts the stepper of a segment from the current state.
pub(super) fn start(sim: &mut Simulation) -> Result<(), SimError> {
    let h = sim.options.max_step.min(RESTART_STEP);
    let y = vector_of(&sim.data.state, &sim.data.quadrature);
    let s = sim.evaluate_now()?;
    let dy = s.derivative(&sim.data.state);
    let s = sim.evaluate_now()?;
    let guards = guards_at(sim, &sim.data.state, &s);
    let coasting = coast::fingers(sim, &s);
    sim.workspace.coast.reset(h);
    sim.data.stepper = Some(Stepper {
        step_size: h,
        y,
        dy,
        guards,
        next_record: None,
        coasting,
    });
    Ok(())
}

pub(super) fn stepper(sim: &Simulation) -> &Stepper {
    sim.data
        .stepper
        .as_ref()
        .expect("a segment starts its stepper before its first step")
}

/// One step towards `bound`, written into `acc`: true when it was accepted, false when it failed
/// the tolerance (the next try is smaller).
pub(super) fn attempt(
    sim: &mut Simulation,
    bound: f64,
    acc: &mut Accepted,
) -> Result<bool, SimError> {
    let t = sim.data.state.time;
    let mut size = stepper(sim).step_size.min(sim.options.max_step);
    let mut lands = t + size >= bound - 1e-13;
    if lands {
        size = bound - t;
    }
    // The coasting fingers first, by their own steps over the step's interval.
    let coasting = stepper(sim).coasting;
    sim.workspace.coast.begin(coasting);
    if sim.workspace.coast.any() {
        let reached = coast::integrate(sim, t + size)?;
        if reached < t + size {
            size = reached - t;
            lands = false;
        }
    }
    dopri5(sim, size, &mut acc.step)?;
    let step = &acc.step;
    if step.error > 1.0 {
        sim.data.stats.rejected += 1;
        let h = size * step_factor(step.error).min(0.9);
        if h < 1e-13 {
            return Err(diverged_step(sim, step));
        }
        if let Some(s) = sim.data.stepper.as_mut() {
            s.step_size = h;
        }
        return Ok(false);
    }
    sim.data.stats.steps += 1;
    acc.t1 = if lands { bound } else { step.t1() };
    acc.size = size;
    acc.lands = lands;
    Ok(true)
}

/// One Dormand–Prince step of size h from the current state (y and ẏ from the stepper), written
/// into `out`; its last stage, evaluated at the step's end, stays in the workspace
/// ([`last_stage`]).
fn dopri5(sim: &mut Simulation, h: f64, out: &mut Step<N>) -> Result<(), SimError> {
    let model = &sim.model;
    let hands = &sim.data.hands;
    let base = &sim.data.state;
    let t = base.time;
    let st = sim
        .data
        .stepper
        .as_ref()
        .expect("a segment starts its stepper before its first step");
    let (y, dy) = (&st.y, &st.dy);
    let workspace = &mut sim.workspace.closed_loop;
    let coast = &sim.workspace.coast;
    let coasting = coast.any();
    let mut evaluations = 0;
    let mut f = |t: f64, y: &Vector, dy: &mut Vector| -> Result<(), DynamicsError> {
        evaluations += 1;
        // The inner stages need the touching fingers' contact frames only; the last (the
        // step's end, whose guards and clearances are read) computes them all.
        let frames = if evaluations < STAGES {
            Frames::Touching
        } else {
            Frames::All
        };
        if coasting {
            // The coasting fingers where their own integration has them at t.
            let mut stage = *y;
            coast.fill(t, &mut stage);
            vector_field_into(model, hands, base, t, &stage, frames, workspace, dy)
        } else {
            vector_field_into(model, hands, base, t, y, frames, workspace, dy)
        }
    };
    if coasting {
        let tolerance = coast.main_tolerance(&sim.workspace.tolerance);
        dopri5_step_into(&mut f, t, y, dy, h, &tolerance, out)?;
        coast.fill(t + h, &mut out.y1);
    } else {
        dopri5_step_into(&mut f, t, y, dy, h, &sim.workspace.tolerance, out)?;
    }
    debug_assert_eq!(
        evaluations, STAGES,
        "a Dormand–Prince step evaluates six stages"
    );
    sim.data.stats.evaluations += evaluations;
    Ok(())
}

/// The closed loop at the accepted step's end (its last stage), until the step is redone to end
/// at a located event.
pub(super) fn last_stage(sim: &Simulation) -> &crate::closed_loop::ClosedLoop {
    &sim.workspace.closed_loop
}

/// Advances the state to the step's end, or to just past the located event (the step redone
/// that far), handing the recorded instants on the way to the observers.
pub(super) fn advance(
    sim: &mut Simulation,
    acc: &Accepted,
    end: &StepEnd,
    obs: &mut dyn Observer,
) -> Result<(), SimError> {
    let t = sim.data.state.time;
    let y1 = match end.event_time {
        Some(te) => {
            let mut short = Step::zeroed();
            dopri5(sim, te - t, &mut short)?;
            publish::samples(sim, Some(&acc.step), te, obs)?;
            short.y1
        }
        None => {
            publish::samples(sim, Some(&acc.step), acc.t1, obs)?;
            acc.step.y1
        }
    };
    let d = &mut sim.data;
    d.state = state_at(&d.state, end.time, &y1);
    d.quadrature = quadrature_of(&y1);
    check_finite(sim)
}

/// Restarts the stepper from the state after the step's events: a fresh derivative and fresh
/// guards when the state or the vector field changed, the step's last ones otherwise.
pub(super) fn restart(
    sim: &mut Simulation,
    acc: &Accepted,
    end: &StepEnd,
    changed: bool,
    projection: &Projection,
) -> Result<(), SimError> {
    let (step_size, next_record) = {
        let st = stepper(sim);
        (st.step_size, st.next_record)
    };
    // The vector field changed: restart the stepper small.
    let step_size = if changed {
        step_size.min(RESTART_STEP)
    } else {
        acc.size * step_factor(acc.step.error)
    };
    let coasted = stepper(sim).coasting;
    let y = vector_of(&sim.data.state, &sim.data.quadrature);
    let (dy, mut guards, coasting) = if changed || end.event_time.is_some() || projection.moved {
        let s = sim.evaluate_now()?;
        (
            s.derivative(&sim.data.state),
            guards_at(sim, &sim.data.state, &s),
            coast::fingers(sim, &s),
        )
    } else {
        // First same as last: no projection, or one that moved the state by round-off only
        // (at most 1e-12 m, 1e-10 m/s), far below the tolerance.
        (
            acc.step.dy1,
            end.guards,
            coast::fingers(sim, last_stage(sim)),
        )
    };
    // The coasting integration goes on into the next step when the same fingers coast there
    // under the same controller; fingers that begin to coast start from the main step's size,
    // and after their hand's set points changed the coasting steps restart small.
    let coast = &mut sim.workspace.coast;
    let controller_changed = coast.go_on(coasting == coasted, &sim.data.hands, &sim.data.state);
    if coasted.is_none() {
        coast.step_size = step_size;
    } else if controller_changed {
        coast.step_size = coast.step_size.min(RESTART_STEP);
    }
    guards.accept_resolved();
    sim.data.stepper = Some(Stepper {
        step_size,
        y,
        dy,
        guards,
        next_record,
        coasting,
    });
    Ok(())
}

/// The guards at `state` (with the run's strategies and armed slips), whose closed loop is `s`.
pub(super) fn guards_at(
    sim: &Simulation,
    state: &crate::state::State,
    s: &crate::closed_loop::ClosedLoop,
) -> GuardValues {
    let d = &sim.data;
    GuardValues::at(&GuardInputs {
        law: &sim.law(),
        model: &sim.model,
        state,
        closed_loop: s,
        giver: d.strategy(crate::model::Hand::Giver).unwrap_or(&d.giver),
        receiver: d.strategy(crate::model::Hand::Receiver),
        slip_armed: &d.slip_armed,
        sleeping: &d.sleeping,
    })
}

fn diverged_step(sim: &Simulation, step: &Step<N>) -> SimError {
    let (k, v) = step
        .y1
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
        .map(|(k, v)| (k, *v))
        .unwrap_or((0, step.h));
    SimError::Diverged {
        time: sim.data.state.time,
        quantity: if step.y1.iter().all(|v| v.is_finite()) {
            "step size [s] (the integrator cannot meet its tolerance)".into()
        } else {
            super::component_name(k)
        },
        value: v,
    }
}

fn check_finite(sim: &Simulation) -> Result<(), SimError> {
    let s = &sim.data.state;
    for (k, v) in s.position.iter().chain(s.velocity.iter()).enumerate() {
        if !v.is_finite() {
            return Err(SimError::Diverged {
                time: s.time,
                quantity: super::component_name(k),
                value: *v,
            });
        }
    }
    Ok(())
}
