//! Tests of how `handover run` and `handover sweep` write their outputs: a failed output costs
//! none of the others (it is reported on stderr, in `summary.json`'s `failed_outputs` and by
//! exit code 4), and every float field of `trajectory.csv`, `events.csv` and `results.csv` is
//! written so that readers type it as a float and read back the bits the run computed.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use assert_cmd::Command;
use handover_cli::output::Figure;
use serde_json::Value;
use std::path::Path;

fn handover() -> Command {
    Command::cargo_bin("handover").unwrap()
}

fn summary(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Runs the default scenario with plots into `dir`, where `blocked` are directories standing
/// in the way of those outputs (so that writing them fails), and returns the exit code and
/// stderr.
fn run_blocked(dir: &Path, blocked: &[&str]) -> (i32, String) {
    for name in blocked {
        std::fs::create_dir_all(dir.join(name)).unwrap();
    }
    let out = handover().args(["run", "--out"]).arg(dir).output().unwrap();
    (
        out.status.code().unwrap(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn failed_outputs(s: &Value) -> Vec<String> {
    s["failed_outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            assert!(!f["error"].as_str().unwrap().is_empty(), "{f}");
            f["file"].as_str().unwrap().to_owned()
        })
        .collect()
}

fn plot_files() -> Vec<String> {
    Figure::ALL
        .iter()
        .flat_map(|f| ["png", "svg"].map(|ext| format!("{}.{ext}", f.name())))
        .collect()
}

#[test]
fn a_complete_run_lists_no_failed_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let (code, stderr) = run_blocked(dir.path(), &[]);
    assert_eq!(code, 0, "{stderr}");
    let s = summary(dir.path());
    assert_eq!(failed_outputs(&s), Vec::<String>::new());
    for name in plot_files() {
        assert!(dir.path().join(&name).is_file(), "{name}");
    }
}

#[test]
fn a_failed_plot_costs_none_of_the_other_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let (code, stderr) = run_blocked(dir.path(), &["forces.png"]);
    assert_eq!(code, 4, "{stderr}");
    assert!(stderr.contains("forces.png"), "{stderr}");
    assert!(stderr.contains("summary.json's failed_outputs"), "{stderr}");
    let s = summary(dir.path());
    assert_eq!(s["outcome"], "handed_over");
    assert_eq!(failed_outputs(&s), ["forces.png"]);
    for name in ["events.csv", "trajectory.csv"] {
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(text.lines().count() > 2, "{name}");
    }
    for name in plot_files().iter().filter(|n| *n != "forces.png") {
        assert!(dir.path().join(name).is_file(), "{name} missing");
    }
    // No temporary file is left behind by the failed one.
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "left over: {name}");
    }
}

#[test]
fn a_failed_trajectory_costs_neither_the_summary_nor_the_plots() {
    let dir = tempfile::tempdir().unwrap();
    let (code, stderr) = run_blocked(dir.path(), &["trajectory.csv", "events.csv"]);
    assert_eq!(code, 4, "{stderr}");
    assert!(stderr.contains("trajectory.csv") && stderr.contains("events.csv"));
    let s = summary(dir.path());
    assert_eq!(s["outcome"], "handed_over");
    assert_eq!(failed_outputs(&s), ["events.csv", "trajectory.csv"]);
    for name in plot_files() {
        assert!(dir.path().join(&name).is_file(), "{name}");
    }
}

/// Every field of the columns not in `skip`: empty, or text with a decimal point or an
/// exponent that parses to a finite f64.
fn assert_float_text(name: &str, header: &[String], rows: &[csv::StringRecord], skip: &[&str]) {
    for (k, h) in header.iter().enumerate() {
        if skip.iter().any(|s| h.starts_with(s)) {
            continue;
        }
        let mut values = 0;
        for r in rows {
            let f = &r[k];
            if f.is_empty() {
                continue;
            }
            values += 1;
            assert!(
                f.contains('.') || f.contains('e'),
                "{name}: {h}: {f:?} reads as an integer"
            );
            let v: f64 = f.parse().unwrap();
            assert!(v.is_finite(), "{name}: {h}: {f}");
        }
        assert!(values > 0 || rows.is_empty(), "{name}: {h}: no value");
    }
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<csv::StringRecord>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(String::from).collect();
    (header, r.records().map(Result::unwrap).collect())
}

fn bits(v: &Value) -> u64 {
    v.as_f64().unwrap().to_bits()
}

fn field_bits(f: &str) -> u64 {
    f.parse::<f64>().unwrap().to_bits()
}

#[test]
fn run_csv_floats_read_as_floats_and_back_to_the_bits_of_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    handover()
        .args(["run", "--no-plots", "--out"])
        .arg(dir.path())
        .assert()
        .success();
    let s = summary(dir.path());
    let (header, rows) = read_csv(&dir.path().join("trajectory.csv"));
    assert_float_text(
        "trajectory.csv",
        &header,
        &rows,
        &["contact_mode", "giver_mass_estimate"],
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    // Zeros are written as 0.0: the friction loss of ideal contacts, the receiver's joint
    // rates before its contact.
    assert_eq!(&rows[0][col("friction_loss [J]")], "0.0");
    assert_eq!(&rows[0][col("joint_rate_3_1 [rad/s]")], "0.0");
    // The last row is at the end time, summary.json's bit for bit (written there by
    // serde_json's own float formatting).
    let last = rows.last().unwrap();
    assert_eq!(field_bits(&last[col("t [s]")]), bits(&s["end_time"]));

    let (header, events) = read_csv(&dir.path().join("events.csv"));
    assert_float_text("events.csv", &header, &events, &["kind", "detail"]);
    let time_of = |detail: &str| {
        events
            .iter()
            .find(|e| &e[2] == detail)
            .map(|e| field_bits(&e[0]))
            .unwrap()
    };
    assert_eq!(time_of("giver: open"), bits(&s["giver_release_time"]));
    assert_eq!(
        time_of("receiver: touching"),
        bits(&s["receiver_contact_time"])
    );
    assert_eq!(time_of("giver: following"), bits(&s["transfer_start_time"]));
}

#[test]
fn sweep_results_floats_read_as_floats_and_match_the_run_of_the_same_sample() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/readers-sweep.toml");
    let out = dir.path().join("out");
    handover()
        .args(["sweep", "--no-plots", "--jobs", "1", "--out"])
        .arg(&out)
        .arg(&sweep)
        .assert()
        .success();
    let (header, rows) = read_csv(&out.join("results.csv"));
    assert_eq!(rows.len(), 4);
    assert_float_text(
        "results.csv",
        &header,
        &rows,
        &[
            "sample",
            "outcome",
            "error",
            "events",
            "steps",
            "sweep_hash",
        ],
    );
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!(&rows[0][col("receiver.load_cap")], "0.0");
    // Sample 3 (m = 0.08 kg, cap 0.2 kg) is the run of the same overrides, bit for bit.
    let run = dir.path().join("run");
    handover()
        .args(["run", "--no-plots", "--set", "timeline.end=9.0"])
        .args([
            "--set",
            "object.mass=0.08",
            "--set",
            "receiver.load_cap=0.2",
        ])
        .arg("--out")
        .arg(&run)
        .assert()
        .success();
    let s = summary(&run);
    let r = &rows[3];
    assert_eq!(&r[col("outcome")], s["outcome"].as_str().unwrap());
    for (column, key) in [
        ("giver_release_time [s]", "giver_release_time"),
        ("receiver_cue_time [s]", "receiver_cue_time"),
        ("end_time [s]", "end_time"),
        ("max_constraint_violation [m]", "max_constraint_violation"),
        ("max_unmodelled_overlap [m]", "max_unmodelled_overlap"),
    ] {
        assert_eq!(field_bits(&r[col(column)]), bits(&s[key]), "{column}");
    }
    assert_eq!(
        field_bits(&r[col("receiver_mass_estimate [kg]")]),
        bits(&s["final"]["receiver_mass_estimate"])
    );
    assert_eq!(
        r[col("steps")].parse::<u64>().unwrap(),
        s["steps"].as_u64().unwrap()
    );
    assert_eq!(
        r[col("events")].parse::<u64>().unwrap(),
        s["events"].as_u64().unwrap()
    );
}
