//! The contact law (docs/model.md, "Contact law"): the conditions under which each mode is
//! valid, the switches the repair makes, the consistency test of the search over mode
//! combinations, and every tolerance they use.
//!
//! | mode | valid while | leaves when (guard) |
//! |---|---|---|
//! | rolling | f ≥ 0, \|λ\| ≤ μ f | f < 0 (tension), μ f − \|λ\| < 0 (cone) |
//! | sliding ± | f ≥ 0, slip along ±t | f < 0, ±v < 0 once armed (slip stop) |
//! | separated | clearance ≥ 0 | clearance < 0: an impact on the nearest edge or vertex |
//!
//! A touching contact is on one feature of the object (an edge or a vertex); its margin there
//! going negative moves it onto the next feature in the same mode (`Guard::Feature`,
//! [`crate::dynamics::contact::feature_margin`]).

use crate::dynamics::{ContactFrame, Evaluation};
use crate::model::{Friction, Model, OBJECT};
use crate::state::{ContactMode, SlipDirection};

/// Forces this close below zero after a resolution count as zero: the consistency search's
/// tolerance on normal forces and on the friction cone [N].
pub const FORCE_TOLERANCE: f64 = 1e-9;
/// A normal impulse this far below zero counts as zero in an impact's complementarity test
/// (round-off of the impulse solve) [N·s].
pub const IMPULSE_TOLERANCE: f64 = 1e-15;
/// The consistency search's tolerance on slip and approach speeds [m/s].
pub const SPEED_TOLERANCE: f64 = 1e-9;
/// The consistency search's tolerance on slip and approach accelerations [m/s²].
pub const ACCELERATION_TOLERANCE: f64 = 1e-9;
/// A separated contact within this of its face counts as at zero gap for the search [m].
pub const GAP_TOLERANCE: f64 = 1e-9;
/// Slip speed a sliding contact must exceed before its slip counts as begun (arms its slip-stop
/// guard) [m/s].
pub const SLIP_SLACK: f64 = 1e-10;
/// Slip acceleration against its direction that makes a fresh slip inconsistent [m/s²].
pub const SLIP_ACCEL_SLACK: f64 = 1e-9;
/// Penetration a separated contact may reach before its impact event fires [m].
pub const GAP_SLACK: f64 = 1e-12;
/// A separated fingertip deeper than this behind its face's plane is inside the object's
/// outline (it came back over the face from beyond its end) and cannot strike the face [m].
pub const INSIDE: f64 = 1e-6;

/// Why a contact changed mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeReason {
    /// The normal force would have become negative.
    Tension,
    /// The tangential force reached the friction cone.
    ConeExceeded,
    /// The slip velocity crossed zero with the cone satisfied.
    SlipStopped,
    /// The contact point left the face (the box's faces before its corners were contacts; no
    /// longer produced: a contact passing the end of an edge goes onto the vertex).
    OffFace,
    /// The fingertip struck the face.
    Impact,
    /// Placed in contact.
    Placed,
    /// Chosen by the search over mode combinations when one-at-a-time repair cycled.
    Search,
}

impl ModeReason {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            ModeReason::Tension => "tension",
            ModeReason::ConeExceeded => "cone-exceeded",
            ModeReason::SlipStopped => "slip-stopped",
            ModeReason::OffFace => "off-face",
            ModeReason::Impact => "impact",
            ModeReason::Placed => "placed",
            ModeReason::Search => "search",
        }
    }
}

/// What the law reads of one contact: its frame (gap, height Y, velocities, rows), its forces
/// and the accelerations of its rows.
#[derive(Debug, Clone, Copy)]
pub struct ContactReading<'a> {
    /// The contact frame.
    pub frame: &'a ContactFrame,
    /// Normal force f_i [N].
    pub normal_force: f64,
    /// Tangential force λ_i [N].
    pub tangential_force: f64,
    /// Slip acceleration A_i ẍ + Ȧ_i ẋ [m/s²].
    pub slip_acceleration: f64,
    /// Approach acceleration D_i ẍ + Ḋ_i ẋ [m/s²].
    pub approach_acceleration: f64,
}

impl<'a> ContactReading<'a> {
    /// Contact `i` as the evaluation `e` found it.
    pub fn of(e: &'a Evaluation, i: usize) -> Self {
        let c = &e.contacts[i];
        let a = &e.acceleration;
        let finger = a.fixed_rows::<3>(3 * i).into_owned();
        let object = a.fixed_rows::<3>(OBJECT).into_owned();
        ContactReading {
            frame: c,
            normal_force: e.normal_force[i],
            tangential_force: e.tangential_force[i],
            slip_acceleration: c.tangent_row.dot(&finger, &object) + c.tangent_bias,
            approach_acceleration: c.normal_row.dot(&finger, &object) + c.normal_bias,
        }
    }

    /// Contact height Y_i on the face [m].
    pub fn height(&self) -> f64 {
        self.frame.point_in_object.y
    }
}

/// The contact law of a model: its friction coefficient and the extent of the box's faces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// Friction coefficient μ (infinite under ideal friction) [-].
    pub mu: f64,
    /// Whether friction is Coulomb's (contacts may slide).
    pub coulomb: bool,
    /// Half the height of the faces h_o/2 [m].
    pub half_height: f64,
}

impl ContactLaw {
    /// The law of `model`.
    pub fn of(model: &Model) -> Self {
        ContactLaw {
            mu: model.friction.mu(),
            coulomb: matches!(model.friction, Friction::Coulomb { .. }),
            half_height: 0.5 * model.object.height,
        }
    }

    /// The modes a contact may take: rolling and separated, and sliding either way under
    /// Coulomb friction. Rolling first (the search's default for a contact it may not change).
    pub fn modes(&self) -> &'static [ContactMode] {
        if self.coulomb {
            &[
                ContactMode::Rolling,
                ContactMode::Sliding(SlipDirection::Positive),
                ContactMode::Sliding(SlipDirection::Negative),
                ContactMode::Separated,
            ]
        } else {
            &[ContactMode::Rolling, ContactMode::Separated]
        }
    }

    /// Tension guard: the normal force f_i, negative when the contact would pull [N].
    pub fn tension_margin(&self, normal_force: f64) -> f64 {
        normal_force
    }

    /// Cone guard: μ f_i − |λ_i|, negative outside the friction cone (None under ideal friction,
    /// whose rolling constraint never breaks) [N].
    pub fn cone_margin(&self, normal_force: f64, tangential_force: f64) -> Option<f64> {
        self.mu
            .is_finite()
            .then(|| self.mu * normal_force - tangential_force.abs())
    }

    /// h_o/2 − |Y_i| for the contact height Y_i on a face of the box, negative once the contact
    /// point has passed the face's end: there the feature guard's margin on the face
    /// ([`crate::dynamics::contact::feature_margin`]), which moves the contact onto the corner [m].
    pub fn face_margin(&self, height: f64) -> f64 {
        self.half_height - height.abs()
    }

    /// Slip-stop guard of a contact sliding in `dir` with slip velocity `slip`: the slip speed
    /// along its direction, which crosses zero when the slip stops [m/s].
    pub fn slip_margin(&self, slip: f64, dir: SlipDirection) -> f64 {
        dir.sign() * slip
    }

    /// Whether a contact sliding in `dir` with slip velocity `slip` has slipped measurably (its
    /// slip-stop guard is armed from then on).
    pub fn slip_begun(&self, slip: f64, dir: SlipDirection) -> bool {
        self.slip_margin(slip, dir) > SLIP_SLACK
    }

    /// Clearance guard of a separated tip: its clearance from the object's outline plus
    /// [`GAP_SLACK`]; `clearance` is [`crate::dynamics::contact::clearance`] [m].
    pub fn clearance_margin(&self, clearance: f64) -> f64 {
        clearance + GAP_SLACK
    }

    /// Whether a separated tip's clearance is an overlap worth reporting (off the face).
    pub fn overlaps(&self, clearance: f64) -> bool {
        clearance < -GAP_SLACK
    }

    /// The repair rule: the mode a contact must switch to, and why, or None when `mode` is
    /// valid. `armed`: its slip has begun; `locked`: the finger is out of the dynamics.
    pub fn violation(
        &self,
        mode: ContactMode,
        armed: bool,
        locked: bool,
        c: &ContactReading,
    ) -> Option<(ContactMode, ModeReason)> {
        let f = c.normal_force;
        let lambda = c.tangential_force;
        match mode {
            ContactMode::Rolling | ContactMode::Sliding(_) if f < 0.0 => {
                Some((ContactMode::Separated, ModeReason::Tension))
            }
            ContactMode::Rolling if self.coulomb && lambda.abs() > self.mu * f => Some((
                ContactMode::Sliding(SlipDirection::of(lambda)),
                ModeReason::ConeExceeded,
            )),
            ContactMode::Sliding(dir) => {
                let v = self.slip_margin(c.frame.slip_velocity, dir);
                // Slip stopped (its velocity crossed zero), or a slip that has just begun
                // accelerates against its direction: try rolling; the next pass turns it into
                // sliding the other way if the cone fails.
                let stopped = armed && v < 0.0;
                let wrong_way = !armed
                    && (v < -SLIP_SLACK
                        || (v.abs() <= SLIP_SLACK
                            && dir.sign() * c.slip_acceleration < -SLIP_ACCEL_SLACK));
                (stopped || wrong_way).then_some((ContactMode::Rolling, ModeReason::SlipStopped))
            }
            ContactMode::Separated
                if !locked
                    && c.frame.gap < -GAP_SLACK
                    && c.frame.gap >= -INSIDE
                    && c.frame.approach_velocity > 0.0 =>
            {
                Some((ContactMode::Rolling, ModeReason::Impact))
            }
            _ => None,
        }
    }

    /// Whether `mode` is consistent for the contact, within the search's tolerances:
    /// compressive normal force, rolling forces inside the cone and no slip, slip along its
    /// direction (or accelerating along it from rest), and no separated contact at zero gap
    /// being driven into its face.
    pub fn consistent(&self, mode: ContactMode, c: &ContactReading) -> bool {
        let f = c.normal_force;
        let fr = c.frame;
        match mode {
            ContactMode::Rolling => {
                !(f < -FORCE_TOLERANCE
                    || c.tangential_force.abs() > self.mu * f.max(0.0) + FORCE_TOLERANCE
                    || fr.slip_velocity.abs() > SPEED_TOLERANCE)
            }
            ContactMode::Sliding(dir) => {
                let v = self.slip_margin(c.frame.slip_velocity, dir);
                !(f < -FORCE_TOLERANCE
                    || v < -SPEED_TOLERANCE
                    || (v.abs() <= SPEED_TOLERANCE
                        && dir.sign() * c.slip_acceleration < -ACCELERATION_TOLERANCE))
            }
            ContactMode::Separated => {
                !(fr.gap.abs() <= GAP_TOLERANCE
                    && fr.approach_velocity >= -SPEED_TOLERANCE
                    && c.approach_acceleration > ACCELERATION_TOLERANCE)
            }
        }
    }

    /// Whether the search over mode combinations may change this contact: an unlocked finger
    /// that touches or is at zero gap.
    pub fn searchable(&self, mode: ContactMode, locked: bool, frame: &ContactFrame) -> bool {
        !locked && (mode.touching() || frame.gap.abs() <= GAP_TOLERANCE)
    }
}
