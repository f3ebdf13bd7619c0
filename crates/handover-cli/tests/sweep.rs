//! Tests of `handover sweep`: results do not depend on the number of jobs, an interrupted sweep
//! resumed gives the identical file, a failing sample is a row with its error, and the shipped
//! sweeps parse.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use assert_cmd::Command;
use std::path::Path;

fn handover() -> Command {
    Command::cargo_bin("handover").unwrap()
}

/// A small sweep: two receivers × three masses (one invalid) on Fig. 1 shortened to 11 s, and a
/// sample whose simulation fails (a constraint-violation limit below round-off).
const SWEEP: &str = r#"
name = "small"
base = { preset = "fig1" }
[set]
"timeline.end" = 11.0
[[vary]]
key = "receiver.behaviour"
values = ["robot", "weak"]
[[vary]]
key = "object.mass"
values = [0.06, -0.1, 0.1]
[[vary]]
key = "simulation.violation_limit"
values = [1e-6, 1e-30]
[map]
x = "object.mass"
y = "simulation.violation_limit"
value = "giver_release_time"
"#;

fn write_sweep(dir: &Path, text: &str) -> std::path::PathBuf {
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) {
    handover()
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .assert()
        .success();
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap()
}

#[test]
fn results_do_not_depend_on_the_number_of_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_sweep(dir.path(), SWEEP);
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    sweep(&file, &one, &["--jobs", "1", "--no-plots"]);
    sweep(&file, &two, &["--jobs", "2"]);
    let a = read(&one.join("results.csv"));
    assert_eq!(a, read(&two.join("results.csv")));
    assert_eq!(a.lines().count(), 1 + 12);
    // Rows in sample order.
    for (k, line) in a.lines().skip(1).enumerate() {
        assert!(line.starts_with(&format!("{k},")), "{line}");
    }
    assert!(two.join("map-outcome-1.png").exists() && two.join("map-value-2.svg").exists());
    assert!(read(&two.join("summary.txt")).contains("receiver.behaviour = weak"));
}

#[test]
fn failing_samples_are_rows_with_their_error_and_the_sweep_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_sweep(dir.path(), SWEEP);
    let out = dir.path().join("out");
    sweep(&file, &out, &["--no-plots"]);
    let text = read(&out.join("results.csv"));
    let rows: Vec<csv::StringRecord> = csv::Reader::from_reader(text.as_bytes())
        .records()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(rows.len(), 12);
    let header = text.lines().next().unwrap();
    let col = |name: &str| header.split(',').position(|h| h == name).unwrap();
    let (mass, limit, outcome, error) = (
        col("object.mass"),
        col("simulation.violation_limit"),
        col("outcome"),
        col("error"),
    );
    for r in &rows {
        let m: f64 = r[mass].parse().unwrap();
        let l: f64 = r[limit].parse().unwrap();
        if m < 0.0 {
            assert_eq!(&r[outcome], "error");
            assert!(r[error].contains("object.mass"), "{:?}", &r[error]);
        } else if l < 1e-20 {
            assert_eq!(&r[outcome], "error");
            assert!(r[error].contains("constraint violation"), "{:?}", &r[error]);
        } else {
            assert!(r[error].is_empty(), "{:?}", &r[error]);
            let expected = if &r[1] == "robot" {
                "handed_over"
            } else {
                "giver_kept"
            };
            assert_eq!(&r[outcome], expected, "{r:?}");
        }
    }
}

#[test]
fn a_resumed_sweep_gives_the_file_of_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_sweep(dir.path(), SWEEP);
    let (full, cut) = (dir.path().join("full"), dir.path().join("cut"));
    sweep(&file, &full, &["--no-plots"]);
    let whole = read(&full.join("results.csv"));
    // Interrupted after five rows, in the middle of writing the sixth.
    std::fs::create_dir_all(&cut).unwrap();
    let lines: Vec<&str> = whole.split_inclusive('\n').collect();
    let mut partial: String = lines[..6].concat();
    partial.push_str(&lines[6][..lines[6].len() / 2]);
    std::fs::write(cut.join("results.csv"), &partial).unwrap();
    std::fs::write(cut.join("timings.csv"), "sample,wall_time [s]\n").unwrap();
    let out = handover()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&cut)
        .args(["--resume", "--no-plots"])
        .assert()
        .success();
    let stdout = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    assert!(stdout.contains("7 of 12 runs"), "{stdout}");
    assert_eq!(read(&cut.join("results.csv")), whole);
}

#[test]
fn a_killed_sweep_resumes_to_the_same_file() {
    let dir = tempfile::tempdir().unwrap();
    // Longer runs, so that the kill lands mid-sweep.
    let text = SWEEP
        .replace("\"timeline.end\" = 11.0", "\"timeline.end\" = 12.0")
        .replace(
            "values = [1e-6, 1e-30]",
            "values = [1e-6, 1e-5, 1e-4, 1e-3]",
        );
    let file = write_sweep(dir.path(), &text);
    let (full, killed) = (dir.path().join("full"), dir.path().join("killed"));
    sweep(&file, &full, &["--no-plots", "--jobs", "1"]);
    let bin = assert_cmd::cargo::cargo_bin("handover");
    let mut child = std::process::Command::new(&bin)
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&killed)
        .args(["--no-plots", "--jobs", "1"])
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(120));
    let _ = child.kill();
    let _ = child.wait();
    sweep(&file, &killed, &["--resume", "--no-plots", "--jobs", "2"]);
    assert_eq!(
        read(&killed.join("results.csv")),
        read(&full.join("results.csv"))
    );
}

#[test]
fn resume_refuses_a_results_file_of_another_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_sweep(dir.path(), SWEEP);
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("results.csv"), "sample,other\n0,1\n").unwrap();
    let o = handover()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--resume", "--no-plots"])
        .assert()
        .code(2);
    assert!(String::from_utf8_lossy(&o.get_output().stderr).contains("cannot resume"));
}

#[test]
fn bad_sweep_files_name_the_file_and_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    for (text, needle) in [
        ("base = { preset = \"fig1\" }\n", "missing field `vary`"),
        (
            "base = { preset = \"nope\" }\n[[vary]]\nkey = \"object.mass\"\nvalues = [0.1]\n",
            "unknown preset",
        ),
        (
            "base = { preset = \"fig1\" }\n[[vary]]\nkey = \"object.mas\"\nvalues = [0.1]\n",
            "object.mass",
        ),
        (
            "base = { preset = \"fig1\" }\n[[vary]]\nkey = \"object.mass\"\n",
            "expected either a non-empty `values` list",
        ),
        (
            "base = { preset = \"fig1\" }\nmode = \"random\"\n[[vary]]\nkey = \"object.mass\"\nuniform = [0.1, 0.2]\n",
            "samples",
        ),
    ] {
        let file = write_sweep(dir.path(), text);
        let o = handover().arg("sweep").arg(&file).assert().code(2);
        let stderr = String::from_utf8_lossy(&o.get_output().stderr).into_owned();
        assert!(stderr.contains(needle), "{text}: {stderr}");
        assert!(stderr.contains("small.toml"), "{stderr}");
    }
}

#[test]
fn random_samples_are_reproducible_by_their_seed() {
    let dir = tempfile::tempdir().unwrap();
    let text = r#"
base = { preset = "one-hand" }
mode = "random"
samples = 6
seed = 7
[set]
"timeline.end" = 1.0
[[vary]]
key = "object.mass"
uniform = [0.05, 0.1]
[[vary]]
key = "giver.grip_force"
normal = [4.5, 0.3]
"#;
    let file = write_sweep(dir.path(), text);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    sweep(&file, &a, &["--jobs", "1"]);
    sweep(&file, &b, &["--jobs", "2"]);
    let ra = read(&a.join("results.csv"));
    assert_eq!(ra, read(&b.join("results.csv")));
    let masses: Vec<f64> = ra
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(masses.len(), 6);
    assert!(masses.iter().all(|m| (0.05..=0.1).contains(m)));
    assert!(masses.windows(2).any(|w| w[0] != w[1]));
    let other = write_sweep(dir.path(), &text.replace("seed = 7", "seed = 8"));
    let c = dir.path().join("c");
    sweep(&other, &c, &["--no-plots"]);
    assert_ne!(ra, read(&c.join("results.csv")));
}

#[test]
fn the_shipped_sweeps_are_valid() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps");
    for name in ["cap-duration.toml", "friction-grip.toml"] {
        handover_cli::sweep::Sweep::read(&root.join(name)).unwrap();
    }
}
