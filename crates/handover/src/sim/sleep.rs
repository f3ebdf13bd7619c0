//! Stage 5b, sleep: a finger of an opened hand that is separated from the object, clear of it
//! and at rest under its controller falls asleep at the end of a step: its joint rates are
//! set to zero and it is held still, out of the dynamics and the error control (so that its
//! stiff, heavily damped distal joint no longer holds the step at the integrator's stability
//! limit), as Rapier and Bullet put resting bodies to sleep. It wakes at the located crossing of its wake guard
//! ([`crate::contact::Guard::Wake`]: its clearance falls below the wake clearance) or at the
//! instant its hand's set points change (a strategy phase, a resumed segment with new set
//! points), and at the start of a segment run with sleeping turned off. A sleeping finger's
//! frozen state is its state: that is what the trajectory reports.

use super::event::{EventKind, SimError, SleepChange};
use super::locate::StepEnd;
use super::{publish, Simulation};
use crate::contact::guard::WAKE_CLEARANCE;
use crate::control::HandMode;
use crate::dynamics;
use crate::dynamics::contact::clearance;
use crate::model::{Hand, FINGERS};
use nalgebra::Vector3;

/// A finger falls asleep only when its tip is farther than this from the object's outline [m]
/// (above [`WAKE_CLEARANCE`], so that it does not wake at once).
pub const SLEEP_CLEARANCE: f64 = 0.005;
/// ... and its joint rates are all below this [rad/s] ...
pub const SLEEP_RATE: f64 = 1e-5;
/// ... and its joint accelerations all below this [rad/s²].
pub const SLEEP_ACCELERATION: f64 = 1e-3;

/// After the step's events: wakes the sleeping fingers whose guard fired or whose hand's set
/// points changed, then (at the end of a step not cut short by an event, with nothing else
/// changed) puts to sleep the fingers that qualify. Returns whether anything changed.
pub(super) fn at_step_end(
    sim: &mut Simulation,
    end: &StepEnd,
    changed: bool,
) -> Result<bool, SimError> {
    let mut woke = wake_on_set_points(sim);
    if end.crossing && sim.data.sleeping.iter().any(|&s| s) {
        woke |= wake_on_clearance(sim);
    }
    if !sim.options.sleep || woke || changed || end.event_time.is_some() || end.at_time_event {
        return Ok(woke);
    }
    Ok(fall_asleep(sim))
}

/// At the start of a run segment: wakes every sleeping finger when sleeping is turned off, and
/// those whose hand's set points changed between the segments.
pub(super) fn at_segment_start(sim: &mut Simulation) {
    if !sim.options.sleep {
        for i in 0..FINGERS {
            if sim.data.sleeping[i] {
                wake(sim, i, SleepChange::WokenBySleepOff);
            }
        }
    }
    wake_on_set_points(sim);
}

/// Wakes every sleeping finger whose hand's mode differs from the one it fell asleep under;
/// returns whether one woke.
fn wake_on_set_points(sim: &mut Simulation) -> bool {
    let mut woke = false;
    for hand in Hand::ALL {
        for i in hand.fingers() {
            let d = &sim.data;
            if d.sleeping[i] && d.hands[hand.index()].mode != d.sleep_mode[i] {
                wake(sim, i, SleepChange::WokenBySetPoints);
                woke = true;
            }
        }
    }
    woke
}

/// Wakes every sleeping finger whose tip is within the wake clearance of the object.
fn wake_on_clearance(sim: &mut Simulation) -> bool {
    let d = &sim.data;
    let (_, _, c) = dynamics::state_stage(&sim.model, &d.state);
    let mut woke = false;
    for i in 0..FINGERS {
        if sim.data.sleeping[i] && clearance(&sim.model, i, &c[i]) < WAKE_CLEARANCE {
            wake(sim, i, SleepChange::WokenByClearance);
            woke = true;
        }
    }
    woke
}

fn wake(sim: &mut Simulation, i: usize, change: SleepChange) {
    let d = &mut sim.data;
    d.sleeping[i] = false;
    d.state.locked[i] = false;
    publish::log(sim, EventKind::Sleep { finger: i, change });
}

/// Puts to sleep the fingers of opened hands that are separated, clear of the object and at
/// rest, read from the step's last stage (its end); returns whether one fell asleep.
fn fall_asleep(sim: &mut Simulation) -> bool {
    let mut slept = false;
    for hand in Hand::ALL {
        let mode = sim.data.hands[hand.index()].mode;
        if !matches!(mode, HandMode::Open { .. }) {
            continue;
        }
        for i in hand.fingers() {
            let e = &sim.workspace.closed_loop.evaluation;
            let s = &sim.data.state;
            let at_rest = !s.locked[i]
                && !s.modes[i].touching()
                && s.joint_rates(i).amax() < SLEEP_RATE
                && e.acceleration.fixed_rows::<3>(3 * i).amax() < SLEEP_ACCELERATION
                && clearance(&sim.model, i, &e.contacts[i]) > SLEEP_CLEARANCE;
            if at_rest {
                let d = &mut sim.data;
                d.sleeping[i] = true;
                d.sleep_mode[i] = mode;
                d.state.locked[i] = true;
                d.state.set_joint_rates(i, &Vector3::zeros());
                publish::log(
                    sim,
                    EventKind::Sleep {
                        finger: i,
                        change: SleepChange::Asleep,
                    },
                );
                slept = true;
            }
        }
    }
    slept
}
