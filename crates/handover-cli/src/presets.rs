//! The preset scenarios (the library's, embedded from `scenarios/`).

pub use handover::scenario::presets::{find, names, recording, Preset, PRESETS, RECORDINGS};
