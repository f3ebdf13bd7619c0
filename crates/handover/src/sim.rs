//! The simulation loop: plant, controllers and strategies, driven by an adaptive Dormand–Prince
//! integrator with event location and projection onto the constraints.
//!
//! One step, in order (pinned by the tests):
//!
//! 1. **Time events** that fall at the current instant are applied (the receiver's contact at
//!    t_0, the start of the transfer, the end of a ramp), each logged.
//! 2. **Controllers** read their hands' measurements (joint angles and rates, time) inside every
//!    evaluation of the vector field; set points change only at events.
//! 3. **Continuous step**: one Dormand–Prince 5(4) step, clipped to the next time event. If it
//!    fails the tolerance it is retried with a smaller size.
//! 4. **State events**: every guard (normal force, friction cone, slip velocity, contact on the
//!    face, gap of a separated contact, the strategies' guards) is checked at the step's end; if
//!    one changed sign, its first zero is located on the dense output (to
//!    [`Options::event_tolerance`]), the step is redone to end just past it, and the new contact
//!    modes and phases are resolved there (impacts included).
//! 5. **Projection** of positions and velocities onto the active constraints.
//! 6. **Observers** receive the recorded instants of the step (dense output) and the events.

use crate::control::{ControlOutput, GraspController, HandMode};
use crate::dynamics::{self, DynamicsError, Evaluation};
use crate::integrate::{dopri5_step, step_factor, Step, Tolerance};
use crate::model::{Friction, Model, DOF, FINGERS, OBJECT};
use crate::placement::{place_finger, Placement};
use crate::state::{ContactMode, SlipDirection, State};
use crate::strategy::{Giver, GiverPhase, PhaseChange, Receiver, ReceiverPhase};
use nalgebra::{SVector, Vector3};

/// Dimension of the integrated vector: x, ẋ and three energy quadratures.
pub const N: usize = 2 * DOF + 3;
const WORK: usize = 2 * DOF;
const FRICTION: usize = 2 * DOF + 1;
const DAMPING: usize = 2 * DOF + 2;

/// The integrated vector y = [x, ẋ, ∫u·q̇ dt, ∫friction power dt, ∫W dt].
pub type Vector = SVector<f64, N>;

/// Numerical and termination options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Relative tolerance of the integrator [-].
    pub relative_tolerance: f64,
    /// Absolute tolerance on positions [rad, m].
    pub position_tolerance: f64,
    /// Absolute tolerance on velocities [rad/s, m/s].
    pub velocity_tolerance: f64,
    /// Largest step [s].
    pub max_step: f64,
    /// Width of the bracket within which events are located [s].
    pub event_tolerance: f64,
    /// End of the simulation [s].
    pub end_time: f64,
    /// Recording interval for observers' samples [s] (None: no samples).
    pub record_interval: Option<f64>,
    /// Speed below which the object and every joint count as at rest [m/s, rad/s].
    pub settle_speed: f64,
    /// The object counts as dropped when no contact holds it and it is this far below the
    /// lowest fingertip centre [m].
    pub drop_distance: f64,
    /// A position-level constraint violation beyond this stops the run as diverged [m].
    pub violation_limit: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            relative_tolerance: 1e-8,
            position_tolerance: 1e-10,
            velocity_tolerance: 1e-8,
            max_step: 0.0125,
            event_tolerance: 1e-10,
            end_time: 12.0,
            record_interval: Some(1e-3),
            settle_speed: 1e-3,
            drop_distance: 0.03,
            violation_limit: 1e-6,
        }
    }
}

/// Why a contact changed mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeReason {
    /// The normal force would have become negative.
    Tension,
    /// The tangential force reached the friction cone.
    ConeExceeded,
    /// The slip velocity crossed zero with the cone satisfied.
    SlipStopped,
    /// The contact point left the face.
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

/// What happened at an event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// A strategy entered a phase.
    Phase(PhaseChange),
    /// A contact changed mode.
    Contact {
        /// Finger index (0..4; the paper's finger is one more).
        finger: usize,
        /// Mode before.
        from: ContactMode,
        /// Mode after.
        to: ContactMode,
        /// Why.
        reason: ModeReason,
    },
    /// An inelastic impact: the normal impulse on a contact [N·s].
    Impact {
        /// Finger index.
        finger: usize,
        /// Normal impulse [N·s].
        normal_impulse: f64,
        /// Tangential impulse [N·s].
        tangential_impulse: f64,
    },
    /// A separated fingertip overlaps the object away from the face it touches (an end or a
    /// corner, where contact is not modelled): reported, not resolved.
    Overlap {
        /// Finger index.
        finger: usize,
    },
    /// The object left the hands.
    Dropped,
}

/// An event with its time and the contact forces at that instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Time [s].
    pub time: f64,
    /// What happened.
    pub kind: EventKind,
    /// Normal forces f_i right after the event [N].
    pub normal_force: [f64; FINGERS],
    /// Tangential forces λ_i right after the event [N].
    pub tangential_force: [f64; FINGERS],
}

/// One recorded instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// The static model.
    pub model: &'a Model,
    /// The plant state.
    pub state: &'a State,
    /// The dynamics evaluated there (forces, contacts, kinematics).
    pub evaluation: &'a Evaluation,
    /// The two hands' controller outputs (giver, receiver).
    pub control: &'a [ControlOutput; 2],
    /// The controllers.
    pub hands: &'a [GraspController; 2],
    /// ∫ Σ u_i·q̇_i dt: work done by the joint torques [J].
    pub actuator_work: f64,
    /// ∫ friction power dt: energy dissipated by sliding [J].
    pub friction_loss: f64,
    /// ∫ W dt with W = Σ k_v ‖q̇_i‖² (eq. 25) [J].
    pub damping_loss: f64,
}

/// Receives recorded instants and events.
pub trait Observer {
    /// A recorded instant.
    fn sample(&mut self, sample: &Sample);
    /// An event.
    fn event(&mut self, _event: &Event) {}
}

/// An observer that records nothing.
pub struct NoObserver;

impl Observer for NoObserver {
    fn sample(&mut self, _sample: &Sample) {}
}

/// A failure that stops the simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The constrained solve failed.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A quantity became non-finite or left its bound.
    #[error("the simulation diverged at t = {time:.6} s: {quantity} = {value:e}")]
    Diverged {
        /// Time [s].
        time: f64,
        /// Which quantity.
        quantity: String,
        /// Its value.
        value: f64,
    },
    /// The receiver's fingers cannot be placed on the object as it is at t_0.
    #[error("at t = {time:.6} s: {message}")]
    Placement {
        /// Time [s].
        time: f64,
        /// What is wrong.
        message: String,
    },
    /// No consistent set of contact modes exists.
    #[error("no consistent set of contact modes at t = {time:.9} s")]
    InconsistentModes {
        /// Time [s].
        time: f64,
    },
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// The end time was reached.
    EndTime,
    /// The object left the hands.
    Dropped,
    /// A failure stopped it.
    Failed(SimError),
}

/// Counters of the integration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Evaluations of the dynamics.
    pub evaluations: u64,
    /// Events applied.
    pub events: u64,
    /// Largest position-level constraint violation found before each projection [m].
    pub max_constraint_violation: f64,
    /// Largest |atan(λ_i / f_i)| of each touching contact at the ends of the accepted steps [rad].
    pub max_force_angle: [f64; FINGERS],
    /// Deepest overlap of a separated fingertip with the object away from its face (an end or
    /// a corner, not modelled as contacts), at the ends of the accepted steps [m].
    pub max_unmodelled_overlap: f64,
}

/// What a run produced besides the observers' records.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// How it ended.
    pub termination: Termination,
    /// Final time [s].
    pub end_time: f64,
    /// Integration counters.
    pub stats: Stats,
    /// Every event, in order.
    pub events: Vec<Event>,
    /// The last instant at which a speed was at or above the settle threshold [s] (None: never).
    pub last_motion: Option<f64>,
}

/// The receiver's part of a scenario: its state machine, placements and contact time t_0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceiverSetup {
    /// The receiver's strategy.
    pub strategy: Receiver,
    /// Placements of fingers 3 and 4 on the object at t_0.
    pub placements: [Placement; 2],
    /// Explicit joint angles of fingers 3 and 4 at t_0 instead of the placements [rad].
    pub joint_angles: Option<[Vector3<f64>; 2]>,
    /// Contact time t_0 [s].
    pub contact_time: f64,
}

/// A simulation: the model, the state, the two hands and their strategies.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The static model.
    pub model: Model,
    /// The plant state.
    pub state: State,
    /// Controllers of the giver (fingers 1, 2) and the receiver (fingers 3, 4).
    pub hands: [GraspController; 2],
    /// The giver's strategy.
    pub giver: Giver,
    /// The receiver, if there is one.
    pub receiver: Option<ReceiverSetup>,
    /// Options.
    pub options: Options,
    quadrature: [f64; 3],
    stats: Stats,
    events: Vec<Event>,
    last_motion: Option<f64>,
    started: bool,
    /// Events already given their forces and passed to the observer.
    published: usize,
    /// Per finger: whether its current overlap with the object (off its face) was reported.
    overlap_reported: [bool; FINGERS],
    /// The next instant to record, kept across run segments.
    next_record: Option<f64>,
    /// The evaluation workspace of the integrator's stages (kept across steps: a locked
    /// finger's kinematics are computed once).
    workspace: Snapshot,
    /// Per contact: whether a sliding contact has slipped measurably since it began to slide
    /// (only then does its slip velocity's zero crossing mean that slip stopped).
    slip_armed: [bool; FINGERS],
}

/// Everything one evaluation of the closed loop derives.
#[derive(Debug, Clone, Copy)]
struct Snapshot {
    evaluation: Evaluation,
    control: [ControlOutput; 2],
    torques: [Vector3<f64>; FINGERS],
    damping_power: f64,
    /// Per hand: whether its finger models and gravity are the plant's (found once: neither
    /// changes during a run).
    shares_kinematics: [Option<bool>; 2],
}

fn closed_loop(
    model: &Model,
    hands: &[GraspController; 2],
    state: &State,
) -> Result<Snapshot, DynamicsError> {
    let mut s = Snapshot::zeroed();
    closed_loop_into(model, hands, state, &mut s)?;
    Ok(s)
}

/// Kinematics, controllers, then the constrained dynamics, written into `s`. A controller whose
/// finger models and gravity are the plant's gets the plant's kinematics of its fingers (the
/// same function of the same measured angles and rates, so bit for bit what it would compute).
fn closed_loop_into(
    model: &Model,
    hands: &[GraspController; 2],
    state: &State,
    s: &mut Snapshot,
) -> Result<(), DynamicsError> {
    dynamics::state_kinematics_into(model, state, &mut s.evaluation);
    let m = [state.hand_measurement(0), state.hand_measurement(1)];
    for h in 0..2 {
        let (a, b) = (2 * h, 2 * h + 1);
        let hand = &hands[h];
        if s.shares_kinematics[h].is_none() {
            s.shares_kinematics[h] = Some(
                hand.fingers == [model.fingers[a], model.fingers[b]]
                    && hand.gravity == model.gravity,
            );
        }
        s.control[h] = if s.shares_kinematics[h] == Some(true) {
            let e = &s.evaluation;
            hand.update_from(
                &m[h],
                [&e.kinematics[a], &e.kinematics[b]],
                [&e.finger_dynamics[a].gravity, &e.finger_dynamics[b].gravity],
            )
        } else {
            hand.update(&m[h])
        };
    }
    s.torques = [
        s.control[0].torques[0],
        s.control[0].torques[1],
        s.control[1].torques[0],
        s.control[1].torques[1],
    ];
    dynamics::solve_into(model, state, &s.torques, &mut s.evaluation)?;
    s.damping_power = hands[0].damping_power(&m[0]) + hands[1].damping_power(&m[1]);
    Ok(())
}

impl Snapshot {
    fn zeroed() -> Self {
        let out = ControlOutput {
            torques: [Vector3::zeros(); 2],
            grip_force: 0.0,
            load: 0.0,
            mass_estimate: None,
            tangential_estimates: [0.0; 2],
            tips: [nalgebra::Vector2::zeros(); 2],
            tip_velocities: [nalgebra::Vector2::zeros(); 2],
        };
        Snapshot {
            evaluation: Evaluation::zeroed(),
            control: [out; 2],
            torques: [Vector3::zeros(); FINGERS],
            damping_power: 0.0,
            shares_kinematics: [None; 2],
        }
    }
}

fn derivative(state: &State, s: &Snapshot) -> Vector {
    let mut dy = Vector::zeros();
    dy.fixed_rows_mut::<DOF>(0).copy_from(&state.velocity);
    dy.fixed_rows_mut::<DOF>(DOF)
        .copy_from(&s.evaluation.acceleration);
    let mut work = 0.0;
    for i in 0..FINGERS {
        if !state.locked[i] {
            work += s.torques[i].dot(&state.joint_rates(i));
        }
    }
    dy[WORK] = work;
    dy[FRICTION] = s.evaluation.friction_power;
    dy[DAMPING] = s.damping_power;
    dy
}

fn with_vector(base: &State, t: f64, y: &Vector) -> State {
    let mut s = *base;
    s.time = t;
    s.position = y.fixed_rows::<DOF>(0).into_owned();
    s.velocity = y.fixed_rows::<DOF>(DOF).into_owned();
    s
}

/// Largest position-level (gap, rolling) and velocity-level violation of the active
/// constraints at a state whose contacts were evaluated in `e` [m, m/s].
fn drift(state: &State, e: &Evaluation) -> (f64, f64) {
    let (mut p, mut v) = (0.0f64, 0.0f64);
    for i in 0..FINGERS {
        let c = &e.contacts[i];
        match state.modes[i] {
            ContactMode::Rolling => {
                p = p
                    .max(c.gap.abs())
                    .max((c.rolling_coordinate - state.rolling_reference[i]).abs());
                v = v.max(c.approach_velocity.abs()).max(c.slip_velocity.abs());
            }
            ContactMode::Sliding(_) => {
                p = p.max(c.gap.abs());
                v = v.max(c.approach_velocity.abs());
            }
            ContactMode::Separated => {}
        }
    }
    (p, v)
}

/// Distance from finger `i`'s tip surface to the object's rectangular outline: positive apart,
/// negative overlapping; in front of the face (|Y| ≤ h_o/2, tip outside) it is the gap g_i [m].
pub fn clearance(model: &Model, i: usize, c: &dynamics::ContactFrame) -> f64 {
    let r = model.fingers[i].tip_radius;
    let half_width = 0.5 * model.object.width;
    let half_height = 0.5 * model.object.height;
    // Tip centre in the object frame: the contact point minus r along the inward normal.
    let x = c.point_in_object.x - r * crate::model::face_of(i).normal_in_object().x;
    let y = c.point_in_object.y;
    let dx = x.abs() - half_width;
    let dy = y.abs() - half_height;
    let distance = if dx > 0.0 || dy > 0.0 {
        dx.max(0.0).hypot(dy.max(0.0))
    } else {
        dx.max(dy)
    };
    distance - r
}

/// Number of guard slots: five per contact and one per strategy.
const GUARDS: usize = 5 * FINGERS + 2;
const INACTIVE: f64 = f64::INFINITY;
/// Guard values this close below zero after a resolution count as zero (the consistency
/// search's tolerance on forces, speeds and gaps).
const GUARD_SLACK: f64 = 1e-9;
/// Slip speed a sliding contact must exceed before its slip counts as begun [m/s].
const SLIP_SLACK: f64 = 1e-10;
/// Slip acceleration against its direction that makes a fresh slip inconsistent [m/s²].
const SLIP_ACCEL_SLACK: f64 = 1e-9;
/// A separated fingertip deeper than this behind its face's plane is inside the object's
/// outline (it came back over the face from beyond its end) and cannot strike the face [m].
const INSIDE: f64 = 1e-6;
/// Penetration a separated contact may reach before its impact event fires [m].
const GAP_SLACK: f64 = 1e-12;

/// The guard values at a state: an event fires when one becomes negative.
fn guards(
    model: &Model,
    state: &State,
    s: &Snapshot,
    giver: &Giver,
    receiver: Option<&Receiver>,
    slip_armed: &[bool; FINGERS],
) -> [f64; GUARDS] {
    let mut g = [INACTIVE; GUARDS];
    let mu = model.friction.mu();
    let half_height = 0.5 * model.object.height;
    for i in 0..FINGERS {
        let c = &s.evaluation.contacts[i];
        let f = s.evaluation.normal_force[i];
        match state.modes[i] {
            ContactMode::Rolling => {
                g[5 * i] = f;
                if mu.is_finite() {
                    g[5 * i + 1] = mu * f - s.evaluation.tangential_force[i].abs();
                }
                g[5 * i + 3] = half_height - c.point_in_object.y.abs();
            }
            ContactMode::Sliding(dir) => {
                g[5 * i] = f;
                if slip_armed[i] {
                    g[5 * i + 2] = dir.sign() * c.slip_velocity;
                }
                g[5 * i + 3] = half_height - c.point_in_object.y.abs();
            }
            // A separated fingertip can strike its face only where the face is: beyond the
            // face's ends (|Y| > h_o / 2) it passes the object (corners are not modelled).
            // The tip's clearance from the object's outline (equal to the gap in front of the
            // face): a crossing in front of the face is an impact; anywhere else (an end or a
            // corner, which are not modelled as contacts) it is reported as an overlap.
            ContactMode::Separated => {
                if !state.locked[i] {
                    g[5 * i + 4] = clearance(model, i, c) + GAP_SLACK;
                }
            }
        }
    }
    if let Some(v) = giver.guard(&s.control[0]) {
        g[5 * FINGERS] = v;
    }
    if let Some(v) = receiver.and_then(|r| r.guard(&s.control[1])) {
        g[5 * FINGERS + 1] = v;
    }
    g
}

impl Simulation {
    /// A simulation from `state` at its time, with the giver holding the object.
    pub fn new(
        model: Model,
        state: State,
        hands: [GraspController; 2],
        giver: Giver,
        receiver: Option<ReceiverSetup>,
        options: Options,
    ) -> Self {
        Simulation {
            model,
            state,
            hands,
            giver,
            receiver,
            options,
            quadrature: [0.0; 3],
            stats: Stats::default(),
            events: Vec::new(),
            last_motion: None,
            started: false,
            published: 0,
            overlap_reported: [false; FINGERS],
            workspace: Snapshot::zeroed(),
            next_record: None,
            slip_armed: [false; FINGERS],
        }
    }

    fn vector(&self) -> Vector {
        let mut y = Vector::zeros();
        y.fixed_rows_mut::<DOF>(0).copy_from(&self.state.position);
        y.fixed_rows_mut::<DOF>(DOF).copy_from(&self.state.velocity);
        y[WORK] = self.quadrature[0];
        y[FRICTION] = self.quadrature[1];
        y[DAMPING] = self.quadrature[2];
        y
    }

    fn set_vector(&mut self, t: f64, y: &Vector) {
        self.state = with_vector(&self.state, t, y);
        self.quadrature = [y[WORK], y[FRICTION], y[DAMPING]];
    }

    fn snapshot(&mut self) -> Result<Snapshot, SimError> {
        self.stats.evaluations += 1;
        Ok(closed_loop(&self.model, &self.hands, &self.state)?)
    }

    /// Logs an event now; its forces are filled in, and observers told, by [`Self::publish`]
    /// once every mode change of the instant has been resolved.
    fn log(&mut self, kind: EventKind) {
        self.stats.events += 1;
        self.events.push(Event {
            time: self.state.time,
            kind,
            normal_force: [0.0; FINGERS],
            tangential_force: [0.0; FINGERS],
        });
    }

    /// Gives the events logged since the last call the contact forces of the current state
    /// (right after the instant's events) and passes them to the observer.
    fn publish(&mut self, obs: &mut dyn Observer) -> Result<(), SimError> {
        if self.published == self.events.len() {
            return Ok(());
        }
        let s = closed_loop(&self.model, &self.hands, &self.state)?;
        for e in &mut self.events[self.published..] {
            e.normal_force = s.evaluation.normal_force;
            e.tangential_force = s.evaluation.tangential_force;
            obs.event(e);
        }
        self.published = self.events.len();
        Ok(())
    }

    fn tolerance(&self) -> Tolerance<N> {
        let o = &self.options;
        let mut absolute = Vector::repeat(o.position_tolerance);
        for k in DOF..2 * DOF {
            absolute[k] = o.velocity_tolerance;
        }
        for k in WORK..N {
            absolute[k] = 1e-9;
        }
        Tolerance {
            relative: o.relative_tolerance,
            absolute,
        }
    }

    fn next_time_event(&self) -> f64 {
        let t = self.state.time;
        let mut next = self.options.end_time;
        let mut consider = |v: Option<f64>| {
            if let Some(v) = v {
                if v > t && v < next {
                    next = v;
                }
            }
        };
        consider(self.giver.next_time_event(t));
        if let Some(r) = &self.receiver {
            if r.strategy.phase == ReceiverPhase::Approaching {
                consider(Some(r.contact_time));
            }
            consider(r.strategy.next_time_event(t));
        }
        consider(self.hands[0].next_kink(t));
        consider(self.hands[1].next_kink(t));
        next
    }

    /// Runs to the end time (or until the object drops or the run fails), feeding `obs`.
    pub fn run(&mut self, obs: &mut dyn Observer) -> Report {
        let termination = match self.run_inner(obs) {
            Ok(t) => t,
            Err(e) => {
                // What was logged before the failure still reaches the observer (with the forces
                // of the last state, if they can be computed).
                if self.publish(obs).is_err() {
                    for e in &self.events[self.published..] {
                        obs.event(e);
                    }
                    self.published = self.events.len();
                }
                Termination::Failed(e)
            }
        };
        Report {
            termination,
            end_time: self.state.time,
            stats: self.stats,
            events: self.events.clone(),
            last_motion: self.last_motion,
        }
    }

    fn start(&mut self, obs: &mut dyn Observer) -> Result<(), SimError> {
        let m = self.state.hand_measurement(0);
        self.giver.start(&mut self.hands[0], &m);
        self.log(EventKind::Phase(PhaseChange::Giver(GiverPhase::Grasping)));
        self.resolve()?;
        // Time events at the start time itself (a receiver in contact from t = 0, say).
        self.apply_time_events()?;
        self.resolve()?;
        self.publish(obs)?;
        self.started = true;
        Ok(())
    }

    fn run_inner(&mut self, obs: &mut dyn Observer) -> Result<Termination, SimError> {
        if self.started {
            // Set points or the model may have been changed between segments (a hand opened,
            // say): start from a fresh workspace and make the contact modes consistent.
            self.workspace = Snapshot::zeroed();
            self.resolve()?;
            self.apply_time_events()?;
            self.resolve()?;
            self.publish(obs)?;
        } else {
            self.start(obs)?;
        }
        let tol = self.tolerance();
        let end = self.options.end_time;
        // The next instant to record: the current one, unless a previous segment recorded it.
        let mut next_record = match (self.options.record_interval, self.next_record) {
            (None, _) => None,
            (Some(_), Some(t)) if t >= self.state.time => Some(t),
            (Some(_), _) => Some(self.state.time),
        };
        self.record_until(None, self.state.time, &mut next_record, obs)?;
        let mut h = self.options.max_step.min(1e-4);
        let mut y = self.vector();
        let snap = self.snapshot()?;
        let mut dy = derivative(&self.state, &snap);
        let mut g0 = self.guard_values()?;
        while self.state.time < end {
            let t = self.state.time;
            let t_event = self.next_time_event();
            let mut size = h.min(self.options.max_step);
            let lands = t + size >= t_event - 1e-13;
            if lands {
                size = t_event - t;
            }
            let (step, s1) = self.attempt(t, &y, &dy, size, &tol)?;
            if step.error > 1.0 {
                self.stats.rejected += 1;
                h = size * step_factor(step.error).min(0.9);
                if h < 1e-13 {
                    return Err(self.diverged_step(&step));
                }
                continue;
            }
            self.stats.steps += 1;
            let t1 = if lands { t_event } else { step.t1() };
            // State events: guards at the end of the step, from the step's last evaluation.
            let end_state = with_vector(&self.state, t1, &step.y1);
            let g1 = guards(
                &self.model,
                &end_state,
                &s1,
                &self.giver,
                self.receiver.as_ref().map(|r| &r.strategy),
                &self.slip_armed,
            );
            let crossing = (0..GUARDS).any(|k| g0[k] >= 0.0 && g1[k] < 0.0);
            let mut event_at = None;
            if crossing {
                let te = self.locate(&step, &g0, t1)?;
                if te < t1 {
                    event_at = Some(te);
                }
            }
            let applied_time_event = match event_at {
                Some(te) => {
                    let (short, _) = self.attempt(t, &y, &dy, te - t, &tol)?;
                    self.record_until(Some(&step), te, &mut next_record, obs)?;
                    self.set_vector(te, &short.y1);
                    false
                }
                None => {
                    self.record_until(Some(&step), t1, &mut next_record, obs)?;
                    self.set_vector(t1, &step.y1);
                    lands
                }
            };
            self.check_finite()?;
            // Projection, when the step drifted off the constraints by more than round-off.
            let (position_drift, velocity_drift) = drift(&end_state, &s1.evaluation);
            let projected = event_at.is_some() || position_drift > 1e-14 || velocity_drift > 1e-12;
            let violation = if projected {
                dynamics::project(&self.model, &mut self.state)?
            } else {
                position_drift
            };
            self.stats.max_constraint_violation =
                self.stats.max_constraint_violation.max(violation);
            if violation > self.options.violation_limit {
                return Err(SimError::Diverged {
                    time: self.state.time,
                    quantity: "constraint violation [m]".into(),
                    value: violation,
                });
            }
            let mut changed = false;
            if crossing {
                changed |= self.resolve()?;
            }
            if applied_time_event {
                changed |= self.apply_time_events()?;
                changed |= self.resolve()?;
            }
            self.publish(obs)?;
            if changed {
                // The vector field changed: restart the stepper from the new state.
                h = h.min(1e-4);
            } else {
                h = size * step_factor(step.error);
            }
            y = self.vector();
            let moved = projected && (violation > 1e-12 || velocity_drift > 1e-10);
            if changed || event_at.is_some() || moved {
                let snap = self.snapshot()?;
                dy = derivative(&self.state, &snap);
                g0 = guards(
                    &self.model,
                    &self.state,
                    &snap,
                    &self.giver,
                    self.receiver.as_ref().map(|r| &r.strategy),
                    &self.slip_armed,
                );
            } else {
                // First same as last: no projection, or one that moved the state by round-off
                // only (at most 1e-12 m, 1e-10 m/s), far below the tolerance.
                dy = step.dy1;
                g0 = g1;
            }
            // A force or slip guard the mode resolution accepted within its tolerance (say
            // f = -1e-12 N) starts at zero, so that its next step still sees it cross. (Not the
            // clearance of a separated tip: a small overlap off the face stays reported.)
            for (k, g) in g0.iter_mut().enumerate() {
                if k < 5 * FINGERS && k % 5 <= 2 && *g < 0.0 && *g > -GUARD_SLACK {
                    *g = 0.0;
                }
            }
            // (A step cut short at an event ends before `end_state`, which is not visited.)
            if event_at.is_none() {
                self.arm_slips(&s1);
            }
            for i in 0..FINGERS {
                if event_at.is_none() && !end_state.locked[i] && !end_state.modes[i].touching() {
                    let clear = clearance(&self.model, i, &s1.evaluation.contacts[i]);
                    if clear < -GAP_SLACK {
                        self.stats.max_unmodelled_overlap =
                            self.stats.max_unmodelled_overlap.max(-clear);
                    } else if event_at.is_none() {
                        self.overlap_reported[i] = false;
                    }
                }
            }
            // (A step cut short at an event ends before `end_state`, which is not visited.)
            for i in 0..FINGERS {
                let f = s1.evaluation.normal_force[i];
                if event_at.is_none() && end_state.modes[i].touching() && f > 0.0 {
                    let angle = (s1.evaluation.tangential_force[i] / f).atan().abs();
                    let m = &mut self.stats.max_force_angle[i];
                    *m = m.max(angle);
                }
            }
            self.track_motion();
            if self.dropped() {
                self.log(EventKind::Dropped);
                self.publish(obs)?;
                self.record_until(None, self.state.time, &mut next_record, obs)?;
                return Ok(Termination::Dropped);
            }
        }
        Ok(Termination::EndTime)
    }

    /// One Dormand–Prince step from (t, y) with derivative dy, and the closed-loop evaluation at
    /// its end (the last stage is evaluated there).
    fn attempt(
        &mut self,
        t: f64,
        y: &Vector,
        dy: &Vector,
        h: f64,
        tol: &Tolerance<N>,
    ) -> Result<(Step<N>, Snapshot), SimError> {
        let model = &self.model;
        let hands = &self.hands;
        let base = &self.state;
        let mut evaluations = 0;
        let snap = &mut self.workspace;
        let mut f = |t: f64, y: &Vector| -> Result<Vector, DynamicsError> {
            evaluations += 1;
            let s = with_vector(base, t, y);
            closed_loop_into(model, hands, &s, snap)?;
            Ok(derivative(&s, snap))
        };
        let step = dopri5_step(&mut f, t, y, dy, h, tol)?;
        self.stats.evaluations += evaluations;
        // The last stage of the step is evaluated at (t + h, y1).
        let last = *snap;
        Ok((step, last))
    }

    fn diverged_step(&self, step: &Step<N>) -> SimError {
        let (k, v) = step
            .y1
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
            .map(|(k, v)| (k, *v))
            .unwrap_or((0, step.h));
        SimError::Diverged {
            time: self.state.time,
            quantity: if step.y1.iter().all(|v| v.is_finite()) {
                "step size [s] (the integrator cannot meet its tolerance)".into()
            } else {
                component_name(k)
            },
            value: v,
        }
    }

    fn check_finite(&self) -> Result<(), SimError> {
        let s = &self.state;
        for (k, v) in s.position.iter().chain(s.velocity.iter()).enumerate() {
            if !v.is_finite() {
                return Err(SimError::Diverged {
                    time: s.time,
                    quantity: component_name(k),
                    value: *v,
                });
            }
        }
        Ok(())
    }

    fn guard_values(&mut self) -> Result<[f64; GUARDS], SimError> {
        let s = self.snapshot()?;
        Ok(guards(
            &self.model,
            &self.state,
            &s,
            &self.giver,
            self.receiver.as_ref().map(|r| &r.strategy),
            &self.slip_armed,
        ))
    }

    /// The earliest instant in the step at which a guard that was non-negative at its start is
    /// negative, as the right end of a bracket narrower than the event tolerance.
    fn locate(&mut self, step: &Step<N>, g0: &[f64; GUARDS], t1: f64) -> Result<f64, SimError> {
        let t0 = step.t0;
        let value_at = |sim: &mut Self, t: f64| -> Result<[f64; GUARDS], SimError> {
            let y = step.interpolate(t);
            let s = with_vector(&sim.state, t, &y);
            let snap = closed_loop(&sim.model, &sim.hands, &s)?;
            sim.stats.evaluations += 1;
            Ok(guards(
                &sim.model,
                &s,
                &snap,
                &sim.giver,
                sim.receiver.as_ref().map(|r| &r.strategy),
                &sim.slip_armed,
            ))
        };
        // Bisection on "some guard has crossed by t", which finds the earliest crossing.
        let crossed = |g: &[f64; GUARDS]| (0..GUARDS).any(|k| g0[k] >= 0.0 && g[k] < 0.0);
        let g1 = value_at(self, t1)?;
        if !crossed(&g1) {
            return Ok(t1);
        }
        let (mut lo, mut hi) = (t0, t1);
        while hi - lo > self.options.event_tolerance {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if crossed(&value_at(self, mid)?) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(hi)
    }

    /// Records the samples due in (previous, t] from `step`'s dense output (or the current state
    /// when `step` is None).
    fn record_until(
        &mut self,
        step: Option<&Step<N>>,
        t: f64,
        next_record: &mut Option<f64>,
        obs: &mut dyn Observer,
    ) -> Result<(), SimError> {
        let (Some(interval), Some(next)) = (self.options.record_interval, *next_record) else {
            return Ok(());
        };
        let mut tk = next;
        let mut k = (tk / interval).round();
        while tk <= t + 1e-12 {
            let s = match step {
                Some(st) => {
                    let y = st.interpolate(tk.min(st.t1()));
                    let mut s = with_vector(&self.state, tk, &y);
                    s.time = tk;
                    (s, [y[WORK], y[FRICTION], y[DAMPING]])
                }
                None => (self.state, self.quadrature),
            };
            let (state, q) = s;
            let snap = closed_loop(&self.model, &self.hands, &state)?;
            obs.sample(&Sample {
                model: &self.model,
                state: &state,
                evaluation: &snap.evaluation,
                control: &snap.control,
                hands: &self.hands,
                actuator_work: q[0],
                friction_loss: q[1],
                damping_loss: q[2],
            });
            k += 1.0;
            tk = k * interval;
        }
        *next_record = Some(tk);
        self.next_record = Some(tk);
        Ok(())
    }

    fn apply_time_events(&mut self) -> Result<bool, SimError> {
        let t = self.state.time;
        let mut changed = false;
        // The receiver's contact at t_0.
        if let Some(r) = self.receiver {
            if r.strategy.phase == ReceiverPhase::Approaching && t >= r.contact_time - 1e-12 {
                self.place_receiver(&r.placements, r.joint_angles)?;
                changed = true;
            }
        }
        let out0 = self.snapshot()?.control[0];
        let m0 = self.state.hand_measurement(0);
        if let Some(p) = self.giver.on_time(&mut self.hands[0], &m0, &out0) {
            self.log(EventKind::Phase(p));
            changed = true;
        }
        if let Some(mut r) = self.receiver {
            let m1 = self.state.hand_measurement(1);
            if let Some(p) = r.strategy.on_time(&mut self.hands[1], &m1) {
                self.receiver = Some(r);
                self.log(EventKind::Phase(p));
                changed = true;
            }
        }
        // A set-point kink needs only a restart of the stepper.
        Ok(changed || self.hands.iter().any(|h| h.next_kink(t - 1e-12) == Some(t)))
    }

    /// Places the receiver's fingers on the object as it is now, at rest, in rolling contact, and
    /// resolves the (inelastic) impact with the moving object.
    fn place_receiver(
        &mut self,
        placements: &[Placement; 2],
        explicit: Option<[Vector3<f64>; 2]>,
    ) -> Result<(), SimError> {
        let pose = self.state.position.fixed_rows::<3>(OBJECT).into_owned();
        for (k, p) in placements.iter().enumerate() {
            let i = 2 + k;
            let time = self.state.time;
            let q = match explicit {
                Some(angles) => {
                    crate::placement::check_explicit(&self.model, i, &angles[k], &pose).map_err(
                        |expected| SimError::Placement {
                            time,
                            message: format!(
                                "receiver.joint_angles[{k}] = {:?}: expected {expected}",
                                angles[k].as_slice()
                            ),
                        },
                    )?;
                    angles[k]
                }
                None => {
                    place_finger(&self.model, i, &pose, p).map_err(|e| SimError::Placement {
                        time,
                        message: format!("receiver placement: {e}"),
                    })?
                }
            };
            self.state.set_joint_angles(i, &q);
            self.state.set_joint_rates(i, &Vector3::zeros());
            self.state.locked[i] = false;
        }
        let (_, _, c) =
            dynamics::kinematics_stage(&self.model, &self.state.position, &self.state.velocity);
        for i in 2..4 {
            self.state.modes[i] = ContactMode::Rolling;
            self.state.rolling_reference[i] = c[i].rolling_coordinate;
        }
        dynamics::project(&self.model, &mut self.state)?;
        let (normal_impulse, tangential_impulse) =
            dynamics::project_velocity(&self.model, &mut self.state)?;
        for i in 2..4 {
            self.log(EventKind::Contact {
                finger: i,
                from: ContactMode::Separated,
                to: ContactMode::Rolling,
                reason: ModeReason::Placed,
            });
            self.log(EventKind::Impact {
                finger: i,
                normal_impulse: normal_impulse[i],
                tangential_impulse: tangential_impulse[i],
            });
        }
        if let Some(mut r) = self.receiver {
            let m = self.state.hand_measurement(1);
            let p = r.strategy.touch(&mut self.hands[1], &m);
            self.receiver = Some(r);
            self.log(EventKind::Phase(p));
        }
        Ok(())
    }

    /// Applies the strategy guards that are negative and makes the contact modes consistent:
    /// no tension, no cone violation, slip in the direction of its acceleration, no contact off
    /// its face, impacts for separated contacts that penetrate while approaching. Returns
    /// whether anything changed.
    fn resolve(&mut self) -> Result<bool, SimError> {
        let mut changed = false;
        // Strategy guards.
        let s = self.snapshot()?;
        if self.giver.guard(&s.control[0]).is_some_and(|g| g < 0.0) {
            let m = self.state.hand_measurement(0);
            if let Some(p) = self.giver.on_guard(&mut self.hands[0], &m) {
                self.log(EventKind::Phase(p));
                changed = true;
            }
        }
        if let Some(mut r) = self.receiver {
            if r.strategy.guard(&s.control[1]).is_some_and(|g| g < 0.0) {
                let m = self.state.hand_measurement(1);
                if let Some(p) = r.strategy.on_guard(&mut self.hands[1], &m, &s.control[1]) {
                    self.receiver = Some(r);
                    self.log(EventKind::Phase(p));
                    changed = true;
                }
            }
        }
        for _ in 0..32 {
            match self.mode_violation()? {
                None => {
                    self.report_overlaps();
                    return Ok(changed);
                }
                Some((i, _, ModeReason::Impact)) => {
                    self.impact(i)?;
                    changed = true;
                }
                Some((i, to, reason)) => {
                    self.switch(i, to, reason);
                    if to == ContactMode::Rolling {
                        dynamics::project(&self.model, &mut self.state)?;
                    } else {
                        dynamics::project_velocity(&self.model, &mut self.state)?;
                    }
                    changed = true;
                }
            }
        }
        // The one-at-a-time repair cycles: search the combinations.
        self.search_modes()?;
        Ok(true)
    }

    /// Sets contact `i` to mode `to` and logs it.
    fn switch(&mut self, i: usize, to: ContactMode, reason: ModeReason) {
        let from = self.state.modes[i];
        self.state.modes[i] = to;
        self.slip_armed[i] = false;
        if to == ContactMode::Rolling {
            let (_, _, c) =
                dynamics::kinematics_stage(&self.model, &self.state.position, &self.state.velocity);
            self.state.rolling_reference[i] = c[i].rolling_coordinate;
        }
        self.log(EventKind::Contact {
            finger: i,
            from,
            to,
            reason,
        });
    }

    /// An inelastic impact of the separated fingertip `i` on its face: the contact becomes
    /// rolling and impulses bring every active contact's relative velocity to zero; under
    /// Coulomb friction an impulse outside the cone makes it a sliding impact (normal impulse
    /// P with μ P against the slip) instead.
    fn impact(&mut self, i: usize) -> Result<(), SimError> {
        let (_, _, c) =
            dynamics::kinematics_stage(&self.model, &self.state.position, &self.state.velocity);
        let slip = c[i].slip_velocity;
        self.switch(i, ContactMode::Rolling, ModeReason::Impact);
        dynamics::project_position(&self.model, &mut self.state)?;
        let before = self.state;
        let (mut normal, mut tangential) =
            dynamics::project_velocity(&self.model, &mut self.state)?;
        if tangential[i].abs() > self.model.friction.mu() * normal[i] && normal[i] > 0.0 {
            let dir = SlipDirection::of(slip);
            self.state = before;
            self.switch(i, ContactMode::Sliding(dir), ModeReason::Impact);
            (normal, tangential) = dynamics::project_velocity(&self.model, &mut self.state)?;
            // The slip is under way: its stop is a zero crossing of the slip velocity.
            self.slip_armed[i] = dir.sign() * slip > SLIP_SLACK;
        }
        self.log(EventKind::Impact {
            finger: i,
            normal_impulse: normal[i],
            tangential_impulse: tangential[i],
        });
        Ok(())
    }

    /// Searches the combinations of modes of the contacts that touch or are at zero gap, fewest
    /// changes first, for one that is consistent; applies and logs it.
    fn search_modes(&mut self) -> Result<(), SimError> {
        let coulomb = matches!(self.model.friction, Friction::Coulomb { .. });
        let half_height = 0.5 * self.model.object.height;
        let original = self.state;
        let (_, _, c) =
            dynamics::kinematics_stage(&self.model, &self.state.position, &self.state.velocity);
        let mut free = [false; FINGERS];
        for i in 0..FINGERS {
            free[i] = !self.state.locked[i]
                && c[i].point_in_object.y.abs() <= half_height
                && (self.state.modes[i].touching() || c[i].gap.abs() <= 1e-9);
        }
        let options: &[ContactMode] = if coulomb {
            &[
                ContactMode::Rolling,
                ContactMode::Sliding(SlipDirection::Positive),
                ContactMode::Sliding(SlipDirection::Negative),
                ContactMode::Separated,
            ]
        } else {
            &[ContactMode::Rolling, ContactMode::Separated]
        };
        let n = options.len();
        let combos = n.pow(FINGERS as u32);
        for changes in 0..=FINGERS {
            for code in 0..combos {
                let mut modes = original.modes;
                let mut k = code;
                let mut count = 0;
                let mut valid = true;
                for i in 0..FINGERS {
                    let m = options[k % n];
                    k /= n;
                    if !free[i] {
                        valid &= m == options[0];
                        continue;
                    }
                    if m != original.modes[i] {
                        count += 1;
                        modes[i] = m;
                    }
                }
                if !valid || count != changes {
                    continue;
                }
                self.state = original;
                self.state.modes = modes;
                for i in 0..FINGERS {
                    if modes[i] == ContactMode::Rolling && original.modes[i] != ContactMode::Rolling
                    {
                        self.state.rolling_reference[i] = c[i].rolling_coordinate;
                    }
                }
                if self.consistent()? {
                    let chosen = self.state;
                    self.state = original;
                    for i in 0..FINGERS {
                        if chosen.modes[i] != original.modes[i] {
                            self.switch(i, chosen.modes[i], ModeReason::Search);
                        }
                    }
                    self.state = chosen;
                    dynamics::project(&self.model, &mut self.state)?;
                    return Ok(());
                }
            }
        }
        self.state = original;
        Err(SimError::InconsistentModes {
            time: self.state.time,
        })
    }

    /// Whether the current modes are consistent: compressive normal forces, rolling forces inside
    /// the cone, slip consistent with its direction, and no separated contact at zero gap being
    /// driven into its face.
    fn consistent(&mut self) -> Result<bool, SimError> {
        let s = self.snapshot()?;
        let e = &s.evaluation;
        let mu = self.model.friction.mu();
        let a = &e.acceleration;
        let tol = 1e-9;
        for i in 0..FINGERS {
            if self.state.locked[i] {
                continue;
            }
            let c = &e.contacts[i];
            let ai = a.fixed_rows::<3>(3 * i).into_owned();
            let ao = a.fixed_rows::<3>(OBJECT).into_owned();
            let f = e.normal_force[i];
            match self.state.modes[i] {
                ContactMode::Rolling => {
                    if f < -tol || e.tangential_force[i].abs() > mu * f.max(0.0) + tol {
                        return Ok(false);
                    }
                    if c.slip_velocity.abs() > 1e-9 {
                        return Ok(false);
                    }
                }
                ContactMode::Sliding(dir) => {
                    let slip_accel = c.tangent_row.dot(&ai, &ao) + c.tangent_bias;
                    let v = dir.sign() * c.slip_velocity;
                    if f < -tol || v < -1e-9 || (v.abs() <= 1e-9 && dir.sign() * slip_accel < -tol)
                    {
                        return Ok(false);
                    }
                }
                ContactMode::Separated => {
                    if c.gap.abs() <= 1e-9 && c.approach_velocity >= -1e-9 {
                        let approach_accel = c.normal_row.dot(&ai, &ao) + c.normal_bias;
                        if approach_accel > tol {
                            return Ok(false);
                        }
                    }
                }
            }
        }
        Ok(true)
    }

    /// The first inconsistency of the current modes (by finger), if any.
    fn mode_violation(&mut self) -> Result<Option<(usize, ContactMode, ModeReason)>, SimError> {
        let s = self.snapshot()?;
        let e = &s.evaluation;
        let mu = self.model.friction.mu();
        let coulomb = matches!(self.model.friction, Friction::Coulomb { .. });
        let half_height = 0.5 * self.model.object.height;
        for i in 0..FINGERS {
            let c = &e.contacts[i];
            let f = e.normal_force[i];
            let lambda = e.tangential_force[i];
            match self.state.modes[i] {
                ContactMode::Rolling | ContactMode::Sliding(_)
                    if c.point_in_object.y.abs() > half_height =>
                {
                    return Ok(Some((i, ContactMode::Separated, ModeReason::OffFace)));
                }
                ContactMode::Rolling | ContactMode::Sliding(_) if f < 0.0 => {
                    return Ok(Some((i, ContactMode::Separated, ModeReason::Tension)));
                }
                ContactMode::Rolling if coulomb && lambda.abs() > mu * f => {
                    let dir = SlipDirection::of(lambda);
                    return Ok(Some((
                        i,
                        ContactMode::Sliding(dir),
                        ModeReason::ConeExceeded,
                    )));
                }
                ContactMode::Sliding(dir) => {
                    let a = &e.acceleration;
                    let slip_accel = c
                        .tangent_row
                        .finger
                        .dot(&a.fixed_rows::<3>(3 * i).into_owned())
                        + c.tangent_row
                            .object
                            .dot(&a.fixed_rows::<3>(OBJECT).into_owned())
                        + c.tangent_bias;
                    let v = dir.sign() * c.slip_velocity;
                    // Slip stopped (its velocity crossed zero), or a slip that has just begun
                    // accelerates against its direction: try rolling; the next pass turns it
                    // into sliding the other way if the cone fails.
                    let stopped = self.slip_armed[i] && v < 0.0;
                    let wrong_way = !self.slip_armed[i]
                        && (v < -SLIP_SLACK
                            || (v.abs() <= SLIP_SLACK
                                && dir.sign() * slip_accel < -SLIP_ACCEL_SLACK));
                    if stopped || wrong_way {
                        return Ok(Some((i, ContactMode::Rolling, ModeReason::SlipStopped)));
                    }
                }
                ContactMode::Separated
                    if !self.state.locked[i]
                        && c.gap < -GAP_SLACK
                        && c.gap >= -INSIDE
                        && c.approach_velocity > 0.0
                        && c.point_in_object.y.abs() <= half_height =>
                {
                    return Ok(Some((i, ContactMode::Rolling, ModeReason::Impact)));
                }
                _ => {}
            }
        }
        Ok(None)
    }

    /// Logs, once per episode, each separated fingertip that overlaps the object off its face,
    /// and keeps the deepest overlap.
    fn report_overlaps(&mut self) {
        let (_, _, c) =
            dynamics::kinematics_stage(&self.model, &self.state.position, &self.state.velocity);
        for i in 0..FINGERS {
            if self.state.locked[i] || self.state.modes[i].touching() {
                self.overlap_reported[i] = false;
                continue;
            }
            let clear = clearance(&self.model, i, &c[i]);
            if clear < -GAP_SLACK {
                self.stats.max_unmodelled_overlap = self.stats.max_unmodelled_overlap.max(-clear);
                if !self.overlap_reported[i] {
                    self.overlap_reported[i] = true;
                    self.log(EventKind::Overlap { finger: i });
                }
            } else {
                self.overlap_reported[i] = false;
            }
        }
    }

    /// Arms the slip-stop guard of sliding contacts that have slipped measurably.
    fn arm_slips(&mut self, s: &Snapshot) {
        for i in 0..FINGERS {
            if let ContactMode::Sliding(dir) = self.state.modes[i] {
                if dir.sign() * s.evaluation.contacts[i].slip_velocity > SLIP_SLACK {
                    self.slip_armed[i] = true;
                }
            }
        }
    }

    fn track_motion(&mut self) {
        let s = &self.state;
        let mut fastest: f64 = 0.0;
        for i in 0..FINGERS {
            if !s.locked[i] {
                fastest = fastest.max(s.joint_rates(i).amax());
            }
        }
        fastest = fastest
            .max(s.object_velocity().amax())
            .max(s.object_angular_velocity().abs());
        if fastest >= self.options.settle_speed {
            self.last_motion = Some(s.time);
        }
    }

    fn dropped(&self) -> bool {
        let s = &self.state;
        if s.modes.iter().any(|m| m.touching()) {
            return false;
        }
        let lowest = (0..FINGERS)
            .filter(|&i| !s.locked[i])
            .map(|i| self.model.fingers[i].tip_position(&s.joint_angles(i)).y)
            .fold(f64::INFINITY, f64::min);
        s.object_position().y < lowest - self.options.drop_distance
    }

    /// The event log so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Integration counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The energy quadratures so far: [∫u·q̇ dt, ∫friction power dt, ∫W dt] [J].
    pub fn quadrature(&self) -> [f64; 3] {
        self.quadrature
    }

    /// Whether a hand is open.
    pub fn hand_open(&self, hand: usize) -> bool {
        matches!(self.hands[hand].mode, HandMode::Open { .. })
    }
}

/// Name of component `k` of [x, ẋ], for error messages.
pub fn component_name(k: usize) -> String {
    let base = |k: usize| -> String {
        if k < OBJECT {
            format!("q_{}{}", k / 3 + 1, k % 3 + 1)
        } else {
            ["x_o", "y_o", "theta_o"][k - OBJECT].to_string()
        }
    };
    if k < DOF {
        base(k)
    } else if k < 2 * DOF {
        format!("d/dt {}", base(k - DOF))
    } else {
        "energy quadrature".to_string()
    }
}
