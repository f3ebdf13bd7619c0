//! Every mutable variable of a run, in one value grouped by the stage that writes it (like
//! MuJoCo's `mjData`): clone it to save a run, put it back to resume it.

use super::event::{Event, Stats};
use crate::closed_loop::Vector;
use crate::contact::GuardValues;
use crate::control::{GraspController, HandMeasurement, HandMode, Sampler};
use crate::model::Hand;
use crate::model::FINGERS;
use crate::placement::Placement;
use crate::state::State;
use crate::strategy::policy::{note_phase, HandStrategy, PolicyDriver};
use crate::strategy::{Giver, PhaseChange, Receiver};
use nalgebra::Vector3;

/// The receiver's part of a scenario: its state machine, placements and contact time t_0.
#[derive(Debug, Clone, PartialEq)]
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

/// The state of the stepper between two steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepper {
    /// The next step size to try [s].
    pub step_size: f64,
    /// The pair the next step is taken with.
    pub method: crate::integrate::Method,
    /// y = [x, ẋ, quadratures] at the current state.
    pub y: Vector,
    /// ẏ there.
    pub dy: Vector,
    /// The guards there.
    pub guards: GuardValues,
    /// The next instant this segment records (None: it records nothing).
    pub next_record: Option<f64>,
    /// The hand that coasts in the next step, if any, and which of its fingers do (an asleep
    /// one does not).
    pub coasting: Option<(crate::model::Hand, [bool; 2])>,
    /// The start of the last step (its instant, y and ẏ) when the next step is by the pair of
    /// extended stability and the vector field did not change at the last step's end: the next
    /// step's solution goes on from it, and that pair interpolates its dense output through it.
    pub previous: Option<(f64, Vector, Vector)>,
    /// The hand-overs from the 8(5,3) pair at its largest step to the 5(4) pair so far.
    pub switching: Switching,
}

/// What the stepper remembers of its hand-overs from the 8(5,3) pair, once that pair's steps
/// reach their largest, to the 5(4) pair. Where the 5(4) pair's error bounds its first step
/// there well below the largest (so that it hands the stepping straight back), the 8(5,3) pair
/// goes on at its largest step for twice as many steps as before the last hand-over, up to
/// [`HOLD_DOUBLINGS`] doublings, before it hands over again. So the pairs do not alternate step
/// by step where the 8(5,3) pair meets the tolerance at its largest step and the 5(4) pair does
/// not (its first step after a hand-over is then often rejected).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Switching {
    /// Whether the last step was the 5(4) pair's first after a hand-over.
    pub probing: bool,
    /// Consecutive hand-overs after which the 5(4) pair handed the stepping straight back (at
    /// most [`HOLD_DOUBLINGS`]).
    pub failures: u32,
    /// The 8(5,3) pair's steps at its largest since it last took the stepping over.
    pub held: u32,
}

/// The most doublings of the 8(5,3) pair's steps at its largest between hand-overs: it goes on
/// for at most 2⁴ − 1 = 15 steps before it hands over again.
pub const HOLD_DOUBLINGS: u32 = 4;

impl Switching {
    /// Whether the 8(5,3) pair, its next step at its largest, hands over to the 5(4) pair now
    /// (and counts the step when it does not).
    pub fn hands_over(&mut self) -> bool {
        if self.held + 1 < 1 << self.failures {
            self.held += 1;
            false
        } else {
            self.held = 0;
            self.probing = true;
            true
        }
    }

    /// After an accepted step of the 5(4) pair: whether it hands the stepping back to the 8(5,3)
    /// pair (`back`). Handing back at the first step after a hand-over counts as a failed one;
    /// a step that does not hand back ends the sequence of failures.
    pub fn after_five_four(&mut self, back: bool) {
        let first = std::mem::take(&mut self.probing);
        if !back {
            self.failures = 0;
        } else {
            if first {
                self.failures = (self.failures + 1).min(HOLD_DOUBLINGS);
            }
            self.held = 0;
        }
    }
}

/// Every mutable variable of a run.
#[derive(Debug, Clone)]
pub struct RunState {
    // --- integrate (t, x, ẋ), project (x, ẋ) and resolve (modes, rolling constants) ---
    /// The plant state.
    pub state: State,
    /// The energy quadratures [∫u·q̇ dt, ∫friction power dt, ∫W dt] [J].
    pub quadrature: [f64; 3],
    /// The stepper (None before a segment starts: it restarts from the state).
    pub(crate) stepper: Option<Stepper>,

    // --- time events and resolve: the hands and their strategies ---
    /// Controllers of the giver (fingers 1, 2) and the receiver (fingers 3, 4).
    pub hands: [GraspController; 2],
    /// The giver's strategy.
    pub giver: Giver,
    /// The receiver, if there is one.
    pub receiver: Option<ReceiverSetup>,
    /// Per hand (giver, receiver): a policy of one's own that replaces the built-in strategy
    /// from the hand's grasp on (the giver's at t = 0, the receiver's at t_0).
    pub policies: [Option<PolicyDriver>; 2],
    /// Per hand (giver, receiver): its sampling clock and sensors when it is a digital
    /// controller (None: continuous, exact measurements).
    pub samplers: [Option<Sampler>; 2],

    // --- resolve and publish: per-contact bookkeeping ---
    /// Per contact: whether a sliding contact has slipped measurably since it began to slide
    /// (only then does its slip velocity's zero crossing mean that slip stopped).
    pub(crate) slip_armed: [bool; FINGERS],
    /// Per finger: whether its current overlap with the object (off its face) was reported.
    pub(crate) overlap_reported: [bool; FINGERS],

    // --- sleep: fingers at rest away from the object, held still until a guard wakes them ---
    /// Per finger: whether it sleeps (it is then also `state.locked`).
    pub(crate) sleeping: [bool; FINGERS],
    /// Per sleeping finger: its hand's mode (the set points) when it fell asleep.
    pub(crate) sleep_mode: [HandMode; FINGERS],

    // --- publish: the books ---
    /// Every event so far.
    pub(crate) events: Vec<Event>,
    /// Events already given their forces and passed to the observer.
    pub(crate) published: usize,
    /// The next instant to record, kept across run segments.
    pub(crate) next_record: Option<f64>,
    /// Integration counters.
    pub(crate) stats: Stats,
    /// The last instant at which a speed was at or above the settle threshold.
    pub(crate) last_motion: Option<f64>,
    /// The time the run started.
    pub(crate) start_time: f64,
    /// Whether the run has started (its first segment's initial events are applied).
    pub(crate) started: bool,
}

impl RunState {
    /// A run about to start from `state`.
    pub fn new(
        state: State,
        hands: [GraspController; 2],
        giver: Giver,
        receiver: Option<ReceiverSetup>,
    ) -> Self {
        RunState {
            state,
            quadrature: [0.0; 3],
            stepper: None,
            hands,
            giver,
            receiver,
            policies: [None, None],
            samplers: [None, None],
            slip_armed: [false; FINGERS],
            overlap_reported: [false; FINGERS],
            sleeping: [false; FINGERS],
            sleep_mode: [HandMode::Idle; FINGERS],
            events: Vec::new(),
            published: 0,
            next_record: None,
            stats: Stats::default(),
            last_motion: None,
            start_time: state.time,
            started: false,
        }
    }

    /// Per finger: whether it sleeps: at rest under an opened hand, separated and clear of the
    /// object, its state frozen (held still and out of the dynamics) until its clearance falls
    /// below [`crate::contact::guard::WAKE_CLEARANCE`] or its hand's set points change.
    pub fn sleeping(&self) -> [bool; FINGERS] {
        self.sleeping
    }

    /// The receiver's built-in state machine, if there is a receiver.
    pub fn receiver_strategy(&self) -> Option<&Receiver> {
        self.receiver.as_ref().map(|r| &r.strategy)
    }

    /// The strategy acting for `hand` (its policy if it has one, else the built-in one); None
    /// for a receiver that is not there.
    pub fn strategy(&self, hand: Hand) -> Option<&dyn HandStrategy> {
        let k = hand.index();
        match (hand, &self.policies[k]) {
            (Hand::Receiver, _) if self.receiver.is_none() => None,
            (_, Some(p)) => Some(p),
            (Hand::Giver, None) => Some(&self.giver),
            (Hand::Receiver, None) => self.receiver.as_ref().map(|r| &r.strategy as _),
        }
    }

    /// Calls `f` with the strategy acting for `hand` and its controller.
    pub(crate) fn with_strategy<R>(
        &mut self,
        hand: Hand,
        f: impl FnOnce(&mut dyn HandStrategy, &mut GraspController) -> R,
    ) -> Option<R> {
        let k = hand.index();
        let controller = &mut self.hands[k];
        match (hand, &mut self.policies[k]) {
            (Hand::Receiver, _) if self.receiver.is_none() => None,
            (_, Some(p)) => Some(f(p, controller)),
            (Hand::Giver, None) => Some(f(&mut self.giver, controller)),
            (Hand::Receiver, None) => self
                .receiver
                .as_mut()
                .map(|r| f(&mut r.strategy, controller)),
        }
    }

    /// What `hand`'s controller and strategy see now: the measurement a sampled hand holds
    /// since its last control instant, else the plant's joint angles and rates.
    pub fn measurement(&self, hand: Hand) -> HandMeasurement {
        match &self.hands[hand.index()].held {
            Some(h) => h.measurement,
            None => self.state.hand_measurement(hand),
        }
    }

    /// Control calls made so far by `hand`'s policy (None: it has none).
    pub fn policy_calls(&self, hand: Hand) -> Option<u64> {
        self.policies[hand.index()].as_ref().map(|p| p.calls)
    }

    /// A phase change at `time`: a policy's is recorded in the built-in machine's books too
    /// (phase, release and cue times), which the built-in strategies keep themselves.
    pub(crate) fn note_phase(&mut self, hand: Hand, change: PhaseChange, time: f64) {
        if self.policies[hand.index()].is_some() {
            let receiver = self.receiver.as_mut().map(|r| &mut r.strategy);
            note_phase(&mut self.giver, receiver, change, time);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Switching, HOLD_DOUBLINGS};

    /// The 8(5,3) pair's steps at its largest before each hand-over, when every hand-over fails
    /// (the 5(4) pair's first step hands straight back): 0, 1, 3, 7, then 15 at most; one
    /// hand-over that holds starts the doubling again.
    #[test]
    fn failed_hand_overs_double_the_high_order_pairs_steps_at_its_largest() {
        let mut s = Switching::default();
        let mut held_before = Vec::new();
        for _ in 0..7 {
            let mut held = 0;
            while !s.hands_over() {
                held += 1;
            }
            held_before.push(held);
            s.after_five_four(true);
        }
        assert_eq!(held_before, [0, 1, 3, 7, 15, 15, 15]);
        assert_eq!(s.failures, HOLD_DOUBLINGS);
        // A 5(4) step that hands back without a hand-over before it is no failure of one.
        s.after_five_four(true);
        assert_eq!(s.failures, HOLD_DOUBLINGS);
        // The 5(4) pair goes on after a hand-over: the next one comes at once.
        while !s.hands_over() {}
        s.after_five_four(false);
        assert_eq!(s, Switching::default());
        assert!(s.hands_over());
    }
}
