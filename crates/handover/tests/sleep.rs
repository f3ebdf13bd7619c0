#[test]
fn sleeping_fingers_wake_when_a_resumed_segment_turns_sleeping_off() {
    let mut sim = Scenario::default().build().expect("fig1 builds");
    sim.options.record_interval = None;
    sim.options.end_time = 10.0;
    sim.run(&mut handover::sim::NoObserver);
    assert_eq!(sim.data.sleeping(), [true, true, false, false]);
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
