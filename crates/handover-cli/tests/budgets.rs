//! Every run and every check is finite: a receiver without grip finishes with a clear cause, a
//! check whose stage drops answers, a run that exceeds a budget exits 3 naming it with its
//! outputs, and values that can never finish are bad input. Each under a timeout harness: a
//! hang fails the test instead of stalling it.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use assert_cmd::Command;
use std::time::Duration;

/// Far beyond what any of these takes (well under a second each): only a hang reaches it.
const HANG: Duration = Duration::from_secs(10);

fn handover() -> Command {
    let mut c = Command::cargo_bin("handover").unwrap();
    c.timeout(HANG);
    c
}

fn stderr(out: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&out.get_output().stderr).into_owned()
}

/// `handover run --no-plots --set SET` into a new directory, which must fail with exit 3:
/// the directory and the run's stderr.
fn failed_run(set: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let out = handover()
        .args(["run", "--no-plots", "--set", set, "--out"])
        .arg(dir.path())
        .assert()
        .code(3);
    (dir, stderr(&out))
}

#[test]
fn a_receiver_without_grip_finishes_with_a_clear_cause() {
    let (dir, err) = failed_run("receiver.grip_slope=0");
    assert!(
        err.contains("finger 4 strikes its face") && err.contains("non-negative normal impulses"),
        "{err}"
    );
    let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    assert!(
        events.lines().count() < 100,
        "{} events",
        events.lines().count()
    );
}

#[test]
fn check_whose_stage_cannot_settle_answers() {
    let out = handover()
        .args([
            "check",
            "--set",
            "contact.friction=coulomb",
            "--set",
            "object.mass=0.4",
            "--set",
            "giver.grip_force=1",
        ])
        .assert()
        .failure();
    let err = stderr(&out);
    assert!(err.contains("giver alone"), "{err}");
}

#[test]
fn a_run_beyond_its_event_budget_exits_3_naming_it_with_its_outputs() {
    let (dir, err) = failed_run("simulation.max_events=3");
    assert!(err.contains("simulation.max_events = 3"), "{err}");
    assert!(err.contains("at t = "), "{err}");
    let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    // It stops at the end of the step whose events went beyond the budget, with those events.
    let rows = events.lines().count() - 1;
    assert!(rows > 3 && rows < 10, "{events}");
    let summary = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    assert!(summary.contains("simulation.max_events"), "{summary}");
}

#[test]
fn values_that_can_never_finish_are_bad_input() {
    for set in [
        vec!["simulation.max_step=1e-12"],
        vec!["timeline.end=1e300", "simulation.record_interval=1e300"],
        vec!["giver.placements[0].orientation=1e300"],
        vec!["timeline.end=1e6"],
    ] {
        let mut c = handover();
        c.args(["run", "--no-plots", "--out", "/nonexistent/never-written"]);
        for s in &set {
            c.args(["--set", s]);
        }
        let out = c.assert().code(2);
        let err = stderr(&out);
        assert!(err.contains("expected"), "{set:?}: {err}");
    }
}
