//! The contact law and its guards: when a contact rolls, slides or separates (docs/model.md,
//! "Contact law"). The geometry and the rows D, A are [`crate::dynamics::contact`]'s; this
//! module says what they must satisfy.
//!
//! - [`law`]: every mode condition and every tolerance, once, named;
//! - [`guard`]: the guards located in time, as a named enum with name, direction and value.

pub mod guard;
pub mod law;

pub use guard::{Direction, Guard, GuardInputs, GuardValues};
pub use law::{ContactLaw, ContactReading, ModeReason};
