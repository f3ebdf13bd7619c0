//! The recorded receiver through the tool: a recording of the weak receiver's step reproduces the
//! `weak-proposed` run, recordings are found relative to the scenario file, and bad recordings
//! are refused (exit 2) naming the file and the line.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

fn handover() -> Command {
    Command::cargo_bin("handover").unwrap()
}

fn run(args: &[&str], out: &Path) -> Value {
    handover()
        .arg("run")
        .args(args)
        .arg("--no-plots")
        .arg("--out")
        .arg(out)
        .assert()
        .success();
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// A scenario in `dir/sub/` whose recorded receiver reads `sub/rec/<name>` with `csv`.
fn recorded_scenario(dir: &Path, csv: &str, time: &str) -> std::path::PathBuf {
    let sub = dir.join("sub");
    std::fs::create_dir_all(sub.join("rec")).unwrap();
    std::fs::write(sub.join("rec/person.csv"), csv).unwrap();
    let scenario = sub.join("person.toml");
    std::fs::write(
        &scenario,
        format!(
            "name = \"person\"\n[receiver]\nbehaviour = \"recorded\"\nrecording = \
             \"rec/person.csv\"\nrecording_time = \"{time}\"\n"
        ),
    )
    .unwrap();
    scenario
}

#[test]
fn a_recording_of_the_weak_step_reproduces_weak_proposed() {
    let dir = tempfile::tempdir().unwrap();
    let builtin = run(&["--preset", "weak-proposed"], &dir.path().join("weak"));
    // The weak receiver: f_init = 0.5 N and no load from its contact at 5.5 s, then from
    // t_start = 6.5 s a 0.02 kg step load and a 0.1 N grip (two rows at 6.5 s: a step).
    for (time, csv) in [
        (
            "absolute",
            "t [s],load [kg],grip_force [N]\n5.5,0,0.5\n6.5,0,0.5\n6.5,0.02,0.1\n",
        ),
        (
            "from_contact",
            "grip_force,t,load\n0.5,0,0\n0.5,1,0\n0.1,1,0.02\n",
        ),
    ] {
        let scenario = recorded_scenario(dir.path(), csv, time);
        // Run from elsewhere: the recording is found relative to the scenario file.
        let recorded = run(
            &[scenario.to_str().unwrap()],
            &dir.path().join(format!("rec-{time}")),
        );
        assert_eq!(recorded["outcome"], "giver_kept", "{time}: {recorded:#}");
        let (a, b) = (
            builtin["final"]["giver_mass_estimate"].as_f64().unwrap(),
            recorded["final"]["giver_mass_estimate"].as_f64().unwrap(),
        );
        assert!((a - b).abs() <= 1e-6, "{time}: {a} vs {b}");
        assert!((a - 0.06).abs() < 0.01, "the weak run's estimate: {a}");
        assert_eq!(recorded["giver_release_time"], Value::Null);
    }
}

/// `handover run` on a scenario whose recording is `csv`: exit 2, stderr returned.
fn refused(csv: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let scenario = recorded_scenario(dir.path(), csv, "from_contact");
    let out = handover()
        .arg("run")
        .arg(&scenario)
        .arg("--no-plots")
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .code(2)
        .get_output()
        .clone();
    let err = String::from_utf8(out.stderr).unwrap();
    let file = dir.path().join("sub/rec/person.csv");
    assert!(
        err.contains(&file.display().to_string()),
        "names the file: {err}"
    );
    assert!(!dir.path().join("out/summary.json").exists());
    err
}

#[test]
fn bad_recordings_exit_2_naming_the_file_and_line() {
    let header = "t [s],load [kg],grip_force [N]\n";
    let err = refused(&format!("{header}0,0,0.5\n1,0.01,1\n0.5,0.02,1\n"));
    assert!(
        err.contains("person.csv:4: t = 0.5 is before the previous row's t = 1"),
        "{err}"
    );
    let err = refused(&format!("{header}0,0,0.5\n# a comment\n1,NaN,1\n"));
    assert!(err.contains("person.csv:4: load = NaN"), "{err}");
    let err = refused(&format!("{header}0,0,-0.5\n"));
    assert!(err.contains("person.csv:2: grip_force = -0.5"), "{err}");
    let err = refused("t [s],grip_force [N]\n0,0.5\n");
    assert!(
        err.contains("person.csv:1: the header `t [s],grip_force [N]` has no column `load`"),
        "{err}"
    );
    let err = refused(&format!("{header}0,0.5\n"));
    assert!(err.contains("person.csv:2: 2 fields: expected 3"), "{err}");
    let err = refused("");
    assert!(err.contains("person.csv: the recording is empty"), "{err}");
    let err = refused(header);
    assert!(
        err.contains("person.csv:1: the recording has a header but no rows"),
        "{err}"
    );
}

#[test]
fn a_missing_recording_and_a_missing_key_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("s.toml");
    std::fs::write(
        &scenario,
        "[receiver]\nbehaviour = \"recorded\"\nrecording = \"nowhere.csv\"\n",
    )
    .unwrap();
    let out = handover().arg("check").arg(&scenario).assert().code(2);
    let err = String::from_utf8(out.get_output().stderr.clone()).unwrap();
    assert!(
        err.contains("nowhere.csv: cannot read the recording"),
        "{err}"
    );
    std::fs::write(&scenario, "[receiver]\nbehaviour = \"recorded\"\n").unwrap();
    let out = handover().arg("check").arg(&scenario).assert().code(2);
    let err = String::from_utf8(out.get_output().stderr.clone()).unwrap();
    assert!(err.contains("receiver.recording"), "{err}");
    assert!(
        err.contains("a CSV file of t [s], load [kg], grip_force [N]"),
        "{err}"
    );
}
