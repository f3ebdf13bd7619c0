//! Stage 1, time events: the instants at which something happens on its own (the receiver's
//! contact at t_0, the start of the transfer, the end of a ramp, a set-point kink), which bound
//! the step, and what happens there.

use super::event::{EventKind, SimError};
use super::{publish, Simulation};
use crate::contact::ModeReason;
use crate::dynamics;
use crate::model::{Hand, OBJECT};
use crate::placement::place_finger;
use crate::state::ContactMode;
use crate::strategy::ReceiverPhase;
use nalgebra::Vector3;

/// The next time event after now, or the end time: where the step must end.
pub(super) fn next(sim: &Simulation) -> f64 {
    let d = &sim.data;
    let t = d.state.time;
    let mut next = sim.options.end_time;
    let mut consider = |v: Option<f64>| {
        if let Some(v) = v {
            if v > t && v < next {
                next = v;
            }
        }
    };
    if let Some(r) = &d.receiver {
        if r.strategy.phase == ReceiverPhase::Approaching {
            consider(Some(r.contact_time));
        }
    }
    for hand in Hand::ALL {
        consider(d.strategy(hand).and_then(|s| s.next_time_event(t)));
    }
    consider(d.hands[0].next_kink(t));
    consider(d.hands[1].next_kink(t));
    next
}

/// Applies the time events due now; returns whether the vector field changed.
pub(super) fn apply(sim: &mut Simulation) -> Result<bool, SimError> {
    let t = sim.data.state.time;
    let mut changed = false;
    // The receiver's contact at t_0.
    let due =
        sim.data.receiver.as_ref().filter(|r| {
            r.strategy.phase == ReceiverPhase::Approaching && t >= r.contact_time - 1e-12
        });
    if let Some((placements, angles)) = due.map(|r| (r.placements, r.joint_angles)) {
        place_receiver(sim, &placements, angles)?;
        changed = true;
    }
    let control = sim.evaluate_now()?.control;
    for hand in Hand::ALL {
        let d = &mut sim.data;
        let m = d.state.hand_measurement(hand);
        let out = control[hand.index()];
        let calls = d.policy_calls(hand);
        let acted = d.with_strategy(hand, |s, c| s.on_time(c, &m, &out));
        // A policy called may have changed its set points without a phase change.
        changed |= sim.data.policy_calls(hand) != calls;
        match acted {
            Some(Ok(Some(p))) => {
                sim.data.note_phase(hand, p, t);
                publish::log(sim, EventKind::Phase(p));
                changed = true;
            }
            Some(Err(e)) => {
                return Err(SimError::Policy {
                    time: t,
                    hand: hand.name(),
                    message: e.0,
                })
            }
            _ => {}
        }
    }
    // A set-point kink needs only a restart of the stepper.
    Ok(changed
        || sim
            .data
            .hands
            .iter()
            .any(|h| h.next_kink(t - 1e-12) == Some(t)))
}

/// Places the receiver's fingers on the object as it is now, at rest, in rolling contact, and
/// resolves the (inelastic) impact with the moving object.
fn place_receiver(
    sim: &mut Simulation,
    placements: &[crate::placement::Placement; 2],
    explicit: Option<[Vector3<f64>; 2]>,
) -> Result<(), SimError> {
    let model = &sim.model;
    let state = &mut sim.data.state;
    let pose = state.position.fixed_rows::<3>(OBJECT).into_owned();
    let fingers = Hand::Receiver.fingers();
    let time = state.time;
    for (k, p) in placements.iter().enumerate() {
        let i = fingers[k];
        let failed = |reason: String| SimError::Placement {
            time,
            finger: i,
            explicit: explicit.is_some(),
            reason,
        };
        let q = match explicit {
            Some(angles) => {
                crate::placement::check_explicit(model, i, &angles[k], &pose).map_err(failed)?;
                angles[k]
            }
            None => place_finger(model, i, &pose, p).map_err(|e| failed(e.to_string()))?,
        };
        state.set_joint_angles(i, &q);
        state.set_joint_rates(i, &Vector3::zeros());
        state.locked[i] = false;
    }
    let (_, _, c) = dynamics::kinematics_stage(model, &state.position, &state.velocity);
    for i in fingers {
        state.modes[i] = ContactMode::Rolling;
        state.rolling_reference[i] = c[i].rolling_coordinate;
    }
    dynamics::project(model, state)?;
    let (normal_impulse, tangential_impulse) = dynamics::project_velocity(model, state)?;
    for i in fingers {
        publish::log(
            sim,
            EventKind::Contact {
                finger: i,
                from: ContactMode::Separated,
                to: ContactMode::Rolling,
                reason: ModeReason::Placed,
            },
        );
        publish::log(
            sim,
            EventKind::Impact {
                finger: i,
                normal_impulse: normal_impulse[i],
                tangential_impulse: tangential_impulse[i],
            },
        );
    }
    let d = &mut sim.data;
    let m = d.state.hand_measurement(Hand::Receiver);
    if let Some(r) = d.receiver.as_mut() {
        let p = r.strategy.touch(&mut d.hands[1], &m);
        publish::log(sim, EventKind::Phase(p));
    }
    Ok(())
}
