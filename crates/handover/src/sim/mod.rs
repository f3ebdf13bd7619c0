//! The simulation loop: plant, controllers and strategies, driven by an adaptive Dormand–Prince
//! integrator with event location and projection onto the constraints.
//!
//! [`Simulation::step`] is the list of stages, each in its own file:
//!
//! 1. [`time_events`]: where the step must end (the receiver's contact at t_0, the start of the
//!    transfer, the end of a ramp, a set-point kink, the end time).
//! 2. [`integrate`]: one Dormand–Prince 5(4) step of the closed loop
//!    ([`crate::closed_loop`]: the controllers read their hands' measurements inside every
//!    evaluation), clipped to that bound; a step that fails the tolerance is retried smaller.
//!    An opened hand clear of the object coasts ([`coast`]): its fingers are integrated first,
//!    by steps of their own, and the main step reads them from those steps' dense output.
//! 3. [`locate`]: every guard ([`crate::contact::Guard`]) at the step's end; if one fired, its
//!    first zero is located on the dense output (to [`Options::event_tolerance`]) and the step
//!    is redone to end just past it. The step's recorded instants go to the observers.
//! 4. [`project`]: positions and velocities back onto the active constraints when they drifted.
//! 5. [`resolve`]: after a located event, the contact modes and strategy phases are made
//!    consistent ([`crate::contact::ContactLaw`]: repair, impacts, the search over mode
//!    combinations); at a time event, the time events apply there and are resolved in turn.
//!    Then [`sleep`]: sleeping fingers whose wake guard fired or whose hand's set points changed
//!    wake; at a plain step end, opened fingers at rest and clear of the object fall asleep.
//!    The stepper restarts from the resolved state.
//! 6. [`publish`]: the events get the forces of the resolved state and go to the observers;
//!    the books (largest force angles, overlaps, motion) and the drop test.
//!
//! The [`Simulation`] holds the static model and options, one [`RunState`] with every mutable
//! variable of the run, and a workspace of derived quantities only.

mod coast;
pub mod event;
mod fork;
mod integrate;
mod locate;
pub mod options;
mod project;
mod publish;
mod resolve;
pub mod run_state;
mod sleep;
mod time_events;

pub use crate::closed_loop::{Vector, N};
pub use crate::contact::ModeReason;
pub use crate::dynamics::contact::clearance;
pub use event::{
    component_name, Event, EventKind, NoObserver, Observer, Report, Sample, SimError, SleepChange,
    Stats, Termination,
};
pub use fork::Prefix;
pub use options::{Budgets, Options};
pub use run_state::{ReceiverSetup, RunState};

use crate::closed_loop::ClosedLoop;
use crate::contact::ContactLaw;
use crate::control::{GraspController, HandMode};
use crate::integrate::Tolerance;
use crate::model::{Hand, Model};
use crate::state::State;
use crate::strategy::{Giver, GiverPhase, PhaseChange};

/// Derived quantities only: what the stages compute and reuse, never the run's state.
#[derive(Debug, Clone)]
struct Workspace {
    /// The closed-loop evaluation of the integrator's stages (kept across steps: a locked
    /// finger's kinematics are computed once).
    closed_loop: ClosedLoop,
    /// The closed-loop evaluation of the recorded instants.
    record: ClosedLoop,
    /// The integrator's tolerance, from the options at the start of the segment.
    tolerance: Tolerance<N>,
    /// The coasting fingers' own steps over the current main step.
    coast: coast::Coast,
    /// The stage derivatives of the last DOP853 step, for its dense output.
    stages: crate::integrate::Dop853Stages<N>,
    /// The closed-loop evaluation of a DOP853 step's dense-output stages (a copy of the stages'
    /// own, so that the step's last stage stays in `closed_loop`).
    dense_stage: ClosedLoop,
    /// The buffer each step is written into (taken for the step and put back).
    accepted: Option<Box<integrate::Accepted>>,
}

/// A simulation: the static model and options, the run's state, and a workspace.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The static model.
    pub model: Model,
    /// Options.
    pub options: Options,
    /// Every mutable variable of the run.
    pub data: RunState,
    workspace: Workspace,
    /// Where a [`Prefix`] stops: the step that lands here pauses before its resolution [s].
    pause_at: Option<f64>,
    /// A step paused before its resolution stage (a [`Prefix`]), finished first by the next
    /// run.
    paused: Option<fork::Paused>,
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
        Simulation::resume(model, options, RunState::new(state, hands, giver, receiver))
    }

    /// A simulation that goes on from a saved run state.
    pub fn resume(model: Model, options: Options, data: RunState) -> Self {
        Simulation {
            model,
            workspace: Workspace {
                closed_loop: ClosedLoop::zeroed(),
                record: ClosedLoop::zeroed(),
                tolerance: options.tolerance(),
                coast: coast::Coast::none(),
                stages: crate::integrate::Dop853Stages::zeroed(),
                dense_stage: ClosedLoop::zeroed(),
                accepted: Some(Box::new(integrate::Accepted::zeroed())),
            },
            options,
            data,
            pause_at: None,
            paused: None,
        }
    }

    /// Runs to the end time (or until the object drops or the run fails), feeding `obs`.
    pub fn run(&mut self, obs: &mut dyn Observer) -> Report {
        let termination = match self.run_segment(obs) {
            Ok(t) => t,
            Err(e) => {
                publish::after_failure(self, obs);
                Termination::Failed(e)
            }
        };
        let d = &self.data;
        Report {
            termination,
            start_time: d.start_time,
            end_time: d.state.time,
            stats: d.stats,
            events: d.events.clone(),
            last_motion: d.last_motion,
        }
    }

    fn run_segment(&mut self, obs: &mut dyn Observer) -> Result<Termination, SimError> {
        match self.paused.take() {
            // A prefix: its segment has begun; its events go to the observer, and the step it
            // stopped in is finished first.
            Some(p) => {
                for e in &self.data.events[..self.data.published] {
                    obs.event(e);
                }
                if let Some(end) = self.finish_step(&p.step, &p.end, &p.projection, obs)? {
                    return Ok(end);
                }
            }
            None => self.begin_segment(obs)?,
        }
        while self.data.state.time < self.options.end_time {
            if let Some(end) = self.step(obs)? {
                return Ok(end);
            }
        }
        Ok(Termination::EndTime)
    }

    /// One step, stage by stage; `Some` when the run ends here.
    fn step(&mut self, obs: &mut dyn Observer) -> Result<Option<Termination>, SimError> {
        options::check_budgets(self)?;
        let bound = time_events::next(self);
        // Written in place by the attempt (a step is some 3 kB: not returned by value, nor
        // cleared for each step), in the workspace's buffer, which is put back after the step.
        let mut step = self
            .workspace
            .accepted
            .take()
            .unwrap_or_else(|| Box::new(integrate::Accepted::zeroed()));
        let result = self.step_with(&mut step, bound, obs);
        self.workspace.accepted = Some(step);
        result
    }

    /// [`step`](Self::step) with the step written into `step`.
    fn step_with(
        &mut self,
        step: &mut integrate::Accepted,
        bound: f64,
        obs: &mut dyn Observer,
    ) -> Result<Option<Termination>, SimError> {
        if !integrate::attempt(self, bound, step)? {
            return Ok(None); // rejected: retried with a smaller size
        }
        let end = locate::first_event(self, step)?;
        integrate::advance(self, step, &end, obs)?;
        let projection = project::onto_constraints(self, &end)?;
        if end.at_time_event && self.pause_at == Some(end.time) {
            self.paused = Some(fork::Paused {
                step: *step,
                end,
                projection,
            });
            return Ok(None);
        }
        self.finish_step(step, &end, &projection, obs)
    }

    /// The stages of a step after its projection: resolution, sleep, the stepper's restart and
    /// publication.
    fn finish_step(
        &mut self,
        step: &integrate::Accepted,
        end: &locate::StepEnd,
        projection: &project::Projection,
        obs: &mut dyn Observer,
    ) -> Result<Option<Termination>, SimError> {
        let changed = resolve::at_step_end(self, end)?;
        let changed = sleep::at_step_end(self, end, changed)? || changed;
        integrate::restart(self, step, end, changed, projection)?;
        publish::at_step_end(self, &step.step, end, obs)
    }

    /// The start of a run segment: the initial events on a first run; on a resumed one (set
    /// points or the model may have been changed between segments: a hand opened, say) a fresh
    /// workspace and consistent contact modes; then the time events due now, and the stepper
    /// started from the state.
    fn begin_segment(&mut self, obs: &mut dyn Observer) -> Result<(), SimError> {
        self.workspace.tolerance = self.options.tolerance();
        if self.data.started {
            self.workspace.closed_loop = ClosedLoop::zeroed();
        } else {
            let m = self.data.state.hand_measurement(Hand::Giver);
            self.data.giver.start(&mut self.data.hands[0], &m);
            publish::log(
                self,
                EventKind::Phase(PhaseChange::Giver(GiverPhase::Grasping)),
            );
        }
        sleep::at_segment_start(self);
        resolve::modes(self)?;
        // Time events at the start time itself (a receiver in contact from t = 0, say).
        time_events::apply(self)?;
        resolve::modes(self)?;
        publish::events(self, obs)?;
        self.data.started = true;
        integrate::start(self)?;
        publish::begin_recording(self, obs)
    }

    /// The closed loop at the current state (counted as an evaluation).
    fn evaluate_now(&mut self) -> Result<ClosedLoop, SimError> {
        self.data.stats.evaluations += 1;
        Ok(ClosedLoop::at(
            &self.model,
            &self.data.hands,
            &self.data.state,
        )?)
    }

    fn law(&self) -> ContactLaw {
        ContactLaw::of(&self.model)
    }

    /// The event log so far.
    pub fn events(&self) -> &[Event] {
        &self.data.events
    }

    /// Integration counters so far.
    pub fn stats(&self) -> Stats {
        self.data.stats
    }

    /// The energy quadratures so far: [∫u·q̇ dt, ∫friction power dt, ∫W dt] [J].
    pub fn quadrature(&self) -> [f64; 3] {
        self.data.quadrature
    }

    /// Hands `hand` to a policy of one's own from its grasp on (the giver's at t = 0, the
    /// receiver's at t_0, each after the built-in grasp: f_d, references φ_i(t_c), the giver's
    /// estimator), in place of the built-in strategy; it is called at its control instants
    /// (exact time events). Set it before the run starts.
    pub fn set_policy(&mut self, hand: Hand, policy: Box<dyn crate::strategy::ControlPolicy>) {
        self.data.policies[hand.index()] = Some(crate::strategy::PolicyDriver::new(hand, policy));
    }

    /// Makes `hand` a digital controller sampled by `sampler` from its grasp on (the giver's at
    /// t = 0, the receiver's at t_0): its controller and strategy act at the sampler's control
    /// instants (exact time events) on its sensed measurement, its torques held between them.
    /// Set it before the run starts.
    pub fn set_sampler(&mut self, hand: Hand, sampler: crate::control::Sampler) {
        self.data.samplers[hand.index()] = Some(sampler);
    }

    /// Whether a hand is open.
    pub fn hand_open(&self, hand: Hand) -> bool {
        matches!(self.data.hands[hand.index()].mode, HandMode::Open { .. })
    }
}
