//! Shared prefixes: runs that differ only in their receiver are the same run until the receiver
//! arrives at t_0, so a parameter sweep over receiver keys can simulate the giver-alone part
//! once and continue each sample from it.
//!
//! Before t_0 the receiver's fingers are parked and locked, its controller idle and its
//! strategy waiting: nothing of the receiver enters the dynamics, the step bounds, the guards
//! or the books. A prefix is run up to the step that lands on t_0 and stopped *inside* that
//! step, after its projection and before its resolution (the time events at t_0: the
//! receiver's contact). A fork takes the prefix with the sample's receiver (controller,
//! strategy, placements) and options, and finishes that step as the sample's own run would.
//! The forked run is therefore the sample's run, bit for bit: the same events, steps, forces
//! and outcome (`tests/fork.rs` compares them).
//!
//! A second, longer prefix serves the runs whose receivers differ only in what they do from the
//! start of the transfer t_start on (the load rate and cap, the cue, the behaviour among those
//! that take the load from t_start: [`crate::strategy::ReceiverParams::same_until_transfer`]):
//! from t_0 to t_start such a receiver only holds the object with f_init, so these runs are the
//! same run up to t_start. That prefix is the first one continued to the step that lands on
//! t_start, stopped there in the same way; a fork takes it with the sample's receiver
//! parameters and options.

use super::integrate::Accepted;
use super::locate::StepEnd;
use super::project::Projection;
use super::{NoObserver, Options, Simulation};
use crate::control::HandMode;
use crate::model::Hand;
use crate::strategy::ReceiverPhase;

/// A step stopped after its projection, before its resolution stage.
#[derive(Debug, Clone, Copy)]
pub(super) struct Paused {
    pub step: Accepted,
    pub end: StepEnd,
    pub projection: Projection,
}

/// The options with the end time left out (it does not act before t_0 as long as it lies
/// after it).
fn without_end(mut o: Options) -> Options {
    o.end_time = 0.0;
    o
}

impl Simulation {
    /// When the receiver arrives (t_0 [s]), if nothing of it can act before then: a continuous
    /// receiver (not sampled, no policy of one's own), idle, approaching, with no set-point kink
    /// or strategy time event before its arrival, in a run not yet started that records nothing.
    fn receiver_arrival(&self) -> Option<f64> {
        let d = &self.data;
        let r = d.receiver.as_ref()?;
        let t = d.state.time;
        let t0 = r.contact_time;
        let hand = &d.hands[Hand::Receiver.index()];
        let quiet = |next: Option<f64>| next.is_none_or(|k| k >= t0);
        let ok = !d.started
            && d.stepper.is_none()
            && t0 > t
            && t0 < self.options.end_time
            && self.options.record_interval.is_none()
            && r.strategy.phase == ReceiverPhase::Approaching
            && d.samplers[Hand::Receiver.index()].is_none()
            && d.policies.iter().all(Option::is_none)
            && hand.mode == HandMode::Idle
            && hand.held.is_none()
            && quiet(hand.next_kink(t))
            && quiet(
                d.strategy(Hand::Receiver)
                    .and_then(|s| s.next_time_event(t)),
            );
        ok.then_some(t0)
    }

    /// The instant t_start up to which this run and `other` are the same run because their
    /// receivers differ at most in what they do from the start of the transfer on: they share
    /// the prefix to t_0 ([`shared_prefix_end`](Self::shared_prefix_end)), the receivers' placements,
    /// contact time and controllers are equal, and their parameters act the same until t_start
    /// ([`crate::strategy::ReceiverParams::same_until_transfer`]), which lies before both runs'
    /// end times. `None` otherwise.
    pub fn transfer_prefix_end(&self, other: &Simulation) -> Option<f64> {
        self.shared_prefix_end(other)?;
        let (a, b) = (self.data.receiver.as_ref()?, other.data.receiver.as_ref()?);
        let t1 = a.strategy.params.same_until_transfer(&b.strategy.params)?;
        let receiver = Hand::Receiver.index();
        let same = t1 > a.contact_time
            && t1 < self.options.end_time
            && t1 < other.options.end_time
            && a.placements == b.placements
            && a.joint_angles == b.joint_angles
            && a.contact_time == b.contact_time
            && a.strategy.phase == b.strategy.phase
            && a.strategy.cue_time == b.strategy.cue_time
            && a.strategy.detector == b.strategy.detector
            && self.data.hands[receiver] == other.data.hands[receiver];
        same.then_some(t1)
    }

    /// The instant t_0 up to which this run and `other` are the same run, if they are: neither
    /// started, recording nothing, the same model, options (the end time aside, both after
    /// t_0), state, giver (strategy, controller, sampling) and start, and each a receiver that
    /// cannot act before it arrives at the same t_0. `None` when anything else differs.
    pub fn shared_prefix_end(&self, other: &Simulation) -> Option<f64> {
        let t0 = self.receiver_arrival()?;
        let (a, b) = (&self.data, &other.data);
        let giver = Hand::Giver.index();
        let same = other.receiver_arrival() == Some(t0)
            && self.model == other.model
            && without_end(self.options) == without_end(other.options)
            && a.state == b.state
            && a.quadrature == b.quadrature
            && a.hands[giver] == b.hands[giver]
            && a.giver == b.giver
            && a.samplers[giver] == b.samplers[giver]
            && a.start_time == b.start_time
            && a.next_record == b.next_record
            && a.events.is_empty()
            && b.events.is_empty();
        same.then_some(t0)
    }
}

/// A run stopped at the receiver's arrival t_0, inside the step that lands there (before the
/// time events at t_0 apply), from which runs that differ from it only in their receiver go on;
/// and, when its receiver only holds the object until the start of the transfer, the same run
/// stopped in the same way at t_start, from which runs whose receivers differ only from then on
/// go on.
#[derive(Debug, Clone)]
pub struct Prefix {
    /// The run as built, not started.
    start: Simulation,
    /// The run stopped at t_0.
    paused: Simulation,
    /// t_0 [s].
    arrival: f64,
    /// The run continued from `paused` and stopped at the start of the transfer t_start, and
    /// t_start [s], when its receiver only holds the object until then.
    transfer: Option<(Simulation, f64)>,
}

impl Prefix {
    /// `sim` simulated up to its receiver's arrival. `None` when it cannot share a prefix (see
    /// [`Simulation::shared_prefix_end`]), or ends or fails before t_0, or no step lands there.
    pub fn of(sim: &Simulation) -> Option<Prefix> {
        let arrival = sim.receiver_arrival()?;
        let mut paused = sim.clone();
        let mut obs = NoObserver;
        paused.begin_segment(&mut obs).ok()?;
        run_to_pause(&mut paused, arrival)?;
        let transfer = continued_to_transfer(sim, &paused);
        Some(Prefix {
            start: sim.clone(),
            paused,
            arrival,
            transfer,
        })
    }

    /// The receiver's arrival t_0, where the prefix stops [s].
    pub fn arrival(&self) -> f64 {
        self.arrival
    }

    /// `sample`'s run continued from this prefix, when the two share it: from the longer
    /// prefix at t_start when [`Simulation::transfer_prefix_end`] is t_start (its state, the
    /// base's receiver controller as it stands there, `sample`'s receiver parameters and
    /// options), else from t_0 when [`Simulation::shared_prefix_end`] is t_0 (the prefix's state
    /// with `sample`'s receiver: controller, strategy and placements, and options). Running it
    /// finishes the paused step and goes on to `sample`'s end, as `sample`'s own run would; its
    /// observer first gets the prefix's events. It records no samples (neither run records),
    /// and it is run as it is: a sampler, a policy or a record interval set on it afterwards
    /// would start mid-step (and, forked at t_start, after the receiver's grasp at t_0).
    pub fn fork(&self, sample: &Simulation) -> Option<Simulation> {
        self.fork_from(sample).map(|(_, sim)| sim)
    }

    /// The start of the transfer t_start where the longer prefix stops, when the base's
    /// receiver only holds the object until then (see the module's documentation) [s].
    pub fn transfer_start(&self) -> Option<f64> {
        self.transfer.as_ref().map(|(_, t1)| *t1)
    }

    /// [`fork`](Self::fork), with the instant the run goes on from: t_start when `sample`'s
    /// receiver differs from the base's only in what it does from the start of the transfer on
    /// ([`Simulation::transfer_prefix_end`]; the run is the longer prefix with the sample's
    /// receiver parameters and options), else t_0.
    pub fn fork_from(&self, sample: &Simulation) -> Option<(f64, Simulation)> {
        if let Some((paused, t1)) = &self.transfer {
            if self.start.transfer_prefix_end(sample) == Some(*t1) {
                let mut sim = with_options(paused, sample);
                if let (Some(r), Some(s)) = (sim.data.receiver.as_mut(), &sample.data.receiver) {
                    r.strategy.params = s.strategy.params.clone();
                }
                return Some((*t1, sim));
            }
        }
        if self.start.shared_prefix_end(sample) != Some(self.arrival) {
            return None;
        }
        let mut sim = with_options(&self.paused, sample);
        let receiver = Hand::Receiver.index();
        sim.data.hands[receiver] = sample.data.hands[receiver];
        sim.data.receiver = sample.data.receiver.clone();
        // The receiver's controller is the sample's: whether it has the plant's finger models
        // is found again.
        sim.workspace
            .closed_loop
            .forget_kinematics_sharing(Hand::Receiver);
        sim.workspace
            .record
            .forget_kinematics_sharing(Hand::Receiver);
        Some((self.arrival, sim))
    }
}

/// A copy of the paused run `paused` with `sample`'s options (and the tolerance they give).
fn with_options(paused: &Simulation, sample: &Simulation) -> Simulation {
    let mut sim = paused.clone();
    sim.options = sample.options;
    sim.workspace.tolerance = sample.options.tolerance();
    sim
}

/// `paused` (`sim` stopped at t_0) continued to the start of the transfer and stopped inside the
/// step that lands there, when `sim`'s receiver only holds the object until then; with t_start.
fn continued_to_transfer(sim: &Simulation, paused: &Simulation) -> Option<(Simulation, f64)> {
    let t1 = sim.transfer_prefix_end(sim)?;
    let mut run = paused.clone();
    let mut obs = NoObserver;
    let p = run.paused.take()?;
    match run.finish_step(&p.step, &p.end, &p.projection, &mut obs) {
        Ok(None) => {}
        Ok(Some(_)) | Err(_) => return None,
    }
    run_to_pause(&mut run, t1)?;
    Some((run, t1))
}

/// Steps `run` (its segment begun) until the step that lands on `at` pauses it before its
/// resolution; `None` when it ends, fails or passes `at` without pausing.
fn run_to_pause(run: &mut Simulation, at: f64) -> Option<()> {
    let mut obs = NoObserver;
    run.pause_at = Some(at);
    while run.paused.is_none() && run.data.state.time < at {
        match run.step(&mut obs) {
            Ok(None) => {}
            Ok(Some(_)) | Err(_) => return None,
        }
    }
    run.pause_at = None;
    run.paused.as_ref().map(|_| ())
}
