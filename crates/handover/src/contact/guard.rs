//! The guards: scalar functions of the state whose zero crossings are the state events of a
//! run, one variant per guard, each with its name, the direction of the crossing that matters
//! and its value (Drake's witness functions, `examples/rod2d`).
//!
//! Every guard fires when its value goes from ≥ 0 to < 0. An inactive guard (a condition that
//! does not apply in the contact's mode, or a strategy phase without a guard) has the value +∞.

use super::law::{ContactLaw, FORCE_TOLERANCE, SPEED_TOLERANCE};
use crate::closed_loop::ClosedLoop;
use crate::dynamics::contact::{clearance, feature_margin};
use crate::model::{Model, FINGERS};
use crate::state::{ContactMode, State};
use crate::strategy::HandStrategy;

/// One guard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guard {
    /// Normal force f_i of a touching contact (tension: it would pull).
    Tension(usize),
    /// μ f_i − |λ_i| of a rolling contact under Coulomb friction (the cone is reached).
    Cone(usize),
    /// Slip speed along the slip direction of a sliding contact whose slip has begun.
    SlipStop(usize),
    /// The margin of a touching contact on its feature (an edge's end reached: onto the vertex;
    /// a vertex's adjacent edge reached: onto that edge), [`feature_margin`].
    Feature(usize),
    /// Clearance of a separated, unlocked fingertip from the object's outline, its distance to
    /// the nearest edge or vertex (an impact there).
    Clearance(usize),
    /// The giver's strategy guard (Algorithm 1: m̂ while following).
    Giver,
    /// The receiver's strategy guard (Algorithm 2: the haptic cue).
    Receiver,
    /// Clearance of a sleeping fingertip from the object's outline less [`WAKE_CLEARANCE`]: the
    /// object has come near enough for the finger to wake.
    Wake(usize),
}

/// A sleeping finger wakes when its tip comes this close to the object's outline [m].
pub const WAKE_CLEARANCE: f64 = 0.004;

/// The direction of a zero crossing that fires a guard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From ≥ 0 to < 0.
    PositiveToNegative,
}

/// Number of guards: five per contact, one per strategy, then one wake guard per finger.
pub const GUARDS: usize = 6 * FINGERS + 2;
const INACTIVE: f64 = f64::INFINITY;

impl Guard {
    /// Every guard, in slot order: per finger tension, cone, slip stop, feature, clearance;
    /// then the giver's and the receiver's; then each finger's wake guard.
    pub fn all() -> impl Iterator<Item = Guard> {
        (0..GUARDS).map(Guard::from_slot)
    }

    /// The guard in slot `k` of [`GuardValues`].
    pub fn from_slot(k: usize) -> Guard {
        if k >= 5 * FINGERS + 2 {
            return Guard::Wake(k - 5 * FINGERS - 2);
        }
        match (k / 5, k % 5) {
            (FINGERS, 0) => Guard::Giver,
            (FINGERS, _) => Guard::Receiver,
            (i, 0) => Guard::Tension(i),
            (i, 1) => Guard::Cone(i),
            (i, 2) => Guard::SlipStop(i),
            (i, 3) => Guard::Feature(i),
            (i, _) => Guard::Clearance(i),
        }
    }

    /// Its slot in [`GuardValues`].
    pub fn slot(self) -> usize {
        match self {
            Guard::Tension(i) => 5 * i,
            Guard::Cone(i) => 5 * i + 1,
            Guard::SlipStop(i) => 5 * i + 2,
            Guard::Feature(i) => 5 * i + 3,
            Guard::Clearance(i) => 5 * i + 4,
            Guard::Giver => 5 * FINGERS,
            Guard::Receiver => 5 * FINGERS + 1,
            Guard::Wake(i) => 5 * FINGERS + 2 + i,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Guard::Tension(_) => "tension",
            Guard::Cone(_) => "cone",
            Guard::SlipStop(_) => "slip-stop",
            Guard::Feature(_) => "feature",
            Guard::Clearance(_) => "clearance",
            Guard::Giver => "giver",
            Guard::Receiver => "receiver",
            Guard::Wake(_) => "wake",
        }
    }

    /// The finger a contact guard belongs to.
    pub fn finger(self) -> Option<usize> {
        match self {
            Guard::Tension(i)
            | Guard::Cone(i)
            | Guard::SlipStop(i)
            | Guard::Feature(i)
            | Guard::Clearance(i)
            | Guard::Wake(i) => Some(i),
            Guard::Giver | Guard::Receiver => None,
        }
    }

    /// The crossing that fires it.
    pub fn direction(self) -> Direction {
        Direction::PositiveToNegative
    }

    /// How far below zero a value the mode resolution accepted may lie and still count as zero
    /// (a force or slip guard accepted at, say, f = −1e-12 N restarts at zero, so that its next
    /// step still sees it cross); 0 for the guards that are not resolved that way.
    pub fn resolution_slack(self) -> f64 {
        match self {
            Guard::Tension(_) | Guard::Cone(_) => FORCE_TOLERANCE,
            Guard::SlipStop(_) => SPEED_TOLERANCE,
            _ => 0.0,
        }
    }

    /// Its value at a state (+∞ when inactive), as [`GuardValues::at`] gives it.
    pub fn value(self, at: &GuardInputs) -> f64 {
        GuardValues::at(at).get(self)
    }
}

/// What the guards read: the law, the model, a state and its closed loop, the strategies and
/// which slips have begun.
#[derive(Debug, Clone, Copy)]
pub struct GuardInputs<'a> {
    /// The contact law.
    pub law: &'a ContactLaw,
    /// The model.
    pub model: &'a Model,
    /// The state.
    pub state: &'a State,
    /// The closed loop evaluated at the state.
    pub closed_loop: &'a ClosedLoop,
    /// The giver's strategy.
    pub giver: &'a dyn HandStrategy,
    /// The receiver's strategy, if there is a receiver.
    pub receiver: Option<&'a dyn HandStrategy>,
    /// Per contact: whether its slip has begun.
    pub slip_armed: &'a [bool; FINGERS],
    /// Per finger: whether it sleeps (see [`crate::sim::RunState::sleeping`]).
    pub sleeping: &'a [bool; FINGERS],
}

/// The values of every guard at one state, by slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardValues(pub [f64; GUARDS]);

impl GuardValues {
    /// Every guard evaluated at a state, contact by contact: each touching contact's tension
    /// and feature margin, a rolling one's cone margin (under Coulomb friction), a sliding one's
    /// slip stop once its slip has begun, a separated and unlocked one's clearance, a sleeping
    /// finger's wake clearance, and the strategies' guards; +∞ for the rest.
    pub fn at(inputs: &GuardInputs) -> Self {
        let (law, state, e) = (inputs.law, inputs.state, &inputs.closed_loop.evaluation);
        let mut g = [INACTIVE; GUARDS];
        for i in 0..FINGERS {
            let contact = &e.contacts[i];
            match state.modes[i] {
                // A separated, unlocked fingertip's clearance is its distance to the nearest
                // edge or vertex (the feature its frame is taken at): a crossing is an impact
                // there. (The frame of a separated, unlocked contact is at its nearest feature:
                // its gap is the clearance.)
                ContactMode::Separated => {
                    if !state.locked[i] {
                        g[Guard::Clearance(i).slot()] = law.clearance_margin(contact.gap);
                    }
                }
                mode => {
                    g[Guard::Tension(i).slot()] = law.tension_margin(e.normal_force[i]);
                    g[Guard::Feature(i).slot()] = feature_margin(
                        &inputs.model.object.shape,
                        state.features[i],
                        &contact.tip_in_object,
                    );
                    match mode {
                        ContactMode::Rolling => {
                            if let Some(m) =
                                law.cone_margin(e.normal_force[i], e.tangential_force[i])
                            {
                                g[Guard::Cone(i).slot()] = m;
                            }
                        }
                        ContactMode::Sliding(dir) if inputs.slip_armed[i] => {
                            g[Guard::SlipStop(i).slot()] =
                                law.slip_margin(contact.slip_velocity, dir);
                        }
                        _ => {}
                    }
                }
            }
            if inputs.sleeping[i] {
                g[Guard::Wake(i).slot()] = clearance(inputs.model, i, contact) - WAKE_CLEARANCE;
            }
        }
        let control = &inputs.closed_loop.control;
        g[Guard::Giver.slot()] = inputs.giver.guard(&control[0]).unwrap_or(INACTIVE);
        g[Guard::Receiver.slot()] = inputs
            .receiver
            .and_then(|r| r.guard(&control[1]))
            .unwrap_or(INACTIVE);
        GuardValues(g)
    }

    /// The value of `guard`.
    pub fn get(&self, guard: Guard) -> f64 {
        self.0[guard.slot()]
    }

    /// Whether some guard that fires from ≥ 0 here has fired by `later`.
    pub fn crossed_by(&self, later: &GuardValues) -> bool {
        (0..GUARDS).any(|k| self.0[k] >= 0.0 && later.0[k] < 0.0)
    }

    /// The first guard (in slot order) that was ≥ 0 here and is < 0 in `later`.
    pub fn first_crossed(&self, later: &GuardValues) -> Option<Guard> {
        (0..GUARDS)
            .find(|&k| self.0[k] >= 0.0 && later.0[k] < 0.0)
            .map(Guard::from_slot)
    }

    /// Sets to zero each value within its guard's resolution slack below zero.
    pub fn accept_resolved(&mut self) {
        for (k, g) in self.0.iter_mut().enumerate() {
            let slack = Guard::from_slot(k).resolution_slack();
            if *g < 0.0 && *g > -slack {
                *g = 0.0;
            }
        }
    }
}
