//! The static model: fingers, object, gravity and friction (MuJoCo's `mjModel`: never changes
//! during a run). What a scenario file compiles to.

pub mod finger;
pub mod object;

pub use finger::{
    Directions, Elbow, Finger, FingerDynamics, FingerKinematics, IkError, Link, LinkDirections,
    JOINTS,
};
pub use object::{Face, Feature, ObjectParams, Polygon, PolygonError, MAX_VERTICES};

use serde::{Deserialize, Serialize};

/// Number of fingers: 1, 2 (giver) and 3, 4 (receiver), stored at indices 0..4.
pub const FINGERS: usize = 4;
/// Dimension of the generalised coordinates x = [q_1, q_2, q_3, q_4, p_o, θ_o].
pub const DOF: usize = 3 * FINGERS + 3;
/// Index of the object's x coordinate in x.
pub const OBJECT: usize = 3 * FINGERS;

/// Standard gravity g [m/s²].
pub const STANDARD_GRAVITY: f64 = 9.81;

/// The tangential contact law (docs/model.md, "Contact modes").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Friction {
    /// The paper's assumption: the rolling constraint never breaks; contacts can still separate.
    Ideal,
    /// Coulomb friction with one coefficient μ for sticking and sliding (static = kinetic).
    Coulomb {
        /// Friction coefficient μ [-].
        mu: f64,
    },
}

impl Friction {
    /// The friction coefficient, infinite for [`Friction::Ideal`].
    pub fn mu(self) -> f64 {
        match self {
            Friction::Ideal => f64::INFINITY,
            Friction::Coulomb { mu } => mu,
        }
    }
}

/// Which hand a finger belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hand {
    /// The giver: fingers 1 and 2 (indices 0, 1), bases at y = 0, pointing up.
    Giver,
    /// The receiver: fingers 3 and 4 (indices 2, 3), bases at y = h, hanging down.
    Receiver,
}

impl Hand {
    /// Finger indices (a, b) of the hand; a touches the left face, b the right.
    pub fn fingers(self) -> [usize; 2] {
        match self {
            Hand::Giver => [0, 1],
            Hand::Receiver => [2, 3],
        }
    }

    /// Both hands, in the order of the simulation's arrays (giver 0, receiver 1).
    pub const ALL: [Hand; 2] = [Hand::Giver, Hand::Receiver];

    /// Its index in the simulation's per-hand arrays: 0 for the giver, 1 for the receiver.
    pub fn index(self) -> usize {
        match self {
            Hand::Giver => 0,
            Hand::Receiver => 1,
        }
    }

    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Hand::Giver => "giver",
            Hand::Receiver => "receiver",
        }
    }
}

/// The face finger `i` touches: fingers 1, 3 the left face, 2, 4 the right.
pub fn face_of(finger: usize) -> Face {
    if finger % 2 == 0 {
        Face::Left
    } else {
        Face::Right
    }
}

/// The edge finger `i` touches unless its placement names one: the edge facing it, whose outward
/// normal is nearest −x_O for fingers 1 and 3 and +x_O for fingers 2 and 4 (the box's left and
/// right faces, edges 2 and 0).
pub fn default_edge(object: &ObjectParams, finger: usize) -> usize {
    let out = -face_of(finger).normal_in_object();
    object.shape.edge_facing(out)
}

/// The hand finger `i` belongs to.
pub fn hand_of(finger: usize) -> Hand {
    if finger < 2 {
        Hand::Giver
    } else {
        Hand::Receiver
    }
}

/// The whole static model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// The four fingers, indices 0..4 for the paper's fingers 1..4.
    pub fingers: [Finger; FINGERS],
    /// The object.
    pub object: ObjectParams,
    /// Gravitational acceleration g along −y [m/s²] (0 switches gravity off).
    pub gravity: f64,
    /// The tangential contact law.
    pub friction: Friction,
}

impl Model {
    /// The paper's model (IROS 2015, docs/model.md, "Defaults"): identical fingers, the giver's bases at (0, 0)
    /// and (d, 0), the receiver's at (0, h) and (d, h), the 0.08 kg object, ideal friction.
    pub fn paper() -> Self {
        let links = paper_links();
        let radius = 0.01;
        let (d, h) = (0.02, 0.14);
        let base = [
            nalgebra::Vector2::new(0.0, 0.0),
            nalgebra::Vector2::new(d, 0.0),
            nalgebra::Vector2::new(0.0, h),
            nalgebra::Vector2::new(d, h),
        ];
        Model {
            fingers: base.map(|b| Finger {
                base: b,
                links,
                tip_radius: radius,
            }),
            object: ObjectParams::rectangle(0.02, 0.036, 0.08, 4e-4),
            gravity: STANDARD_GRAVITY,
            friction: Friction::Ideal,
        }
    }
}

/// The paper's links: masses 0.045, 0.03, 0.015 kg; lengths 0.04, 0.03, 0.02 m; inertias 6e-6,
/// 4e-6, 2e-6 kg·m²; centres of mass mid-link.
pub fn paper_links() -> [Link; JOINTS] {
    let lengths = [0.04, 0.03, 0.02];
    let masses = [0.045, 0.03, 0.015];
    let inertias = [6e-6, 4e-6, 2e-6];
    std::array::from_fn(|j| Link {
        length: lengths[j],
        mass: masses[j],
        com_offset: 0.5 * lengths[j],
        inertia: inertias[j],
    })
}
