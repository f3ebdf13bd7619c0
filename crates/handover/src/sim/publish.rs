//! Stage 6, publish: the observers get the recorded instants of a step (dense output) and the
//! events with the forces of the resolved state; the books (largest force angles, overlaps,
//! motion) are kept and the drop test made.

use super::event::{Event, EventKind, Sample, SimError, Termination};
use super::integrate::stepper;
use super::locate::{bracket, StepEnd};
use super::{Observer, Simulation};
use crate::closed_loop::{quadrature_of, state_at, ClosedLoop, N};
use crate::dynamics::contact::clearance;
use crate::integrate::Step;
use crate::model::FINGERS;
use crate::state::ContactMode;
use std::convert::Infallible;

/// Logs an event now; its forces are filled in, and observers told, by [`events`] once every
/// mode change of the instant has been resolved.
pub(super) fn log(sim: &mut Simulation, kind: EventKind) {
    log_at(sim, kind, sim.data.state.time);
}

/// [`log`] with the event at `time` [s] (a drop located within the step that found it).
fn log_at(sim: &mut Simulation, kind: EventKind, time: f64) {
    let d = &mut sim.data;
    d.stats.events += 1;
    d.events.push(Event {
        time,
        kind,
        normal_force: [0.0; FINGERS],
        tangential_force: [0.0; FINGERS],
    });
}

/// Gives the events logged since the last call the contact forces of the current state (right
/// after the instant's events) and passes them to the observer.
pub(super) fn events(sim: &mut Simulation, obs: &mut dyn Observer) -> Result<(), SimError> {
    let d = &mut sim.data;
    if d.published == d.events.len() {
        return Ok(());
    }
    let s = ClosedLoop::at(&sim.model, &d.hands, &d.state)?;
    for e in &mut d.events[d.published..] {
        e.normal_force = s.evaluation.normal_force;
        e.tangential_force = s.evaluation.tangential_force;
        obs.event(e);
    }
    d.published = d.events.len();
    Ok(())
}

/// After a failure: what was logged still reaches the observer (with the forces of the last
/// state, if they can be computed).
pub(super) fn after_failure(sim: &mut Simulation, obs: &mut dyn Observer) {
    if events(sim, obs).is_err() {
        let d = &mut sim.data;
        for e in &d.events[d.published..] {
            obs.event(e);
        }
        d.published = d.events.len();
    }
}

/// Starts the segment's recording: the current instant, unless a previous segment recorded it.
pub(super) fn begin_recording(
    sim: &mut Simulation,
    obs: &mut dyn Observer,
) -> Result<(), SimError> {
    let next = match (sim.options.record_interval, sim.data.next_record) {
        (None, _) => None,
        (Some(_), Some(t)) if t >= sim.data.state.time => Some(t),
        (Some(_), _) => Some(sim.data.state.time),
    };
    if let Some(s) = sim.data.stepper.as_mut() {
        s.next_record = next;
    }
    samples(sim, None, sim.data.state.time, obs)
}

/// Records the samples due in (previous, t] from `step`'s dense output (or the current state
/// when `step` is None).
pub(super) fn samples(
    sim: &mut Simulation,
    step: Option<&Step<N>>,
    t: f64,
    obs: &mut dyn Observer,
) -> Result<(), SimError> {
    let (Some(interval), Some(next)) = (sim.options.record_interval, stepper(sim).next_record)
    else {
        return Ok(());
    };
    let d = &sim.data;
    let mut tk = next;
    let mut k = (tk / interval).round();
    let mut recorded = 0;
    while tk <= t + 1e-12 {
        let (state, q) = match step {
            Some(st) => {
                let y = sim.workspace.coast.dense(st, tk.min(st.t1()));
                (state_at(&d.state, tk, &y), quadrature_of(&y))
            }
            None => (d.state, d.quadrature),
        };
        let s = &mut sim.workspace.record;
        s.evaluate(&sim.model, &d.hands, &state)?;
        obs.sample(&Sample {
            model: &sim.model,
            state: &state,
            evaluation: &s.evaluation,
            control: &s.control,
            hands: &d.hands,
            actuator_work: q[0],
            friction_loss: q[1],
            damping_loss: q[2],
        });
        k += 1.0;
        tk = k * interval;
        recorded += 1;
    }
    sim.data.stats.samples += recorded;
    if let Some(s) = sim.data.stepper.as_mut() {
        s.next_record = Some(tk);
    }
    sim.data.next_record = Some(tk);
    Ok(())
}

/// The end of a step: its events to the observer, the books, and the drop test (`Some` when the
/// object dropped).
pub(super) fn at_step_end(
    sim: &mut Simulation,
    step: &Step<N>,
    end: &StepEnd,
    obs: &mut dyn Observer,
) -> Result<Option<Termination>, SimError> {
    events(sim, obs)?;
    // (A step cut short at an event ends before `end.end_state`, which is not visited.)
    if end.event_time.is_none() {
        keep_books(sim, end);
    }
    track_motion(sim, step, end);
    if dropped(sim, &sim.data.state) {
        // Logged at the instant the object reached the drop distance within the step.
        let at = drop_instant(sim, step, end);
        log_at(sim, EventKind::Dropped, at);
        events(sim, obs)?;
        samples(sim, None, sim.data.state.time, obs)?;
        return Ok(Some(Termination::Dropped));
    }
    Ok(None)
}

/// At the end of a step not cut short (its last stage, in the workspace, is the step's end): arms the slip-stop guard of sliding contacts that have
/// slipped measurably, keeps the deepest unmodelled overlap and the largest force angles.
fn keep_books(sim: &mut Simulation, end: &StepEnd) {
    let law = sim.law();
    let e = &sim.workspace.closed_loop.evaluation;
    let d = &mut sim.data;
    for i in 0..FINGERS {
        if let ContactMode::Sliding(dir) = d.state.modes[i] {
            if law.slip_begun(e.contacts[i].slip_velocity, dir) {
                d.slip_armed[i] = true;
            }
        }
    }
    let s = &end.end_state;
    for i in 0..FINGERS {
        if !s.locked[i] && !s.modes[i].touching() {
            let clear = clearance(&sim.model, i, &e.contacts[i]);
            if law.overlaps(clear) {
                d.stats.max_unmodelled_overlap = d.stats.max_unmodelled_overlap.max(-clear);
            } else {
                d.overlap_reported[i] = false;
            }
        }
    }
    for i in 0..FINGERS {
        if let Some(ratio) = e.force_ratio(i).filter(|_| s.modes[i].touching()) {
            d.stats.keep_force_ratio(i, ratio);
        }
    }
}

/// Keeps the last instant at which a joint of an unlocked finger or the object moved at or
/// above the settle speed: the step's end when something still does there; when everything
/// fell below it within the step (it moved at the step's start), the instant it did, located by
/// bisection on the step's dense output to the event tolerance, so that the settle time does not
/// depend on where the steps end.
fn track_motion(sim: &mut Simulation, step: &Step<N>, end: &StepEnd) {
    let settle = sim.options.settle_speed;
    let d = &sim.data;
    let now = d.state.time;
    if d.state.max_speed() >= settle {
        sim.data.last_motion = Some(now);
        return;
    }
    if d.last_motion != Some(step.t0) || now <= step.t0 || now > step.t1() {
        return;
    }
    // Within the step, the fingers locked as they were in it (not as its events left them: a
    // finger that falls asleep at its end was awake in it).
    let still = |t: f64| -> Result<bool, Infallible> {
        let y = sim.workspace.coast.dense(step, t);
        Ok(state_at(&end.end_state, t, &y).max_speed() < settle)
    };
    let Ok((last, _)) = bracket(step.t0, now, sim.options.event_tolerance, still);
    sim.data.last_motion = Some(last);
}

/// The first instant within the step at which the object was dropped (it was not at the step's
/// start, or the run would have ended there), located by bisection on the step's dense output
/// to the event tolerance; the step's end when it was dropped only after the step's events
/// (its last contact let go there).
fn drop_instant(sim: &Simulation, step: &Step<N>, end: &StepEnd) -> f64 {
    let now = sim.data.state.time;
    if now <= step.t0 || now > step.t1() {
        return now;
    }
    let dropped_at = |t: f64| -> Result<bool, Infallible> {
        let y = sim.workspace.coast.dense(step, t);
        Ok(dropped(sim, &state_at(&end.end_state, t, &y)))
    };
    let Ok((_, at)) = bracket(step.t0, now, sim.options.event_tolerance, dropped_at);
    at
}

/// Whether no contact holds the object in `s` and it is the drop distance below the lowest
/// fingertip.
fn dropped(sim: &Simulation, s: &crate::state::State) -> bool {
    if s.modes.iter().any(|m| m.touching()) {
        return false;
    }
    let lowest = (0..FINGERS)
        .filter(|&i| !s.locked[i] || sim.data.sleeping[i])
        .map(|i| sim.model.fingers[i].tip_position(&s.joint_angles(i)).y)
        .fold(f64::INFINITY, f64::min);
    s.object_position().y < lowest - sim.options.drop_distance
}
