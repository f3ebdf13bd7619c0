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
    for name in [
        "cap-duration.toml",
        "friction-grip.toml",
        "period-noise.toml",
        "model-error-limit.toml",
        "cue-mass-rate.toml",
    ] {
        handover_cli::sweep::Sweep::read(&root.join(name)).unwrap();
    }
}

// ---- Shards and merges ----

/// A grid of 9 samples on the giver alone (1 s), its first sample invalid (a negative mass).
const GRID: &str = r#"
name = "g"
base = { preset = "one-hand" }
[set]
"timeline.end" = 1.0
[[vary]]
key = "object.mass"
values = [-0.1, 0.06, 0.1]
[[vary]]
key = "giver.grip_force"
range = { from = 4.0, to = 5.0, count = 3 }
[map]
x = "object.mass"
y = "giver.grip_force"
"#;

/// Ten random samples of three keys, one of them drawn from a list of words.
const RANDOM: &str = r#"
name = "r"
base = { preset = "one-hand" }
mode = "random"
samples = 10
seed = 3
[set]
"timeline.end" = 1.0
[[vary]]
key = "object.mass"
uniform = [0.05, 0.1]
[[vary]]
key = "giver.grip_force"
normal = [4.5, 0.3]
[[vary]]
key = "contact.friction"
values = ["ideal", "coulomb"]
[map]
x = "object.mass"
y = "giver.grip_force"
"#;

/// `handover ARGS` in `dir`, without SLURM variables from the environment the tests run in.
fn in_dir(dir: &Path) -> Command {
    let mut c = handover();
    c.current_dir(dir);
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_STEP",
        "SLURM_ARRAY_TASK_MAX",
        "SLURM_CPUS_PER_TASK",
    ] {
        c.env_remove(v);
    }
    c
}

fn stderr_of(o: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&o.get_output().stderr).into_owned()
}

/// Runs shards 1..=n of `file` into `DIR/shard-K`, returning the directories.
fn run_shards(dir: &Path, file: &Path, n: usize, extra: &[&str]) -> Vec<std::path::PathBuf> {
    (1..=n)
        .map(|k| {
            let out = dir.join(format!("n{n}-shard-{k}"));
            sweep(
                file,
                &out,
                &[&["--shard", &format!("{k}/{n}")], extra].concat(),
            );
            out
        })
        .collect()
}

fn merge(dir: &Path, shards: &[std::path::PathBuf], out: &Path) -> assert_cmd::assert::Assert {
    in_dir(dir)
        .arg("sweep-merge")
        .args(shards)
        .arg("--out")
        .arg(out)
        .assert()
}

#[test]
fn merged_shards_equal_the_whole_sweep_byte_for_byte() {
    for (text, samples) in [(GRID, 9), (RANDOM, 10)] {
        let dir = tempfile::tempdir().unwrap();
        let file = write_sweep(dir.path(), text);
        let whole = dir.path().join("whole");
        sweep(&file, &whole, &["--jobs", "2"]);
        let expected = read(&whole.join("results.csv"));
        assert_eq!(expected.lines().count(), 1 + samples);
        for n in [1, 3, 7] {
            let shards = run_shards(dir.path(), &file, n, &["--jobs", "1"]);
            // Shard K holds the samples i with i mod N = K - 1, in order.
            for (k, s) in shards.iter().enumerate() {
                let rows: Vec<usize> = read(&s.join("results.csv"))
                    .lines()
                    .skip(1)
                    .map(|l| l.split(',').next().unwrap().parse().unwrap())
                    .collect();
                let owned: Vec<usize> = (0..samples).filter(|i| i % n == k).collect();
                assert_eq!(rows, owned, "shard {}/{n}", k + 1);
                // Shard 1/1 is the whole sweep; the summary of a part is the merge's.
                assert_eq!(s.join("summary.txt").exists(), n == 1);
            }
            let merged = dir.path().join(format!("merged-{n}"));
            // Given in any order.
            let mut given = shards.clone();
            given.reverse();
            merge(dir.path(), &given, &merged).success();
            assert_eq!(read(&merged.join("results.csv")), expected, "N = {n}");
            // Every output of the whole sweep, the same (the maps as SVG text; wall times aside).
            let mut files: Vec<String> = std::fs::read_dir(&whole)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|f| f != "timings.csv" && !f.ends_with(".png"))
                .collect();
            files.sort();
            assert!(files.len() >= 4, "{files:?}");
            for f in &files {
                assert_eq!(read(&merged.join(f)), read(&whole.join(f)), "N = {n}: {f}");
            }
            for f in std::fs::read_dir(&whole).unwrap() {
                assert!(merged.join(f.unwrap().file_name()).exists());
            }
            assert_eq!(
                read(&merged.join("timings.csv")).lines().count(),
                1 + samples
            );
        }
    }
}

#[test]
fn shard_auto_takes_the_slurm_array_task() {
    let dir = tempfile::tempdir().unwrap();
    write_sweep(dir.path(), GRID);
    let o = in_dir(dir.path())
        .args(["sweep", "small.toml", "--shard", "auto", "--no-plots"])
        .env("SLURM_ARRAY_TASK_ID", "12")
        .env("SLURM_ARRAY_TASK_MIN", "10")
        .env("SLURM_ARRAY_TASK_MAX", "13")
        .env("SLURM_ARRAY_TASK_COUNT", "4")
        .env("SLURM_CPUS_PER_TASK", "1")
        .assert()
        .success();
    // Task 12 of an array from 10 is shard 3 of 4, in its own default directory, on one thread.
    assert!(stderr_of(&o).contains("1 thread"), "{}", stderr_of(&o));
    let out = dir.path().join("handover-out/g/shard-3-of-4");
    let manifest: serde_json::Value =
        serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    assert_eq!(manifest["shard"]["index"], 3);
    assert_eq!(manifest["shard"]["count"], 4);
    assert_eq!(manifest["owned"]["first"], 2);
    assert_eq!(manifest["owned"]["count"], 2);
    let rows: Vec<String> = read(&out.join("results.csv"))
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_owned())
        .collect();
    assert_eq!(rows, ["2", "6"]);
    // Outside a job array: a clear error.
    let o = in_dir(dir.path())
        .args(["sweep", "small.toml", "--shard", "auto"])
        .assert()
        .code(2);
    assert!(stderr_of(&o).contains("SLURM_ARRAY_TASK_ID is not set"));
    let o = in_dir(dir.path())
        .args(["sweep", "small.toml", "--shard", "4/3"])
        .assert()
        .code(2);
    assert!(stderr_of(&o).contains("--shard 4/3: expected K/N"));
}

#[test]
fn a_merge_refuses_missing_repeated_foreign_and_cut_shards() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_sweep(dir.path(), GRID);
    let shards = run_shards(dir.path(), &file, 3, &["--no-plots"]);
    let other = dir.path().join("other.toml");
    std::fs::write(&other, GRID.replace("count = 3", "count = 4")).unwrap();
    let foreign = dir.path().join("foreign");
    sweep(&other, &foreign, &["--shard", "2/3", "--no-plots"]);
    // Cut mid-row, and cut after its first row.
    let (cut, short) = (dir.path().join("cut"), dir.path().join("short"));
    let rows = read(&shards[1].join("results.csv"));
    let first_row: String = rows.split_inclusive('\n').take(2).collect();
    for (d, text) in [(&cut, &rows[..rows.len() - 5]), (&short, &first_row[..])] {
        std::fs::create_dir_all(d).unwrap();
        std::fs::copy(shards[1].join("manifest.json"), d.join("manifest.json")).unwrap();
        std::fs::write(d.join("results.csv"), text).unwrap();
    }
    let s = |i: usize| shards[i].clone();
    for (given, needles) in [
        (
            vec![s(0), s(2)],
            vec!["shard 2/3 of sweep g is missing", "--shard 2/3"],
        ),
        (
            vec![s(0), s(1), s(2), s(1)],
            vec!["shard 2/3 of sweep g is given 2 times"],
        ),
        (
            vec![s(0), foreign.clone(), s(2)],
            vec![
                "foreign: foreign shard",
                "12 samples",
                "shard 2/3 of sweep g is missing",
            ],
        ),
        (
            vec![s(0), cut.clone(), s(2)],
            vec![
                "shard 2/3 is incomplete: its last row is cut mid-line",
                "--resume",
            ],
        ),
        (
            vec![s(0), short.clone(), s(2)],
            vec!["shard 2/3 is incomplete: 1 of its 3 rows"],
        ),
    ] {
        let out = dir.path().join("merged");
        let o = merge(dir.path(), &given, &out).code(2);
        let stderr = stderr_of(&o);
        for needle in needles {
            assert!(stderr.contains(needle), "{given:?}: {needle}: {stderr}");
        }
        assert!(!out.exists(), "{given:?}: wrote {out:?}");
    }
    merge(dir.path(), &shards, &dir.path().join("merged")).success();
}

#[test]
fn a_killed_shard_resumed_then_merged_equals_the_whole_sweep() {
    let dir = tempfile::tempdir().unwrap();
    // Fig. 1 runs of about 20 ms each, 40 samples: the kill lands mid-shard.
    let text = r#"
name = "long"
base = { preset = "fig1" }
[[vary]]
key = "object.mass"
range = { from = 0.06, to = 0.1, count = 10 }
[[vary]]
key = "simulation.violation_limit"
values = [1e-6, 1e-5, 1e-4, 1e-3]
"#;
    let file = write_sweep(dir.path(), text);
    let whole = dir.path().join("whole");
    sweep(&file, &whole, &["--no-plots"]);
    let shards = run_shards(dir.path(), &file, 2, &["--no-plots"]);
    let killed = dir.path().join("killed");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("handover"))
        .arg("sweep")
        .arg(&file)
        .args(["--shard", "1/2", "--no-plots", "--jobs", "1", "--out"])
        .arg(&killed)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(150));
    let _ = child.kill();
    let _ = child.wait();
    // Killed before its last row: the merge refuses it, and writes nothing.
    let rows = std::fs::read_to_string(killed.join("results.csv")).unwrap_or_default();
    if killed.join("manifest.json").exists() && rows.lines().count() < 1 + 20 {
        let m0 = dir.path().join("m0");
        let o = merge(dir.path(), &[killed.clone(), shards[1].clone()], &m0).code(2);
        assert!(stderr_of(&o).contains("incomplete"), "{}", stderr_of(&o));
        assert!(!m0.exists());
    }
    sweep(
        &file,
        &killed,
        &["--shard", "1/2", "--resume", "--no-plots"],
    );
    let merged = dir.path().join("merged");
    merge(dir.path(), &[killed, shards[1].clone()], &merged).success();
    assert_eq!(
        read(&merged.join("results.csv")),
        read(&whole.join("results.csv"))
    );
}

// ---- Resume only the same sweep; limits; per-sample errors ----

fn resume(dir: &Path, file: &Path, out: &Path) -> assert_cmd::assert::Assert {
    in_dir(dir)
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(["--resume", "--no-plots"])
        .assert()
}

#[test]
fn resume_refuses_a_changed_sweep_and_surplus_rows() {
    let dir = tempfile::tempdir().unwrap();
    // The base is a file, so that it can change while the sweep file does not.
    std::fs::write(dir.path().join("base.toml"), "[timeline]\nend = 1.0\n").unwrap();
    let text = RANDOM
        .replace(
            "base = { preset = \"one-hand\" }",
            "base = { file = \"base.toml\" }",
        )
        .replace(
            "\"timeline.end\" = 1.0",
            "\"receiver.behaviour\" = \"none\"",
        );
    let file = write_sweep(dir.path(), &text);
    let out = dir.path().join("out");
    sweep(&file, &out, &["--no-plots"]);
    let before = read(&out.join("results.csv"));
    let manifest: serde_json::Value =
        serde_json::from_str(&read(&out.join("manifest.json"))).unwrap();
    let hash = manifest["sweep_hash"].as_str().unwrap().to_owned();
    assert_eq!(hash.len(), "sha256:".len() + 16);
    assert!(before.lines().next().unwrap().ends_with(",sweep_hash"));
    assert!(before
        .lines()
        .skip(1)
        .all(|l| l.ends_with(&format!(",{hash}"))));
    // Resuming the same sweep runs nothing and changes nothing.
    let o = resume(dir.path(), &file, &out).success();
    assert!(String::from_utf8_lossy(&o.get_output().stdout).contains("0 of 10 runs"));
    assert_eq!(read(&out.join("results.csv")), before);
    // Another seed, or the same sweep file over a changed base: refused, the file untouched.
    for (sweep_text, base_text) in [
        (
            text.replace("seed = 3", "seed = 4"),
            "[timeline]\nend = 1.0\n",
        ),
        (text.clone(), "[timeline]\nend = 1.5\n"),
    ] {
        std::fs::write(&file, &sweep_text).unwrap();
        std::fs::write(dir.path().join("base.toml"), base_text).unwrap();
        let o = resume(dir.path(), &file, &out).code(2);
        let stderr = stderr_of(&o);
        assert!(stderr.contains("cannot resume"), "{stderr}");
        assert!(stderr.contains("changed"), "{stderr}");
        assert_eq!(read(&out.join("results.csv")), before);
        // Without the manifest, the rows' own hash refuses them.
        let kept = read(&out.join("manifest.json"));
        std::fs::remove_file(out.join("manifest.json")).unwrap();
        let o = resume(dir.path(), &file, &out).code(2);
        assert!(
            stderr_of(&o).contains("row 1 is of another sweep"),
            "{}",
            stderr_of(&o)
        );
        std::fs::write(out.join("manifest.json"), kept).unwrap();
    }
    // More rows than samples: refused, never "18446744073709551615 of 10 runs".
    std::fs::write(&file, &text).unwrap();
    std::fs::write(dir.path().join("base.toml"), "[timeline]\nend = 1.0\n").unwrap();
    let last = before.lines().last().unwrap();
    let extra = last.replacen("9,", "10,", 1);
    std::fs::write(out.join("results.csv"), format!("{before}{extra}\n")).unwrap();
    let o = resume(dir.path(), &file, &out).code(2);
    assert!(
        stderr_of(&o).contains("more rows than the 10 samples"),
        "{}",
        stderr_of(&o)
    );
}

#[test]
fn a_key_varied_twice_or_also_fixed_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let twice = GRID.replace("key = \"giver.grip_force\"", "key = \"object.mass\"");
    let file = write_sweep(dir.path(), &twice);
    let o = in_dir(dir.path()).arg("sweep").arg(&file).assert().code(2);
    let stderr = stderr_of(&o);
    assert!(
        stderr.contains("vary `object.mass` is given twice ([[vary]] entries 1 and 2)"),
        "{stderr}"
    );
    let fixed = GRID.replace("\"timeline.end\" = 1.0", "\"object.mass\" = 0.1");
    let file = write_sweep(dir.path(), &fixed);
    let o = in_dir(dir.path()).arg("sweep").arg(&file).assert().code(2);
    assert!(stderr_of(&o).contains("`object.mass` is both in [set] and varied"));
}

#[test]
fn huge_sweeps_are_refused_before_any_sample_is_made() {
    let dir = tempfile::tempdir().unwrap();
    let axis = |key: &str, count: &str| {
        format!("[[vary]]\nkey = \"{key}\"\nrange = {{ from = 0.05, to = 0.1, count = {count} }}\n")
    };
    let base = "base = { preset = \"one-hand\" }\n";
    for (text, needle) in [
        (
            format!("{base}{}", axis("object.mass", "10000000")),
            "10000000 samples (a grid of 10000000)",
        ),
        (
            format!(
                "{base}{}{}{}",
                axis("object.mass", "100000000000000000"),
                axis("object.width", "100000000000000000"),
                axis("giver.grip_force", "100000000000000000")
            ),
            "1e51 samples",
        ),
        (
            format!("{base}mode = \"random\"\nsamples = 1e10\n[[vary]]\nkey = \"object.mass\"\nuniform = [0.05, 0.1]\n"),
            "10000000000 samples",
        ),
    ] {
        let file = write_sweep(dir.path(), &text);
        // A sweep that enumerated its samples would not end: the timeout guards the test run.
        let o = in_dir(dir.path())
            .arg("sweep")
            .arg(&file)
            .timeout(std::time::Duration::from_secs(60))
            .assert()
            .code(2);
        let stderr = stderr_of(&o);
        assert!(stderr.contains(needle), "{stderr}");
        assert!(stderr.contains("more than the limit of 1000000 samples"), "{stderr}");
        assert!(stderr.contains("--max-samples"), "{stderr}");
        assert!(!dir.path().join("handover-out").exists());
    }
    // The limit is the user's: 9 samples are refused under 8 and run under 9 (or 9e0).
    let file = write_sweep(dir.path(), GRID);
    let out = dir.path().join("limited");
    let o = in_dir(dir.path())
        .arg("sweep")
        .arg(&file)
        .args(["--max-samples", "8", "--no-plots", "--out"])
        .arg(&out)
        .assert()
        .code(2);
    assert!(stderr_of(&o).contains("9 samples (a grid of 3 × 3): more than the limit of 8"));
    let o = in_dir(dir.path())
        .arg("sweep")
        .arg(&file)
        .args(["--max-samples", "9e0", "--no-plots", "--out"])
        .arg(&out)
        .assert()
        .success();
    // The count and an estimate are printed before the sweep goes on.
    let stderr = stderr_of(&o);
    assert!(stderr.contains("g: 9 samples"), "{stderr}");
    assert!(stderr.contains("estimated"), "{stderr}");
}

#[test]
fn an_invalid_value_in_a_list_is_an_error_row_even_in_the_first_sample() {
    let dir = tempfile::tempdir().unwrap();
    // The first sample has a negative mass, the last a mass that is a word.
    let text = GRID.replace(
        "values = [-0.1, 0.06, 0.1]",
        "values = [-0.1, 0.06, \"heavy\"]",
    );
    let file = write_sweep(dir.path(), &text);
    let out = dir.path().join("out");
    sweep(&file, &out, &["--no-plots"]);
    let text = read(&out.join("results.csv"));
    let rows: Vec<csv::StringRecord> = csv::Reader::from_reader(text.as_bytes())
        .records()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(rows.len(), 9);
    for r in &rows {
        match &r[1] {
            "-0.1" => {
                assert_eq!(&r[3], "error");
                assert!(r[4].contains("object.mass = -0.1"), "{:?}", &r[4]);
            }
            "heavy" => {
                assert_eq!(&r[3], "error");
                assert!(r[4].contains("expected a number"), "{:?}", &r[4]);
            }
            _ => assert!(r[4].is_empty(), "{:?}", &r[4]),
        }
    }
}

#[test]
fn sampling_mistakes_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let random = "base = { preset = \"one-hand\" }\nmode = \"random\"\nsamples = 5\n[[vary]]\nkey = \"object.mass\"\n";
    let grid = "base = { preset = \"one-hand\" }\n[[vary]]\nkey = \"object.mass\"\n";
    for (text, needle) in [
        (
            format!("{random}uniform = [0.1, 0.05]\n"),
            "vary `object.mass` ([[vary]] entry 1): uniform = [0.1, 0.05]: expected low ≤ high (uniform = [0.05, 0.1])",
        ),
        (
            format!("{random}normal = [0.1, -0.01]\n"),
            "normal = [0.1, -0.01]: expected a standard deviation ≥ 0",
        ),
        (
            format!("{random}range = {{ from = 0.05, to = 0.1, count = 3 }}\n"),
            "`range` is for grid sweeps",
        ),
        (
            format!("{random}uniform = [0.05, 0.1]\nvalues = [0.1]\n"),
            "not uniform and values",
        ),
        (format!("{grid}uniform = [0.05, 0.1]\n"), "`uniform` is for random sweeps"),
        (
            format!("{grid}range = {{ from = 0.05, to = 0.1, count = 0 }}\n"),
            "range.count = 0: expected a whole number ≥ 1",
        ),
        (
            format!("{}uniform = [0.05, 0.1]\n", random.replace("samples = 5", "samples = 2.5")),
            "samples = 2.5: expected a whole number ≥ 1",
        ),
        (
            format!("{grid}range = {{ from = 0.05, to = 0.1, count = 1 }}\n"),
            "count = 1 }: one value cannot span two ends",
        ),
        (
            format!(
                "{grid}values = [0.05]\n[[vary]]\nkey = \"giver.grip_force\"\nvalues = [4.0]\n[map]\nx = \"object.mass\"\ny = \"object.mass\"\n"
            ),
            "map: x = y = `object.mass`: expected two different varied keys",
        ),
    ] {
        let file = write_sweep(dir.path(), &text);
        let o = in_dir(dir.path()).arg("sweep").arg(&file).assert().code(2);
        let stderr = stderr_of(&o);
        assert!(stderr.contains(needle), "{text}: {stderr}");
        assert!(stderr.contains("small.toml"), "{stderr}");
    }
}

#[test]
fn a_sweep_named_outside_its_output_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["../../escape", "..", "a/b"] {
        let text = GRID.replace("name = \"g\"", &format!("name = {name:?}"));
        let file = write_sweep(dir.path(), &text);
        let o = in_dir(dir.path()).arg("sweep").arg(&file).assert().code(2);
        assert!(
            stderr_of(&o).contains("expected a name usable as a directory name"),
            "{name}: {}",
            stderr_of(&o)
        );
        assert!(!dir.path().join("handover-out").exists(), "{name}");
        assert!(!dir.path().parent().unwrap().join("escape").exists());
    }
}

#[test]
fn a_resume_after_a_cut_header_starts_afresh_and_timings_list_each_sample_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_sweep(dir.path(), GRID);
    let whole = dir.path().join("whole");
    sweep(&file, &whole, &["--no-plots"]);
    let cut = dir.path().join("cut");
    sweep(&file, &cut, &["--no-plots"]);
    // Cut mid-header: nothing complete to keep, so the resume runs every sample.
    let results = read(&cut.join("results.csv"));
    std::fs::write(cut.join("results.csv"), &results[..10]).unwrap();
    resume(dir.path(), &file, &cut).success();
    assert_eq!(
        read(&cut.join("results.csv")),
        read(&whole.join("results.csv"))
    );
    // Cut after four rows: the resume keeps them, and timings.csv lists every sample once.
    let lines: Vec<&str> = results.lines().collect();
    std::fs::write(cut.join("results.csv"), lines[..5].join("\n") + "\n").unwrap();
    resume(dir.path(), &file, &cut).success();
    assert_eq!(
        read(&cut.join("results.csv")),
        read(&whole.join("results.csv"))
    );
    let timings = read(&cut.join("timings.csv"));
    let samples: Vec<&str> = timings
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(samples, (0..9).map(|i| i.to_string()).collect::<Vec<_>>());
}

#[test]
fn a_sweep_run_again_leaves_none_of_the_earlier_maps_or_report() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_sweep(dir.path(), GRID);
    let out = dir.path().join("out");
    sweep(&file, &out, &[]);
    let derived = |out: &Path| {
        let mut names: Vec<String> = std::fs::read_dir(out)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.starts_with("map-") || n == "report.html")
            .collect();
        names.sort();
        names
    };
    assert!(derived(&out).iter().any(|n| n == "report.html"));
    assert!(derived(&out).iter().any(|n| n.starts_with("map-outcome")));
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    sweep(&file, &out, &["--no-plots"]);
    assert_eq!(derived(&out), Vec::<String>::new());
    assert!(out.join("summary.txt").is_file());
    assert_eq!(read(&out.join("notes.txt")), "mine");
}

#[test]
fn integers_given_for_float_keys_are_written_as_the_floats_they_run_as() {
    let dir = tempfile::tempdir().unwrap();
    let text = r#"
name = "ints"
base = { preset = "one-hand" }
[set]
"timeline.end" = 0.2
[[vary]]
key = "giver.grip_force"
values = [4, 5]
[[vary]]
key = "receiver.seed"
values = [7]
"#;
    let file = write_sweep(dir.path(), text);
    let out = dir.path().join("out");
    sweep(&file, &out, &["--no-plots"]);
    let results = read(&out.join("results.csv"));
    let mut rows = results
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>());
    // The float key as a float, the integer key (a seed) as an integer.
    assert_eq!(rows.next().unwrap()[1..3], ["4.0", "7"]);
    assert_eq!(rows.next().unwrap()[1..3], ["5.0", "7"]);
}

/// Writes the sweep `text` into `dir`, runs it without plots into `dir/<out>` and returns its
/// standard output.
fn sweep_stdout(dir: &Path, text: &str, out: &str) -> String {
    let file = write_sweep(dir, text);
    let o = handover()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(dir.join(out))
        .arg("--no-plots")
        .assert()
        .success();
    String::from_utf8_lossy(&o.get_output().stdout).to_string()
}

/// Checks every row of the sweep `name` in `dir` over `key` against `handover run` of the same
/// sample on its own (Fig. 1 cut to 9 s).
fn assert_rows_are_the_runs_alone(dir: &Path, name: &str, key: &str) {
    let mut rows = csv::Reader::from_path(dir.join(format!("{name}/results.csv"))).unwrap();
    let header = rows.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for row in rows.records() {
        let row = row.unwrap();
        let value = &row[col(key)];
        let alone = dir.join(format!("alone-{name}-{value}"));
        handover()
            .args([
                "run",
                "--preset",
                "fig1",
                "--no-plots",
                "--set",
                "timeline.end=9.0",
            ])
            .arg("--set")
            .arg(format!("{key}={value}"))
            .arg("--out")
            .arg(&alone)
            .assert()
            .success();
        let summary: serde_json::Value =
            serde_json::from_str(&read(&alone.join("summary.json"))).unwrap();
        for (column, field) in [
            ("giver_release_time [s]", "giver_release_time"),
            ("receiver_cue_time [s]", "receiver_cue_time"),
            ("end_time [s]", "end_time"),
            ("steps", "steps"),
            ("events", "events"),
        ] {
            let v: f64 = row[col(column)].parse().unwrap();
            assert_eq!(
                v,
                summary[field].as_f64().unwrap(),
                "{column} at {key} = {value}"
            );
        }
        assert_eq!(&row[col("outcome")], summary["outcome"].as_str().unwrap());
    }
}

#[test]
fn samples_that_differ_only_in_their_receiver_share_the_giver_alone_prefix() {
    // Two receiver load rates on Fig. 1 (cut to 9 s): the load rate acts from the start of the
    // transfer on, so both runs go on from the base's run up to t_start; two initial grips act
    // from the receiver's contact, so those go on from t_0. Each row is what `handover run`
    // gives for that sample on its own.
    let dir = tempfile::tempdir().unwrap();
    let rates = r#"
name = "rates"
base = { preset = "fig1" }
[set]
"timeline.end" = 9.0
[[vary]]
key = "receiver.load_rate"
values = [0.1, 0.3]
"#;
    let stdout = sweep_stdout(dir.path(), rates, "rates");
    let transfer = "2 of the runs went on from the base's run up to the start of the transfer \
                    (t_start = 6.5 s)";
    assert!(stdout.contains(transfer), "{stdout}");
    assert!(!stdout.contains("receiver's arrival"), "{stdout}");
    assert_rows_are_the_runs_alone(dir.path(), "rates", "receiver.load_rate");
    let grips = rates
        .replace("\"rates\"", "\"grips\"")
        .replace("receiver.load_rate", "receiver.initial_grip")
        .replace("[0.1, 0.3]", "[0.4, 0.7]");
    let stdout = sweep_stdout(dir.path(), &grips, "grips");
    let arrival =
        "2 of the runs went on from the base's run up to the receiver's arrival (t_0 = 5.5 s)";
    assert!(stdout.contains(arrival), "{stdout}");
    assert!(!stdout.contains("start of the transfer"), "{stdout}");
    assert_rows_are_the_runs_alone(dir.path(), "grips", "receiver.initial_grip");
    // A sweep over a key that acts before t_0 shares nothing.
    let masses = rates
        .replace("\"rates\"", "\"masses\"")
        .replace("receiver.load_rate", "object.mass")
        .replace("[0.1, 0.3]", "[0.07, 0.09]");
    let stdout = sweep_stdout(dir.path(), &masses, "masses");
    assert!(!stdout.contains("went on from"), "{stdout}");
}
