//! Stage 3, locate: the guards at the accepted step's end and, if one fired, the earliest
//! instant at which one did, by bisection on the dense output (to the event tolerance).

use super::event::SimError;
use super::integrate::{guards_at, last_stage, stepper, Accepted};
use super::Simulation;
use crate::closed_loop::{state_at, ClosedLoop, N};
use crate::contact::GuardValues;
use crate::integrate::Step;
use crate::state::State;

/// Where the step ends and why.
#[derive(Debug, Clone, Copy)]
pub(super) struct StepEnd {
    /// The time the state is advanced to: the located event, or the step's end [s].
    pub time: f64,
    /// The located state event strictly inside the step, if any [s].
    pub event_time: Option<f64>,
    /// Whether a guard fired by the step's end (its zero may lie at the end itself).
    pub crossing: bool,
    /// Whether the step ends on a time event (and no state event cut it short).
    pub at_time_event: bool,
    /// The state at the accepted step's end, with the step's contact modes (not visited when
    /// the step is cut short at an event).
    pub end_state: State,
    /// The guards there.
    pub guards: GuardValues,
}

/// The guards at the step's end and the first event inside the step.
pub(super) fn first_event(sim: &mut Simulation, acc: &Accepted) -> Result<StepEnd, SimError> {
    let end_state = acc.end_state(sim);
    let g1 = guards_at(sim, &end_state, last_stage(sim));
    let g0 = stepper(sim).guards;
    let crossing = g0.crossed_by(&g1);
    let mut event_time = None;
    if crossing {
        let te = bisect(sim, &acc.step, &g0, acc.t1)?;
        if te < acc.t1 {
            event_time = Some(te);
        }
    }
    Ok(StepEnd {
        time: event_time.unwrap_or(acc.t1),
        event_time,
        crossing,
        at_time_event: event_time.is_none() && acc.lands,
        end_state,
        guards: g1,
    })
}

/// The earliest instant in the step at which a guard that was non-negative at its start is
/// negative, as the right end of a bracket narrower than the event tolerance.
fn bisect(
    sim: &mut Simulation,
    step: &Step<N>,
    g0: &GuardValues,
    t1: f64,
) -> Result<f64, SimError> {
    let value_at = |sim: &mut Simulation, t: f64| -> Result<GuardValues, SimError> {
        let y = sim.workspace.coast.dense(step, t);
        let s = state_at(&sim.data.state, t, &y);
        let closed = ClosedLoop::at(&sim.model, &sim.data.hands, &s)?;
        sim.data.stats.evaluations += 1;
        Ok(guards_at(sim, &s, &closed))
    };
    // Bisection on "some guard has crossed by t", which finds the earliest crossing.
    if !g0.crossed_by(&value_at(sim, t1)?) {
        return Ok(t1);
    }
    let tolerance = sim.options.event_tolerance;
    let crossed = |t: f64| -> Result<bool, SimError> { Ok(g0.crossed_by(&value_at(sim, t)?)) };
    let (_, hi) = bracket(step.t0, t1, tolerance, crossed)?;
    Ok(hi)
}

/// The bracket [lo, hi], narrower than `tolerance`, of the instant at which `past` turns true
/// between `lo` (false there) and `hi` (true there), by bisection: for the guards' crossings,
/// the settle time and the drop.
pub(super) fn bracket<E>(
    mut lo: f64,
    mut hi: f64,
    tolerance: f64,
    mut past: impl FnMut(f64) -> Result<bool, E>,
) -> Result<(f64, f64), E> {
    while hi - lo > tolerance {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if past(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok((lo, hi))
}
