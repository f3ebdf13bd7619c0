//! Stage 1, time events: the instants at which something happens on its own (the receiver's
//! contact at t_0, the start of the transfer, the end of a ramp, a set-point kink), which bound
//! the step, and what happens there.

use super::event::{EventKind, SimError};
use super::{publish, Simulation};
use crate::contact::ModeReason;
use crate::control::{HandMode, Held};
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
        match &d.samplers[hand.index()] {
            // A sampled hand acts at its control instants only (its strategy's own times and
            // its set points' kinks take effect at the first instant at or after them).
            Some(s) => consider(s.next_instant(t)),
            None => {
                consider(d.strategy(hand).and_then(|s| s.next_time_event(t)));
                consider(d.hands[hand.index()].next_kink(t));
            }
        }
    }
    next
}

/// The control instants due now: each sampled hand reads its sensors and holds the sensed
/// measurement (and the torques its motors deliver now) until its next instant. Returns whether
/// any hand was sampled.
fn sample(sim: &mut Simulation) -> bool {
    let d = &mut sim.data;
    let t = d.state.time;
    let mut sampled = false;
    for hand in Hand::ALL {
        let k = hand.index();
        let grasping = d.hands[k].mode != HandMode::Idle;
        let Some(sampler) = d.samplers[k].as_mut().filter(|s| s.due(t, grasping)) else {
            continue;
        };
        let truth = d.state.hand_measurement(hand);
        let measurement = sampler.sample(&truth);
        let controller = &mut d.hands[k];
        // The motors go on from what they deliver now; at the hand's first instant they start
        // at its command.
        let delivered = match controller.held {
            Some(_) => controller.update(&truth).torques,
            None => controller.command(&measurement).torques,
        };
        controller.held = Some(Held {
            measurement,
            delivered,
        });
        sampled = true;
    }
    sampled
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
    changed |= sample(sim);
    let control = sim.evaluate_now()?.control;
    for hand in Hand::ALL {
        let d = &mut sim.data;
        let m = d.measurement(hand);
        let out = control[hand.index()];
        let calls = d.policy_calls(hand);
        let guard = d.strategy(hand).and_then(|s| s.guard(&out));
        let acted = d.with_strategy(hand, |s, c| s.on_time(c, &m, &out));
        // A strategy's guard changed by its time event (a detector's reference) restarts the
        // stepper's guards.
        changed |= sim.data.strategy(hand).and_then(|s| s.guard(&out)) != guard;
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
                let edge = crate::placement::placement_edge(model, i, p);
                crate::placement::check_explicit(model, i, edge, &angles[k], &pose)
                    .map_err(failed)?;
                angles[k]
            }
            None => place_finger(model, i, &pose, p).map_err(|e| failed(e.to_string()))?,
        };
        state.set_joint_angles(i, &q);
        state.set_joint_rates(i, &Vector3::zeros());
        state.locked[i] = false;
    }
    for (k, p) in placements.iter().enumerate() {
        state.features[fingers[k]] = crate::placement::placement_feature(model, fingers[k], p);
    }
    for i in fingers {
        state.modes[i] = ContactMode::Rolling;
    }
    let (_, _, c) = dynamics::state_stage(model, state);
    for i in fingers {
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
