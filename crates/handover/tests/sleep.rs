//! Sleeping fingers: runs with and without sleep compared (outcome, phase and contact event
//! times, the object pose along the trajectory, the constraint violation), and a sleeping
//! finger woken by its hand's set points changing.

mod common;
use common::{move_open_target, physical_events};
use handover::scenario::Scenario;
use handover::sim::{EventKind, Observer, Report, Sample, SleepChange};

/// Records the object pose at every recorded instant.
#[derive(Default)]
struct Poses(Vec<(f64, [f64; 3])>);

impl Observer for Poses {
    fn sample(&mut self, s: &Sample) {
        let p = s.state.object_position();
        self.0
            .push((s.state.time, [p.x, p.y, s.state.object_angle()]));
    }
}

fn run(sc: &Scenario, sleep: bool, coast: bool) -> (Report, Poses) {
    let mut sim = sc.build().expect("the scenario builds");
    sim.options.sleep = sleep;
    sim.options.coast = coast;
    let mut poses = Poses::default();
    let report = sim.run(&mut poses);
    (report, poses)
}

/// The `robot-giver-initiated` preset, read from its file.
fn robot_giver_initiated() -> Scenario {
    let text = include_str!("../../../scenarios/robot-giver-initiated.toml");
    toml::from_str(text).expect("the preset parses")
}

/// Fig. 1 run to 10 s, recording nothing: both opened giver fingers are asleep by then.
fn fig1_asleep_at_10s() -> handover::sim::Simulation {
    let mut sim = Scenario::default().build().expect("fig1 builds");
    sim.options.record_interval = None;
    sim.options.end_time = 10.0;
    let first = sim.run(&mut handover::sim::NoObserver);
    assert_eq!(first.termination, handover::sim::Termination::EndTime);
    assert_eq!(sim.data.sleeping(), [true, true, false, false]);
    sim
}

#[test]
fn sleeping_changes_no_outcome_event_or_object_pose() {
    for (sc, coast) in [Scenario::default(), robot_giver_initiated()]
        .into_iter()
        .flat_map(|sc| [(sc.clone(), false), (sc, true)])
    {
        let (awake, poses_awake) = run(&sc, false, coast);
        let (slept, poses_slept) = run(&sc, true, coast);
        assert_eq!(awake.termination, slept.termination, "{}", sc.name);
        let (ea, es) = (physical_events(&awake), physical_events(&slept));
        assert_eq!(ea.len(), es.len(), "{}: the events", sc.name);
        for ((ta, ka), (ts, ks)) in ea.iter().zip(&es) {
            assert_eq!(ka, ks, "{}", sc.name);
            assert!(
                (ta - ts).abs() <= 1e-8,
                "{}: {ka:?} at {ta} and {ts}",
                sc.name
            );
        }
        // Both opened giver fingers fall asleep, and the run does less work: fewer evaluations
        // of the main integration (whose steps may be fewer but of the 8(5,3) pair while the
        // freed fingers are awake in it), or (while they coast) fewer steps of their own.
        let asleep = |r: &Report| {
            r.events
                .iter()
                .filter(|e| {
                    matches!(
                        e.kind,
                        EventKind::Sleep {
                            change: SleepChange::Asleep,
                            ..
                        }
                    )
                })
                .count()
        };
        assert_eq!(asleep(&awake), 0);
        assert_eq!(asleep(&slept), 2, "{}", sc.name);
        if coast {
            assert!(
                slept.stats.coast_steps < awake.stats.coast_steps,
                "{}",
                sc.name
            );
        } else {
            assert!(
                slept.stats.evaluations < awake.stats.evaluations,
                "{}",
                sc.name
            );
        }
        assert!(slept.stats.max_constraint_violation <= 1e-12);
        assert_eq!(poses_awake.0.len(), poses_slept.0.len());
        for ((ta, pa), (ts, ps)) in poses_awake.0.iter().zip(&poses_slept.0) {
            assert_eq!(ta, ts);
            assert!((pa[0] - ps[0]).abs() <= 1e-7, "{}: x at {ta}", sc.name);
            assert!((pa[1] - ps[1]).abs() <= 1e-7, "{}: y at {ta}", sc.name);
            assert!((pa[2] - ps[2]).abs() <= 1e-6, "{}: theta at {ta}", sc.name);
        }
    }
}

#[test]
fn a_sleeping_finger_is_held_still_and_wakes_when_its_set_points_change() {
    let mut sim = fig1_asleep_at_10s();
    // Frozen: held still at zero joint rates.
    let q = sim.data.state.joint_angles(0);
    assert_eq!(sim.data.state.joint_rates(0).amax(), 0.0);
    // The giver's set points change between segments: its opening target moves.
    move_open_target(&mut sim, 0, |t| t + nalgebra::Vector2::new(0.0, 0.01));
    sim.options.end_time = 10.5;
    let second = sim.run(&mut handover::sim::NoObserver);
    assert_eq!(second.termination, handover::sim::Termination::EndTime);
    let woken: Vec<_> = second
        .events
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                EventKind::Sleep {
                    change: SleepChange::WokenBySetPoints,
                    ..
                }
            )
        })
        .map(|e| (e.time, e.kind))
        .collect();
    assert_eq!(woken.len(), 2, "{woken:?}");
    assert!(woken.iter().all(|(t, _)| *t == 10.0));
    // Woken, finger 1 moves towards its new target.
    assert!((sim.data.state.joint_angles(0) - q).amax() > 1e-3);
}

/// Finger `i`'s clearance from the object at a state.
fn clearance_at(sim: &handover::sim::Simulation, state: &handover::state::State, i: usize) -> f64 {
    let (_, _, c) =
        handover::dynamics::kinematics_stage(&sim.model, &state.position, &state.velocity);
    handover::sim::clearance(&sim.model, i, &c[i])
}

#[test]
fn a_sleeping_finger_wakes_where_a_free_object_comes_within_the_wake_clearance() {
    use handover::state::ContactMode;
    let mut sim = fig1_asleep_at_10s();
    // The receiver lets go (its fingers held still, apart), and the object is thrown at the
    // sleeping finger 1 at 0.2 m/s, spinning at none.
    let s = &mut sim.data.state;
    for i in [2, 3] {
        s.modes[i] = ContactMode::Separated;
        s.locked[i] = true;
        s.set_joint_rates(i, &nalgebra::Vector3::zeros());
    }
    let tip = sim.model.fingers[0].tip_position(&s.joint_angles(0));
    let towards = (tip - s.object_position()).normalize() * 0.2;
    let start = *s;
    s.velocity[handover::model::OBJECT] = towards.x;
    s.velocity[handover::model::OBJECT + 1] = towards.y;
    s.velocity[handover::model::OBJECT + 2] = 0.0;
    let start = handover::state::State {
        velocity: s.velocity,
        ..start
    };
    let clear0 = clearance_at(&sim, &start, 0);
    assert!(clear0 > 0.005, "{clear0}");
    sim.options.end_time = 10.1;
    let report = sim.run(&mut handover::sim::NoObserver);
    let wake = report
        .events
        .iter()
        .find(|e| {
            matches!(
                e.kind,
                EventKind::Sleep {
                    change: SleepChange::WokenByClearance,
                    ..
                }
            )
        })
        .expect("finger 1 wakes");
    assert_eq!(
        wake.kind,
        EventKind::Sleep {
            finger: 0,
            change: SleepChange::WokenByClearance
        }
    );
    // The object flew freely until then: its pose in closed form at the wake time, and finger
    // 1's clearance there is the wake clearance (to the event tolerance times the speed).
    let dt = wake.time - start.time;
    let mut flown = start;
    let g = sim.model.gravity;
    let o = handover::model::OBJECT;
    flown.position[o] += towards.x * dt;
    flown.position[o + 1] += towards.y * dt - 0.5 * g * dt * dt;
    let clear = clearance_at(&sim, &flown, 0);
    assert!(
        (clear - handover::contact::guard::WAKE_CLEARANCE).abs() < 1e-9,
        "clearance {clear} at the wake, {dt} s after the throw"
    );
    // Nothing woke or slept finger 1 between the throw and then.
    assert!(report
        .events
        .iter()
        .filter(|e| e.time > start.time && e.time < wake.time)
        .all(|e| !matches!(e.kind, EventKind::Sleep { finger: 0, .. })));
}

#[test]
fn sleeping_fingers_wake_when_a_resumed_segment_turns_sleeping_off() {
    let mut sim = fig1_asleep_at_10s();
    sim.options.sleep = false;
    sim.options.end_time = 10.2;
    let report = sim.run(&mut handover::sim::NoObserver);
    assert_eq!(sim.data.sleeping(), [false; 4]);
    let woken: Vec<_> = report
        .events
        .iter()
        .filter(|e| e.time >= 10.0 && matches!(e.kind, EventKind::Sleep { .. }))
        .map(|e| (e.time, e.kind))
        .collect();
    assert_eq!(
        woken,
        [0, 1].map(|finger| (
            10.0,
            EventKind::Sleep {
                finger,
                change: SleepChange::WokenBySleepOff
            }
        ))
    );
    // Awake, the fingers are in the dynamics again: unlocked.
    assert!(!sim.data.state.locked[0] && !sim.data.state.locked[1]);
}

/// Records finger 1's joint angles and rates at every recorded instant.
#[derive(Default)]
struct FingerOne(Vec<(f64, nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)>);

impl Observer for FingerOne {
    fn sample(&mut self, s: &Sample) {
        let st = s.state;
        self.0
            .push((st.time, st.joint_angles(0), st.joint_rates(0)));
    }
}

#[test]
fn the_trajectory_reports_a_sleeping_finger_as_frozen() {
    let mut sim = Scenario::default().build().expect("fig1 builds");
    sim.options.end_time = 9.0;
    let mut rows = FingerOne::default();
    let report = sim.run(&mut rows);
    let asleep = report
        .events
        .iter()
        .find(|e| {
            e.kind
                == EventKind::Sleep {
                    finger: 0,
                    change: SleepChange::Asleep,
                }
        })
        .expect("finger 1 falls asleep")
        .time;
    let frozen = sim.data.state.joint_angles(0);
    let after: Vec<_> = rows.0.iter().filter(|(t, _, _)| *t > asleep).collect();
    assert!(after.len() > 1000);
    for (t, q, qd) in after {
        assert_eq!(*q, frozen, "finger 1's angles at {t}");
        assert_eq!(qd.amax(), 0.0, "finger 1's rates at {t}");
    }
    // Before it fell asleep it was still creeping (slower than the sleep rate at the end).
    let before = rows
        .0
        .iter()
        .rev()
        .find(|(t, _, _)| *t < asleep)
        .expect("a row before");
    assert!(
        before.2.amax() > 0.0 && before.2.amax() < 1e-5,
        "{:?}",
        before.2
    );
}
