//! Keeps README.md true: every key of its scenario-key table exists with the default it states,
//! and its preset table lists every preset with the outcome the preset is tested to give.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use handover::scenario::Scenario;
use handover_cli::presets::PRESETS;

fn readme() -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md");
    std::fs::read_to_string(path).unwrap()
}

/// The cells of the README's table rows whose first cell starts with a backtick.
fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_owned())
                .collect()
        })
        .collect()
}

fn lookup<'a>(value: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(value, |v, k| v.get(k))
}

#[test]
fn readme_key_table_states_the_defaults() {
    let defaults = toml::Value::try_from(Scenario::default()).unwrap();
    let mut checked = 0;
    for row in rows(&readme()) {
        let key = row[0].trim_matches('`');
        if !key.contains('.') {
            continue; // the preset table
        }
        let stated = &row[2];
        if key == "receiver.load_cap" {
            assert_eq!(stated, "absent");
            assert!(Scenario::default().receiver.load_cap.is_none());
            continue;
        }
        if key == "receiver.recording" {
            assert_eq!(stated, "absent");
            assert!(Scenario::default().receiver.recording.is_none());
            continue;
        }
        if key == "object.vertices" {
            assert_eq!(stated, "absent (the box)");
            assert!(Scenario::default().object.vertices.is_none());
            continue;
        }
        if stated == "absent" {
            assert!(
                lookup(&defaults, key).is_none(),
                "README says {key} is absent"
            );
            continue;
        }
        let actual = lookup(&defaults, key).unwrap_or_else(|| panic!("README key {key} unknown"));
        let Some(literal) = stated.strip_prefix('`').and_then(|s| s.strip_suffix('`')) else {
            continue; // described in words
        };
        let stated: toml::Value = toml::from_str::<toml::Table>(&format!("v = {literal}"))
            .unwrap()
            .remove("v")
            .unwrap();
        match (
            stated.as_float().or(stated.as_integer().map(|i| i as f64)),
            actual.as_float(),
        ) {
            (Some(a), Some(b)) => assert!(
                (a - b).abs() <= 1e-12 * b.abs(),
                "README says {key} = {a}, the default is {b}"
            ),
            _ => assert_eq!(&stated, actual, "README's default of {key}"),
        }
        checked += 1;
    }
    assert!(checked >= 30, "only {checked} keys checked");
}

#[test]
fn readme_preset_table_lists_every_preset_and_outcome() {
    let rows = rows(&readme());
    for p in &PRESETS {
        let row = rows
            .iter()
            .find(|r| r[0] == format!("`{}`", p.name))
            .unwrap_or_else(|| panic!("README lacks preset {}", p.name));
        assert!(
            row[2].starts_with(&format!("`{}`", p.expected_outcome)),
            "README's outcome of {}: {}",
            p.name,
            row[2]
        );
    }
}
