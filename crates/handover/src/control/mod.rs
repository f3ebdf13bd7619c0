//! Hand controllers: the grasp controller of paper eqs. (6)–(8).

pub mod grasp;
pub mod sampled;

pub use grasp::{
    ControlOutput, GraspController, GraspGains, GripLaw, HandMeasurement, HandMode, LoadLaw,
    OpeningGains, Profile, MAX_KNOTS,
};
pub use sampled::{Actuation, ControlClock, Held, RateSensing, Sampler, Sensing};
