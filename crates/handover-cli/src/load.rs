//! Loading a scenario: a file, a preset or the default, then `--set` overrides, with every
//! problem reported as where (file, line and column, or the `--set` argument), which key, which
//! value and what was expected.
//!
//! The pipeline: parse the TOML (syntax errors with line and column), check every key against
//! the schema (the dotted paths of `Scenario::default()` serialised, plus `receiver.load_cap`;
//! an unknown key names the nearest valid one), apply the overrides to the document's table,
//! deserialise [`Scenario`] (a wrong type names its key), then [`Scenario::validate`] (ranges and
//! the timeline) and, in [`Loaded::build`], [`Scenario::build`] (reachable placements).

use crate::error::CliError;
use crate::presets;
use handover::scenario::{InvalidValue, Scenario};
use handover::sim::Simulation;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::de::{DeTable, DeValue};
use toml::{Table, Value};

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
    /// Reads the scenario file, or takes the preset's text, or the default (empty) scenario.
    pub fn new(file: Option<&Path>, preset: Option<&str>) -> Result<Source, CliError> {
        match (file, preset) {
            (Some(_), Some(_)) => Err(CliError::bad_input(
                "give either a scenario file or --preset, not both",
            )),
            (Some(path), None) => {
                let text = std::fs::read_to_string(path).map_err(|e| {
                    CliError::bad_input(format!(
                        "{}: cannot read the scenario file: {e}",
                        path.display()
                    ))
                })?;
                Ok(Source {
                    origin: Origin::File(path.display().to_string()),
                    text,
                })
            }
            (None, Some(name)) => match presets::find(name) {
                Some(p) => Ok(Source {
                    origin: Origin::Preset(name.to_owned()),
                    text: p.text.to_owned(),
                }),
                None => Err(CliError::bad_input(format!(
                    "unknown preset `{name}`: expected one of {}",
                    presets::names()
                ))),
            },
            (None, None) => Ok(Source {
                origin: Origin::Default,
                text: String::new(),
            }),
        }
    }

    /// How messages name the source, with a position when there is one.
    fn at(&self, pos: Option<(usize, usize)>) -> String {
        match (&self.origin, pos) {
            (Origin::File(p), Some((l, c))) => format!("{p}:{l}:{c}"),
            (Origin::File(p), None) => p.clone(),
            (Origin::Preset(n), Some((l, c))) => format!("preset `{n}` (line {l}, column {c})"),
            (Origin::Preset(n), None) => format!("preset `{n}`"),
            (Origin::Default, _) => "the default scenario".into(),
        }
    }
}

/// One segment of a dotted key: a name, and an index when it selects an array element.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Segment {
    name: String,
    index: Option<usize>,
}

/// Parses `a.b[2].c` into segments.
fn parse_key(key: &str) -> Result<Vec<Segment>, String> {
    if key.is_empty() {
        return Err("the key is empty".into());
    }
    key.split('.')
        .map(|part| {
            let (name, index) = match part.split_once('[') {
                None => (part, None),
                Some((name, rest)) => {
                    let digits = rest
                        .strip_suffix(']')
                        .ok_or_else(|| format!("`{part}`: expected `name[index]`"))?;
                    let index = digits
                        .parse::<usize>()
                        .map_err(|_| format!("`{part}`: the index must be a whole number"))?;
                    (name, Some(index))
                }
            };
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(format!("`{part}` is not a key name"));
            }
            Ok(Segment {
                name: name.to_owned(),
                index,
            })
        })
        .collect()
}

/// The schema's form of a key: indices written as `[]`.
fn normalise(segments: &[Segment]) -> String {
    segments
        .iter()
        .map(|s| match s.index {
            Some(_) => format!("{}[]", s.name),
            None => s.name.clone(),
        })
        .collect::<Vec<_>>()
        .join(".")
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_owned()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Every valid key (tables included) with its default value, keys normalised (`a.b[].c`).
#[derive(Debug, Clone)]
pub struct Schema {
    entries: BTreeMap<String, Value>,
    defaults: Value,
}

impl Schema {
    /// The schema of [`Scenario`], from its default serialised, plus the keys absent by default
    /// (`receiver.load_cap`, `giver.joint_angles`, `receiver.joint_angles`).
    pub fn new() -> anyhow::Result<Schema> {
        let defaults = Value::try_from(Scenario::default())?;
        let mut entries = BTreeMap::new();
        fn walk(v: &Value, path: &str, out: &mut BTreeMap<String, Value>) {
            if !path.is_empty() {
                out.insert(path.to_owned(), v.clone());
            }
            match v {
                Value::Table(t) => {
                    for (k, v) in t {
                        walk(v, &join(path, k), out);
                    }
                }
                Value::Array(a) => {
                    if let Some(first) = a.first() {
                        walk(first, &format!("{path}[]"), out);
                    }
                }
                _ => {}
            }
        }
        walk(&defaults, "", &mut entries);
        // Keys that are absent by default.
        entries.insert("receiver.load_cap".into(), Value::Float(0.0));
        let angles = Value::Array(vec![Value::Array(vec![Value::Float(0.0); 3]); 2]);
        for key in ["giver.joint_angles", "receiver.joint_angles"] {
            walk(&angles, key, &mut entries);
        }
        Ok(Schema { entries, defaults })
    }

    /// Every valid dotted key that names a value (not a table), in order.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.entries
            .iter()
            .filter(|(_, v)| !v.is_table())
            .map(|(k, _)| k.as_str())
    }

    fn get(&self, normalised: &str) -> Option<&Value> {
        self.entries.get(normalised)
    }

    /// The valid key nearest to `key` (edit distance), written with `key`'s indices.
    fn nearest(&self, segments: &[Segment]) -> String {
        let normalised = normalise(segments);
        let best = self
            .entries
            .keys()
            .min_by_key(|k| strsim::levenshtein(k, &normalised))
            .cloned()
            .unwrap_or_default();
        // Put the key's own indices back where the suggestion has `[]`.
        let mut indices = segments.iter().filter_map(|s| s.index);
        let mut out = String::new();
        let mut rest = best.as_str();
        while let Some(k) = rest.find("[]") {
            out.push_str(&rest[..k]);
            out.push_str(&format!("[{}]", indices.next().unwrap_or(0)));
            rest = &rest[k + 2..];
        }
        out.push_str(rest);
        out
    }
}

/// 1-based line and column of byte `offset` in `text`.
fn position(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Byte offsets of every key of a document, by dotted key with real indices (`a.b[1].c`).
fn key_offsets(table: &DeTable, prefix: &str, out: &mut BTreeMap<String, usize>) {
    for (k, v) in table.iter() {
        let path = join(prefix, k.get_ref());
        out.insert(path.clone(), k.span().start);
        match v.get_ref() {
            DeValue::Table(t) => key_offsets(t, &path, out),
            DeValue::Array(a) => {
                for (i, e) in a.iter().enumerate() {
                    let p = format!("{path}[{i}]");
                    out.entry(p.clone()).or_insert(e.span().start);
                    if let DeValue::Table(t) = e.get_ref() {
                        key_offsets(t, &p, out);
                    }
                }
            }
            _ => {}
        }
    }
}

/// The keys of `table` that the schema does not know, as (key, segments).
fn unknown_keys(table: &Table, prefix: &str, schema: &Schema, out: &mut Vec<String>) {
    for (k, v) in table {
        let path = join(prefix, k);
        let Ok(segments) = parse_key(&path) else {
            out.push(path);
            continue;
        };
        match (schema.get(&normalise(&segments)), v) {
            (None, _) => out.push(path),
            (Some(Value::Table(_)), Value::Table(t)) => unknown_keys(t, &path, schema, out),
            (Some(Value::Array(_)), Value::Array(items)) => {
                for (i, item) in items.iter().enumerate() {
                    if let Value::Table(t) = item {
                        unknown_keys(t, &format!("{path}[{i}]"), schema, out);
                    }
                }
            }
            _ => {}
        }
    }
}

/// Sets `value` at the key `segments` in `table`, creating tables on the way and taking an
/// array from the defaults when an element of an absent array is set.
fn set_key(
    table: &mut Table,
    segments: &[Segment],
    done: &[Segment],
    value: Value,
    schema: &Schema,
) -> Result<(), String> {
    let Some((seg, rest)) = segments.split_first() else {
        return Err("the key is empty".into());
    };
    let mut here = done.to_vec();
    here.push(seg.clone());
    let shown = display_key(&here);
    match seg.index {
        None if rest.is_empty() => {
            table.insert(seg.name.clone(), value);
            Ok(())
        }
        None => {
            let entry = table
                .entry(seg.name.clone())
                .or_insert_with(|| Value::Table(Table::new()));
            match entry {
                Value::Table(t) => set_key(t, rest, &here, value, schema),
                other => Err(format!("`{shown}` is a {}, not a table", other.type_str())),
            }
        }
        Some(i) => {
            let mut array_key = done.to_vec();
            array_key.push(Segment {
                name: seg.name.clone(),
                index: None,
            });
            let default = schema
                .get(&normalise(&array_key))
                .cloned()
                .unwrap_or(Value::Array(Vec::new()));
            let entry = table.entry(seg.name.clone()).or_insert(default);
            let Value::Array(items) = entry else {
                return Err(format!("`{}` is not an array", display_key(&array_key)));
            };
            let len = items.len();
            let Some(item) = items.get_mut(i) else {
                return Err(format!(
                    "index {i} is out of range: `{}` has {len} entries",
                    display_key(&array_key)
                ));
            };
            if rest.is_empty() {
                *item = value;
                Ok(())
            } else {
                match item {
                    Value::Table(t) => set_key(t, rest, &here, value, schema),
                    other => Err(format!("`{shown}` is a {}, not a table", other.type_str())),
                }
            }
        }
    }
}

fn display_key(segments: &[Segment]) -> String {
    segments
        .iter()
        .map(|s| match s.index {
            Some(i) => format!("{}[{i}]", s.name),
            None => s.name.clone(),
        })
        .collect::<Vec<_>>()
        .join(".")
}

/// The value of `--set KEY=VALUE`: VALUE as a TOML value, or else as a string.
fn parse_value(text: &str) -> Value {
    toml::from_str::<Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(text.to_owned()))
}

/// The leaves a user gave (values that are not tables, elements of arrays of tables entered).
fn leaves(table: &Table, prefix: &str, out: &mut Vec<(String, Value)>) {
    for (k, v) in table {
        let path = join(prefix, k);
        match v {
            Value::Table(t) => leaves(t, &path, out),
            Value::Array(items) if items.iter().all(Value::is_table) && !items.is_empty() => {
                for (i, item) in items.iter().enumerate() {
                    if let Value::Table(t) = item {
                        leaves(t, &format!("{path}[{i}]"), out);
                    }
                }
            }
            _ => out.push((path, v.clone())),
        }
    }
}

/// Rewrites serde's type names as a user reads them.
fn plain_expected(message: &str) -> String {
    message
        .replace("expected f64", "expected a number")
        .replace("expected u64", "expected a whole number ≥ 0")
        .replace("expected a boolean", "expected true or false")
}

/// A parsed scenario and what is needed to say where its values came from.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The scenario, overrides applied, deserialised and validated.
    pub scenario: Scenario,
    source: Source,
    offsets: BTreeMap<String, usize>,
    overrides: Vec<(String, String)>,
}

impl Loaded {
    /// Where the value of `key` came from: the `--set` that gave it, its position in the file, or
    /// the file alone (a default value).
    fn locate(&self, key: &str) -> String {
        let related = |a: &str, b: &str| {
            a == b
                || a.strip_prefix(b)
                    .is_some_and(|r| r.starts_with('.') || r.starts_with('['))
        };
        if let Some((_, arg)) = self
            .overrides
            .iter()
            .rev()
            .find(|(k, _)| related(key, k) || related(k, key))
        {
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

    /// A bad-input error of one value, naming where it came from.
    pub fn bad_value(&self, key: &str, value: impl std::fmt::Display, expected: &str) -> CliError {
        self.invalid(vec![InvalidValue {
            key: key.into(),
            value: value.to_string(),
            expected: expected.into(),
        }])
    }

    /// The bad-input error of `errors`, each line naming where the value came from.
    pub fn invalid(&self, errors: Vec<InvalidValue>) -> CliError {
        CliError::BadInput(
            errors
                .iter()
                .map(|e| {
                    format!(
                        "{}: {} = {}: expected {}",
                        self.locate(&e.key),
                        e.key,
                        e.value,
                        e.expected
                    )
                })
                .collect(),
        )
    }

    /// Compiles the scenario into a simulation ([`Scenario::build`]: validation, then the
    /// placements by inverse kinematics), naming the source of any bad value.
    pub fn build(&self) -> Result<Simulation, CliError> {
        self.scenario.build().map_err(|e| self.invalid(e))
    }
}

/// Parses the source, applies the `--set KEY=VALUE` overrides and validates the scenario.
pub fn load(source: Source, sets: &[String]) -> Result<Loaded, CliError> {
    let schema = Schema::new()?;
    let at = |offset: Option<usize>| source.at(offset.map(|o| position(&source.text, o)));
    // Syntax.
    let document = DeTable::parse(&source.text).map_err(|e| {
        CliError::bad_input(format!(
            "{}: TOML syntax error: {}",
            at(e.span().map(|s| s.start)),
            e.message()
        ))
    })?;
    let mut offsets = BTreeMap::new();
    key_offsets(document.get_ref(), "", &mut offsets);
    let mut table = toml::from_str::<Table>(&source.text).map_err(|e| {
        CliError::bad_input(format!(
            "{}: TOML syntax error: {}",
            at(e.span().map(|s| s.start)),
            e.message()
        ))
    })?;
    // Unknown keys in the file.
    let mut unknown = Vec::new();
    unknown_keys(&table, "", &schema, &mut unknown);
    let mut problems: Vec<String> = unknown
        .iter()
        .map(|key| {
            let segments = parse_key(key).unwrap_or_default();
            format!(
                "{}: unknown key `{key}` (the nearest valid key is `{}`)",
                at(offsets.get(key).copied()),
                schema.nearest(&segments)
            )
        })
        .collect();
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
        if let Err(e) = set_key(
            &mut table,
            &segments,
            &[],
            parse_value(text.trim()),
            &schema,
        ) {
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
        return Err(CliError::BadInput(problems));
    }
    // Types: on failure, find the value at fault by trying each leaf alone over the defaults.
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
                if set_key(t, &segments, &[], value.clone(), &schema).is_err() {
                    continue;
                }
                if let Err(e) = Scenario::deserialize(trial) {
                    let message = e.message().lines().next().unwrap_or_default().to_owned();
                    problems.push(format!(
                        "{}: {key} = {value}: {}",
                        loaded.locate(&key),
                        plain_expected(&message)
                    ));
                }
            }
            if problems.is_empty() {
                let text = whole.to_string().replace('\n', " ");
                problems.push(format!(
                    "{}: {}",
                    loaded.source.at(None),
                    plain_expected(text.trim())
                ));
            }
            return Err(CliError::BadInput(problems));
        }
    };
    // Ranges and the timeline.
    loaded.scenario.validate().map_err(|e| loaded.invalid(e))?;
    Ok(loaded)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load_text(text: &str, sets: &[&str]) -> Result<Loaded, CliError> {
        let source = Source {
            origin: Origin::File("s.toml".into()),
            text: text.into(),
        };
        load(
            source,
            &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
    }

    fn message(r: Result<Loaded, CliError>) -> String {
        match r {
            Err(e) => e.to_string(),
            Ok(_) => panic!("expected an error"),
        }
    }

    #[test]
    fn schema_has_the_documented_keys() {
        let s = Schema::new().unwrap();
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
    fn syntax_error_has_line_and_column() {
        let m = message(load_text("[object]\nmass = = 3\n", &[]));
        assert!(m.starts_with("s.toml:2:8: TOML syntax error"), "{m}");
    }
}
