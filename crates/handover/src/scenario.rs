//! Scenarios: the serde schema of a scenario file, its validation with user-facing errors, and
//! the compilation of a scenario into a [`Simulation`] (the presets are the CLI's, files under
//! `scenarios/`).
//!
//! Every key has a default (the paper's value, docs/model.md, "Defaults"), so a scenario file names only what
//! it changes. Parsing is from strings: the library does no I/O.

use crate::control::{GraspController, GraspGains, OpeningGains};
use crate::model::{Finger, Friction, Link, Model, ObjectParams, FINGERS};
use crate::placement::{
    placed_state, table_ii_joints, Placement, DEFAULT_OBJECT_POSE, TABLE_II_PLACEMENTS,
};
use crate::sim::{Options, ReceiverSetup, SimError, Simulation};
use crate::strategy::{
    Giver, GiverParams, GiverStrategyKind, Receiver, ReceiverBehaviour, ReceiverParams,
};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name, used for the output directory.
    pub name: String,
    /// One line saying what the scenario shows.
    pub description: String,
    /// The object.
    pub object: ObjectSpec,
    /// The fingers (all four identical).
    pub fingers: FingerSpec,
    /// The contact law.
    pub contact: ContactSpec,
    /// Gains shared by both hands.
    pub controller: ControllerSpec,
    /// The giver.
    pub giver: GiverSpec,
    /// The receiver.
    pub receiver: ReceiverSpec,
    /// Timeline.
    pub timeline: TimelineSpec,
    /// Numerical options.
    pub simulation: SimulationSpec,
}

/// The object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectSpec {
    /// Mass m_o [kg].
    pub mass: f64,
    /// Width l between the faces [m].
    pub width: f64,
    /// Height h_o of the faces [m].
    pub height: f64,
    /// Moment of inertia I_o [kg·m²].
    pub inertia: f64,
    /// Initial pose [x_o m, y_o m, θ_o rad].
    pub pose: [f64; 3],
}

/// The fingers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FingerSpec {
    /// The three links, base outwards.
    pub links: [Link; 3],
    /// Fingertip radius r [m].
    pub tip_radius: f64,
    /// Distance d between the bases of a hand's fingers [m].
    pub base_spacing: f64,
    /// Height h of the receiver's bases [m].
    pub receiver_height: f64,
}

/// The tangential contact law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionKind {
    /// Rolling never breaks.
    Ideal,
    /// Coulomb friction with μ.
    Coulomb,
}

/// Contacts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSpec {
    /// `ideal` or `coulomb`.
    pub friction: FrictionKind,
    /// Friction coefficient μ (used under `coulomb`) [-].
    pub mu: f64,
}

/// Gains shared by both hands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Joint damping k_v [N·m·s/rad].
    pub damping: f64,
    /// Tangential gain γ_i [s²/kg].
    pub tangential_gain: f64,
}

/// The giver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GiverSpec {
    /// `receiver-initiated`, `giver-initiated` or `hold`.
    pub strategy: GiverStrategyKind,
    /// Grasp grip force f_d [N].
    pub grip_force: f64,
    /// Estimator gain γ_M [m²/(s²·kg)].
    pub estimator_gain: f64,
    /// Initial estimate m̂(0) [kg].
    pub initial_estimate: f64,
    /// ε_g of Algorithm 1 [m/s²].
    pub grip_slope: f64,
    /// f_end of Algorithm 1 [N].
    pub final_grip: f64,
    /// m_gf of the giver-initiated ramp [kg].
    pub release_load: f64,
    /// f_dgf of the giver-initiated ramp [N].
    pub release_grip: f64,
    /// How far each fingertip is driven outward when opening [m].
    pub open_distance: f64,
    /// Task-space stiffness of the opening [N/m].
    pub open_stiffness: f64,
    /// Task-space damping of the opening [N·s/m].
    pub open_damping: f64,
    /// Placements of fingers 1 and 2 (contact height, orientation, elbow).
    pub placements: [Placement; 2],
    /// Explicit joint angles of fingers 1 and 2 at t = 0 [rad], used instead of the placements
    /// and checked against the faces (absent: placed by inverse kinematics).
    pub joint_angles: Option<[[f64; 3]; 2]>,
}

/// The receiver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReceiverSpec {
    /// `robot`, `estimating`, `weak`, `delayed`, `slow`, `hesitant`, `noisy`, or `none`.
    pub behaviour: BehaviourSpec,
    /// Initial grip f_init [N].
    pub initial_grip: f64,
    /// Grip slope ε_r [m/s²].
    pub grip_slope: f64,
    /// Load ramp rate μ_r [kg/s].
    pub load_rate: f64,
    /// Largest load term [kg]; absent: no cap (the weak receiver takes 0.02 kg when absent).
    pub load_cap: Option<f64>,
    /// Fixed grip of the weak receiver f_dr [N].
    pub grip_force: f64,
    /// Estimator gain γ_M [m²/(s²·kg)].
    pub estimator_gain: f64,
    /// Initial estimate of the estimating receiver [kg].
    pub initial_estimate: f64,
    /// Haptic-cue threshold on both fingertips' upward velocity [m/s].
    pub cue_threshold: f64,
    /// Delay of the `delayed` receiver [s].
    pub delay: f64,
    /// Rate factor of the `slow` receiver [-].
    pub slow_factor: f64,
    /// Load at which the `hesitant` receiver pauses [kg].
    pub pause_load: f64,
    /// Pause of the `hesitant` receiver [s].
    pub pause_duration: f64,
    /// Standard deviation of the `noisy` receiver's load knots [kg].
    pub noise: f64,
    /// Interval between the `noisy` receiver's knots [s].
    pub noise_interval: f64,
    /// Seed of the `noisy` receiver.
    pub seed: u64,
    /// Placements of fingers 3 and 4 at t_0.
    pub placements: [Placement; 2],
    /// Explicit joint angles of fingers 3 and 4 at t_0 [rad], used instead of the placements
    /// and checked against the faces at t_0 (absent: placed by inverse kinematics).
    pub joint_angles: Option<[[f64; 3]; 2]>,
}

/// A receiver behaviour, or none (the giver alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BehaviourSpec {
    /// No receiver.
    None,
    /// Algorithm 2.
    Robot,
    /// MED 2014's estimating receiver.
    Estimating,
    /// Insufficiently responsive.
    Weak,
    /// Delayed ramp.
    Delayed,
    /// Slow ramp.
    Slow,
    /// Ramp with a pause.
    Hesitant,
    /// Noisy ramp.
    Noisy,
}

impl BehaviourSpec {
    fn behaviour(self) -> Option<ReceiverBehaviour> {
        Some(match self {
            BehaviourSpec::None => return None,
            BehaviourSpec::Robot => ReceiverBehaviour::Robot,
            BehaviourSpec::Estimating => ReceiverBehaviour::Estimating,
            BehaviourSpec::Weak => ReceiverBehaviour::Weak,
            BehaviourSpec::Delayed => ReceiverBehaviour::Delayed,
            BehaviourSpec::Slow => ReceiverBehaviour::Slow,
            BehaviourSpec::Hesitant => ReceiverBehaviour::Hesitant,
            BehaviourSpec::Noisy => ReceiverBehaviour::Noisy,
        })
    }
}

/// Timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimelineSpec {
    /// Receiver contact t_0 [s].
    pub receiver_contact: f64,
    /// Start of the transfer t_start [s].
    pub transfer_start: f64,
    /// Duration Δt of the giver-initiated ramp [s].
    pub transfer_duration: f64,
    /// End of the simulation [s].
    pub end: f64,
}

/// Numerical options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// Relative tolerance of the integrator [-].
    pub relative_tolerance: f64,
    /// Absolute tolerance on positions [rad, m].
    pub position_tolerance: f64,
    /// Absolute tolerance on velocities [rad/s, m/s].
    pub velocity_tolerance: f64,
    /// Largest step [s].
    pub max_step: f64,
    /// Event location tolerance [s].
    pub event_tolerance: f64,
    /// Recording interval [s].
    pub record_interval: f64,
    /// Speed below which everything counts as at rest [m/s, rad/s].
    pub settle_speed: f64,
    /// Distance below the lowest fingertip at which a free object counts as dropped [m].
    pub drop_distance: f64,
    /// Constraint violation that stops the run as diverged [m].
    pub violation_limit: f64,
}

impl Default for ObjectSpec {
    fn default() -> Self {
        let o = Model::paper().object;
        ObjectSpec {
            mass: o.mass,
            width: o.width,
            height: o.height,
            inertia: o.inertia,
            pose: DEFAULT_OBJECT_POSE,
        }
    }
}

impl Default for FingerSpec {
    fn default() -> Self {
        FingerSpec {
            links: crate::model::paper_links(),
            tip_radius: 0.01,
            base_spacing: 0.02,
            receiver_height: 0.14,
        }
    }
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec {
            friction: FrictionKind::Ideal,
            mu: 1.0,
        }
    }
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec {
            damping: 0.001,
            tangential_gain: 0.001,
        }
    }
}

impl Default for GiverSpec {
    fn default() -> Self {
        let o = OpeningGains::default();
        GiverSpec {
            strategy: GiverStrategyKind::ReceiverInitiated,
            grip_force: 4.5,
            estimator_gain: 0.1,
            initial_estimate: 0.02,
            grip_slope: 50.0,
            final_grip: 0.5,
            release_load: 0.0,
            release_grip: 0.1,
            open_distance: o.distance,
            open_stiffness: o.stiffness,
            open_damping: o.damping,
            placements: [TABLE_II_PLACEMENTS[0], TABLE_II_PLACEMENTS[1]],
            joint_angles: None,
        }
    }
}

impl Default for ReceiverSpec {
    fn default() -> Self {
        ReceiverSpec {
            behaviour: BehaviourSpec::Robot,
            initial_grip: 0.5,
            grip_slope: 50.0,
            load_rate: 0.16,
            load_cap: None,
            grip_force: 0.1,
            estimator_gain: 0.8,
            initial_estimate: 0.02,
            cue_threshold: 0.009,
            delay: 0.3,
            slow_factor: 0.5,
            pause_load: 0.04,
            pause_duration: 0.3,
            noise: 0.005,
            noise_interval: 0.05,
            seed: 1,
            placements: [TABLE_II_PLACEMENTS[2], TABLE_II_PLACEMENTS[3]],
            joint_angles: None,
        }
    }
}

impl Default for TimelineSpec {
    fn default() -> Self {
        TimelineSpec {
            receiver_contact: 5.5,
            transfer_start: 6.5,
            transfer_duration: 0.5,
            end: 12.0,
        }
    }
}

impl Default for SimulationSpec {
    fn default() -> Self {
        let o = Options::default();
        SimulationSpec {
            relative_tolerance: o.relative_tolerance,
            position_tolerance: o.position_tolerance,
            velocity_tolerance: o.velocity_tolerance,
            max_step: o.max_step,
            event_tolerance: o.event_tolerance,
            record_interval: 1e-3,
            settle_speed: o.settle_speed,
            drop_distance: o.drop_distance,
            violation_limit: o.violation_limit,
        }
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "fig1".into(),
            description: "The paper's Fig. 1: a robotic receiver and the receiver-initiated giver"
                .into(),
            object: ObjectSpec::default(),
            fingers: FingerSpec::default(),
            contact: ContactSpec::default(),
            controller: ControllerSpec::default(),
            giver: GiverSpec::default(),
            receiver: ReceiverSpec::default(),
            timeline: TimelineSpec::default(),
            simulation: SimulationSpec::default(),
        }
    }
}

/// A scenario value that is out of range or inconsistent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} = {value}: expected {expected}")]
pub struct InvalidValue {
    /// Dotted key, e.g. `object.mass`.
    pub key: String,
    /// The value as given.
    pub value: String,
    /// What was expected.
    pub expected: String,
}

/// A placement as a message shows it.
fn placement_text(p: &Placement) -> String {
    format!(
        "{{ contact_height = {}, orientation = {}, elbow = {:?} }}",
        p.contact_height, p.orientation, p.elbow
    )
}

/// A value as a message shows it: plainly at ordinary magnitudes, in exponent form otherwise.
fn show(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn check(errors: &mut Vec<InvalidValue>, key: &str, value: f64, ok: bool, expected: &str) {
    if !ok || !value.is_finite() {
        errors.push(InvalidValue {
            key: key.into(),
            value: show(value),
            expected: expected.into(),
        });
    }
}

impl Scenario {
    /// Checks every value's range and the timeline's order; returns all problems found.
    pub fn validate(&self) -> Result<(), Vec<InvalidValue>> {
        let mut e = Vec::new();
        let positive = "a positive number";
        let nonneg = "a number ≥ 0";
        let o = &self.object;
        check(&mut e, "object.mass", o.mass, o.mass > 0.0, positive);
        check(&mut e, "object.width", o.width, o.width > 0.0, positive);
        check(&mut e, "object.height", o.height, o.height > 0.0, positive);
        check(
            &mut e,
            "object.inertia",
            o.inertia,
            o.inertia > 0.0,
            positive,
        );
        for (k, v) in o.pose.iter().enumerate() {
            check(
                &mut e,
                &format!("object.pose[{k}]"),
                *v,
                true,
                "a finite number",
            );
        }
        let f = &self.fingers;
        for (j, l) in f.links.iter().enumerate() {
            let k = |n: &str| format!("fingers.links[{j}].{n}");
            check(&mut e, &k("length"), l.length, l.length > 0.0, positive);
            check(&mut e, &k("mass"), l.mass, l.mass > 0.0, positive);
            check(&mut e, &k("inertia"), l.inertia, l.inertia > 0.0, positive);
            check(
                &mut e,
                &k("com_offset"),
                l.com_offset,
                (0.0..=l.length).contains(&l.com_offset),
                "a distance between 0 and the link's length",
            );
        }
        check(
            &mut e,
            "fingers.tip_radius",
            f.tip_radius,
            f.tip_radius > 0.0,
            positive,
        );
        check(
            &mut e,
            "fingers.base_spacing",
            f.base_spacing,
            true,
            "a finite number",
        );
        check(
            &mut e,
            "fingers.receiver_height",
            f.receiver_height,
            true,
            "a finite number",
        );
        let c = &self.contact;
        check(&mut e, "contact.mu", c.mu, c.mu >= 0.0, nonneg);
        let k = &self.controller;
        check(
            &mut e,
            "controller.damping",
            k.damping,
            k.damping >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "controller.tangential_gain",
            k.tangential_gain,
            k.tangential_gain > 0.0,
            positive,
        );
        let g = &self.giver;
        check(
            &mut e,
            "giver.grip_force",
            g.grip_force,
            g.grip_force > 0.0,
            positive,
        );
        check(
            &mut e,
            "giver.estimator_gain",
            g.estimator_gain,
            g.estimator_gain > 0.0,
            positive,
        );
        check(
            &mut e,
            "giver.initial_estimate",
            g.initial_estimate,
            true,
            "a finite number",
        );
        check(
            &mut e,
            "giver.grip_slope",
            g.grip_slope,
            g.grip_slope >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "giver.final_grip",
            g.final_grip,
            g.final_grip >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "giver.release_load",
            g.release_load,
            true,
            "a finite number",
        );
        check(
            &mut e,
            "giver.release_grip",
            g.release_grip,
            g.release_grip >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "giver.open_distance",
            g.open_distance,
            g.open_distance > 0.0,
            positive,
        );
        check(
            &mut e,
            "giver.open_stiffness",
            g.open_stiffness,
            g.open_stiffness > 0.0,
            positive,
        );
        check(
            &mut e,
            "giver.open_damping",
            g.open_damping,
            g.open_damping >= 0.0,
            nonneg,
        );
        let r = &self.receiver;
        check(
            &mut e,
            "receiver.initial_grip",
            r.initial_grip,
            r.initial_grip >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "receiver.grip_slope",
            r.grip_slope,
            r.grip_slope >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "receiver.load_rate",
            r.load_rate,
            r.load_rate > 0.0,
            positive,
        );
        if let Some(cap) = r.load_cap {
            check(&mut e, "receiver.load_cap", cap, cap >= 0.0, nonneg);
        }
        check(
            &mut e,
            "receiver.grip_force",
            r.grip_force,
            r.grip_force >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "receiver.estimator_gain",
            r.estimator_gain,
            r.estimator_gain > 0.0,
            positive,
        );
        check(
            &mut e,
            "receiver.initial_estimate",
            r.initial_estimate,
            true,
            "a finite number",
        );
        check(
            &mut e,
            "receiver.cue_threshold",
            r.cue_threshold,
            r.cue_threshold > 0.0,
            positive,
        );
        check(&mut e, "receiver.delay", r.delay, r.delay >= 0.0, nonneg);
        check(
            &mut e,
            "receiver.slow_factor",
            r.slow_factor,
            r.slow_factor > 0.0,
            positive,
        );
        check(
            &mut e,
            "receiver.pause_load",
            r.pause_load,
            r.pause_load > 0.0,
            positive,
        );
        check(
            &mut e,
            "receiver.pause_duration",
            r.pause_duration,
            r.pause_duration >= 0.0,
            nonneg,
        );
        check(&mut e, "receiver.noise", r.noise, r.noise >= 0.0, nonneg);
        check(
            &mut e,
            "receiver.noise_interval",
            r.noise_interval,
            r.noise_interval > 0.0,
            positive,
        );
        let half = 0.5 * self.object.height;
        for (hand, placements) in [
            ("giver", &self.giver.placements),
            ("receiver", &self.receiver.placements),
        ] {
            for (k, p) in placements.iter().enumerate() {
                check(
                    &mut e,
                    &format!("{hand}.placements[{k}].contact_height"),
                    p.contact_height,
                    p.contact_height.abs() <= half,
                    &format!("a height on the face, within ±h_o/2 = ±{half} m"),
                );
                check(
                    &mut e,
                    &format!("{hand}.placements[{k}].orientation"),
                    p.orientation,
                    true,
                    "a finite angle",
                );
            }
        }
        for (hand, angles) in [
            ("giver", &self.giver.joint_angles),
            ("receiver", &self.receiver.joint_angles),
        ] {
            for (k, a) in angles.iter().flatten().enumerate() {
                for (j, v) in a.iter().enumerate() {
                    check(
                        &mut e,
                        &format!("{hand}.joint_angles[{k}][{j}]"),
                        *v,
                        true,
                        "a finite angle",
                    );
                }
            }
        }
        let t = &self.timeline;
        check(&mut e, "timeline.end", t.end, t.end > 0.0, positive);
        check(
            &mut e,
            "timeline.receiver_contact",
            t.receiver_contact,
            t.receiver_contact >= 0.0,
            nonneg,
        );
        check(
            &mut e,
            "timeline.transfer_start",
            t.transfer_start,
            self.receiver.behaviour == BehaviourSpec::None
                || t.transfer_start >= t.receiver_contact,
            &format!(
                "a time at or after timeline.receiver_contact ({} s)",
                t.receiver_contact
            ),
        );
        check(
            &mut e,
            "timeline.transfer_duration",
            t.transfer_duration,
            t.transfer_duration > 0.0,
            positive,
        );
        let s = &self.simulation;
        let tol = "a positive number below 1";
        check(
            &mut e,
            "simulation.relative_tolerance",
            s.relative_tolerance,
            s.relative_tolerance > 0.0 && s.relative_tolerance < 1.0,
            tol,
        );
        check(
            &mut e,
            "simulation.position_tolerance",
            s.position_tolerance,
            s.position_tolerance > 0.0 && s.position_tolerance < 1.0,
            tol,
        );
        check(
            &mut e,
            "simulation.velocity_tolerance",
            s.velocity_tolerance,
            s.velocity_tolerance > 0.0 && s.velocity_tolerance < 1.0,
            tol,
        );
        check(
            &mut e,
            "simulation.max_step",
            s.max_step,
            s.max_step > 0.0,
            positive,
        );
        check(
            &mut e,
            "simulation.event_tolerance",
            s.event_tolerance,
            s.event_tolerance > 0.0,
            positive,
        );
        check(
            &mut e,
            "simulation.record_interval",
            s.record_interval,
            s.record_interval > 0.0,
            positive,
        );
        check(
            &mut e,
            "simulation.settle_speed",
            s.settle_speed,
            s.settle_speed > 0.0,
            positive,
        );
        check(
            &mut e,
            "simulation.drop_distance",
            s.drop_distance,
            s.drop_distance > 0.0,
            positive,
        );
        check(
            &mut e,
            "simulation.violation_limit",
            s.violation_limit,
            s.violation_limit > 0.0,
            positive,
        );
        if e.is_empty() {
            Ok(())
        } else {
            Err(e)
        }
    }

    /// The static model the scenario describes.
    pub fn model(&self) -> Model {
        let f = &self.fingers;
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
            object: ObjectParams {
                width: self.object.width,
                height: self.object.height,
                mass: self.object.mass,
                inertia: self.object.inertia,
            },
            gravity: crate::model::STANDARD_GRAVITY,
            friction: match self.contact.friction {
                FrictionKind::Ideal => Friction::Ideal,
                FrictionKind::Coulomb => Friction::Coulomb {
                    mu: self.contact.mu,
                },
            },
        }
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
        let k = finger.saturating_sub(2).min(1);
        let r = &self.receiver;
        match (explicit, r.joint_angles) {
            (true, Some(angles)) => format!(
                "at t = {time:.6} s: receiver.joint_angles[{k}] = {:?}: expected {reason}",
                angles[k]
            ),
            _ => format!(
                "at t = {time:.6} s: receiver.placements[{k}] = {}: expected a placement the \
                 finger can reach on the object as it is at t_0 ({reason})",
                placement_text(&r.placements[k])
            ),
        }
    }

    /// Whether the scenario has a receiver.
    pub fn has_receiver(&self) -> bool {
        self.receiver.behaviour != BehaviourSpec::None
    }

    /// Validates the scenario and compiles it into a simulation ready to run.
    pub fn build(&self) -> Result<Simulation, Vec<InvalidValue>> {
        self.validate()?;
        let model = self.model();
        let pose = Vector3::from(self.object.pose);
        let placements: [Option<Placement>; FINGERS] = [
            Some(self.giver.placements[0]),
            Some(self.giver.placements[1]),
            None,
            None,
        ];
        let parked = table_ii_joints();
        let mut state = placed_state(&model, &pose, &placements, &parked).map_err(|err| {
            vec![InvalidValue {
                key: format!("giver.placements[{}]", err.finger - 1),
                value: placement_text(&self.giver.placements[err.finger - 1]),
                expected: format!("a placement the finger can reach ({})", err.source),
            }]
        })?;
        if let Some(angles) = self.giver.joint_angles {
            for (k, a) in angles.iter().enumerate() {
                let q = Vector3::from(*a);
                crate::placement::check_explicit(&model, k, &q, &pose).map_err(|expected| {
                    vec![InvalidValue {
                        key: format!("giver.joint_angles[{k}]"),
                        value: format!("{a:?}"),
                        expected,
                    }]
                })?;
                state.set_joint_angles(k, &q);
            }
            crate::placement::engage_rolling_references(&model, &mut state);
            // Onto the faces exactly (a move of at most EXPLICIT_TOLERANCE).
            crate::dynamics::project(&model, &mut state).map_err(|e| {
                vec![InvalidValue {
                    key: "giver.joint_angles".into(),
                    value: format!("{angles:?}"),
                    expected: format!("joint angles with independent contact constraints ({e})"),
                }]
            })?;
        }
        // The receiver's placements are checked now on the initial pose, so that an unreachable
        // one is reported before the run rather than at t_0.
        if self.has_receiver() {
            for k in 0..2 {
                crate::placement::place_finger(&model, 2 + k, &pose, &self.receiver.placements[k])
                    .map_err(|err| {
                        vec![InvalidValue {
                            key: format!("receiver.placements[{k}]"),
                            value: placement_text(&self.receiver.placements[k]),
                            expected: format!("a placement the finger can reach ({})", err.source),
                        }]
                    })?;
            }
        }
        let gains = |estimator_gain| GraspGains {
            damping: self.controller.damping,
            tangential_gain: self.controller.tangential_gain,
            estimator_gain,
        };
        let mut giver_hand = GraspController::new(
            [model.fingers[0], model.fingers[1]],
            model.gravity,
            gains(self.giver.estimator_gain),
        );
        giver_hand.opening = OpeningGains {
            distance: self.giver.open_distance,
            stiffness: self.giver.open_stiffness,
            damping: self.giver.open_damping,
            ..OpeningGains::default()
        };
        let receiver_hand = GraspController::new(
            [model.fingers[2], model.fingers[3]],
            model.gravity,
            gains(self.receiver.estimator_gain),
        );
        let g = &self.giver;
        let t = &self.timeline;
        let giver = Giver::new(GiverParams {
            kind: if self.has_receiver() {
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
        });
        let r = &self.receiver;
        let receiver = r.behaviour.behaviour().map(|behaviour| ReceiverSetup {
            strategy: Receiver::new(ReceiverParams {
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
                transfer_start: t.transfer_start,
                initial_estimate: r.initial_estimate,
                delay: r.delay,
                slow_factor: r.slow_factor,
                pause_load: r.pause_load,
                pause_duration: r.pause_duration,
                noise: r.noise,
                noise_interval: r.noise_interval,
                seed: r.seed,
            }),
            placements: r.placements,
            joint_angles: r.joint_angles.map(|a| a.map(Vector3::from)),
            contact_time: t.receiver_contact,
        });
        let s = &self.simulation;
        let options = Options {
            relative_tolerance: s.relative_tolerance,
            position_tolerance: s.position_tolerance,
            velocity_tolerance: s.velocity_tolerance,
            max_step: s.max_step,
            event_tolerance: s.event_tolerance,
            end_time: t.end,
            record_interval: Some(s.record_interval),
            settle_speed: s.settle_speed,
            drop_distance: s.drop_distance,
            violation_limit: s.violation_limit,
        };
        Ok(Simulation::new(
            model,
            state,
            [giver_hand, receiver_hand],
            giver,
            receiver,
            options,
        ))
    }
}
