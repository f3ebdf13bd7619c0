//! Dotted keys (`object.pose[2]`, `giver.placements[0].contact_height`) and the schema they are
//! checked against: parsing, the nearest valid key, setting a key's value in a document, and the
//! key offsets that give a value its line and column.

use super::*;

/// One segment of a dotted key: a name, and an index when it selects an array element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Segment {
    pub(super) name: String,
    pub(super) index: Option<usize>,
}

/// Parses `a.b[2].c` into segments.
pub(super) fn parse_key(key: &str) -> Result<Vec<Segment>, String> {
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
pub(super) fn normalise(segments: &[Segment]) -> String {
    segments
        .iter()
        .map(|s| match s.index {
            Some(_) => format!("{}[]", s.name),
            None => s.name.clone(),
        })
        .collect::<Vec<_>>()
        .join(".")
}

pub(super) fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_owned()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Every valid key (tables included) with its default value, keys normalised (`a.b[].c`).
#[derive(Debug, Clone)]
pub struct Schema {
    pub(super) entries: BTreeMap<String, Value>,
    /// The default scenario as a TOML value, with the keys absent by default present.
    pub(super) defaults: Value,
}

impl Schema {
    /// The schema of [`Scenario`], from its default serialised, plus the keys absent by default
    /// (`receiver.load_cap`, `giver.joint_angles`, `receiver.joint_angles`, `object.vertices`,
    /// the placements' `edge`).
    pub fn new() -> Result<Schema, toml::ser::Error> {
        let mut defaults = Value::try_from(Scenario::default())?;
        // Keys that are absent by default, with a value of their type.
        let angles = Value::Array(vec![Value::Array(vec![Value::Float(0.0); 3]); 2]);
        if let Value::Table(t) = &mut defaults {
            let vertex = Value::Array(vec![Value::Float(0.0); 2]);
            if let Some(Value::Table(o)) = t.get_mut("object") {
                o.insert("vertices".into(), Value::Array(vec![vertex; 3]));
            }
            for hand in ["giver", "receiver"] {
                let placements = t.get_mut(hand).and_then(|h| h.get_mut("placements"));
                if let Some(Value::Array(p)) = placements {
                    for placement in p {
                        if let Value::Table(p) = placement {
                            p.insert("edge".into(), Value::Integer(0));
                        }
                    }
                }
            }
            for (hand, key, value) in [
                ("receiver", "load_cap", Value::Float(0.0)),
                ("receiver", "recording", Value::String(String::new())),
                ("giver", "joint_angles", angles.clone()),
                ("receiver", "joint_angles", angles),
                ("controller", "period", Value::Float(0.0)),
                ("actuation", "torque_limit", Value::Float(0.0)),
                ("actuation", "motor_time_constant", Value::Float(0.0)),
            ] {
                if let Some(Value::Table(h)) = t.get_mut(hand) {
                    h.insert(key.into(), value);
                }
            }
        }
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
        Ok(Schema { entries, defaults })
    }

    /// The schema, built once per process ([`Schema::new`]): loading a scenario reads it, and a
    /// sweep loads one per sample.
    pub fn shared() -> Result<&'static Schema, String> {
        static SCHEMA: std::sync::OnceLock<Result<Schema, String>> = std::sync::OnceLock::new();
        SCHEMA
            .get_or_init(|| Schema::new().map_err(|e| e.to_string()))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// Every valid dotted key that names a value (not a table), in order.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.entries
            .iter()
            .filter(|(_, v)| !v.is_table())
            .map(|(k, _)| k.as_str())
    }

    /// Whether the dotted `key` (indices allowed) names a float of the scenario: an integer given
    /// for it is read as that float.
    pub fn is_float(&self, key: &str) -> bool {
        parse_key(key)
            .ok()
            .and_then(|s| self.get(&normalise(&s)))
            .is_some_and(Value::is_float)
    }

    pub(super) fn get(&self, normalised: &str) -> Option<&Value> {
        self.entries.get(normalised)
    }

    /// The valid key nearest to `key` (edit distance), written with `key`'s indices.
    pub(super) fn nearest(&self, segments: &[Segment]) -> String {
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
pub(super) fn position(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Byte offsets of every key of a document, by dotted key with real indices (`a.b[1].c`).
pub(super) fn key_offsets(table: &DeTable, prefix: &str, out: &mut BTreeMap<String, usize>) {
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
pub(super) fn unknown_keys(table: &Table, prefix: &str, schema: &Schema, out: &mut Vec<String>) {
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
pub(super) fn set_key(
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
            let mut default = schema
                .get(&normalise(&array_key))
                .cloned()
                .unwrap_or(Value::Array(Vec::new()));
            // The keys the defaults carry only for their type (a placement's `edge`) are not
            // given by taking the array.
            if let Value::Array(items) = &mut default {
                for item in items.iter_mut() {
                    if let Value::Table(t) = item {
                        t.retain(|k, _| !super::messages::OPTIONAL_IN_TABLES.contains(&k));
                    }
                }
            }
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

pub(super) fn display_key(segments: &[Segment]) -> String {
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
pub(super) fn parse_value(text: &str) -> Value {
    toml::from_str::<Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(text.to_owned()))
}

/// The leaves a user gave (values that are not tables, elements of arrays of tables entered).
pub(super) fn leaves(table: &Table, prefix: &str, out: &mut Vec<(String, Value)>) {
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
