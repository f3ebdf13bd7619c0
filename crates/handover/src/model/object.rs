//! The grasped object: a rigid rectangle with two parallel faces.
//!
//! ```text
//!          y_O ^
//!              |
//!     +--------+--------+   ^
//!     |        |        |   |
//!  -> |        +----> x_O|   | height h_o     left face X = −l/2, inward normal +x_O
//!     |      {O}        | <-|                 right face X = +l/2, inward normal −x_O
//!     +-----------------+   v
//!     <----- width l ---->
//! ```

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Which of the object's two parallel faces a finger touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Face {
    /// The face at X = −l/2 of the object frame (fingers 1 and 3).
    Left,
    /// The face at X = +l/2 of the object frame (fingers 2 and 4).
    Right,
}

impl Face {
    /// Inward normal in the object frame: +x_O on the left face, −x_O on the right.
    pub fn normal_in_object(self) -> Vector2<f64> {
        match self {
            Face::Left => Vector2::new(1.0, 0.0),
            Face::Right => Vector2::new(-1.0, 0.0),
        }
    }

    /// X coordinate of the face in the object frame, ∓ l/2 [m].
    pub fn x_in_object(self, width: f64) -> f64 {
        match self {
            Face::Left => -0.5 * width,
            Face::Right => 0.5 * width,
        }
    }
}

/// Physical parameters of the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectParams {
    /// Width l between the two parallel faces [m].
    pub width: f64,
    /// Height h_o of the faces [m]; a contact point with |Y| > h_o/2 has left the face.
    pub height: f64,
    /// Mass m_o [kg].
    pub mass: f64,
    /// Moment of inertia I_o about the centre of mass, about z [kg·m²].
    pub inertia: f64,
}
