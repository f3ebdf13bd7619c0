//! Tests of the `handover` binary itself: every preset runs and gives its outcome, every class of
//! bad input gives its message and exit code 2, a failing simulation gives exit code 3 with the
//! outputs recorded up to then, overrides reach the simulation, and the outputs have their
//! documented headers and no NaN.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use assert_cmd::Command;
use handover_cli::output::{trajectory_header, EVENTS_HEADER};
use handover_cli::presets::PRESETS;
use predicates::prelude::*;
use serde_json::Value;
use std::path::Path;

fn handover() -> Command {
    Command::cargo_bin("handover").unwrap()
}

fn summary(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Runs `handover run ARGS --no-plots --out <temp>` and returns the temp dir.
fn run_ok(args: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    handover()
        .arg("run")
        .args(args)
        .arg("--no-plots")
        .arg("--out")
        .arg(dir.path())
        .assert()
        .success()
        // No progress bar (nor anything else) on a stderr that is not a terminal.
        .stderr(predicate::str::is_empty());
    dir
}

fn preset_gives_its_outcome(name: &str) {
    let preset = PRESETS.iter().find(|p| p.name == name).unwrap();
    let dir = run_ok(&["--preset", name]);
    let s = summary(dir.path());
    assert_eq!(s["name"], name);
    assert_eq!(s["outcome"], preset.expected_outcome, "{name}: {s:#}");
    assert!(s.get("error").is_none());
}

macro_rules! preset_tests {
    ($($test:ident => $name:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                preset_gives_its_outcome($name);
            }
        )*

        #[test]
        fn every_preset_has_a_test() {
            let tested = [$($name),*];
            for p in &PRESETS {
                assert!(tested.contains(&p.name), "no test for preset {}", p.name);
            }
        }
    };
}

preset_tests! {
    preset_fig1_hands_over => "fig1",
    preset_weak_proposed_giver_keeps_the_object => "weak-proposed",
    preset_weak_giver_initiated_drops_the_object => "weak-giver-initiated",
    preset_robot_giver_initiated_hands_over => "robot-giver-initiated",
    preset_one_hand_giver_keeps_the_object => "one-hand",
    preset_delayed => "delayed",
    preset_slow => "slow",
    preset_hesitant => "hesitant",
    preset_noisy => "noisy",
    preset_wedge_hands_over => "wedge",
    preset_hexagon_hands_over => "hexagon",
    preset_recorded_linear => "recorded-linear",
    preset_recorded_hesitant => "recorded-hesitant",
    preset_recorded_partial => "recorded-partial",
}

#[test]
fn default_run_is_fig1_with_plots_in_handover_out() {
    let cwd = tempfile::tempdir().unwrap();
    handover()
        .current_dir(cwd.path())
        .arg("run")
        .assert()
        .success()
        .stdout(predicate::str::contains("fig1: handed_over"));
    let dir = cwd.path().join("handover-out/fig1");
    let s = summary(&dir);
    assert_eq!(s["outcome"], "handed_over");
    for name in [
        "load_estimates",
        "forces",
        "contact_offsets",
        "object_angle",
        "receiver_tip_velocities",
        "force_angles",
    ] {
        let png = std::fs::read(dir.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}.png");
        let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("</svg>"), "{name}.svg");
    }
    // Only the final names are left: no temporary files.
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "left over: {name}");
    }
}

#[test]
fn summary_has_the_documented_fields() {
    let dir = run_ok(&[]);
    let s = summary(dir.path());
    for key in [
        "name",
        "outcome",
        "giver_release_time",
        "receiver_cue_time",
        "receiver_contact_time",
        "transfer_start_time",
        "settle_time",
        "final",
        "max_force_angle_deg",
        "max_constraint_violation",
        "steps",
        "evaluations",
        "coast_steps",
        "coast_evaluations",
        "wall_time_s",
        "scenario",
    ] {
        assert!(s.get(key).is_some(), "summary lacks {key}: {s:#}");
    }
    let t = |k: &str| s[k].as_f64().unwrap();
    assert_eq!(t("receiver_contact_time"), 5.5);
    assert_eq!(t("transfer_start_time"), 6.5);
    assert!(t("giver_release_time") > 6.5 && t("giver_release_time") < t("receiver_cue_time"));
    assert!(t("settle_time") > t("receiver_cue_time") && t("settle_time") < 12.0);
    assert!(s["final"]["giver_mass_estimate"].is_null());
    let m = s["final"]["receiver_mass_estimate"].as_f64().unwrap();
    assert!((m - 0.08).abs() < 1e-3, "{m}");
    assert_eq!(s["final"]["object_pose"].as_array().unwrap().len(), 3);
    let angles = s["max_force_angle_deg"].as_array().unwrap();
    assert_eq!(angles.len(), 4);
    assert!(
        angles.iter().all(|a| a.as_f64().unwrap() < 5.0),
        "{angles:?}"
    );
    assert_eq!(s["scenario"]["object"]["mass"], 0.08);
    assert_eq!(s["scenario"]["receiver"]["behaviour"], "robot");
}

#[test]
fn outputs_have_their_headers_and_no_nan() {
    let dir = run_ok(&["--preset", "weak-giver-initiated"]);
    let mut events = csv::Reader::from_path(dir.path().join("events.csv")).unwrap();
    assert_eq!(events.headers().unwrap(), EVENTS_HEADER.as_slice());
    let rows: Vec<_> = events.records().map(Result::unwrap).collect();
    assert!(rows.iter().any(|r| &r[1] == "contact"
        && r[2].contains("rolling -> sliding")
        && r[2].contains("(cone-exceeded)")));
    assert!(rows.iter().any(|r| &r[1] == "dropped"));
    assert!(rows.iter().any(|r| r[2].starts_with("giver: ramping")));

    let text = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
    assert!(!text.to_lowercase().contains("nan"));
    assert!(!text.contains("inf"));
    let mut traj = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = traj.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header, trajectory_header());
    assert_eq!(
        &header[..7],
        [
            "t [s]",
            "object_x [m]",
            "object_y [m]",
            "object_theta [rad]",
            "object_vx [m/s]",
            "object_vy [m/s]",
            "object_omega [rad/s]"
        ]
    );
    for name in [
        "normal_force_1 [N]",
        "tangential_force_4 [N]",
        "force_angle_3 [deg]",
        "contact_height_2 [m]",
        "contact_mode_1 [-]",
        "giver_mass_estimate [kg]",
        "receiver_grip_force [N]",
        "tangential_estimate_1 [N]",
        "lyapunov [J]",
        "damping_loss [J]",
    ] {
        assert!(header.iter().any(|h| h == name), "no column {name}");
    }
    let rows: Vec<_> = traj.records().map(Result::unwrap).collect();
    // One row per millisecond (the default record interval) up to the drop.
    assert!(rows.len() > 7000, "{} rows", rows.len());
    let t: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(t.windows(2).all(|w| w[1] > w[0]));
    assert!((t[1] - t[0] - 1e-3).abs() < 1e-12);
    // The receiver has no estimator before its cue: its mass estimate is empty, not NaN.
    let col = header
        .iter()
        .position(|h| h == "receiver_mass_estimate [kg]")
        .unwrap();
    assert!(rows.iter().all(|r| r[col].is_empty()));
    for r in &rows {
        assert_eq!(r.len(), header.len());
        for (k, f) in r.iter().enumerate() {
            if !f.is_empty() && !header[k].starts_with("contact_mode") {
                let v: f64 = f.parse().unwrap_or_else(|_| panic!("{}: {f}", header[k]));
                assert!(v.is_finite());
            }
        }
    }
}

#[test]
fn record_interval_sets_the_trajectory_rows() {
    let dir = run_ok(&[
        "--preset",
        "one-hand",
        "--set",
        "simulation.record_interval=0.01",
        "--set",
        "timeline.end=1",
    ]);
    let text = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
    assert_eq!(text.lines().count(), 1 + 101);
}

#[test]
fn mass_override_reaches_the_simulation() {
    let dir = run_ok(&["--set", "object.mass=0.12"]);
    let s = summary(dir.path());
    assert_eq!(s["outcome"], "handed_over");
    assert_eq!(s["scenario"]["object"]["mass"], 0.12);
    let m = s["final"]["receiver_mass_estimate"].as_f64().unwrap();
    assert!((m - 0.12).abs() < 0.01 * 0.12, "receiver estimate {m}");
}

#[test]
fn overrides_of_strategy_friction_and_timeline_reach_the_simulation() {
    // The weak-giver-initiated preset rebuilt from the defaults by overrides.
    let dir = run_ok(&[
        "--set",
        "giver.strategy=giver-initiated",
        "--set",
        "receiver.behaviour=weak",
        "--set",
        "contact.friction=coulomb",
        "--set",
        "contact.mu=1.0",
        "--set",
        "timeline.end=8",
    ]);
    let s = summary(dir.path());
    assert_eq!(s["outcome"], "dropped");
    assert_eq!(s["scenario"]["timeline"]["end"], 8.0);
    // A weak receiver's step load set by receiver.load_cap; the giver then keeps the object.
    let dir = run_ok(&[
        "--preset",
        "weak-proposed",
        "--set",
        "receiver.load_cap=0.03",
        "--set",
        "timeline.end=8",
    ]);
    let s = summary(dir.path());
    assert_eq!(s["scenario"]["receiver"]["load_cap"], 0.03);
    assert_eq!(s["outcome"], "giver_kept");
}

#[test]
fn scenario_file_runs_and_names_its_outputs_after_the_file() {
    let work = tempfile::tempdir().unwrap();
    let file = work.path().join("lighter.toml");
    std::fs::write(&file, "[object]\nmass = 0.06\n").unwrap();
    handover()
        .current_dir(work.path())
        .args(["run", "lighter.toml", "--no-plots"])
        .assert()
        .success();
    let s = summary(&work.path().join("handover-out/lighter"));
    assert_eq!(s["name"], "lighter");
    assert_eq!(s["outcome"], "handed_over");
    assert_eq!(s["scenario"]["object"]["mass"], 0.06);
}

/// Runs `handover ARGS` expecting exit code 2 with every `needles` in stderr and no backtrace.
fn bad_input(args: &[&str], needles: &[&str]) {
    let out = handover().args(args).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    for n in needles {
        assert!(
            stderr.contains(n),
            "{args:?}: stderr lacks {n:?}:\n{stderr}"
        );
    }
    assert!(!stderr.contains("panicked") && !stderr.contains("backtrace"));
}

fn scenario_file(text: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let p = path.display().to_string();
    (dir, p)
}

#[test]
fn unknown_key_names_the_file_line_and_the_nearest_key() {
    let (_d, f) = scenario_file("[object]\nmass = 0.1\nwidht = 0.02\n");
    bad_input(
        &["run", &f],
        &[
            &format!("{f}:3:1"),
            "unknown key `object.widht`",
            "`object.width`",
        ],
    );
    let (_d, f) = scenario_file("[recevier]\nbehaviour = \"weak\"\n");
    bad_input(&["check", &f], &[&format!("{f}:1:2"), "`receiver`"]);
    bad_input(
        &["run", "--set", "receiver.load_capp=0.1"],
        &["--set receiver.load_capp=0.1", "`receiver.load_cap`"],
    );
}

#[test]
fn wrong_type_names_the_key_value_and_expected_type() {
    let (_d, f) = scenario_file("[object]\nmass = \"heavy\"\n");
    bad_input(
        &["run", &f],
        &[
            &format!("{f}:2:1"),
            "object.mass = \"heavy\"",
            "expected a number",
        ],
    );
    bad_input(
        &["run", "--set", "giver.strategy=sideways"],
        &[
            "--set giver.strategy=sideways",
            "giver.strategy = \"sideways\"",
            "`receiver-initiated`, `giver-initiated`",
        ],
    );
    bad_input(
        &["run", "--set", "receiver.behaviour=lazy"],
        &["`robot`", "`weak`", "`none`"],
    );
}

#[test]
fn out_of_range_values_name_key_value_and_range() {
    bad_input(
        &["run", "--set", "object.mass=-0.1"],
        &["object.mass = -0.1", "expected a positive number"],
    );
    let (_d, f) = scenario_file("[object]\nwidth = 0\n\n[contact]\nmu = -0.5\n");
    bad_input(
        &["run", &f],
        &[
            &format!("{f}:2:1: object.width = 0: expected a positive number"),
            &format!("{f}:5:1: contact.mu = -0.5: expected a number ≥ 0"),
        ],
    );
    bad_input(
        &["run", "--set", "timeline.transfer_start=5"],
        &[
            "timeline.transfer_start = 5",
            "at or after timeline.receiver_contact (5.5 s)",
        ],
    );
    bad_input(
        &["run", "--set", "giver.placements[0].contact_height=0.3"],
        &[
            "giver.placements[0].contact_height = 0.3",
            "a height on the face, within ±h_o/2 = ±0.018 m",
        ],
    );
    // On the face, but out of the finger's reach: inverse kinematics says so.
    bad_input(
        &["run", "--set", "object.pose=[0.3, 0.06, 0.08]"],
        &["giver.placements[0]", "a placement the finger can reach"],
    );
}

#[test]
fn syntax_error_names_line_and_column() {
    let (_d, f) = scenario_file("[object]\nmass = = 0.1\n");
    bad_input(&["run", &f], &[&format!("{f}:2:8"), "TOML syntax error"]);
}

#[test]
fn missing_file_and_unknown_preset_are_bad_input() {
    bad_input(
        &["run", "no/such/scenario.toml"],
        &["no/such/scenario.toml", "cannot read"],
    );
    bad_input(
        &["run", "--preset", "fig2"],
        &["unknown preset `fig2`", "fig1, weak-proposed"],
    );
    bad_input(&["show", "fig2"], &["unknown preset `fig2`"]);
    bad_input(&["run", "--set", "object.mass"], &["expected KEY=VALUE"]);
}

#[test]
fn failing_simulation_exits_3_with_the_outputs_so_far() {
    let dir = tempfile::tempdir().unwrap();
    let out = handover()
        .args([
            "run",
            "--no-plots",
            "--set",
            "simulation.violation_limit=1e-30",
        ])
        .arg("--out")
        .arg(dir.path())
        .assert()
        .code(3);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    assert!(stderr.contains("the simulation failed"), "{stderr}");
    assert!(stderr.contains("constraint violation"), "{stderr}");
    assert!(stderr.contains("at t = "), "{stderr}");
    let s = summary(dir.path());
    assert!(s["outcome"].is_null());
    assert!(s["error"]
        .as_str()
        .unwrap()
        .contains("constraint violation"));
    assert_eq!(s["termination"], "failed");
    let events = std::fs::read_to_string(dir.path().join("events.csv")).unwrap();
    assert!(events.lines().count() >= 2, "{events}");
    let traj = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
    assert!(traj.lines().count() >= 2);
}

#[test]
fn presets_and_show_list_and_print_the_presets() {
    let out = handover().arg("presets").assert().success();
    let stdout = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    assert_eq!(stdout.lines().count(), PRESETS.len());
    for p in &PRESETS {
        assert!(stdout.lines().any(|l| l.starts_with(p.name)));
    }
    assert!(stdout.contains("slips and drops"));
    for p in &PRESETS {
        let out = handover().args(["show", p.name]).assert().success();
        let text = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
        assert_eq!(text, p.text);
        // The shipped file is the embedded one.
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(format!("{}.toml", p.name));
        assert_eq!(std::fs::read_to_string(shipped).unwrap(), p.text);
    }
    let out = handover()
        .args(["show", "one-hand", "--full"])
        .assert()
        .success();
    let text = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    let full: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(full["receiver"]["behaviour"].as_str(), Some("none"));
    assert!(full["simulation"].get("record_interval").is_some());
}

#[test]
fn check_prints_every_relation_and_passes_on_fig1() {
    let out = handover().arg("check").assert().success();
    let stdout = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    for needle in [
        "giver alone",
        "both hands",
        "receiver alone",
        "(9) i=1",
        "(15)",
        "(16) i=3",
        "(23)",
        "tolerance 1e-6",
        "left side",
        "right side",
        "residual",
        "pass",
    ] {
        assert!(
            stdout.contains(needle),
            "check output lacks {needle}:\n{stdout}"
        );
    }
    assert!(!stdout.contains("FAIL"));
}

#[test]
fn check_of_the_giver_alone_has_one_stage() {
    let out = handover()
        .args(["check", "--preset", "one-hand"])
        .assert()
        .success();
    let stdout = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    assert!(stdout.contains("giver alone") && !stdout.contains("both hands"));
}

#[test]
fn binary_under_test_is_optimised() {
    // The workspace's [profile.test] has opt-level = 3, and cargo builds the binary that these
    // tests run with it: fig1 simulates in about 0.05 s so, against about 4.5 s unoptimised.
    let dir = run_ok(&[]);
    let wall = summary(dir.path())["wall_time_s"].as_f64().unwrap();
    assert!(wall < 1.5, "fig1 took {wall} s: is the binary unoptimised?");
}

#[test]
fn record_interval_too_small_for_memory_is_bad_input() {
    bad_input(
        &["run", "--set", "simulation.record_interval=1e-9"],
        &[
            "--set simulation.record_interval=1e-9",
            "simulation.record_interval = 1e-9",
            "an interval of at least",
        ],
    );
}
