//! Hand-over strategies as explicit state machines (docs/model.md, "Strategies"): the giver's (the paper's
//! receiver-initiated Algorithm 1, and the giver-initiated baseline of its reference [5]) and the
//! receiver's behaviours (the robotic Algorithm 2, MED 2014's estimating receiver, the
//! insufficiently responsive one, and human-like variants).
//!
//! A strategy acts only through its hand's controller set points (grip law, load law, opening)
//! and switches phase on time or on what its hand senses (its mass estimate, its fingertip
//! velocities from its own kinematics). Each phase change is reported to the simulation, which
//! logs it.

//!
//! - [`giver`]: the giver's strategies and phases;
//! - [`receiver`]: the receiver's behaviours and phases;
//! - [`policy`]: the [`HandStrategy`] interface below, and sampled policies of one's own
//!   ([`ControlPolicy`]) driven through it at the control instants they choose;
//! - [`cue`]: the receiver's haptic cues (Algorithm 2's, and one relative to its own ramp);
//! - [`recording`]: a recorded receiver's load and grip profile, read from CSV;
//! - [`rng`]: the seeded generator of the noisy profiles (and of the CLI's random sweeps).
//!
//! Both machines offer the simulation the same four entry points, the trait
//! [`HandStrategy`] that a pluggable hand policy implements: `next_time_event(t)` (when it next acts on its own),
//! `on_time` (what it does then), `guard` (its state guard from its hand's control output) and
//! `on_guard` (what it does when the guard fires); each acts only on its hand's
//! [`GraspController`](crate::control::GraspController) set points and reports a
//! [`PhaseChange`].

pub mod cue;
pub mod giver;
pub mod policy;
pub mod receiver;
pub mod recording;
pub mod rng;

pub use giver::{Giver, GiverParams, GiverPhase, GiverStrategyKind};
pub use policy::{
    Command, ControlPolicy, EstimatorCommand, GripCommand, HandStrategy, LoadCommand, Observation,
    PolicyDriver, PolicyError,
};
pub use receiver::{HapticCue, Receiver, ReceiverBehaviour, ReceiverParams, ReceiverPhase};
pub use recording::{Recording, RecordingError, RecordingRow, RecordingTime};
pub use rng::SplitMix64;

/// A phase change, reported to the simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhaseChange {
    /// The giver entered a phase.
    Giver(GiverPhase),
    /// The receiver entered a phase.
    Receiver(ReceiverPhase),
}
