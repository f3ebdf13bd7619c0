//! Coasting fingers: multirate integration of an opened hand that is clear of the object.
//!
//! Once a hand has opened and each of its fingers is separated and farther than
//! [`COAST_CLEARANCE`] from the object's outline (or asleep), its fingers are decoupled from the
//! rest of the system: no contact force reaches them, and their controller reads only their own
//! joint angles and rates (the opening law, eq. 6's damping and gravity terms). Their freed
//! distal joints are stiff (eigenvalues near −k_v/I₃ ≈ −500 s⁻¹) and, inside the main step,
//! would hold it at the explicit integrator's stability limit, or at the step their own accuracy
//! asks for, long after the object and the other hand could step farther.
//!
//! So the coasting fingers are integrated alone, by steps of their own with their own error
//! control (the same tolerances, each component weighted as in the main step's norm), of the
//! pair of extended stability ([`coast_method`]), whose dense output is kept: each main step
//! first makes them reach its end (they go on from where they stopped, at their own pace, not
//! cut at the main steps' ends, for as long as the same fingers coast under the same controller
//! and nothing moved them). The main step then takes the coasting fingers' joint angles and
//! rates at each of its stages from that dense output, leaves them out of its error estimate,
//! and ends with their values at its end.
//! Everything that reads the state inside the step (the guards and their location, the recorded
//! instants, the quadratures, the sleep test) reads the coasting fingers from their own dense
//! output: a coasting finger that swings back towards the object is caught by its contact guard
//! as before, and stops coasting at the next step, once nearer than [`COAST_CLEARANCE`].
//!
//! The fingers are the same ODE integrated to the same tolerance: the run differs from one with
//! `simulation.coast = false` by round-off and the integrators' own errors only (the tests
//! compare the two).

use super::event::SimError;
use super::sleep::SLEEP_CLEARANCE;
use super::Simulation;
use crate::closed_loop::{ClosedLoop, Vector, N};
use crate::control::{ControlOutput, GraspController, HandMeasurement, HandMode};
use crate::dynamics::contact::clearance;
use crate::dynamics::{free_acceleration, DynamicsError};
use crate::integrate::{dopri5_step_into, extended54_step_into, Method, Step, Tolerance};
use crate::model::{
    Directions, FingerDynamics, FingerKinematics, Hand, LinkDirections, Model, DOF,
};
use nalgebra::{SVector, Vector3};

/// A finger coasts only when its tip is farther than this from the object's outline [m].
pub const COAST_CLEARANCE: f64 = SLEEP_CLEARANCE;

/// Dimension of the coasting state: the joint angles and then the joint rates of the coasting
/// hand's two fingers (an asleep one's held, and left out of the error estimate).
pub(super) const C: usize = 12;

/// The coasting state vector [q_a, q_b, q̇_a, q̇_b].
type CoastVector = SVector<f64, C>;

/// Most coasting steps within one main step; a main step that would need more is shortened to
/// where they reach.
const CAPACITY: usize = 64;

/// The coasting hand's own integration: its steps that cover the current main step (the last
/// of them may reach beyond it: the coasting fingers step at their own pace, not clipped to the
/// main steps' ends), and where it goes on from.
#[derive(Debug, Clone)]
pub(super) struct Coast {
    /// The hand that coasts in the current main step, if any.
    pub hand: Option<Hand>,
    /// Which of its two fingers coast (an asleep one does not).
    pub fingers: [bool; 2],
    /// The coasting steps, in order, of which the first `len` are current (allocated once: no
    /// allocation in a step).
    steps: Box<[Step<C>]>,
    len: usize,
    /// Whether the integration goes on from its last step (false: it starts afresh from the
    /// state at the next main step).
    going: bool,
    /// The end of the last step [s], the coasting state and its derivative there.
    t_end: f64,
    y_end: CoastVector,
    dy_end: CoastVector,
    /// The start of the last step, the coasting state and its derivative there: the third point
    /// of the next step's dense output (none after a fresh start).
    previous: Option<(f64, CoastVector, CoastVector)>,
    /// When the integration last started afresh [s].
    start: f64,
    /// The next step size to try (after a fresh start: the one the stepper gave it) [s].
    pub step_size: f64,
    /// The coasting hand's controller the integration started under (its set points).
    controller: Option<GraspController>,
}

/// Which fingers coast: the hand, and which of its two fingers.
pub(super) type Coasting = Option<(Hand, [bool; 2])>;

impl Coast {
    /// No finger coasting.
    pub fn none() -> Self {
        Coast {
            hand: None,
            fingers: [false; 2],
            steps: vec![Step::zeroed(); CAPACITY].into_boxed_slice(),
            len: 0,
            going: false,
            t_end: 0.0,
            y_end: CoastVector::zeros(),
            dy_end: CoastVector::zeros(),
            previous: None,
            start: 0.0,
            step_size: 0.0,
            controller: None,
        }
    }

    /// Starts a main step in which `coasting` coast: an integration that goes on when the same
    /// fingers coasted in the step before and nothing changed at its end ([`Self::go_on`]),
    /// afresh otherwise.
    #[inline]
    pub fn begin(&mut self, coasting: Coasting) {
        let (hand, fingers) = match coasting {
            Some((hand, fingers)) => (Some(hand), fingers),
            None => (None, [false; 2]),
        };
        if hand != self.hand || fingers != self.fingers {
            self.going = false;
        }
        (self.hand, self.fingers) = (hand, fingers);
        if !self.going {
            self.len = 0;
        }
    }

    /// Whether a finger coasts in the current main step.
    #[inline]
    pub fn any(&self) -> bool {
        self.hand.is_some()
    }

    /// At the end of a main step, after its events: the integration goes on into the next
    /// step when the same fingers coast there (`same`), their hand's controller is the one it
    /// started under (its vector field unchanged: no new set points) and the coasting fingers in
    /// `state` are where their steps have them (nothing moved them); otherwise it starts afresh.
    /// Returns whether the coasting hand's controller changed.
    pub fn go_on(
        &mut self,
        same: bool,
        hands: &[GraspController; 2],
        state: &crate::state::State,
    ) -> bool {
        let controller_changed = match (self.hand, &self.controller) {
            (Some(h), Some(c)) => hands[h.index()] != *c,
            _ => false,
        };
        self.going = same && !controller_changed && self.any() && self.len > 0 && {
            let mut y = crate::closed_loop::vector_of(state, &[0.0; 3]);
            let y0 = y;
            self.fill(state.time, &mut y);
            y == y0
        };
        controller_changed
    }

    /// Forgets the integration: the next main step starts it afresh, with steps of `step_size`
    /// [s].
    pub fn reset(&mut self, step_size: f64) {
        self.going = false;
        self.len = 0;
        self.step_size = step_size;
    }

    /// Calls `f` with the (coasting vector, main vector) indices of each coasting finger's joint
    /// angles and rates (plain loops: a flattened iterator costs more than the copies it makes).
    #[inline]
    fn each_component(&self, mut f: impl FnMut(usize, usize)) {
        if let Some(hand) = self.hand {
            for k in 0..2 {
                if self.fingers[k] {
                    for (c, m) in components(hand, k) {
                        f(c, m);
                    }
                }
            }
        }
    }

    /// Writes the coasting fingers' joint angles and rates at `t` (within the coasting steps)
    /// into the main integrated vector `y`.
    #[inline]
    pub fn fill(&self, t: f64, y: &mut Vector) {
        if self.len == 0 || self.hand.is_none() {
            return;
        }
        let steps = &self.steps[..self.len];
        let k = steps
            .iter()
            .position(|s| t <= s.t1())
            .unwrap_or(self.len - 1);
        let s = &steps[k];
        let c = if t == s.t1() {
            s.y1
        } else {
            s.interpolate(t.clamp(s.t0, s.t1()))
        };
        self.each_component(|k, m| y[m] = c[k]);
    }

    /// The dense output of the main step `step` at `t`, with the coasting fingers' joint angles
    /// and rates from their own steps.
    #[inline]
    pub fn dense(&self, step: &Step<N>, t: f64) -> Vector {
        let mut y = step.interpolate(t);
        self.fill(t, &mut y);
        y
    }

    /// The main step's tolerance with the coasting fingers' components left out (an infinite
    /// absolute tolerance: their scaled error is zero).
    pub fn main_tolerance(&self, tolerance: &Tolerance<N>) -> Tolerance<N> {
        let mut t = *tolerance;
        self.each_component(|_, m| t.absolute[m] = f64::INFINITY);
        t
    }
}

/// The (coasting vector, main vector) indices of the joint angles and rates of `hand`'s
/// finger k (0 or 1): the coasting vector is [q_a, q_b, q̇_a, q̇_b], the main one [x, ẋ, …].
#[inline]
fn components(hand: Hand, k: usize) -> [(usize, usize); 6] {
    let i = hand.fingers()[k];
    std::array::from_fn(|n| {
        let j = n % 3;
        if n < 3 {
            (3 * k + j, 3 * i + j)
        } else {
            (6 + 3 * k + j, DOF + 3 * i + j)
        }
    })
}

/// The fingers that coast from the current state, whose closed loop (with every contact
/// frame) is `s`: those of the first opened hand whose every finger is separated and either
/// asleep or farther than [`COAST_CLEARANCE`] from the object, the asleep ones excepted; none
/// while a hand is sampled or driven by a policy.
pub(super) fn fingers(sim: &Simulation, s: &ClosedLoop) -> Coasting {
    let d = &sim.data;
    // A sampled hand's or a policy's control instants are time events that end the main steps
    // and may change the vector field (new held measurements, new set points), at every control
    // period: the coasting integration would start afresh at each of them, and the main steps
    // could not grow.
    let periodic = d.samplers.iter().any(|s| s.is_some()) || d.policies.iter().any(|p| p.is_some());
    if !sim.options.coast || periodic {
        return None;
    }
    Hand::ALL.into_iter().find_map(|hand| {
        if !matches!(d.hands[hand.index()].mode, HandMode::Open { .. }) {
            return None;
        }
        let clear = hand.fingers().into_iter().all(|i| {
            !d.state.modes[i].touching()
                && (d.state.locked[i]
                    || clearance(&sim.model, i, &s.evaluation.contacts[i]) > COAST_CLEARANCE)
        });
        let awake = hand.fingers().map(|i| !d.state.locked[i]);
        (clear && awake.iter().any(|&a| a)).then_some((hand, awake))
    })
}

/// Makes the coasting steps cover the current time to `t1`: drops those that end before the
/// current time and steps on from the last (or afresh from the current state, with ẏ there
/// from the stepper), each step of the size its own error control chooses; returns the time
/// they reach: at least `t1`, or less when [`CAPACITY`] steps did not reach it.
pub(super) fn integrate(sim: &mut Simulation, t1: f64) -> Result<f64, SimError> {
    let Some(hand) = sim.workspace.coast.hand else {
        return Ok(t1);
    };
    let t = sim.data.state.time;
    let awake = sim.workspace.coast.fingers;
    let method = coast_method(&sim.options);
    // Either pair's steps up to `max_step`: the coasting fingers' steps sit at the stiff modes'
    // stability bound, and the extended pair's steps allowed up to twice `max_step` (as in the
    // main step) overshoot it as the motion decays: 16 % more evaluations in the presets.
    let max_step = sim.options.max_step;
    let coast = &mut sim.workspace.coast;
    if coast.going {
        // Drop the steps that end at or before t (keeping the one going on from t).
        let first = coast.steps[..coast.len]
            .iter()
            .position(|s| s.t1() > t)
            .unwrap_or(coast.len);
        coast.steps.copy_within(first..coast.len, 0);
        coast.len -= first;
    } else {
        let st = super::integrate::stepper(sim);
        let mut y = CoastVector::zeros();
        let mut dy = CoastVector::zeros();
        for k in 0..2 {
            for (c, m) in components(hand, k) {
                y[c] = st.y[m];
                if awake[k] {
                    dy[c] = st.dy[m];
                }
            }
        }
        let coast = &mut sim.workspace.coast;
        coast.controller = Some(sim.data.hands[hand.index()]);
        (coast.t_end, coast.y_end, coast.dy_end) = (t, y, dy);
        coast.previous = None;
        coast.start = t;
        coast.len = 0;
        coast.going = true;
    }
    let coast = &mut sim.workspace.coast;
    if coast.t_end >= t1 {
        return Ok(coast.t_end);
    }
    let tolerance = coast_tolerance(&sim.workspace.tolerance, hand, &awake);
    let mut field = Field::new(
        &sim.model,
        &sim.data.hands[hand.index()],
        hand,
        awake,
        method.evaluations(),
        &coast.y_end,
    );
    let mut f = |t: f64, y: &CoastVector, dy: &mut CoastVector| field.at(t, y, dy);
    let mut h = coast.step_size.min(max_step);
    let mut rejected = 0;
    let mut taken = 0;
    while coast.t_end < t1 && coast.len < CAPACITY {
        // The third point of the dense output is the start of the step that ends at t_end, of
        // the same integration (none before its first step).
        debug_assert!(coast
            .previous
            .is_none_or(|(t, ..)| coast.start <= t && t < coast.t_end));
        let step = &mut coast.steps[coast.len];
        let (t0, y0, dy0) = (coast.t_end, &coast.y_end, &coast.dy_end);
        match method {
            Method::Extended54 => {
                let previous = coast.previous.as_ref().map(|(t, y, dy)| (*t, y, dy));
                extended54_step_into(&mut f, t0, y0, dy0, h, previous, &tolerance, step)?;
            }
            _ => dopri5_step_into(&mut f, t0, y0, dy0, h, &tolerance, step)?,
        }
        if step.error > 1.0 {
            rejected += 1;
            h *= method.step_factor(step.error).min(0.9);
            if h < 1e-13 {
                return Err(SimError::Diverged {
                    time: coast.t_end,
                    quantity: "coasting step size [s] (the integrator cannot meet its tolerance)"
                        .into(),
                    value: h,
                });
            }
            continue;
        }
        coast.previous = Some((coast.t_end, coast.y_end, coast.dy_end));
        coast.t_end = step.t1();
        coast.y_end = step.y1;
        coast.dy_end = step.dy1;
        h = (h * method.step_factor(step.error)).min(max_step);
        coast.len += 1;
        taken += 1;
    }
    coast.step_size = h;
    let reached = coast.t_end;
    let evaluations = field.evaluations;
    let stats = &mut sim.data.stats;
    stats.coast_evaluations += evaluations;
    stats.coast_steps += taken;
    stats.coast_rejected += rejected;
    Ok(reached)
}

/// The pair the coasting fingers step by: the seven-stage 5(4) pair of extended stability
/// (`simulation.extended_stability`), with its three-point dense output through the step
/// before, else the Dormand–Prince 5(4) pair. The coasting fingers are the stiff part of the
/// system by construction (their freed distal joints, λ ≈ −k_v/I₃): the Dormand–Prince pair's
/// steps sit at its stability bound h |λ| ≈ 3.3 for most of their coasting, where the pair of
/// extended stability, bounded at about twice that, takes half as many steps of seven
/// evaluations instead of six.
fn coast_method(options: &super::Options) -> Method {
    if options.extended_stability {
        Method::Extended54
    } else {
        Method::DormandPrince54
    }
}

/// The coasting steps' tolerance: the main one's on the coasting fingers' angles and rates,
/// infinite on an asleep finger's, scaled so that each component weighs in the root-mean-square
/// error as it does in the main step's (whose mean runs over N components, this one's over C).
fn coast_tolerance(tolerance: &Tolerance<N>, hand: Hand, awake: &[bool; 2]) -> Tolerance<C> {
    let scale = (N as f64 / C as f64).sqrt();
    let mut absolute = CoastVector::repeat(f64::INFINITY);
    for k in (0..2).filter(|&k| awake[k]) {
        for (c, m) in components(hand, k) {
            absolute[c] = tolerance.absolute[m] * scale;
        }
    }
    Tolerance {
        relative: tolerance.relative * scale,
        absolute,
    }
}

/// The coasting fingers' vector field: their joint rates and the accelerations their
/// controller's torques give them, free of the object, q̈_i = M_i⁻¹ (u_i − C_i q̇_i − g_i); zero
/// for an asleep finger (held).
struct Field<'a> {
    model: &'a Model,
    controller: &'a GraspController,
    indices: [usize; 2],
    awake: [bool; 2],
    /// Whether the controller's finger models and gravity are the plant's (then it gets the
    /// plant's kinematics, as in the main evaluation).
    shares: bool,
    kinematics: [FingerKinematics; 2],
    dynamics: [FingerDynamics; 2],
    /// The link directions of each finger at the last step end, from which the inner stages
    /// rotate theirs.
    reference: [LinkDirections; 2],
    /// Each finger's inertia terms (its link parameters do not change over the main step).
    terms: [crate::model::finger::InertiaTerms; 2],
    output: ControlOutput,
    evaluations: u64,
    /// Evaluations of one step of the pair in use; the last is at its end.
    stages: u64,
}

impl<'a> Field<'a> {
    fn new(
        model: &'a Model,
        controller: &'a GraspController,
        hand: Hand,
        awake: [bool; 2],
        stages: u64,
        y: &CoastVector,
    ) -> Self {
        let indices = hand.fingers();
        let shares = controller.fingers == [model.fingers[indices[0]], model.fingers[indices[1]]]
            && controller.gravity == model.gravity;
        let mut field = Field {
            model,
            controller,
            indices,
            awake,
            shares,
            kinematics: [FingerKinematics::zeroed(); 2],
            dynamics: [FingerDynamics::zeroed(); 2],
            reference: [LinkDirections::zero(); 2],
            terms: indices.map(|i| model.fingers[i].inertia_terms()),
            output: ControlOutput::zeroed(),
            evaluations: 0,
            stages,
        };
        // Every finger's terms at the start (an asleep one's stay so: it is held).
        for k in 0..2 {
            field.finger(k, y, true);
        }
        field
    }

    /// Finger k's kinematics and dynamics at `y`: its link directions afresh (kept as the
    /// reference) or rotated from the reference.
    #[inline]
    fn finger(&mut self, k: usize, y: &CoastVector, fresh: bool) {
        let q = Vector3::new(y[3 * k], y[3 * k + 1], y[3 * k + 2]);
        let qd = Vector3::new(y[6 + 3 * k], y[6 + 3 * k + 1], y[6 + 3 * k + 2]);
        let directions = if fresh {
            Directions::Fresh(&mut self.reference[k])
        } else {
            Directions::Near(&self.reference[k])
        };
        self.model.fingers[self.indices[k]].evaluate_near_with(
            &self.terms[k],
            &q,
            &qd,
            self.model.gravity,
            directions,
            &mut self.kinematics[k],
            &mut self.dynamics[k],
        );
    }

    fn at(&mut self, t: f64, y: &CoastVector, dy: &mut CoastVector) -> Result<(), DynamicsError> {
        self.evaluations += 1;
        // The last stage of a step (its end) takes its directions afresh.
        let fresh = self.evaluations % self.stages == 0;
        for k in 0..2 {
            if self.awake[k] {
                self.finger(k, y, fresh);
            }
        }
        let m = HandMeasurement {
            time: t,
            angles: [y.fixed_rows::<3>(0).into(), y.fixed_rows::<3>(3).into()],
            rates: [y.fixed_rows::<3>(6).into(), y.fixed_rows::<3>(9).into()],
        };
        if self.shares {
            self.controller.update_from_into(
                &m,
                [&self.kinematics[0], &self.kinematics[1]],
                [&self.dynamics[0].gravity, &self.dynamics[1].gravity],
                &mut self.output,
            );
        } else {
            self.output = self.controller.update(&m);
        }
        *dy = CoastVector::zeros();
        for k in 0..2 {
            if !self.awake[k] {
                continue;
            }
            let acc = free_acceleration(&self.dynamics[k], &self.output.torques[k])
                .ok_or(DynamicsError::SingularConstraintSystem { time: t })?;
            for j in 0..3 {
                dy[3 * k + j] = y[6 + 3 * k + j];
                dy[6 + 3 * k + j] = acc[j];
            }
        }
        Ok(())
    }
}
