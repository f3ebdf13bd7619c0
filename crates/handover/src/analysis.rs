//! Analysis of simulated states: the paper's equilibrium relations (9)–(15) (one hand) and
//! (16)–(23) (two hands), the Lyapunov function (24) and its dissipation (25), and the outcome
//! of a run.
//!
//! Forces f_i, λ_i are the multipliers the dynamics computed at the state; N̂_i and m̂ are the
//! controllers' estimates; Y_i are the contact heights. Eq. (14) is read with f_d / r, like (20)
//! (the printed 2r is a misprint, MODEL.md §9).

use crate::control::{GraspController, HandMode, LoadLaw};
use crate::dynamics::{self, DynamicsError, Evaluation};
use crate::model::{Model, FINGERS};
use crate::sim::{Report, Simulation, Termination};
use crate::state::State;
use nalgebra::Vector2;
use serde::Serialize;

/// One equilibrium relation evaluated at a state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Relation {
    /// The paper's equation, e.g. `(9) i=1`.
    pub equation: String,
    /// What it says.
    pub meaning: &'static str,
    /// Left side.
    pub lhs: f64,
    /// Right side.
    pub rhs: f64,
    /// |lhs − rhs| relative to the largest term of the relation.
    pub residual: f64,
}

impl Relation {
    fn new(equation: String, meaning: &'static str, lhs: f64, rhs: f64, scale: f64) -> Self {
        let scale = scale.max(lhs.abs()).max(rhs.abs()).max(f64::MIN_POSITIVE);
        Relation {
            equation,
            meaning,
            lhs,
            rhs,
            residual: (lhs - rhs).abs() / scale,
        }
    }

    /// Whether the residual is within `tolerance`.
    pub fn holds(&self, tolerance: f64) -> bool {
        self.residual <= tolerance
    }
}

/// Evaluates the closed loop (both controllers, then the dynamics) at `state`.
pub fn closed_loop_evaluation(
    model: &Model,
    hands: &[GraspController; 2],
    state: &State,
) -> Result<Evaluation, DynamicsError> {
    let out = [0, 1].map(|h| hands[h].update(&state.hand_measurement(h)));
    let torques = [
        out[0].torques[0],
        out[0].torques[1],
        out[1].torques[0],
        out[1].torques[1],
    ];
    dynamics::evaluate(model, state, &torques)
}

/// The per-finger relations (9)/(16) and (10)/(17) and (12) for the fingers (a, b) of one hand
/// that carries `load_share` of the weight in its equilibrium (1: the whole weight, 0: none).
#[allow(clippy::too_many_arguments)]
fn finger_relations(
    out: &mut Vec<Relation>,
    model: &Model,
    state: &State,
    e: &Evaluation,
    hand: &GraspController,
    fingers: [usize; 2],
    grip: f64,
    load_share: f64,
    numbers: (&str, &str),
) {
    let r = model.fingers[fingers[0]].tip_radius;
    let tips = fingers.map(|i| e.kinematics[i].tip);
    let span = tips[1] - tips[0];
    let weight = model.object.mass * model.gravity;
    let up = Vector2::new(0.0, 1.0);
    let est = hand
        .update(&state.hand_measurement(fingers[0] / 2))
        .tangential_estimates;
    for (k, &i) in fingers.iter().enumerate() {
        let sign = if k == 0 { 1.0 } else { -1.0 };
        let c = &e.contacts[i];
        // (9)/(16) along the normal, (10)/(17) along the tangent.
        for (number, direction, force, meaning) in [
            (
                numbers.0,
                c.normal,
                e.normal_force[i],
                "normal force: grip plus share of the weight",
            ),
            (
                numbers.1,
                c.tangent,
                e.tangential_force[i],
                "tangential force: grip plus share of the weight",
            ),
        ] {
            let grip_part = sign * grip / (2.0 * r) * direction.dot(&span);
            let load_part = load_share * 0.5 * weight * direction.dot(&up);
            out.push(Relation::new(
                format!("{number} i={}", i + 1),
                meaning,
                force,
                grip_part + load_part,
                grip_part.abs().max(load_part.abs()),
            ));
        }
        out.push(Relation::new(
            format!("(12) i={}", i + 1),
            "tangential estimate equals minus the tangential force",
            est[k],
            -e.tangential_force[i],
            weight,
        ));
    }
}

fn grip_now(hand: &GraspController, state: &State, hand_index: usize) -> f64 {
    hand.update(&state.hand_measurement(hand_index)).grip_force
}

/// Relations (9)–(15) for the hand `hand_index` (0 giver, 1 receiver) holding the object alone.
pub fn one_hand_relations(
    model: &Model,
    state: &State,
    hands: &[GraspController; 2],
    hand_index: usize,
) -> Result<Vec<Relation>, DynamicsError> {
    let e = closed_loop_evaluation(model, hands, state)?;
    let hand = &hands[hand_index];
    let fingers = [2 * hand_index, 2 * hand_index + 1];
    let m = state.hand_measurement(hand_index);
    let grip = grip_now(hand, state, hand_index);
    let r = model.fingers[fingers[0]].tip_radius;
    let weight = model.object.mass * model.gravity;
    let theta = state.object_angle();
    let y = fingers.map(|i| e.contacts[i].point_in_object.y);
    let est = hand.update(&m).tangential_estimates;
    let mut out = Vec::new();
    finger_relations(
        &mut out,
        model,
        state,
        &e,
        hand,
        fingers,
        grip,
        1.0,
        ("(9)", "(10)"),
    );
    let t1 = grip * (y[0] - y[1]);
    let t2 = 0.5 * weight * theta.sin() * (y[0] + y[1]);
    out.push(Relation::new(
        "(11)".into(),
        "moment balance of the object",
        t1 + t2,
        0.0,
        t1.abs().max(t2.abs()),
    ));
    if let Some(mhat) = hand.mass_estimate(&m.angles) {
        out.push(Relation::new(
            "(13)".into(),
            "mass estimate equals the object's mass",
            mhat,
            model.object.mass,
            model.object.mass,
        ));
    }
    out.push(Relation::new(
        "(14)".into(),
        "sum of tangential estimates (read with f_d / r)",
        est[0] + est[1],
        grip / r * (y[0] - y[1]),
        weight,
    ));
    out.push(Relation::new(
        "(15)".into(),
        "difference of tangential estimates carries the weight",
        est[1] - est[0],
        weight * theta.cos(),
        weight,
    ));
    Ok(out)
}

/// Relations (16)–(23) with both hands in contact: the receiver (fingers 3, 4) with grip
/// f_init and no load term, the giver (fingers 1, 2) with f_d and its estimator.
pub fn two_hand_relations(
    model: &Model,
    state: &State,
    hands: &[GraspController; 2],
) -> Result<Vec<Relation>, DynamicsError> {
    let e = closed_loop_evaluation(model, hands, state)?;
    let m = [state.hand_measurement(0), state.hand_measurement(1)];
    let f_d = grip_now(&hands[0], state, 0);
    let f_init = grip_now(&hands[1], state, 1);
    let r = model.fingers[0].tip_radius;
    let weight = model.object.mass * model.gravity;
    let theta = state.object_angle();
    let y: [f64; FINGERS] = std::array::from_fn(|i| e.contacts[i].point_in_object.y);
    let est = [hands[0].update(&m[0]), hands[1].update(&m[1])].map(|o| o.tangential_estimates);
    let mut out = Vec::new();
    finger_relations(
        &mut out,
        model,
        state,
        &e,
        &hands[1],
        [2, 3],
        f_init,
        0.0,
        ("(16)", "(17)"),
    );
    finger_relations(
        &mut out,
        model,
        state,
        &e,
        &hands[0],
        [0, 1],
        f_d,
        1.0,
        ("(16)", "(17)"),
    );
    if let Some(mhat) = hands[0].mass_estimate(&m[0].angles) {
        out.push(Relation::new(
            "(18)".into(),
            "giver's mass estimate equals the object's mass",
            mhat,
            model.object.mass,
            model.object.mass,
        ));
    }
    let a = f_d * (y[0] - y[1]);
    let b = f_init * (y[2] - y[3]);
    let c = 0.5 * weight * theta.sin() * (y[0] + y[1]);
    out.push(Relation::new(
        "(19)".into(),
        "moment balance of the object with both hands",
        a + b + c,
        0.0,
        a.abs().max(b.abs()).max(c.abs()),
    ));
    out.push(Relation::new(
        "(20)".into(),
        "sum of the giver's tangential estimates",
        est[0][0] + est[0][1],
        f_d / r * (y[0] - y[1]),
        weight,
    ));
    out.push(Relation::new(
        "(21)".into(),
        "the giver's tangential estimates carry the weight",
        est[0][1] - est[0][0],
        weight * theta.cos(),
        weight,
    ));
    out.push(Relation::new(
        "(22)".into(),
        "the receiver's tangential estimates are equal",
        est[1][0],
        est[1][1],
        weight,
    ));
    out.push(Relation::new(
        "(23)".into(),
        "the receiver's tangential estimates balance its grip offset",
        2.0 * est[1][0],
        f_init / r * (y[2] - y[3]),
        weight,
    ));
    Ok(out)
}

/// The Lyapunov function (24), generalised to any set of hands with constant set points:
///
/// V = ½ ẋᵀ M_s ẋ + Σ_i γ_i N̂_i²/2 + Σ_hands (f_d / 4r) ‖p_ta − p_tb‖² + U_load + m_o g y_o,
///
/// with U_load = γ_M m̂²/2 for a hand whose estimator runs and −(m g / 2)(y_ta + y_tb) for a
/// constant load term m. With one estimating hand this equals the paper's (24) up to a constant
/// (γ_M (m_o − m̂)²/2 + m_o g Δy differs from γ_M m̂²/2 + m_o g y_o by a constant along (8)).
/// An opening hand contributes its task-space springs; an idle hand's fingers their gravity.
/// Along a constant-parameter phase dV/dt = −W − (friction power) (eq. 25).
pub fn lyapunov(model: &Model, state: &State, hands: &[GraspController; 2]) -> f64 {
    let mut v = dynamics::kinetic_energy(model, state)
        + model.object.mass * model.gravity * state.object_position().y;
    for (h, hand) in hands.iter().enumerate() {
        let m = state.hand_measurement(h);
        let fingers = [2 * h, 2 * h + 1];
        let tips = [0, 1].map(|k| hand.fingers[k].tip_position(&m.angles[k]));
        match hand.mode {
            HandMode::Idle => {
                for i in fingers {
                    if !state.locked[i] {
                        v += model.fingers[i]
                            .potential_energy(&state.joint_angles(i), model.gravity);
                    }
                }
            }
            HandMode::Grasp => {
                let out = hand.update(&m);
                let r = hand.fingers[0].tip_radius;
                for n in out.tangential_estimates {
                    v += 0.5 * hand.gains.tangential_gain * n * n;
                }
                v += out.grip_force / (4.0 * r) * (tips[0] - tips[1]).norm_squared();
                v += match hand.load {
                    LoadLaw::Estimator { .. } => {
                        0.5 * hand.gains.estimator_gain * out.load * out.load
                    }
                    _ => -0.5 * out.load * model.gravity * (tips[0].y + tips[1].y),
                };
            }
            HandMode::Open {
                targets,
                orientations,
            } => {
                let o = &hand.opening;
                for k in 0..2 {
                    v += 0.5 * o.stiffness * (targets[k] - tips[k]).norm_squared();
                    let phi = crate::model::Finger::orientation(&m.angles[k]);
                    v += 0.5 * o.orientation_stiffness * (phi - orientations[k]).powi(2);
                }
            }
        }
    }
    v
}

/// The outcome of a hand-over run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The giver's fingers no longer touch the object and the receiver holds it at rest at the
    /// end.
    HandedOver,
    /// The giver's fingers still touch the object at the end.
    GiverKept,
    /// The object left the hands.
    Dropped,
    /// The giver let go; the object is touched but not held at rest by the receiver.
    Unsettled,
}

impl Outcome {
    /// snake_case name, as in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::HandedOver => "handed_over",
            Outcome::GiverKept => "giver_kept",
            Outcome::Dropped => "dropped",
            Outcome::Unsettled => "unsettled",
        }
    }
}

/// Classifies a finished run from its simulated state (None when the run failed).
pub fn outcome(sim: &Simulation, report: &Report) -> Option<Outcome> {
    match report.termination {
        Termination::Failed(_) => return None,
        Termination::Dropped => return Some(Outcome::Dropped),
        Termination::EndTime => {}
    }
    let s = &sim.state;
    let touching = |i: usize| s.modes[i].touching();
    let at_rest = s.object_velocity().norm() < sim.options.settle_speed
        && s.object_angular_velocity().abs() < sim.options.settle_speed;
    let giver_touches = touching(0) || touching(1);
    let receiver_holds = touching(2) && touching(3);
    // From the simulated contacts; the strategy's phase names nothing here.
    Some(if giver_touches {
        Outcome::GiverKept
    } else if receiver_holds && at_rest {
        Outcome::HandedOver
    } else if (0..FINGERS).any(touching) {
        Outcome::Unsettled
    } else {
        Outcome::Dropped
    })
}

/// Force angle atan(λ_i / f_i) of each touching contact [rad] (0 for separated ones).
pub fn force_angles(e: &Evaluation, state: &State) -> [f64; FINGERS] {
    std::array::from_fn(|i| {
        if state.modes[i].touching() && e.normal_force[i] != 0.0 {
            (e.tangential_force[i] / e.normal_force[i]).atan()
        } else {
            0.0
        }
    })
}

/// One settled state of a scenario and the equilibrium relations evaluated there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckStage {
    /// Which state: `giver alone`, `both hands`, `receiver alone`.
    pub name: String,
    /// Time at which the state was taken [s].
    pub time: f64,
    /// Largest joint or object speed there [rad/s, m/s].
    pub speed: f64,
    /// Whether the speeds fell below the check's threshold (otherwise the state is the one at
    /// its time limit, and the residuals include the remaining motion).
    pub settled: bool,
    /// Why the stage's relations were not evaluated, if they were not.
    pub note: Option<String>,
    /// The relations.
    pub relations: Vec<Relation>,
}

/// Why an equilibrium check could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckError {
    /// The scenario is invalid.
    #[error("invalid scenario: {}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<crate::scenario::InvalidValue>),
    /// A simulation failed.
    #[error("{stage}: {error}")]
    Failed {
        /// The stage.
        stage: String,
        /// The failure.
        error: crate::sim::SimError,
    },
}

/// Largest joint (of unlocked fingers) or object speed [rad/s, m/s].
pub fn max_speed(state: &State) -> f64 {
    let mut v: f64 = state
        .object_velocity()
        .amax()
        .max(state.object_angular_velocity().abs());
    for i in 0..FINGERS {
        if !state.locked[i] {
            v = v.max(state.joint_rates(i).amax());
        }
    }
    v
}

/// Runs `sim` on from its current time in one-second pieces until every speed is below
/// `speed` (or `limit` seconds have passed); returns whether it got below.
pub fn settle(
    sim: &mut Simulation,
    speed: f64,
    limit: f64,
    stage: &str,
) -> Result<bool, CheckError> {
    let start = sim.state.time;
    sim.options.record_interval = None;
    loop {
        let report = sim.run(&mut crate::sim::NoObserver);
        if let Termination::Failed(error) = report.termination {
            return Err(CheckError::Failed {
                stage: stage.into(),
                error,
            });
        }
        if max_speed(&sim.state) < speed {
            return Ok(true);
        }
        if sim.state.time >= start + limit {
            return Ok(false);
        }
        sim.options.end_time = sim.state.time + 1.0;
    }
}

/// Simulates a scenario to its settled states and evaluates the paper's equilibrium relations
/// there: the giver alone before t_0 ((9)–(15)); with a receiver, both hands with the transfer
/// postponed until they have settled ((16)–(23)); and, when the hand-over succeeds, the receiver
/// alone at its final rest ((9)–(15) for fingers 3, 4 with its final grip).
pub fn equilibrium_check(
    scenario: &crate::scenario::Scenario,
) -> Result<Vec<CheckStage>, CheckError> {
    const SPEED: f64 = 1e-11;
    const LIMIT: f64 = 300.0;
    // Speeds of 1e-11 are below the default tolerances: settle with tighter ones, and a step
    // limit well inside the explicit integrator's stability bound for free fingers.
    let mut scenario = scenario.clone();
    let s = &mut scenario.simulation;
    s.relative_tolerance = s.relative_tolerance.min(1e-10);
    s.position_tolerance = s.position_tolerance.min(1e-12);
    s.velocity_tolerance = s.velocity_tolerance.min(1e-11);
    s.max_step = s.max_step.min(5e-3);
    let scenario = &scenario;
    let mut stages = Vec::new();
    let stage = |name: &str, sim: &Simulation, settled, relations| CheckStage {
        name: name.into(),
        time: sim.state.time,
        speed: max_speed(&sim.state),
        settled,
        note: None,
        relations,
    };
    let failed = |stage: &str| {
        let stage = stage.to_string();
        move |e: DynamicsError| CheckError::Failed {
            stage: stage.clone(),
            error: e.into(),
        }
    };
    // The giver alone.
    let mut alone = scenario.clone();
    alone.receiver.behaviour = crate::scenario::BehaviourSpec::None;
    alone.timeline.end = 1.0;
    let mut sim = alone.build().map_err(CheckError::Invalid)?;
    let settled = settle(&mut sim, SPEED, LIMIT, "giver alone")?;
    let rel =
        one_hand_relations(&sim.model, &sim.state, &sim.hands, 0).map_err(failed("giver alone"))?;
    stages.push(stage("giver alone", &sim, settled, rel));
    if !scenario.has_receiver() {
        return Ok(stages);
    }
    // Both hands, the transfer postponed.
    let mut both = scenario.clone();
    both.timeline.transfer_start = f64::MAX;
    both.timeline.end = scenario.timeline.receiver_contact + 1.0;
    let mut sim = both.build().map_err(CheckError::Invalid)?;
    let settled = settle(&mut sim, SPEED, LIMIT, "both hands")?;
    let receiver_load = sim.hands[1].load_value(
        sim.state.time,
        &[sim.state.joint_angles(2), sim.state.joint_angles(3)],
    );
    if receiver_load == 0.0 {
        let rel =
            two_hand_relations(&sim.model, &sim.state, &sim.hands).map_err(failed("both hands"))?;
        stages.push(stage("both hands", &sim, settled, rel));
    } else {
        let mut s = stage("both hands", &sim, settled, Vec::new());
        s.note = Some(format!(
            "not evaluated: (16)-(23) hold for a receiver without a load term (f_init, no \
             estimate); this receiver's load term is {receiver_load:.6} kg"
        ));
        stages.push(s);
    }
    // The receiver alone after a successful hand-over.
    let mut sim = scenario.build().map_err(CheckError::Invalid)?;
    sim.options.record_interval = None;
    let report = sim.run(&mut crate::sim::NoObserver);
    if let Termination::Failed(error) = report.termination {
        return Err(CheckError::Failed {
            stage: "hand-over".into(),
            error,
        });
    }
    if outcome(&sim, &report) == Some(Outcome::HandedOver) {
        sim.options.end_time = sim.state.time + 1.0;
        let settled = settle(&mut sim, SPEED, LIMIT, "receiver alone")?;
        let rel = one_hand_relations(&sim.model, &sim.state, &sim.hands, 1)
            .map_err(failed("receiver alone"))?;
        stages.push(stage("receiver alone", &sim, settled, rel));
    }
    Ok(stages)
}
