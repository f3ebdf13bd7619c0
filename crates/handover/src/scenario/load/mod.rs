//! Loading a scenario from TOML text and dotted-key overrides (the CLI's `--set KEY=VALUE`,
//! the Python package's `with_overrides`), with every problem reported as where (file, line
//! and column, or the `--set` argument), which key, which value and what was expected.
//!
//! The pipeline: parse the TOML (syntax errors with line and column), check every key against
//! the schema (the dotted paths of `Scenario::default()` serialised, plus the keys absent by
//! default; an unknown key names the nearest valid one; the first [`MAX_LISTED_UNKNOWN_KEYS`]
//! are listed, the others counted), apply the overrides to the document's table, check each
//! value's type against the default's (one error per value of the wrong type, with its full key
//! and indices), deserialise [`Scenario`] (an unknown variant names its key), then
//! [`Scenario::validate`] (ranges and the timeline) and, in [`Loaded::build`],
//! [`Scenario::build`] (reachable placements). [`Loaded::invalid`] turns the library's errors
//! into messages: values in short form, only the values the user gave when one of them is at
//! fault, and a default made invalid by a given value blamed on that value. Reading files and
//! finding presets is the caller's (the library does no I/O).

use super::{InvalidValue, Scenario};
use crate::sim::Simulation;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::de::{DeTable, DeValue};
use toml::{Table, Value};

/// Bad input: one problem a line, each naming where, the key, the value and what was expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", .0.join("\n"))]
pub struct LoadError(pub Vec<String>);

impl LoadError {
    /// One problem.
    pub fn one(message: impl Into<String>) -> Self {
        LoadError(vec![message.into()])
    }
}

/// Where a scenario's text came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A scenario file (its path as given).
    File(String),
    /// An embedded preset.
    Preset(String),
    /// Neither: the default scenario (the paper's Fig. 1).
    Default,
}

/// A scenario's text and where it came from.
#[derive(Debug, Clone)]
pub struct Source {
    /// Where the text came from.
    pub origin: Origin,
    /// The TOML text.
    pub text: String,
}

impl Source {
    /// How messages name the source, with a position when there is one.
    pub fn at(&self, pos: Option<(usize, usize)>) -> String {
        match (&self.origin, pos) {
            (Origin::File(p), Some((l, c))) => format!("{p}:{l}:{c}"),
            (Origin::File(p), None) => p.clone(),
            (Origin::Preset(n), Some((l, c))) => format!("preset `{n}` (line {l}, column {c})"),
            (Origin::Preset(n), None) => format!("preset `{n}`"),
            (Origin::Default, _) => "the default scenario".into(),
        }
    }
}
mod keys;
mod messages;

pub use keys::Schema;
use keys::*;
use messages::*;
pub use messages::{short_number, short_numbers, MAX_LISTED_UNKNOWN_KEYS};

/// A parsed scenario and what is needed to say where its values came from.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The scenario, overrides applied, deserialised and validated.
    pub scenario: Scenario,
    source: Source,
    offsets: BTreeMap<String, usize>,
    overrides: Vec<(String, String)>,
}

/// Whether key `a` is `b` or lies inside it (`a.b[1].c` inside `a.b`).
fn within(a: &str, b: &str) -> bool {
    a == b
        || a.strip_prefix(b)
            .is_some_and(|r| r.starts_with('.') || r.starts_with('['))
}

impl Loaded {
    /// The `--set` argument that gave the value of `key` (or a table or array holding it, or a
    /// value inside it), the last one when several did.
    fn override_of(&self, key: &str) -> Option<&str> {
        self.overrides
            .iter()
            .rev()
            .find(|(k, _)| within(key, k) || within(k, key))
            .map(|(_, arg)| arg.as_str())
    }

    /// Whether the user gave the value of `key` (a `--set`, or the file or preset names it or a
    /// value inside it); a value not given is the default.
    fn given(&self, key: &str) -> bool {
        if self.override_of(key).is_some() || self.offsets.contains_key(key) {
            return true;
        }
        // A value inside it: the first key after `key.` or `key[` in order.
        [".", "["].iter().any(|sep| {
            let inside = format!("{key}{sep}");
            self.offsets
                .range(inside.clone()..)
                .next()
                .is_some_and(|(k, _)| k.starts_with(&inside))
        })
    }

    /// Where the value of `key` came from: the `--set` that gave it, its position in the file, or
    /// the file alone (a default value).
    fn locate(&self, key: &str) -> String {
        if let Some(arg) = self.override_of(key) {
            return format!("--set {arg}");
        }
        let mut k = key.to_owned();
        loop {
            if let Some(&offset) = self.offsets.get(&k) {
                return self.source.at(Some(position(&self.source.text, offset)));
            }
            match k.rfind(['.', '[']) {
                Some(cut) => k.truncate(cut),
                None => return self.source.at(None),
            }
        }
    }

    /// The scenario's value at `key` as a message shows it.
    fn shown(&self, key: &str) -> Option<String> {
        let value = Value::try_from(&self.scenario).ok()?;
        value_at(&value, key).map(show_value)
    }

    /// A bad-input error of one value, naming where it came from.
    pub fn bad_value(&self, key: &str, value: impl std::fmt::Display, expected: &str) -> LoadError {
        self.invalid(vec![InvalidValue {
            key: key.into(),
            value: value.to_string(),
            expected: expected.into(),
        }])
    }

    /// The bad-input error of `errors`, each line naming where the value came from, its value in
    /// short form and what was expected. A value the user did not give is valid by itself (the
    /// defaults and presets are), so its error follows from one they gave: when some given value
    /// is at fault, only those are reported (one error per root cause); otherwise the error is
    /// blamed on the given key its expectation names (`timeline.end` for the recording
    /// interval), or says that the value is the default.
    pub fn invalid(&self, errors: Vec<InvalidValue>) -> LoadError {
        let any_given = errors.iter().any(|e| self.given(&e.key));
        let mut lines: Vec<String> = Vec::new();
        // Defaults made invalid by values given elsewhere, grouped by what was expected.
        let mut defaults: Vec<(String, Vec<String>)> = Vec::new();
        for e in errors.iter().filter(|e| !any_given || self.given(&e.key)) {
            let value = self
                .shown(&e.key)
                .unwrap_or_else(|| short_numbers(&e.value));
            let expected = short_numbers(&e.expected);
            if any_given {
                lines.push(format!(
                    "{}: {} = {value}: expected {expected}",
                    self.locate(&e.key),
                    e.key
                ));
            } else if let Some(cause) = self.cause_named_in(&e.expected, &e.key) {
                lines.push(format!(
                    "{}: {cause} = {} makes {} = {value} (the default) invalid: expected {expected}",
                    self.locate(&cause),
                    self.shown(&cause).unwrap_or_default(),
                    e.key
                ));
            } else {
                let item = format!("{} = {value}", e.key);
                match defaults.iter_mut().find(|(x, _)| *x == expected) {
                    Some((_, items)) => items.push(item),
                    None => defaults.push((expected, vec![item])),
                }
            }
        }
        for (expected, items) in defaults {
            let what = if items.len() == 1 {
                "the default"
            } else {
                "the defaults"
            };
            lines.push(format!(
                "{}: {} ({what}, made invalid by the values given): expected {expected}",
                self.given_sources(),
                items.join(", ")
            ));
        }
        lines.dedup();
        LoadError(lines)
    }

    /// The sources of the values given: the file or preset, and the `--set` arguments.
    fn given_sources(&self) -> String {
        let mut parts = Vec::new();
        if self.source.origin != Origin::Default {
            parts.push(self.source.at(None));
        }
        parts.extend(self.overrides.iter().map(|(_, arg)| format!("--set {arg}")));
        if parts.is_empty() {
            self.source.at(None)
        } else {
            parts.join(", ")
        }
    }

    /// The first key other than `key` that `text` names and the user gave.
    fn cause_named_in(&self, text: &str, key: &str) -> Option<String> {
        let schema = Schema::shared().ok()?;
        text.split(|c: char| !(c.is_ascii_alphanumeric() || "_.[]".contains(c)))
            .map(|w| w.trim_matches('.'))
            .filter(|w| w.contains('.') && *w != key)
            .find(|w| {
                parse_key(w).is_ok_and(|s| schema.get(&normalise(&s)).is_some()) && self.given(w)
            })
            .map(str::to_owned)
    }

    /// The file the recorded receiver reads (`receiver.recording`, as given), when its
    /// behaviour is `recorded`.
    pub fn recording_file(&self) -> Option<&str> {
        let r = &self.scenario.receiver;
        match r.behaviour {
            super::BehaviourSpec::Recorded => r.recording.as_deref(),
            _ => None,
        }
    }

    /// Attaches the recorded receiver's CSV text, read by the caller from the file that
    /// messages call `name`; a bad recording is reported as `name:line: problem`.
    pub fn attach_recording(&mut self, name: &str, text: &str) -> Result<(), LoadError> {
        let recording =
            crate::strategy::Recording::parse(text).map_err(|e| LoadError::one(e.in_file(name)))?;
        self.scenario.receiver.recording_data = Some(std::sync::Arc::new(recording));
        Ok(())
    }

    /// Attaches the recorded receiver's recording when the scenario has one
    /// ([`Loaded::recording_file`]): a preset's from the recordings embedded with the presets
    /// ([`super::presets::recording`]), a file's read by `read` from its path relative to the
    /// scenario file (for the default scenario, as given). `read` returns the text, or the
    /// message of why it could not (naming the path).
    pub fn resolve_recording(
        &mut self,
        read: impl FnOnce(&Path) -> Result<String, String>,
    ) -> Result<(), LoadError> {
        let Some(file) = self.recording_file().map(str::to_owned) else {
            return Ok(());
        };
        let (name, text) = match &self.source.origin {
            Origin::Preset(p) => match super::presets::recording(&file) {
                Some(text) => (format!("preset `{p}`: {file}"), text.to_owned()),
                None => {
                    return Err(LoadError::one(format!(
                        "preset `{p}`: receiver.recording = {file:?}: expected one of the \
                         recordings shipped with the presets ({})",
                        super::presets::RECORDINGS.map(|(n, _)| n).join(", ")
                    )))
                }
            },
            Origin::File(scenario) => {
                let dir = Path::new(scenario).parent().unwrap_or(Path::new(""));
                let path = dir.join(&file);
                let text = read(&path).map_err(LoadError::one)?;
                (path.display().to_string(), text)
            }
            Origin::Default => (
                file.clone(),
                read(Path::new(&file)).map_err(LoadError::one)?,
            ),
        };
        self.attach_recording(&name, &text)
    }

    /// Compiles the scenario into a simulation ([`Scenario::build`]: validation, then the
    /// placements by inverse kinematics), naming the source of any bad value.
    pub fn build(&self) -> Result<Simulation, LoadError> {
        self.scenario.build().map_err(|e| self.invalid(e))
    }
}

/// Parses the source, applies the `--set KEY=VALUE` overrides and validates the scenario.
pub fn load(source: Source, sets: &[String]) -> Result<Loaded, LoadError> {
    let schema =
        Schema::shared().map_err(|e| LoadError(vec![format!("the scenario schema: {e}")]))?;
    let at = |offset: Option<usize>| source.at(offset.map(|o| position(&source.text, o)));
    // Syntax.
    let document = DeTable::parse(&source.text).map_err(|e| {
        LoadError::one(format!(
            "{}: TOML syntax error: {}",
            at(e.span().map(|s| s.start)),
            plain_syntax(e.message())
        ))
    })?;
    let mut offsets = BTreeMap::new();
    key_offsets(document.get_ref(), "", &mut offsets);
    let mut table = toml::from_str::<Table>(&source.text).map_err(|e| {
        LoadError::one(format!(
            "{}: TOML syntax error: {}",
            at(e.span().map(|s| s.start)),
            plain_syntax(e.message())
        ))
    })?;
    // Unknown keys in the file, in the file's order: the first ones with the nearest valid key,
    // then a count (each is found in one pass; only the listed ones are located and matched).
    let mut unknown = Vec::new();
    unknown_keys(&table, "", schema, &mut unknown);
    let mut unknown: Vec<(Option<usize>, String)> = unknown
        .into_iter()
        .map(|key| (offsets.get(&key).copied(), key))
        .collect();
    unknown.sort();
    let mut problems: Vec<String> = unknown
        .iter()
        .take(MAX_LISTED_UNKNOWN_KEYS)
        .map(|(offset, key)| {
            let segments = parse_key(key).unwrap_or_default();
            format!(
                "{}: unknown key `{}` (the nearest valid key is `{}`)",
                at(*offset),
                short_key(key),
                schema.nearest(&segments)
            )
        })
        .collect();
    if unknown.len() > MAX_LISTED_UNKNOWN_KEYS {
        problems.push(format!(
            "{}: and {} more unknown keys ({} in all)",
            source.at(None),
            unknown.len() - MAX_LISTED_UNKNOWN_KEYS,
            unknown.len()
        ));
    }
    // A file that does not name its scenario is named after the file.
    if let Origin::File(path) = &source.origin {
        if !table.contains_key("name") {
            let stem = Path::new(path)
                .file_stem()
                .map_or_else(|| "scenario".into(), |s| s.to_string_lossy().into_owned());
            table.insert("name".into(), Value::String(stem));
        }
    }
    // Overrides.
    let mut overrides = Vec::new();
    for arg in sets {
        let Some((key, text)) = arg.split_once('=') else {
            problems.push(format!("--set {arg}: expected KEY=VALUE"));
            continue;
        };
        let key = key.trim();
        let segments = match parse_key(key) {
            Ok(s) => s,
            Err(e) => {
                problems.push(format!("--set {arg}: bad key `{key}`: {e}"));
                continue;
            }
        };
        if schema.get(&normalise(&segments)).is_none() {
            problems.push(format!(
                "--set {arg}: unknown key `{key}` (the nearest valid key is `{}`)",
                schema.nearest(&segments)
            ));
            continue;
        }
        if let Err(e) = set_key(&mut table, &segments, &[], parse_value(text.trim()), schema) {
            problems.push(format!("--set {arg}: {e}"));
            continue;
        }
        overrides.push((display_key(&segments), arg.clone()));
    }
    let mut loaded = Loaded {
        scenario: Scenario::default(),
        source,
        offsets,
        overrides,
    };
    if !problems.is_empty() {
        return Err(LoadError(problems));
    }
    // Types, against the defaults' types: one error per value of the wrong type or length.
    let mut shape = Vec::new();
    check_shape(
        &Value::Table(table.clone()),
        &schema.defaults,
        "",
        schema,
        &mut shape,
    );
    if !shape.is_empty() {
        return Err(LoadError(
            shape
                .iter()
                .map(|p| format!("{}: {}", loaded.locate(&p.key), p.text))
                .collect(),
        ));
    }
    // What the types allow but the scenario does not (an unknown variant of a string, say):
    // find the value at fault by trying each leaf alone over the defaults.
    loaded.scenario = match Scenario::deserialize(Value::Table(table.clone())) {
        Ok(s) => s,
        Err(whole) => {
            let mut all = Vec::new();
            leaves(&table, "", &mut all);
            let mut problems = Vec::new();
            for (key, value) in all {
                let mut trial = schema.defaults.clone();
                let (Ok(segments), Value::Table(t)) = (parse_key(&key), &mut trial) else {
                    continue;
                };
                if set_key(t, &segments, &[], value.clone(), schema).is_err() {
                    continue;
                }
                if let Err(e) = Scenario::deserialize(trial) {
                    problems.push(format!(
                        "{}: {key} = {}: {}",
                        loaded.locate(&key),
                        show_value(&value),
                        plain_message(e.message())
                    ));
                }
            }
            if problems.is_empty() {
                let text = whole.to_string().replace('\n', " ");
                problems.push(format!(
                    "{}: {}",
                    loaded.source.at(None),
                    plain_message(text.trim())
                ));
            }
            return Err(LoadError(problems));
        }
    };
    // Ranges and the timeline.
    loaded.scenario.validate().map_err(|e| loaded.invalid(e))?;
    Ok(loaded)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load_text(text: &str, sets: &[&str]) -> Result<Loaded, LoadError> {
        let source = Source {
            origin: Origin::File("s.toml".into()),
            text: text.into(),
        };
        load(
            source,
            &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
    }

    fn message(r: Result<Loaded, LoadError>) -> String {
        match r {
            Err(e) => e.to_string(),
            Ok(_) => panic!("expected an error"),
        }
    }

    #[test]
    fn schema_has_the_documented_keys() {
        let s = Schema::new().expect("the schema");
        let keys: Vec<_> = s.keys().collect();
        for k in [
            "object.mass",
            "giver.strategy",
            "receiver.load_cap",
            "simulation.record_interval",
            "giver.placements[].contact_height",
            "fingers.links[].mass",
        ] {
            assert!(keys.contains(&k), "{k} missing from {keys:?}");
        }
    }

    #[test]
    fn unknown_key_names_line_and_nearest_key() {
        let m = message(load_text("[object]\nmas = 0.1\n", &[]));
        assert!(m.contains("s.toml:2:1"), "{m}");
        assert!(m.contains("`object.mass`"), "{m}");
    }

    #[test]
    fn overrides_set_nested_and_indexed_keys() {
        let l = load_text(
            "",
            &[
                "object.mass=0.1",
                "giver.strategy=giver-initiated",
                "receiver.load_cap=0.03",
                "timeline.end=8",
                "giver.placements[1].contact_height=-0.006",
                "object.pose[2]=0.05",
            ],
        )
        .unwrap();
        assert_eq!(l.scenario.object.mass, 0.1);
        assert_eq!(l.scenario.receiver.load_cap, Some(0.03));
        assert_eq!(l.scenario.timeline.end, 8.0);
        assert_eq!(l.scenario.giver.placements[1].contact_height, -0.006);
        assert_eq!(l.scenario.object.pose[2], 0.05);
        assert_eq!(l.scenario.name, "s");
    }

    #[test]
    fn wrong_type_names_key_value_and_expectation() {
        let m = message(load_text("[object]\nmass = \"heavy\"\n", &[]));
        assert!(m.contains("s.toml:2:1: object.mass = \"heavy\""), "{m}");
        assert!(m.contains("expected a number"), "{m}");
        let m = message(load_text("", &["giver.strategy=sideways"]));
        assert!(m.contains("--set giver.strategy=sideways"), "{m}");
        assert!(m.contains("receiver-initiated"), "{m}");
    }

    #[test]
    fn out_of_range_value_names_its_source() {
        let m = message(load_text("[object]\n\nmass = -1\n", &[]));
        assert!(m.contains("s.toml:3:1: object.mass = -1"), "{m}");
        let m = message(load_text("", &["contact.mu=-0.5"]));
        assert!(
            m.contains("--set contact.mu=-0.5: contact.mu = -0.5"),
            "{m}"
        );
    }

    #[test]
    fn long_decimals_become_short_and_other_text_stays() {
        let long = format!("at or after t_0 ({} s)", 1e300);
        assert_eq!(short_numbers(&long), "at or after t_0 (1e300 s)");
        assert_eq!(short_numbers("0.000000001 and 0.0000001"), "1e-9 and 1e-7");
        for kept in [
            "fingers.links[1].mass = 0.007334576040682363",
            "unknown key `k_123456789012`",
            "1.8e19 and 2^63 - 1 and 12345",
            "b-1000000000100000000000000ehaviour",
        ] {
            assert_eq!(short_numbers(kept), kept);
        }
        assert_eq!(short_number(-1e300), "-1e300");
        assert_eq!(short_number(0.5), "0.5");
    }

    #[test]
    fn a_default_made_invalid_by_a_file_value_is_not_reported_beside_it() {
        // One NaN height makes every contact height's range NaN: one error, at the height.
        let m = message(load_text("[object]\nheight = nan\n", &[]));
        assert_eq!(
            m,
            "s.toml:2:1: object.height = NaN: expected a positive number"
        );
        // A valid height that leaves every default contact height off the faces: one error, at
        // the height, with the height the placements need.
        let m = message(load_text("[object]\nheight = 0.001\n", &[]));
        assert_eq!(m.lines().count(), 1, "{m}");
        assert!(m.starts_with("s.toml:2:1: object.height = 0.001: "), "{m}");
        assert!(m.contains("at least 0.0199299 m"), "{m}");
        assert!(!m.contains("contact_height"), "{m}");
    }

    #[test]
    fn syntax_error_has_line_and_column() {
        let m = message(load_text("[object]\nmass = = 3\n", &[]));
        assert!(m.starts_with("s.toml:2:8: TOML syntax error"), "{m}");
    }
}
