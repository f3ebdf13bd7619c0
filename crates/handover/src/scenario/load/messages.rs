//! How bad input is shown: numbers in short form, values as the user wrote them, the kind of
//! value a key expects, and the parser's and the schema's messages in plain words.

use super::*;
/// Most unknown keys listed one by one; the others are counted.
pub const MAX_LISTED_UNKNOWN_KEYS: usize = 20;

/// A number as a message shows it: its shortest round-trip digits, in exponent form when very
/// small or large (`1e300`, never a 300-digit decimal).
pub fn short_number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `text` with every plain decimal number of 8 characters or more that is very small or large
/// rewritten in exponent form (`100000000000` → `1e11`); other text is unchanged.
pub fn short_numbers(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < bytes.len() {
        let starts_number = bytes[i].is_ascii_digit()
            && (i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || b"_.".contains(&bytes[i - 1])));
        if !starts_number {
            let c = text[i..].chars().next().unwrap_or(' ');
            out.push(c);
            i += c.len_utf8();
            continue;
        }
        let mut j = i;
        while j < bytes.len() && (bytes[j].is_ascii_digit() || bytes[j] == b'.') {
            j += 1;
        }
        let token = &text[i..j];
        let followed = j < bytes.len() && (bytes[j].is_ascii_alphanumeric() || bytes[j] == b'_');
        match token.parse::<f64>() {
            Ok(v) if !followed && token.len() >= 8 => out.push_str(&short_number(v)),
            _ => out.push_str(token),
        }
        i = j;
    }
    out
}

/// A TOML value as a message shows it: numbers in short form, strings quoted, long values cut.
pub(super) fn show_value(v: &Value) -> String {
    pub(super) fn write(v: &Value, out: &mut String) {
        if out.len() > 200 {
            return;
        }
        match v {
            Value::Float(f) => out.push_str(&short_number(*f)),
            Value::Array(items) => {
                out.push('[');
                for (k, item) in items.iter().enumerate() {
                    if k > 0 {
                        out.push_str(", ");
                    }
                    write(item, out);
                }
                out.push(']');
            }
            Value::Table(t) if t.is_empty() => out.push_str("{}"),
            Value::Table(t) => {
                out.push_str("{ ");
                for (k, (key, item)) in t.iter().enumerate() {
                    if k > 0 {
                        out.push_str(", ");
                    }
                    out.push_str(&short_key(key));
                    out.push_str(" = ");
                    write(item, out);
                }
                out.push_str(" }");
            }
            other => out.push_str(&other.to_string()),
        }
    }
    let mut out = String::new();
    write(v, &mut out);
    if out.chars().count() > 120 {
        out = out.chars().take(100).collect::<String>() + "…";
    }
    out
}

/// A key as a message shows it: cut when it is very long.
pub(super) fn short_key(key: &str) -> String {
    if key.chars().count() > 80 {
        key.chars().take(60).collect::<String>() + "…"
    } else {
        key.to_owned()
    }
}

/// The value at the dotted key `key` of `root`, if there is one.
pub(super) fn value_at<'a>(root: &'a Value, key: &str) -> Option<&'a Value> {
    let mut v = root;
    for seg in parse_key(key).ok()? {
        v = v.as_table()?.get(&seg.name)?;
        if let Some(i) = seg.index {
            v = v.as_array()?.get(i)?;
        }
    }
    Some(v)
}

/// What a value of the default's type is, in words.
pub(super) fn kind_of(default: &Value) -> String {
    match default {
        Value::Float(_) => "a number".into(),
        Value::Integer(_) => "a whole number ≥ 0".into(),
        Value::Boolean(_) => "true or false".into(),
        Value::String(_) => "a string".into(),
        Value::Datetime(_) => "a date".into(),
        Value::Array(items) => {
            let n = items.len();
            match items.first() {
                Some(Value::Table(t)) => format!(
                    "an array of {n} tables, each with the keys {}",
                    t.keys().map(String::as_str).collect::<Vec<_>>().join(", ")
                ),
                Some(Value::Array(inner)) => {
                    format!("an array of {n} arrays of {} numbers", inner.len())
                }
                _ => format!("an array of {n} numbers"),
            }
        }
        Value::Table(t) => format!(
            "a table with the keys {}",
            t.keys().map(String::as_str).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// Arrays of any length (their default shows one element's shape).
const VARIABLE_ARRAYS: [&str; 1] = ["object.vertices"];
/// Keys that the tables of an array may leave out (a placement's `edge`).
pub(super) const OPTIONAL_IN_TABLES: [&str; 1] = ["edge"];

/// A type problem found by [`check_shape`]: the key, and the message after its source.
pub(super) struct ShapeProblem {
    pub(super) key: String,
    pub(super) text: String,
}

/// The key whose value is a number or an array of three.
const TORQUE_LIMIT: &str = "actuation.torque_limit";

/// Compares the value given at `path` with the default's type, key by key and element by element,
/// and records one problem per value of the wrong type or length (its children are not visited):
/// one error per root cause, each with the full key path and its indices.
pub(super) fn check_shape(
    given: &Value,
    default: &Value,
    path: &str,
    schema: &Schema,
    out: &mut Vec<ShapeProblem>,
) {
    let problem = |expected: String| ShapeProblem {
        key: path.to_owned(),
        text: format!("{path} = {}: expected {expected}", show_value(given)),
    };
    match (default, given) {
        (Value::Float(_), Value::Float(_) | Value::Integer(_))
        | (Value::Boolean(_), Value::Boolean(_))
        | (Value::String(_), Value::String(_)) => {}
        (Value::Integer(_), Value::Integer(i)) if *i >= 0 => {}
        // A limit for every joint, or one per joint.
        (Value::Float(_), given) if path == TORQUE_LIMIT => {
            let numbers = |v: &Value| matches!(v, Value::Float(_) | Value::Integer(_));
            let ok = match given {
                Value::Array(g) => g.len() == 3 && g.iter().all(numbers),
                v => numbers(v),
            };
            if !ok {
                out.push(problem("a number or an array of 3 numbers".into()));
            }
        }
        (Value::String(_), _) => out.push(problem(string_kind(schema, path))),
        (Value::Array(d), Value::Array(g)) if VARIABLE_ARRAYS.contains(&path) => {
            // Any number of elements of the default's first element's shape (the count is
            // the scenario's validation's).
            if let Some(first) = d.first() {
                for (i, g) in g.iter().enumerate() {
                    check_shape(g, first, &format!("{path}[{i}]"), schema, out);
                }
            }
        }
        (Value::Array(d), Value::Array(g)) => {
            if d.len() != g.len() {
                out.push(problem(kind_of(default)));
                return;
            }
            for (i, (d, g)) in d.iter().zip(g).enumerate() {
                check_shape(g, d, &format!("{path}[{i}]"), schema, out);
            }
        }
        (Value::Table(d), Value::Table(g)) => {
            for (k, g) in g {
                let key = join(path, k);
                match d.get(k) {
                    Some(d) => check_shape(g, d, &key, schema, out),
                    None => {
                        let segments = parse_key(&key).unwrap_or_default();
                        out.push(ShapeProblem {
                            key: key.clone(),
                            text: format!(
                                "unknown key `{}` (the nearest valid key is `{}`)",
                                short_key(&key),
                                schema.nearest(&segments)
                            ),
                        });
                    }
                }
            }
            // The tables of an array (links, placements) have no defaults of their own.
            if path.ends_with(']') {
                let missing: Vec<&str> = d
                    .keys()
                    .filter(|k| !g.contains_key(*k) && !OPTIONAL_IN_TABLES.contains(&k.as_str()))
                    .map(String::as_str)
                    .collect();
                if !missing.is_empty() {
                    out.push(problem(format!(
                        "{} (missing {})",
                        kind_of(default),
                        missing.join(", ")
                    )));
                }
            }
        }
        _ => out.push(problem(kind_of(default))),
    }
}

/// What the string at `path` may be: the variants serde lists for an enum, or any string.
pub(super) fn string_kind(schema: &Schema, path: &str) -> String {
    let mut trial = schema.defaults.clone();
    let (Ok(segments), Value::Table(t)) = (parse_key(path), &mut trial) else {
        return "a string".into();
    };
    if set_key(t, &segments, &[], Value::String("\u{1}".into()), schema).is_err() {
        return "a string".into();
    }
    match Scenario::deserialize(trial) {
        Ok(_) => "a string".into(),
        Err(e) => match e.message().split_once(", expected ") {
            Some((_, variants)) => variants.lines().next().unwrap_or_default().to_owned(),
            None => "a string".into(),
        },
    }
}

/// Rewrites a serde message as a user reads it: no Rust type names, numbers in short form.
pub(super) fn plain_message(message: &str) -> String {
    let first = message.lines().next().unwrap_or_default();
    // "unknown variant `x`, expected `a` or `b`": the value is shown already.
    let text = match first.split_once("unknown variant ") {
        Some((_, rest)) => match rest.split_once(", expected ") {
            Some((_, variants)) => format!("expected {variants}"),
            None => first.to_owned(),
        },
        None => first.to_owned(),
    };
    short_numbers(
        &text
            .replace("expected f64", "expected a number")
            .replace("expected u64", "expected a whole number ≥ 0")
            .replace("expected a boolean", "expected true or false"),
    )
}

/// Rewrites a TOML parser message as a user reads it: an integer beyond TOML's 64 bits is said
/// so (not "u64 value was too large" nor "invalid type: integer … as i128" or "as u128").
pub(super) fn plain_syntax(message: &str) -> String {
    let first = message.lines().next().unwrap_or_default();
    let integer = first.starts_with("invalid type: integer") && first.contains(" as ");
    if integer || first.contains("value was too large") || first.contains("value was too small") {
        return "integer out of range: a TOML integer lies between -2^63 and 2^63 - 1 (write a \
                number with a decimal point or an exponent for a float)"
            .into();
    }
    short_numbers(first)
}
