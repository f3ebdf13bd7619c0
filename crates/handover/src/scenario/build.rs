//! Compilation of a scenario into a [`Simulation`]: the runtime types built from the schema by
//! `From` / `TryFrom`, the initial placement, and the errors of both phrased in scenario keys.

use super::{placement_text, BehaviourSpec, FrictionKind, InvalidValue, Scenario};
use crate::control::{
    Actuation, GraspController, GraspGains, OpeningGains, RateSensing, Sampler, Sensing,
};
use crate::model::{Finger, Friction, Hand, Model, ObjectParams, FINGERS};
use crate::placement::{placed_state, table_ii_joints, Placement};
use crate::sim::{Options, ReceiverSetup, SimError, Simulation};
use crate::strategy::RecordingTime;
use crate::strategy::{
    Giver, GiverParams, GiverStrategyKind, HapticCue, Receiver, ReceiverBehaviour, ReceiverParams,
};
use nalgebra::{Vector2, Vector3};
use std::sync::Arc;

/// The scenario has no receiver (`receiver.behaviour = "none"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the scenario has no receiver")]
pub struct NoReceiver;

impl TryFrom<BehaviourSpec> for ReceiverBehaviour {
    type Error = NoReceiver;

    fn try_from(spec: BehaviourSpec) -> Result<Self, NoReceiver> {
        Ok(match spec {
            BehaviourSpec::None => return Err(NoReceiver),
            BehaviourSpec::Robot => ReceiverBehaviour::Robot,
            BehaviourSpec::Estimating => ReceiverBehaviour::Estimating,
            BehaviourSpec::Weak => ReceiverBehaviour::Weak,
            BehaviourSpec::Delayed => ReceiverBehaviour::Delayed,
            BehaviourSpec::Slow => ReceiverBehaviour::Slow,
            BehaviourSpec::Hesitant => ReceiverBehaviour::Hesitant,
            BehaviourSpec::Noisy => ReceiverBehaviour::Noisy,
            BehaviourSpec::Recorded => ReceiverBehaviour::Recorded,
        })
    }
}

impl From<&super::ContactSpec> for Friction {
    fn from(c: &super::ContactSpec) -> Self {
        match c.friction {
            FrictionKind::Ideal => Friction::Ideal,
            FrictionKind::Coulomb => Friction::Coulomb { mu: c.mu },
        }
    }
}

/// The object of a scenario: the box, or the polygon of `object.vertices` (width and height
/// then its extents), with I_o given or that of the uniform polygon.
fn object_params(o: &super::ObjectSpec) -> ObjectParams {
    let Some(shape) = o.shape().filter(|_| o.vertices.is_some()) else {
        let mut p = ObjectParams::rectangle(o.width, o.height, o.mass, o.inertia);
        if o.uniform_inertia {
            p.inertia = p.shape.uniform_inertia(o.mass);
        }
        return p;
    };
    let (width, height) = shape.extent();
    ObjectParams {
        width,
        height,
        mass: o.mass,
        inertia: if o.uniform_inertia {
            shape.uniform_inertia(o.mass)
        } else {
            o.inertia
        },
        shape,
    }
}

impl From<&Scenario> for Model {
    fn from(s: &Scenario) -> Self {
        let f = &s.fingers;
        let bases = [
            Vector2::new(0.0, 0.0),
            Vector2::new(f.base_spacing, 0.0),
            Vector2::new(0.0, f.receiver_height),
            Vector2::new(f.base_spacing, f.receiver_height),
        ];
        Model {
            fingers: bases.map(|base| Finger {
                base,
                links: f.links,
                tip_radius: f.tip_radius,
            }),
            object: object_params(&s.object),
            gravity: crate::model::STANDARD_GRAVITY,
            friction: Friction::from(&s.contact),
        }
    }
}

impl From<&Scenario> for Options {
    fn from(sc: &Scenario) -> Self {
        let s = &sc.simulation;
        Options {
            relative_tolerance: s.relative_tolerance,
            position_tolerance: s.position_tolerance,
            velocity_tolerance: s.velocity_tolerance,
            max_step: s.max_step,
            high_order: s.high_order,
            extended_stability: s.extended_stability,
            event_tolerance: s.event_tolerance,
            end_time: sc.timeline.end,
            record_interval: Some(s.record_interval),
            settle_speed: s.settle_speed,
            drop_distance: s.drop_distance,
            violation_limit: s.violation_limit,
            budgets: crate::sim::Budgets {
                max_events: s.max_events,
                max_events_per_second: s.max_events_per_second,
                max_steps: s.max_steps,
                max_rows: s.max_rows,
            },
            sleep: s.sleep,
            coast: s.coast,
        }
    }
}

impl From<&Scenario> for GiverParams {
    fn from(s: &Scenario) -> Self {
        let (g, t) = (&s.giver, &s.timeline);
        GiverParams {
            kind: if s.has_receiver() {
                g.strategy
            } else {
                GiverStrategyKind::Hold
            },
            grip_force: g.grip_force,
            initial_estimate: g.initial_estimate,
            grip_slope: g.grip_slope,
            final_grip: g.final_grip,
            transfer_start: t.transfer_start,
            transfer_duration: t.transfer_duration,
            release_load: g.release_load,
            release_grip: g.release_grip,
        }
    }
}

impl TryFrom<&Scenario> for ReceiverParams {
    type Error = NoReceiver;

    fn try_from(s: &Scenario) -> Result<Self, NoReceiver> {
        let r = &s.receiver;
        let behaviour = ReceiverBehaviour::try_from(r.behaviour)?;
        Ok(ReceiverParams {
            behaviour,
            initial_grip: r.initial_grip,
            grip_slope: r.grip_slope,
            load_rate: r.load_rate,
            load_cap: match (behaviour, r.load_cap) {
                (_, Some(c)) => c,
                (ReceiverBehaviour::Weak, None) => 0.02,
                (_, None) => f64::INFINITY,
            },
            weak_grip: r.grip_force,
            cue_threshold: r.cue_threshold,
            cue: match r.cue {
                super::CueSpec::Paper => HapticCue::Paper,
                super::CueSpec::RampRelative => HapticCue::RampRelative {
                    window: r.cue_window,
                },
            },
            transfer_start: s.timeline.transfer_start,
            initial_estimate: r.initial_estimate,
            delay: r.delay,
            slow_factor: r.slow_factor,
            pause_load: r.pause_load,
            pause_duration: r.pause_duration,
            noise: r.noise,
            noise_interval: r.noise_interval,
            seed: r.seed,
            recording: match (behaviour, &r.recording_data, r.recording_time) {
                (ReceiverBehaviour::Recorded, Some(data), RecordingTime::FromContact) => {
                    Some(Arc::new(data.shifted(s.timeline.receiver_contact)))
                }
                (ReceiverBehaviour::Recorded, Some(data), RecordingTime::Absolute) => {
                    Some(Arc::clone(data))
                }
                _ => None,
            },
        })
    }
}

/// Both hands' controllers of a scenario, idle until their strategies take hold.
fn hands(s: &Scenario, model: &Model) -> [GraspController; 2] {
    let gains = |estimator_gain| GraspGains {
        damping: s.controller.damping,
        tangential_gain: s.controller.tangential_gain,
        estimator_gain,
    };
    let e = &s.controller.model_error;
    // The controller's model of a finger: the plant's with the model errors.
    let modelled = |f: Finger| Finger {
        links: f.links.map(|l| crate::model::Link {
            length: l.length * (1.0 + e.link_length),
            mass: l.mass * (1.0 + e.link_mass),
            com_offset: l.com_offset * (1.0 + e.link_length),
            inertia: l.inertia * (1.0 + e.link_mass) * (1.0 + e.link_length).powi(2),
        }),
        tip_radius: f.tip_radius * (1.0 + e.tip_radius),
        ..f
    };
    let exact = *e == super::ModelErrorSpec::default();
    let actuation = Actuation {
        torque_limit: s
            .actuation
            .torque_limit
            .map(|l| Vector3::from(l.per_joint())),
        motor_time_constant: s.actuation.motor_time_constant,
    };
    let controller = |hand: Hand, estimator_gain| {
        let [a, b] = hand.fingers();
        let fingers = [model.fingers[a], model.fingers[b]];
        let mut c = GraspController::new(
            if exact {
                fingers
            } else {
                fingers.map(modelled)
            },
            model.gravity,
            gains(estimator_gain),
        );
        c.actuation = actuation;
        c
    };
    let mut giver = controller(Hand::Giver, s.giver.estimator_gain);
    giver.opening = OpeningGains {
        distance: s.giver.open_distance,
        stiffness: s.giver.open_stiffness,
        damping: s.giver.open_damping,
        ..OpeningGains::default()
    };
    [giver, controller(Hand::Receiver, s.receiver.estimator_gain)]
}

fn invalid(key: String, value: String, expected: String) -> Vec<InvalidValue> {
    vec![InvalidValue {
        key,
        value,
        expected,
    }]
}

impl Scenario {
    /// The static model the scenario describes.
    pub fn model(&self) -> Model {
        Model::from(self)
    }

    /// Whether the scenario has a receiver.
    pub fn has_receiver(&self) -> bool {
        self.receiver.behaviour != BehaviourSpec::None
    }

    /// The message of a failed run in this scenario's keys: a receiver that cannot be placed at
    /// t_0 is named by `receiver.placements[k]` or `receiver.joint_angles[k]` with its value;
    /// every other failure as the simulation states it.
    pub fn explain(&self, error: &SimError) -> String {
        let SimError::Placement {
            time,
            finger,
            explicit,
            reason,
        } = error
        else {
            return error.to_string();
        };
        let r = &self.receiver;
        let k = Hand::Receiver
            .fingers()
            .iter()
            .position(|i| i == finger)
            .unwrap_or(0);
        match (explicit, r.joint_angles) {
            (true, Some(angles)) => format!(
                "at t = {time:.6} s: receiver.joint_angles[{k}] = {}: expected {reason}",
                super::angles_text(&angles[k])
            ),
            _ => format!(
                "at t = {time:.6} s: receiver.placements[{k}] = {}: expected a placement the \
                 finger can reach on the object as it is at t_0 ({reason})",
                placement_text(&r.placements[k])
            ),
        }
    }

    /// Validates the scenario and compiles it into a simulation ready to run.
    pub fn build(&self) -> Result<Simulation, Vec<InvalidValue>> {
        self.validate()?;
        let model = self.model();
        let pose = Vector3::from(self.object.pose);
        let [a, b] = Hand::Giver.fingers();
        let mut placements: [Option<Placement>; FINGERS] = [None; FINGERS];
        placements[a] = Some(self.giver.placements[0]);
        placements[b] = Some(self.giver.placements[1]);
        let mut state =
            placed_state(&model, &pose, &placements, &table_ii_joints()).map_err(|err| {
                let k = err.finger - 1;
                invalid(
                    format!("giver.placements[{k}]"),
                    placement_text(&self.giver.placements[k]),
                    format!("a placement the finger can reach ({})", err.source),
                )
            })?;
        if let Some(angles) = self.giver.joint_angles {
            for (k, a) in angles.iter().enumerate() {
                let q = Vector3::from(*a);
                let i = Hand::Giver.fingers()[k];
                let edge = crate::placement::placement_edge(&model, i, &self.giver.placements[k]);
                crate::placement::check_explicit(&model, i, edge, &q, &pose).map_err(
                    |expected| {
                        invalid(
                            format!("giver.joint_angles[{k}]"),
                            format!("{a:?}"),
                            expected,
                        )
                    },
                )?;
                state.set_joint_angles(i, &q);
            }
            crate::placement::engage_rolling_references(&model, &mut state);
            // Onto the faces exactly (a move of at most EXPLICIT_TOLERANCE).
            crate::dynamics::project(&model, &mut state).map_err(|e| {
                invalid(
                    "giver.joint_angles".into(),
                    format!("{angles:?}"),
                    format!("joint angles with independent contact constraints ({e})"),
                )
            })?;
        }
        // The receiver's placements are checked now on the initial pose, so that an unreachable
        // one is reported before the run rather than at t_0.
        if self.has_receiver() {
            for (k, &i) in Hand::Receiver.fingers().iter().enumerate() {
                let p = &self.receiver.placements[k];
                crate::placement::place_finger(&model, i, &pose, p).map_err(|err| {
                    invalid(
                        format!("receiver.placements[{k}]"),
                        placement_text(p),
                        format!("a placement the finger can reach ({})", err.source),
                    )
                })?;
            }
        }
        let r = &self.receiver;
        if r.behaviour == BehaviourSpec::Recorded && r.recording_data.is_none() {
            return Err(invalid(
                "receiver.recording".into(),
                format!("{:?}", r.recording.as_deref().unwrap_or("")),
                "a recording read by the tool (the library reads no files: give it with \
                 Loaded::attach_recording)"
                    .into(),
            ));
        }
        let receiver = ReceiverParams::try_from(self)
            .ok()
            .map(|params| ReceiverSetup {
                strategy: Receiver::new(params),
                placements: r.placements,
                joint_angles: r.joint_angles.map(|a| a.map(Vector3::from)),
                contact_time: self.timeline.receiver_contact,
            });
        let mut sim = Simulation::new(
            model,
            state,
            hands(self, &model),
            Giver::new(GiverParams::from(self)),
            receiver,
            Options::from(self),
        );
        if let Some(period) = self.controller.period {
            let sensing = self.sensing();
            for hand in Hand::ALL {
                sim.set_sampler(hand, Sampler::new(period, sensing, hand.index() as u64));
            }
        }
        Ok(sim)
    }

    /// The hands' sensors (meaningful with `controller.period`).
    pub fn sensing(&self) -> Sensing {
        let s = &self.sensing;
        let period = self.controller.period.unwrap_or(f64::INFINITY);
        Sensing {
            encoder_resolution: s.encoder_resolution,
            angle_noise: s.angle_noise,
            rate: match s.rate {
                super::RateSpec::Measured => RateSensing::Measured {
                    noise: s.rate_noise,
                },
                super::RateSpec::Differentiated => RateSensing::Differentiated { cutoff: s.cutoff },
            },
            delay_samples: (s.delay / period).round() as usize,
            seed: s.seed,
        }
    }
}
