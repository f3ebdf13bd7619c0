//! A fuzzer of the scenario parser, the sweep parser and `--set`: generated and mutated inputs
//! (from the seed corpus in `tests/fuzz-corpus/` and the presets) must never panic nor hang,
//! must come back as a scenario that validates or as a bad-input error, and their messages must
//! not leak serde's internals or print a number as a long decimal.
//!
//! `cargo test -p handover-cli --test fuzz` runs a few hundred cases of each target (a few
//! seconds); `HANDOVER_FUZZ_SECONDS=600 cargo test -p handover-cli --test fuzz -- --ignored`
//! keeps generating new cases for that long (the long mode).
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use handover_cli::error::CliError;
use handover_cli::load::{load, Origin, Schema, Source};
use handover_cli::sweep::Sweep;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Cases that loaded (scenarios that validated and built, sweeps that were read) and cases
/// refused as bad input, for the long mode's report.
static ACCEPTED: AtomicU64 = AtomicU64::new(0);
static REFUSED: AtomicU64 = AtomicU64::new(0);

fn tally(accepted: bool) {
    let counter = if accepted { &ACCEPTED } else { &REFUSED };
    counter.fetch_add(1, Ordering::Relaxed);
}

/// Longest a single case may take before it counts as a hang.
const HANG: Duration = Duration::from_secs(20);

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-corpus")
}

fn read_dir_texts(dir: &Path, skip: &[&str]) -> Vec<String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .filter(|p| !skip.iter().any(|s| p.ends_with(s)))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned())
        .collect()
}

/// The seed scenarios: the corpus's and the shipped presets.
fn scenario_corpus() -> Vec<String> {
    let mut v = read_dir_texts(&corpus_dir().join("scenarios"), &[]);
    v.extend(read_dir_texts(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios"),
        &[],
    ));
    v
}

/// The seed sweeps: the corpus's and the shipped ones.
fn sweep_corpus() -> Vec<String> {
    let mut v = read_dir_texts(&corpus_dir().join("sweeps"), &["base.toml"]);
    v.extend(read_dir_texts(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sweeps"),
        &[],
    ));
    v
}

fn set_corpus() -> Vec<String> {
    std::fs::read_to_string(corpus_dir().join("sets.txt"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// Every valid key, indices as `[]`.
fn schema_keys() -> Vec<String> {
    Schema::new().unwrap().keys().map(str::to_owned).collect()
}

/// Values that have broken parsers before: extreme and non-finite numbers, wrong types, odd
/// strings, nested structures.
const TRICKY: &[&str] = &[
    "1e300",
    "-1e300",
    "1e-320",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "-0.0",
    "0",
    "1",
    "-1",
    "0.5",
    "12.0",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "181000000000000000000446744073709551615",
    "-99999999999999999999999",
    "1e99999",
    "0x10",
    "1_000",
    "\"\"",
    "\"x\"",
    "\"positive\"",
    "\"coulomb\"",
    "\"giver-initiated\"",
    "\"weak\"",
    "'''\n'''",
    "\"\\u0000\"",
    "\"\\u00e9\"",
    "[]",
    "[1, 2]",
    "[0.01, 0.07, 0.0]",
    "[1, \"a\", 3]",
    "[[1, 2, 3], [4, 5, 6]]",
    "[[1, 2, 3]]",
    "{}",
    "{ a = 1 }",
    "{ contact_height = 0, orientation = 0.5, elbow = \"positive\" }",
    "{ length = 0.04, mass = 0.045, com_offset = 0.02, inertia = 6e-6 }",
    "true",
    "false",
    "1979-05-27T07:32:00Z",
    "[[[[[[[[1]]]]]]]]",
];

/// A value: a tricky one, a random number in a notation TOML reads, or random text.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(TRICKY).prop_map(str::to_owned),
        3 => (1e-3f64..1.0).prop_map(|f| format!("{f}")),
        2 => any::<f64>().prop_map(|f| format!("{f:?}")),
        1 => any::<i64>().prop_map(|i| i.to_string()),
        1 => "\\PC{0,12}",
    ]
}

/// A key: a valid one with indices filled in, a near miss, or random text.
fn key(keys: Vec<String>) -> impl Strategy<Value = String> {
    let valid = (proptest::sample::select(keys), 0usize..4).prop_map(|(k, i)| {
        k.replace("[][]", &format!("[{i}][{}]", i % 3))
            .replace("[]", &format!("[{i}]"))
    });
    prop_oneof![
        6 => valid.clone(),
        2 => (valid, any::<proptest::sample::Index>(), "[a-z._\\[\\]0-9]{0,3}").prop_map(
            |(k, at, insert)| {
                let at = at.index(k.len() + 1);
                format!("{}{insert}{}", &k[..at], &k[at..])
            }
        ),
        1 => "[a-z._\\[\\]0-9-]{0,24}",
    ]
}

/// A `--set` argument.
fn set_arg(keys: Vec<String>, corpus: Vec<String>) -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (key(keys), value()).prop_map(|(k, v)| format!("{k}={v}")),
        2 => proptest::sample::select(corpus),
        1 => "\\PC{0,30}",
    ]
}

/// `text` with random edits: a range deleted, a tricky token or random text inserted, a line
/// repeated.
fn mutate(text: String, edits: Vec<(u8, proptest::sample::Index, usize, String)>) -> String {
    let mut t = text;
    for (kind, at, len, insert) in edits {
        let mut a = at.index(t.len() + 1);
        while !t.is_char_boundary(a) {
            a -= 1;
        }
        let mut b = (a + len % 16).min(t.len());
        while !t.is_char_boundary(b) {
            b += 1;
        }
        match kind % 4 {
            0 => t.replace_range(a..b, ""),
            1 => t.insert_str(a, &insert),
            2 => t.replace_range(a..b, &insert),
            _ => {
                let start = t[..a].rfind('\n').map_or(0, |p| p + 1);
                let end = t[a..].find('\n').map_or(t.len(), |p| a + p + 1);
                let line = t[start..end].to_owned();
                t.insert_str(end, &line);
            }
        }
    }
    t
}

fn edits() -> impl Strategy<Value = Vec<(u8, proptest::sample::Index, usize, String)>> {
    proptest::collection::vec(
        (
            any::<u8>(),
            any::<proptest::sample::Index>(),
            0usize..16,
            prop_oneof![value(), "[\\[\\]{}=\",.\n a-z0-9]{0,6}"],
        ),
        1..6,
    )
}

/// A scenario text: generated lines of keys and values (under table headers or dotted), a
/// corpus file with random edits, or random text.
fn scenario_text(keys: Vec<String>, corpus: Vec<String>) -> impl Strategy<Value = String> {
    let plain: Vec<String> = keys.iter().filter(|k| !k.contains('[')).cloned().collect();
    let line = (proptest::sample::select(plain), value(), any::<bool>()).prop_map(
        |(k, v, header)| match k.rsplit_once('.') {
            Some((table, leaf)) if header => format!("[{table}]\n{leaf} = {v}\n"),
            _ => format!("{k} = {v}\n"),
        },
    );
    prop_oneof![
        3 => proptest::collection::vec(line, 0..8).prop_map(|l| l.concat()),
        4 => (proptest::sample::select(corpus.clone()), edits()).prop_map(|(t, e)| mutate(t, e)),
        1 => proptest::sample::select(corpus),
        1 => "\\PC{0,200}",
    ]
}

/// A sweep text: assembled from parts (base, mode, samples, fixed keys, varied keys with their
/// values, ranges or distributions, a map), a corpus sweep with random edits, or random text.
fn sweep_text(keys: Vec<String>, corpus: Vec<String>) -> impl Strategy<Value = String> {
    let number = prop_oneof![
        proptest::sample::select(&["0", "1", "-1", "0.05", "0.1", "1e300", "nan", "inf"][..])
            .prop_map(str::to_owned),
        any::<f64>().prop_map(|f| format!("{f:?}")),
    ];
    let spread = prop_oneof![
        proptest::collection::vec(value(), 0..4)
            .prop_map(|v| format!("values = [{}]", v.join(", "))),
        (number.clone(), number.clone(), 0u32..6)
            .prop_map(|(a, b, n)| format!("range = {{ from = {a}, to = {b}, count = {n} }}")),
        (number.clone(), number.clone()).prop_map(|(a, b)| format!("uniform = [{a}, {b}]")),
        (number.clone(), number).prop_map(|(a, b)| format!("normal = [{a}, {b}]")),
    ];
    let vary = (key(keys.clone()), proptest::collection::vec(spread, 0..3))
        .prop_map(|(k, s)| format!("[[vary]]\nkey = \"{k}\"\n{}\n", s.join("\n")));
    let base = proptest::sample::select(
        &[
            "base = { preset = \"fig1\" }",
            "base = { preset = \"one-hand\" }",
            "base = { preset = \"nope\" }",
            "base = { file = \"base.toml\" }",
            "base = { file = \"missing.toml\" }",
            "base = { file = \".\" }",
            "base = {}",
            "",
        ][..],
    );
    let mode = proptest::sample::select(
        &[
            "",
            "mode = \"grid\"",
            "mode = \"random\"",
            "mode = \"other\"",
        ][..],
    );
    let samples = prop_oneof![
        Just(String::new()),
        (0u32..8).prop_map(|n| format!("samples = {n}")),
        Just("samples = -1".to_owned())
    ];
    let fixed = proptest::collection::vec((key(keys), value()), 0..3).prop_map(|s| {
        let lines: Vec<String> = s.iter().map(|(k, v)| format!("{k:?} = {v}")).collect();
        format!("[set]\n{}\n", lines.join("\n"))
    });
    let assembled = (
        base,
        mode,
        samples,
        fixed,
        proptest::collection::vec(vary, 0..4),
        any::<bool>(),
    )
        .prop_map(|(base, mode, samples, fixed, vary, map)| {
            let map = if map {
                "[map]\nx = \"object.mass\"\ny = \"giver.grip_force\"\n"
            } else {
                ""
            };
            format!(
                "{base}\n{mode}\n{samples}\nseed = 1\n{fixed}{}{map}",
                vary.concat()
            )
        });
    prop_oneof![
        4 => assembled,
        3 => (proptest::sample::select(corpus), edits()).prop_map(|(t, e)| mutate(t, e)),
        1 => "\\PC{0,200}",
    ]
}

/// Runs `body` on its own thread; a case that does not finish within [`HANG`] fails.
fn bounded<T: Send + 'static>(
    what: String,
    body: impl FnOnce() -> T + Send + 'static,
) -> Result<T, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)));
    });
    match rx.recv_timeout(HANG) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(_)) => Err(TestCaseError::fail(format!("panicked on {what}"))),
        Err(_) => Err(TestCaseError::fail(format!(
            "no answer within {HANG:?} on {what}"
        ))),
    }
}

/// A message a user can read: no serde internals, no Rust type names, numbers in short form.
fn check_message(message: &str, input: &str) -> Result<(), TestCaseError> {
    for leak in [
        "unit variant",
        "struct ",
        "Spec",
        "invalid type:",
        "expected f64",
        "expected u64",
        "Negative",
        "Positive",
        "wanted exactly 1 element",
    ] {
        prop_assert!(
            !message.contains(leak) || input.contains(leak),
            "message leaks `{leak}` for {input:?}:\n{message}"
        );
    }
    // A long run of digits is the user's own text echoed (a key, a string) or a number printed
    // as a long decimal.
    for digits in message.split(|c: char| !c.is_ascii_digit()) {
        prop_assert!(
            digits.len() <= 24 || input.contains(digits),
            "a number of {} digits for {input:?}:\n{message}",
            digits.len()
        );
    }
    Ok(())
}

/// One scenario case: load (and, when it loads, build) the scenario with the overrides.
fn scenario_case(text: String, sets: Vec<String>) -> Result<(), TestCaseError> {
    let what = format!("scenario {text:?} with --set {sets:?}");
    let result = bounded(what.clone(), move || {
        let source = Source {
            origin: Origin::File("fuzz.toml".into()),
            text,
        };
        match load(source, &sets) {
            Ok(loaded) => loaded.build().map(|_| ()).map_err(Into::into),
            Err(e) => Err(e),
        }
    })?;
    tally(result.is_ok());
    match result {
        Ok(()) => Ok(()),
        Err(CliError::BadInput(lines)) => {
            prop_assert!(!lines.is_empty(), "an empty error for {what}");
            check_message(&lines.join("\n"), &what)
        }
        Err(e) => Err(TestCaseError::fail(format!(
            "not a bad-input error for {what}: {e}"
        ))),
    }
}

/// One sweep case: write the sweep (beside a valid base scenario) and read it.
fn sweep_case(text: String, dir: &Path) -> Result<(), TestCaseError> {
    let file = dir.join("fuzz-sweep.toml");
    std::fs::write(&file, &text).unwrap();
    let what = format!("sweep {text:?}");
    let result = bounded(what.clone(), move || {
        Sweep::read(&file).map(|s| {
            // The first samples' overrides, as the sweep would run them.
            for i in 0..s.count.min(3) {
                let _ = s.sets(i);
            }
        })
    })?;
    tally(result.is_ok());
    match result {
        Ok(()) | Err(CliError::BadInput(_)) => Ok(()),
        Err(e) => Err(TestCaseError::fail(format!(
            "not a bad-input error for {what}: {e}"
        ))),
    }
}

fn sweep_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        corpus_dir().join("sweeps/base.toml"),
        dir.path().join("base.toml"),
    )
    .unwrap();
    dir
}

/// Runs the three targets with `cases` cases each, `rounds` times with fresh random seeds, until
/// `deadline` (when given); returns the number of cases run.
fn fuzz(cases: u32, deadline: Option<Instant>) -> u64 {
    let keys = schema_keys();
    let scenario = (
        scenario_text(keys.clone(), scenario_corpus()),
        proptest::collection::vec(set_arg(keys.clone(), set_corpus()), 0..4),
    );
    let sweep = sweep_text(keys, sweep_corpus());
    let dir = sweep_dir();
    let mut total = 0;
    loop {
        let config = Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        };
        let mut runner = TestRunner::new(config.clone());
        if let Err(e) = runner.run(&scenario, |(text, sets)| scenario_case(text, sets)) {
            panic!("scenario fuzzing failed: {e}");
        }
        let mut runner = TestRunner::new(config);
        if let Err(e) = runner.run(&sweep, |text| sweep_case(text, dir.path())) {
            panic!("sweep fuzzing failed: {e}");
        }
        total += 2 * u64::from(cases);
        match deadline {
            Some(d) if Instant::now() < d => continue,
            _ => return total,
        }
    }
}

/// The corpus itself: every seed loads or is refused cleanly.
#[test]
fn every_seed_of_the_corpus_is_answered() {
    let dir = sweep_dir();
    for text in scenario_corpus() {
        scenario_case(text, Vec::new()).unwrap();
    }
    for arg in set_corpus() {
        scenario_case(String::new(), vec![arg]).unwrap();
    }
    for text in sweep_corpus() {
        sweep_case(text, dir.path()).unwrap();
    }
}

/// The quick mode, run with the test suite: a few hundred generated cases of each target.
#[test]
fn generated_inputs_never_panic_nor_hang() {
    let total = fuzz(256, None);
    assert_eq!(total, 512);
}

/// The long mode: `HANDOVER_FUZZ_SECONDS` (default 600) of fresh cases.
#[test]
#[ignore = "long: HANDOVER_FUZZ_SECONDS=600 cargo test -p handover-cli --test fuzz -- --ignored"]
fn long_fuzzing() {
    let seconds: u64 = std::env::var("HANDOVER_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let started = Instant::now();
    let total = fuzz(512, Some(started + Duration::from_secs(seconds)));
    eprintln!(
        "fuzzed {total} cases in {:.0} s without a panic or a hang: {} accepted, {} refused \
         as bad input",
        started.elapsed().as_secs_f64(),
        ACCEPTED.load(Ordering::Relaxed),
        REFUSED.load(Ordering::Relaxed)
    );
}
