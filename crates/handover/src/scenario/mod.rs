//! Scenarios: the serde schema of a scenario file (this file), its validation with user-facing
//! errors ([`validate`]: a table of rules), and the compilation of a scenario into a
//! [`Simulation`](crate::sim::Simulation) ([`build`]: the runtime types from the schema by `From`/`TryFrom`; errors
//! phrased in scenario keys), the loading of TOML text with dotted-key overrides and messages
//! naming where each bad value came from ([`load`]), and the presets ([`presets`], the files
//! under `scenarios/`).
//!
//! Every key has a default (the paper's value, docs/model.md, "Defaults"), so a scenario file names only what
//! it changes. Parsing is from strings: the library does no I/O.

pub mod build;
pub mod load;
pub mod presets;
pub mod summary;
pub mod validate;

pub use load::short_number;

use crate::control::OpeningGains;
use crate::model::{Link, Model};
use crate::placement::{Placement, DEFAULT_OBJECT_POSE, TABLE_II_PLACEMENTS};
use crate::sim::Options;
use crate::strategy::{GiverStrategyKind, Recording, RecordingTime};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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
    /// The hands' sensors (with `controller.period`).
    pub sensing: SensingSpec,
    /// The hands' motors.
    pub actuation: ActuationSpec,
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
    /// The outline as a convex polygon, `[[x, y], ...]` in the body frame (centre of mass at the
    /// origin, strictly inside) [m], counter-clockwise (clockwise is reversed); absent: the box
    /// of `width` × `height`, whose keys are then ignored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertices: Option<Vec<[f64; 2]>>,
    /// Whether I_o is that of a uniform object of mass m_o filling the outline (then
    /// `inertia` is ignored, and the outline's centroid must be the origin); false by default:
    /// I_o is `inertia`.
    pub uniform_inertia: bool,
}

impl ObjectSpec {
    /// The outline: the polygon of `vertices`, or the box; None when `vertices` is invalid.
    pub fn shape(&self) -> Option<crate::model::Polygon> {
        match &self.vertices {
            Some(v) => crate::model::Polygon::new(v).ok(),
            None => Some(crate::model::Polygon::rectangle(self.width, self.height)),
        }
    }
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
    /// Control period T of both hands (absent: continuous control) [s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// Relative errors of the controllers' finger model against the plant's.
    pub model_error: ModelErrorSpec,
}

/// Relative errors of the controllers' model of their fingers: each controller computes its
/// kinematics and gravity torques with link masses (and inertias) × (1 + `link_mass`), link
/// lengths (and centre-of-mass offsets) × (1 + `link_length`) and tip radius × (1 +
/// `tip_radius`) [-].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ModelErrorSpec {
    /// Relative error of the link masses [-].
    pub link_mass: f64,
    /// Relative error of the link lengths [-].
    pub link_length: f64,
    /// Relative error of the tip radius [-].
    pub tip_radius: f64,
}

/// How the joint rates are sensed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RateSpec {
    /// Measured: the true rate plus `sensing.rate_noise`.
    Measured,
    /// The backward difference of the sensed angles through a first-order low-pass of cut-off
    /// `sensing.cutoff`.
    Differentiated,
}

/// The hands' sensors (both hands alike; they need `controller.period`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensingSpec {
    /// Encoder resolution (0: exact angles) [rad].
    pub encoder_resolution: f64,
    /// Standard deviation of the Gaussian angle noise [rad].
    pub angle_noise: f64,
    /// `measured` or `differentiated`.
    pub rate: RateSpec,
    /// Standard deviation of the Gaussian noise of measured rates [rad/s].
    pub rate_noise: f64,
    /// Cut-off frequency of the differentiated rates' low-pass filter [Hz].
    pub cutoff: f64,
    /// Measurement delay, a whole number of control periods [s].
    pub delay: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
}

impl Default for SensingSpec {
    fn default() -> Self {
        SensingSpec {
            encoder_resolution: 0.0,
            angle_noise: 0.0,
            rate: RateSpec::Measured,
            rate_noise: 0.0,
            cutoff: 50.0,
            delay: 0.0,
            seed: 1,
        }
    }
}

/// A torque limit: one for every joint, or one per joint (base outwards) [N·m].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TorqueLimitSpec {
    /// The same limit on every joint [N·m].
    All(f64),
    /// Limits of joints 1, 2, 3 of every finger [N·m].
    PerJoint([f64; 3]),
}

impl TorqueLimitSpec {
    /// The limits of joints 1, 2, 3 [N·m].
    pub fn per_joint(&self) -> [f64; 3] {
        match *self {
            TorqueLimitSpec::All(v) => [v; 3],
            TorqueLimitSpec::PerJoint(v) => v,
        }
    }
}

/// The hands' motors (both hands alike).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ActuationSpec {
    /// Largest |u| of a joint (absent: unlimited) [N·m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<TorqueLimitSpec>,
    /// Time constant of the motors' first-order lag (absent: none; needs `controller.period`)
    /// [s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor_time_constant: Option<f64>,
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
    /// `robot`, `estimating`, `weak`, `delayed`, `slow`, `hesitant`, `noisy`, `recorded`, or
    /// `none`.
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
    /// How the cue is detected: `paper` (Algorithm 2) or `ramp-relative`.
    pub cue: CueSpec,
    /// Window of the `ramp-relative` cue: the rise is compared with the ramp's up to this long
    /// ago [s].
    pub cue_window: f64,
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
    /// The `recorded` receiver's CSV file of `t [s]`, `load [kg]`, `grip_force [N]`, relative
    /// to the scenario file (a preset's names one shipped with it).
    pub recording: Option<String>,
    /// Where the recording's times count from: `from_contact` (t = 0 at
    /// `timeline.receiver_contact`) or `absolute` (simulation time).
    pub recording_time: RecordingTime,
    /// The recording itself, read from `recording` by the loader's caller (the library does
    /// no I/O; see [`load::Loaded::attach_recording`]).
    #[serde(skip)]
    pub recording_data: Option<Arc<Recording>>,
}

/// How the receiver detects the giver's release.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CueSpec {
    /// Algorithm 2: both fingertips rising faster than `receiver.cue_threshold`.
    Paper,
    /// The rise above the fastest rise of the receiver's own ramp up to `receiver.cue_window`
    /// ago.
    RampRelative,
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
    /// A recorded load and grip profile (`receiver.recording`).
    Recorded,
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
    /// Largest step of the Dormand–Prince 5(4) pair; the 8(5,3) pair's is 1.5 times it, the pair
    /// of extended stability's twice it (the coasting fingers' own steps: `max_step` by either
    /// pair) [s].
    pub max_step: f64,
    /// Whether the stepper takes the Dormand–Prince 8(5,3) pair where accuracy bounds its
    /// steps below half of `max_step` (the 5(4) pair elsewhere, and everywhere when false).
    pub high_order: bool,
    /// Whether the stepper takes the seven-stage 5(4) pair of extended stability, with steps up
    /// to twice `max_step`, where `max_step` and not accuracy bounds the Dormand–Prince 5(4)
    /// pair's steps (a grasp held at rest), and for the coasting fingers' own steps; when false,
    /// the Dormand–Prince pairs alone.
    pub extended_stability: bool,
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
    /// Most events (mode changes, impacts, phases) in one run.
    pub max_events: f64,
    /// Most events per second of simulated time, counted over any 0.1 s [1/s].
    pub max_events_per_second: f64,
    /// Most integration steps (accepted and rejected) in one run.
    pub max_steps: f64,
    /// Most recorded instants (trajectory rows) in one run.
    pub max_rows: f64,
    /// Whether fingers at rest under an opened hand, clear of the object, sleep.
    pub sleep: bool,
    /// Whether the fingers of an opened hand clear of the object coast (are integrated apart,
    /// by steps of their own).
    pub coast: bool,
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
            vertices: None,
            uniform_inertia: false,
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
            period: None,
            model_error: ModelErrorSpec::default(),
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
            cue: CueSpec::Paper,
            cue_window: 0.1,
            delay: 0.3,
            slow_factor: 0.5,
            pause_load: 0.04,
            pause_duration: 0.3,
            noise: 0.005,
            noise_interval: 0.05,
            seed: 1,
            placements: [TABLE_II_PLACEMENTS[2], TABLE_II_PLACEMENTS[3]],
            joint_angles: None,
            recording: None,
            recording_time: RecordingTime::FromContact,
            recording_data: None,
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
            high_order: o.high_order,
            extended_stability: o.extended_stability,
            event_tolerance: o.event_tolerance,
            record_interval: 1e-3,
            settle_speed: o.settle_speed,
            drop_distance: o.drop_distance,
            violation_limit: o.violation_limit,
            max_events: o.budgets.max_events,
            max_events_per_second: o.budgets.max_events_per_second,
            max_steps: o.budgets.max_steps,
            max_rows: o.budgets.max_rows,
            sleep: o.sleep,
            coast: o.coast,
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
            sensing: SensingSpec::default(),
            actuation: ActuationSpec::default(),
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
pub(crate) fn placement_text(p: &Placement) -> String {
    format!(
        "{{ {}contact_height = {}, orientation = {}, elbow = \"{}\" }}",
        p.edge.map(|k| format!("edge = {k}, ")).unwrap_or_default(),
        short_number(p.contact_height),
        short_number(p.orientation),
        match p.elbow {
            crate::model::Elbow::Positive => "positive",
            crate::model::Elbow::Negative => "negative",
        }
    )
}

/// Joint angles as a message shows them: `[q1, q2, q3]` in short numbers.
pub(crate) fn angles_text(q: &[f64; 3]) -> String {
    format!(
        "[{}, {}, {}]",
        short_number(q[0]),
        short_number(q[1]),
        short_number(q[2])
    )
}
