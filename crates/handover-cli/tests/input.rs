//! Tests of the tool's input and output directory handling under hostile input: files that are
//! not regular or too large are refused at once, a file full of unknown keys answers with the
//! first 20 and a count, a run clears the outputs of an earlier run (and nothing else), and
//! messages show short numbers, no serde internals, the right source, the full key and one
//! error per root cause. Every command runs under a timeout: a hang fails the test.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use assert_cmd::Command;
use handover_cli::load::{MAX_INPUT_BYTES, MAX_LISTED_UNKNOWN_KEYS};
use std::path::Path;
use std::time::Duration;

/// Longer than any of these commands takes on a loaded machine; a command still running then
/// has hung.
const TIMEOUT: Duration = Duration::from_secs(60);

fn handover() -> Command {
    let mut c = Command::cargo_bin("handover").unwrap();
    c.timeout(TIMEOUT);
    c
}

/// Runs `handover ARGS`, expects exit code 2 and returns stderr.
fn refused(args: &[&str]) -> String {
    let out = handover().args(args).assert().code(2);
    String::from_utf8_lossy(&out.get_output().stderr).into_owned()
}

/// The error lines of `handover check --set ARG`, expected to be bad input.
fn set_errors(arg: &str) -> Vec<String> {
    refused(&["check", "--set", arg])
        .lines()
        .map(str::to_owned)
        .collect()
}

/// The longest run of digits in `text`.
fn longest_digits(text: &str) -> usize {
    text.split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0)
}

#[test]
fn a_fifo_is_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("scenario.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let err = refused(&["check", fifo.to_str().unwrap()]);
    assert!(
        err.contains("scenario.toml: cannot read the scenario file: it is a FIFO"),
        "{err}"
    );
    assert!(err.contains("expected a regular file"), "{err}");
}

#[test]
fn a_sweep_file_that_is_a_fifo_is_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("sweep.toml");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let err = refused(&[
        "sweep",
        fifo.to_str().unwrap(),
        "--out",
        dir.path().join("out").to_str().unwrap(),
    ]);
    assert!(
        err.contains("sweep.toml: cannot read the sweep file: it is a FIFO"),
        "{err}"
    );
}

#[test]
fn a_sweep_whose_base_is_a_fifo_is_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let made = std::process::Command::new("mkfifo")
        .arg(dir.path().join("base.toml"))
        .status()
        .unwrap();
    assert!(made.success());
    let sweep = dir.path().join("s.toml");
    std::fs::write(
        &sweep,
        "base = { file = \"base.toml\" }\n[[vary]]\nkey = \"object.mass\"\nvalues = [0.1]\n",
    )
    .unwrap();
    let err = refused(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(
        err.contains("base.toml: cannot read the scenario file: it is a FIFO"),
        "{err}"
    );
}

#[test]
fn a_device_and_a_directory_are_refused_without_reading() {
    let err = refused(&["check", "/dev/zero"]);
    assert!(
        err.contains("/dev/zero: cannot read the scenario file: it is a device"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let err = refused(&["run", dir.path().to_str().unwrap()]);
    assert!(
        err.contains("it is a directory; expected a regular file"),
        "{err}"
    );
}

#[test]
fn a_file_over_the_size_limit_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.toml");
    // A valid scenario padded with comments to one byte over the limit.
    let mut text = String::from("[object]\nmass = 0.1\n");
    let line = format!("#{}\n", "x".repeat(1023));
    while (text.len() + line.len()) as u64 <= MAX_INPUT_BYTES {
        text.push_str(&line);
    }
    text.push_str(&"#".repeat(MAX_INPUT_BYTES as usize + 1 - text.len()));
    assert_eq!(text.len() as u64, MAX_INPUT_BYTES + 1);
    std::fs::write(&path, &text).unwrap();
    let err = refused(&["check", path.to_str().unwrap()]);
    assert!(
        err.contains(&format!(
            "big.toml: the scenario file has {} bytes: expected at most {MAX_INPUT_BYTES} (16 MiB)",
            MAX_INPUT_BYTES + 1
        )),
        "{err}"
    );
    // At the limit it is read.
    text.truncate(MAX_INPUT_BYTES as usize);
    std::fs::write(&path, &text).unwrap();
    handover()
        .args(["check", path.to_str().unwrap(), "--set", "timeline.end=0.5"])
        .assert()
        .code(predicates::ord::ne(2));
}

#[test]
fn two_hundred_thousand_unknown_keys_list_twenty_and_a_count() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.toml");
    let n = 200_000;
    let mut text = String::from("[object]\nmass = 0.1\n[receiver]\n");
    for i in 0..n {
        text.push_str(&format!("unknown_{i} = {i}\n"));
    }
    std::fs::write(&path, &text).unwrap();
    let err = refused(&["check", path.to_str().unwrap()]);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), MAX_LISTED_UNKNOWN_KEYS + 1, "{err}");
    // In the file's order, each with its line and the nearest valid key.
    for (i, line) in lines[..MAX_LISTED_UNKNOWN_KEYS].iter().enumerate() {
        assert!(
            line.starts_with(&format!(
                "error: {}:{}:1: unknown key `receiver.unknown_{i}` (the nearest valid key is `receiver.",
                path.display(),
                i + 4
            )),
            "{line}"
        );
    }
    assert_eq!(
        lines[MAX_LISTED_UNKNOWN_KEYS],
        format!(
            "error: {}: and {} more unknown keys ({n} in all)",
            path.display(),
            n - MAX_LISTED_UNKNOWN_KEYS
        )
    );
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_rerun_removes_the_earlier_outputs_and_keeps_the_users_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let run = |extra: &[&str]| {
        handover()
            .args(["run", "--set", "timeline.end=2", "--out"])
            .arg(out)
            .args(extra)
            .assert()
            .success();
    };
    run(&[]);
    let plots = names(out)
        .iter()
        .filter(|n| n.ends_with(".png") || n.ends_with(".svg"))
        .count();
    assert!(plots >= 12, "{:?}", names(out));
    // A user's files, a stray temporary file of a killed run (a process id no Linux process can
    // have), and files that only look like the tool's.
    let dead = ".trajectory.partial-4194305.csv";
    for f in [
        "notes.txt",
        "forces.png.bak",
        "my-plot.svg",
        ".notes.partial-4194305.csv",
        dead,
    ] {
        std::fs::write(out.join(f), "mine").unwrap();
    }
    std::fs::create_dir(out.join("figures")).unwrap();
    run(&["--no-plots"]);
    assert_eq!(
        names(out),
        [
            ".notes.partial-4194305.csv",
            "events.csv",
            "figures",
            "forces.png.bak",
            "my-plot.svg",
            "notes.txt",
            "summary.json",
            "trajectory.csv",
        ]
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn huge_numbers_are_shown_in_short_form() {
    let err = set_errors("timeline.receiver_contact=1e300").join("\n");
    assert!(err.contains("(1e300 s)"), "{err}");
    assert!(longest_digits(&err) < 20, "{err}");
    let err = set_errors("giver.placements[0].orientation=1e300").join("\n");
    assert!(err.contains("orientation = 1e300"), "{err}");
    assert!(longest_digits(&err) < 20, "{err}");
}

#[test]
fn messages_have_no_serde_internals() {
    let err = set_errors("giver.placements[0].elbow=1").join("\n");
    assert!(
        err.contains("giver.placements[0].elbow = 1: expected `positive` or `negative`"),
        "{err}"
    );
    assert!(!err.contains("variant"), "{err}");
    let err = set_errors("object=3").join("\n");
    assert!(
        err.contains(
            "object = 3: expected a table with the keys height, inertia, mass, pose, \
             uniform_inertia, vertices, width"
        ),
        "{err}"
    );
    assert!(!err.contains("struct") && !err.contains("Spec"), "{err}");
    // (An orientation of 1e300 is refused as an angle now: 10 rad is a valid angle that the
    // finger cannot reach.)
    let err = set_errors("giver.placements[1].orientation=10").join("\n");
    assert!(err.contains("elbow = \"positive\""), "{err}");
    assert!(!err.contains("Positive"), "{err}");
    let err = set_errors("receiver.behaviour=2").join("\n");
    assert!(err.contains("expected one of `none`, `robot`"), "{err}");
    assert!(!err.contains("variant"), "{err}");
}

#[test]
fn a_table_given_for_a_number_is_blamed_on_its_set_argument() {
    let err = set_errors("object.mass={a=1}");
    assert_eq!(
        err,
        ["error: --set object.mass={a=1}: object.mass = { a = 1 }: expected a number"]
    );
}

#[test]
fn a_wrong_type_in_an_array_of_tables_keeps_its_index() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    let link = |mass: &str| {
        format!(
            "[[fingers.links]]\nlength = 0.04\nmass = {mass}\ncom_offset = 0.02\ninertia = 6e-6\n"
        )
    };
    std::fs::write(&path, link("0.05") + &link("\"heavy\"") + &link("0.015")).unwrap();
    let err = refused(&["check", path.to_str().unwrap()]);
    assert_eq!(
        err.trim_end(),
        format!(
            "error: {}:8:1: fingers.links[1].mass = \"heavy\": expected a number",
            path.display()
        )
    );
    let err = set_errors("fingers.links[1].mass={a=1}");
    assert_eq!(
        err,
        ["error: --set fingers.links[1].mass={a=1}: fingers.links[1].mass = { a = 1 }: expected a \
          number"]
    );
    let err = set_errors("fingers.links[1]=3");
    assert_eq!(
        err,
        ["error: --set fingers.links[1]=3: fingers.links[1] = 3: expected a table with the keys \
          com_offset, inertia, length, mass"]
    );
}

#[test]
fn one_nan_gives_one_error() {
    let err = set_errors("object.height=nan");
    assert_eq!(
        err,
        ["error: --set object.height=nan: object.height = NaN: expected a positive number"]
    );
}

#[test]
fn a_recording_limit_reached_through_the_end_time_is_blamed_on_the_end_time() {
    let dir = tempfile::tempdir().unwrap();
    let err = refused(&[
        "run",
        "--no-plots",
        "--out",
        dir.path().to_str().unwrap(),
        "--set",
        "timeline.end=1001",
    ]);
    assert!(
        err.starts_with(
            "error: --set timeline.end=1001: timeline.end = 1001 makes simulation.record_interval"
        ),
        "{err}"
    );
}
