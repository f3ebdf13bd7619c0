//! Stage 2, integrate: one Runge–Kutta step of the closed loop from the current state (Dormand–
//! Prince 5(4), or 8(5,3) where accuracy bounds the step well below the largest step), clipped
//! to the next time event, with step-size control; then the state advanced to the step's end (or
//! to the located event), and the stepper restarted after the step's events.

use super::coast;
use super::event::SimError;
use super::locate::StepEnd;
use super::project::Projection;
use super::run_state::{Stepper, Switching};
use super::{publish, Observer, Simulation};
use crate::closed_loop::{quadrature_of, state_at, vector_field_into, vector_of, Vector, N};
use crate::contact::{GuardInputs, GuardValues};
use crate::dynamics::{DynamicsError, Frames};
use crate::integrate::{
    dop853_dense_into, dop853_step_into, dopri5_step_into, extended54_step_into, Method, Step,
};
use crate::model::FINGERS;

/// Size of the first step of a segment, and the most a step may be after the vector field
/// changed [s].
const RESTART_STEP: f64 = 1e-4;

/// The 5(4) pair hands the stepping over to the 8(5,3) pair after an accepted step whose error,
/// not the growth bound, set the next step, to below this fraction of `max_step`: there the
/// higher order takes steps long enough to pay for its twelve evaluations.
const HIGH_ORDER_BELOW: f64 = 0.5;

/// The first 8(5,3) step is this multiple of the 5(4) pair's proposal (about what the higher
/// order allows at the same tolerance where accuracy bounds the step).
const HIGH_ORDER_GAIN: f64 = 3.0;

/// The steps of the 8(5,3) pair are at most this multiple of `max_step`. Where the 5(4) pair is
/// stable at `max_step`, every real eigenvalue of the closed loop's Jacobian has h |λ| ≤ 3.31
/// there, so that the 8(5,3) pair, stable on the negative real axis to 6.39, is stable at up to
/// 1.93 times that step; this leaves a margin of 29 %. At the default 16 ms that is every real
/// eigenvalue within 266 s⁻¹ (the held grasps' fastest are −154 to −217 s⁻¹); a closed loop
/// stiffer than that (a doubled joint damping, say), where the 5(4) pair is not stable at
/// `max_step` either, has its steps shortened by the error control, as the 5(4) pair's are.
const HIGH_ORDER_STEP: f64 = 1.5;

/// The 5(4) pair hands the stepping over to the pair of extended stability after an accepted
/// step of `max_step` whose scaled error is below this: `max_step` (and, in a held grasp, the
/// stability of its stiff damped modes) bounds the step, not accuracy, by a margin that leaves
/// room for the other pair's larger error constants.
const EXTENDED_BELOW_ERROR: f64 = 0.1;

/// The steps of the pair of extended stability are at most this multiple of `max_step`. Where
/// the 5(4) pair is stable at `max_step`, every real eigenvalue of the closed loop's Jacobian
/// has h |λ| ≤ 3.31 there, so that the other pair, stable to 8.75, is stable at up to 2.6 times
/// that step; this leaves a margin of a third.
const EXTENDED_STEP: f64 = 2.0;

/// An accepted step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Accepted {
    /// The step (its dense output, error and last derivative).
    pub step: Step<N>,
    /// The pair it was taken with.
    pub method: Method,
    /// Per finger, the largest tangential-to-normal force ratio |λ_i|/f_i over the step's
    /// stages with the contact touching and pressing, and the stage's time: where the force
    /// angle may peak inside the step (located by [`super::locate`]) [-, s].
    pub stage_peaks: [(f64, f64); FINGERS],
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
            method: Method::DormandPrince54,
            stage_peaks: [(0.0, 0.0); FINGERS],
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
        method: Method::DormandPrince54,
        y,
        dy,
        guards,
        next_record: None,
        coasting,
        previous: None,
        switching: Switching::default(),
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
    let mut size = stepper(sim)
        .step_size
        .min(largest_step(sim, stepper(sim).method));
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
    let method = stepper(sim).method;
    acc.method = method;
    take_step(sim, size, method, &mut acc.step, &mut acc.stage_peaks)?;
    let step = &acc.step;
    if step.error > 1.0 {
        sim.data.stats.rejected += 1;
        let h = size * method.step_factor(step.error).min(0.9);
        if h < 1e-13 {
            return Err(diverged_step(sim, step));
        }
        if let Some(s) = sim.data.stepper.as_mut() {
            s.step_size = h;
            // The accuracy, not the stability, bounded that step: the 5(4) pair tries again.
            if method == Method::Extended54 {
                s.method = Method::DormandPrince54;
            }
        }
        return Ok(false);
    }
    sim.data.stats.steps += 1;
    acc.t1 = if lands { bound } else { step.t1() };
    acc.size = size;
    acc.lands = lands;
    Ok(true)
}

/// The largest step `method` takes: `max_step` for the 5(4) pair, [`HIGH_ORDER_STEP`] times it
/// for the 8(5,3) pair and [`EXTENDED_STEP`] times it for the pair of extended stability [s].
fn largest_step(sim: &Simulation, method: Method) -> f64 {
    match method {
        Method::Extended54 => EXTENDED_STEP * sim.options.max_step,
        Method::Dop853 => HIGH_ORDER_STEP * sim.options.max_step,
        Method::DormandPrince54 => sim.options.max_step,
    }
}

/// One step of size h by `method` from the current state (y and ẏ from the stepper), written
/// into `out`, with the stages' largest force ratios into `peaks` ([`Accepted::stage_peaks`]);
/// its last stage, evaluated at the step's end, stays in the workspace ([`last_stage`]), and a
/// DOP853 step's stages in the workspace's stages.
fn take_step(
    sim: &mut Simulation,
    h: f64,
    method: Method,
    out: &mut Step<N>,
    peaks: &mut [(f64, f64); FINGERS],
) -> Result<(), SimError> {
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
    // The fingers' inertia terms once for the step's stages (the model may change between
    // steps, not within one).
    workspace.evaluation.hold_inertia_terms(model);
    let stages = &mut sim.workspace.stages;
    let coast = &sim.workspace.coast;
    let coasting = coast.any();
    let stage_count = method.evaluations();
    let mut evaluations = 0;
    *peaks = [(0.0, t); FINGERS];
    let mut f = |t: f64, y: &Vector, dy: &mut Vector| -> Result<(), DynamicsError> {
        evaluations += 1;
        // The inner stages need the touching fingers' contact frames only; the last (the
        // step's end, whose guards and clearances are read) computes them all.
        let frames = if evaluations < stage_count {
            Frames::Touching
        } else {
            Frames::All
        };
        stage_field(model, hands, base, coast, t, y, frames, workspace, dy)?;
        let e = &workspace.evaluation;
        for (i, peak) in peaks.iter_mut().enumerate() {
            if let Some(ratio) = e.force_ratio(i).filter(|_| base.modes[i].touching()) {
                if ratio > peak.0 {
                    *peak = (ratio, t);
                }
            }
        }
        Ok(())
    };
    let tolerance = if coasting {
        coast.main_tolerance(&sim.workspace.tolerance)
    } else {
        sim.workspace.tolerance
    };
    let stepped = match method {
        Method::DormandPrince54 => dopri5_step_into(&mut f, t, y, dy, h, &tolerance, out),
        Method::Dop853 => dop853_step_into(&mut f, t, y, dy, h, &tolerance, stages, out),
        Method::Extended54 => {
            let previous = st.previous.as_ref().map(|(t, y, dy)| (*t, y, dy));
            extended54_step_into(&mut f, t, y, dy, h, previous, &tolerance, out)
        }
    };
    sim.workspace.closed_loop.evaluation.release_inertia_terms();
    stepped?;
    if coasting {
        sim.workspace.coast.fill(t + h, &mut out.y1);
    }
    debug_assert_eq!(
        evaluations, stage_count,
        "a step evaluates its method's stages"
    );
    sim.data.stats.evaluations += evaluations;
    Ok(())
}

/// The closed loop's vector field at a stage (t, y) of a main step, into `dy`: with the coasting
/// fingers where their own integration has them at t.
#[allow(clippy::too_many_arguments)]
#[inline]
fn stage_field(
    model: &crate::model::Model,
    hands: &[crate::control::GraspController; 2],
    base: &crate::state::State,
    coast: &coast::Coast,
    t: f64,
    y: &Vector,
    frames: Frames,
    workspace: &mut crate::closed_loop::ClosedLoop,
    dy: &mut Vector,
) -> Result<(), DynamicsError> {
    if coast.any() {
        let mut stage = *y;
        coast.fill(t, &mut stage);
        vector_field_into(model, hands, base, t, &stage, frames, workspace, dy)
    } else {
        vector_field_into(model, hands, base, t, y, frames, workspace, dy)
    }
}

/// Completes the dense output of the accepted step `acc` when it is a DOP853 step's (three
/// more evaluations, from the step's start; the step's last stage stays in the workspace):
/// before anything reads it (the event location, the recorded instants, the settle time, the
/// drop), while the discrete state is still the step's.
pub(super) fn complete_dense(sim: &mut Simulation, acc: &mut Accepted) -> Result<(), SimError> {
    if acc.method != Method::Dop853 {
        return Ok(());
    }
    let model = &sim.model;
    let hands = &sim.data.hands;
    let base = &sim.data.state;
    let w = &mut sim.workspace;
    // The same directions and cached terms as the step's stages.
    w.dense_stage.clone_from(&w.closed_loop);
    let (coast, workspace) = (&w.coast, &mut w.dense_stage);
    let mut evaluations = 0;
    let mut f = |t: f64, y: &Vector, dy: &mut Vector| -> Result<(), DynamicsError> {
        evaluations += 1;
        stage_field(
            model,
            hands,
            base,
            coast,
            t,
            y,
            Frames::Touching,
            workspace,
            dy,
        )
    };
    // (The coasting fingers' values are read from their own steps' dense output: Coast::dense.)
    dop853_dense_into(&mut f, &mut w.stages, &mut acc.step)?;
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
            let mut peaks = [(0.0, 0.0); FINGERS];
            take_step(sim, te - t, acc.method, &mut short, &mut peaks)?;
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
    // The vector field changed: restart the stepper small, by the 5(4) pair.
    let max_step = sim.options.max_step;
    let mut switching = stepper(sim).switching;
    let (step_size, method) = if changed {
        switching = Switching::default();
        (step_size.min(RESTART_STEP), Method::DormandPrince54)
    } else {
        let factor = acc.method.step_factor(acc.step.error);
        let next = acc.size * factor;
        match acc.method {
            // The 8(5,3) pair's step was cut short to land on a time event, or its steps reach
            // their largest (and it has gone on there for as long as `switching` asks): the
            // 5(4) pair takes over, at about the size its lower order allows.
            Method::Dop853 => {
                let hands_over = if acc.lands {
                    true
                } else if next >= largest_step(sim, Method::Dop853) {
                    // Counts the step at its largest when it goes on there.
                    switching.hands_over()
                } else {
                    false
                };
                if hands_over {
                    (next / HIGH_ORDER_GAIN, Method::DormandPrince54)
                } else {
                    (next, Method::Dop853)
                }
            }
            // The error, not the growth bound (5) or a time event, set the next step, well below
            // `max_step`, and no time event comes within the 8(5,3) step (a sampled hand's
            // control instants keep the 5(4) pair).
            Method::DormandPrince54
                if sim.options.high_order
                    && !acc.lands
                    && factor < 5.0
                    && next < HIGH_ORDER_BELOW * max_step
                    && super::time_events::next(sim) - sim.data.state.time
                        >= HIGH_ORDER_GAIN * next =>
            {
                switching.after_five_four(true);
                (HIGH_ORDER_GAIN * next, Method::Dop853)
            }
            // A step of the largest size met the tolerance by a margin (the largest step, not
            // the error, bounds the stepping), and none of the next two steps of the other pair
            // would be cut short by a time event.
            Method::DormandPrince54
                if sim.options.extended_stability
                    && !acc.lands
                    && acc.size >= max_step
                    && acc.step.error < EXTENDED_BELOW_ERROR
                    && super::time_events::next(sim) - sim.data.state.time
                        >= 2.0 * largest_step(sim, Method::Extended54) =>
            {
                switching.after_five_four(false);
                (largest_step(sim, Method::Extended54), Method::Extended54)
            }
            Method::DormandPrince54 => {
                switching.after_five_four(false);
                (next, Method::DormandPrince54)
            }
            // The pair of extended stability goes on while its steps reach their largest; when
            // the error bounds them, or a step lands on a time event, the 5(4) pair takes over.
            Method::Extended54 if next < largest_step(sim, Method::Extended54) || acc.lands => {
                (next.min(max_step), Method::DormandPrince54)
            }
            Method::Extended54 => (largest_step(sim, Method::Extended54), Method::Extended54),
        }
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
    // The step's start, on the solution the next step continues, for the pair of extended
    // stability's dense output (none after a change of the vector field).
    let previous = (!changed && method == Method::Extended54).then(|| {
        let st = stepper(sim);
        (acc.step.t0, st.y, st.dy)
    });
    sim.data.stepper = Some(Stepper {
        step_size,
        method,
        y,
        dy,
        guards,
        next_record,
        coasting,
        previous,
        switching,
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
    // (Over the contiguous slices: nalgebra's strided iterators cost more than the test.)
    let (position, velocity) = (s.position.as_slice(), s.velocity.as_slice());
    if position.iter().chain(velocity).all(|v| v.is_finite()) {
        return Ok(());
    }
    for (k, v) in position.iter().chain(velocity).enumerate() {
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
