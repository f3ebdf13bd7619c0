//! # handover
//!
//! Exact planar simulation and control of object hand-overs between two dual-fingered robot
//! hands (Psomopoulou & Doulgeri, "Human-inspired object load transfer in hand-over tasks").
//!
//! ```text
//!    y ^            receiver hand: bases of fingers 3, 4 at (0, h), (d, h); fingers hang down
//!      |                 3 o     o 4
//!      |                   \   /
//!      |               +---[ ]---+    object {O}: two parallel vertical faces, width l
//!      |                   /   \      fingers 1, 3 touch the LEFT face, 2, 4 the RIGHT face
//!      |                 1 o     o 2
//!      |            giver hand: bases of fingers 1, 2 at (0, 0), (d, 0); fingers point up
//!   {P}+------------------------------> x
//! ```
//!
//! Angles turn counter-clockwise about +z (out of the screen); gravity is along −y; SI units
//! throughout. Modules depend in one direction: [`model`] → [`dynamics`] → [`integrate`];
//! [`model`] → [`control`]; everything → [`sim`]. The library does no I/O.
#![warn(missing_docs)]

pub mod analysis;
pub mod closed_loop;
pub mod contact;
pub mod control;
pub mod dynamics;
pub mod integrate;
pub mod model;
pub mod placement;
pub mod scenario;
pub mod sim;
pub mod state;
pub mod strategy;
