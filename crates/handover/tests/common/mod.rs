//! Fixtures shared by the tests and the benchmarks ([`observers`]: the shared recorder). The
//! four-finger grasp of the allocation tests and the benchmarks: the paper's model,
//! Table II's placements on the consistent pose, both hands holding the object as their
//! strategies take hold (the giver with its grip and estimator, the receiver with its initial
//! grip).
#![allow(dead_code)] // each user takes what it needs

pub mod observers;
pub mod reference;

use handover::closed_loop::ClosedLoop;
use handover::control::GraspController;
use handover::model::{Hand, Model, DOF, FINGERS};
use handover::placement::{
    placed_state, table_ii_joints, DEFAULT_OBJECT_POSE, TABLE_II_PLACEMENTS,
};
use handover::scenario::Scenario;
use handover::state::State;
use nalgebra::Vector3;

/// Model, state and both hands' controllers.
pub struct Grasp {
    pub model: Model,
    pub state: State,
    pub hands: [GraspController; 2],
}

/// The grasp at rest, or (`moving`) with a consistent velocity so that no velocity-dependent
/// term is trivially zero.
pub fn grasp(moving: bool) -> Grasp {
    let mut sim = Scenario::default()
        .build()
        .expect("the default scenario builds");
    let model = sim.model;
    let mut state = placed_state(
        &model,
        &Vector3::from(DEFAULT_OBJECT_POSE),
        &TABLE_II_PLACEMENTS.map(Some),
        &table_ii_joints(),
    )
    .expect("Table II's placements are reachable");
    if moving {
        for k in 0..DOF {
            state.velocity[k] = 0.01 * (k as f64 - 7.0);
        }
        handover::dynamics::project_velocity(&model, &mut state)
            .expect("the grasp's rows are independent");
    }
    let mut hands = sim.data.hands;
    sim.data
        .giver
        .start(&mut hands[0], &state.hand_measurement(Hand::Giver));
    let mut receiver = sim
        .data
        .receiver
        .expect("the default scenario has a receiver");
    receiver
        .strategy
        .touch(&mut hands[1], &state.hand_measurement(Hand::Receiver));
    Grasp {
        model,
        state,
        hands,
    }
}

impl Grasp {
    /// Both controllers' torques at the grasp, by finger (the closed loop's).
    pub fn torques(&self) -> [Vector3<f64>; FINGERS] {
        ClosedLoop::at(&self.model, &self.hands, &self.state)
            .expect("the grasp evaluates")
            .torques
    }
}

/// Both hands' controllers with the paper's gains, idle until a strategy takes hold.
pub fn paper_hands(model: &Model) -> [GraspController; 2] {
    let gains = handover::control::GraspGains {
        damping: 0.001,
        tangential_gain: 0.001,
        estimator_gain: 0.1,
    };
    [
        GraspController::new([model.fingers[0], model.fingers[1]], model.gravity, gains),
        GraspController::new([model.fingers[2], model.fingers[3]], model.gravity, gains),
    ]
}

/// A giver that only holds, with no grip and no load term: its fingers just compensate their
/// own weight.
pub fn holding_giver() -> handover::strategy::Giver {
    gripping_giver(0.0)
}

/// A giver that only holds, with grip f_d = `grip` and no load term.
pub fn gripping_giver(grip: f64) -> handover::strategy::Giver {
    use handover::strategy::{Giver, GiverParams, GiverStrategyKind};
    Giver::new(GiverParams {
        kind: GiverStrategyKind::Hold,
        grip_force: grip,
        initial_estimate: 0.0,
        grip_slope: 0.0,
        final_grip: 0.0,
        transfer_start: f64::INFINITY,
        transfer_duration: 1.0,
        release_load: 0.0,
        release_grip: 0.0,
    })
}

/// Joint rates of `finger` at `q` that move its tip centre at `velocity` without turning the
/// fingertip (φ̇ = 0).
pub fn tip_rates(
    finger: &handover::model::Finger,
    q: &Vector3<f64>,
    velocity: nalgebra::Vector2<f64>,
) -> Vector3<f64> {
    let jac = finger.tip_jacobian(q);
    let mut a = nalgebra::Matrix3::zeros();
    for k in 0..3 {
        a[(0, k)] = jac[(0, k)];
        a[(1, k)] = jac[(1, k)];
        a[(2, k)] = 1.0;
    }
    a.try_inverse()
        .expect("a finger away from its singularities")
        * Vector3::new(velocity.x, velocity.y, 0.0)
}

/// The paper's Fig. 1 run, recording nothing.
pub fn fig1() -> handover::sim::Simulation {
    let mut sim = Scenario::default()
        .build()
        .expect("the default scenario builds");
    sim.options.record_interval = None;
    sim
}

/// The giver alone for 3 s, recording nothing.
pub fn one_hand() -> handover::sim::Simulation {
    let mut sc = Scenario::default();
    sc.receiver.behaviour = handover::scenario::BehaviourSpec::None;
    sc.timeline.end = 3.0;
    let mut sim = sc.build().expect("the one-hand scenario builds");
    sim.options.record_interval = None;
    sim
}

/// The embedded preset `name`.
pub fn preset(name: &str) -> Scenario {
    toml::from_str(
        handover::scenario::presets::find(name)
            .expect("a preset")
            .text,
    )
    .expect("the preset parses")
}

/// Asserts that two runs of `name` have the same events but their sleep events, in the same
/// order, at times within 1e-8 s (impacts: the same finger; their impulses are compared by the
/// callers, to their own tolerance).
pub fn same_physical_events(name: &str, a: &handover::sim::Report, b: &handover::sim::Report) {
    use handover::sim::EventKind;
    let (ea, eb) = (physical_events(a), physical_events(b));
    assert_eq!(ea.len(), eb.len(), "{name}: the events {ea:?} and {eb:?}");
    for ((ta, ka), (tb, kb)) in ea.iter().zip(&eb) {
        let same = match (ka, kb) {
            (EventKind::Impact { finger: fa, .. }, EventKind::Impact { finger: fb, .. }) => {
                fa == fb
            }
            _ => ka == kb,
        };
        assert!(same, "{name}: {ka:?} and {kb:?}");
        assert!((ta - tb).abs() <= 1e-8, "{name}: {ka:?} at {ta} and {tb}");
    }
}

/// The times of every event of a run that is not a sleep event, with its kind.
pub fn physical_events(r: &handover::sim::Report) -> Vec<(f64, handover::sim::EventKind)> {
    r.events
        .iter()
        .filter(|e| !matches!(e.kind, handover::sim::EventKind::Sleep { .. }))
        .map(|e| (e.time, e.kind))
        .collect()
}

/// Moves the opening target of the opened giver's finger `finger` (0 or 1) to `to(target)`:
/// new set points, as a resumed segment would be given them.
pub fn move_open_target(
    sim: &mut handover::sim::Simulation,
    finger: usize,
    to: impl FnOnce(nalgebra::Vector2<f64>) -> nalgebra::Vector2<f64>,
) {
    let handover::control::HandMode::Open {
        mut targets,
        orientations,
    } = sim.data.hands[0].mode
    else {
        panic!("the giver is open at t = {} s", sim.data.state.time);
    };
    targets[finger] = to(targets[finger]);
    sim.data.hands[0].mode = handover::control::HandMode::Open {
        targets,
        orientations,
    };
}
