//! A receiver's recorded load and grip: a table of `t [s]`, `load [kg]`, `grip_force [N]` rows,
//! followed by linear interpolation (the shape of the load and grip-force profiles that human
//! hand-over studies record), read from CSV text.
//!
//! The CSV has a header naming the three columns (`t`, `load`, `grip_force`, in any order, each
//! optionally with its unit in brackets: `t [s]`, `load [kg]`, `grip_force [N]`); every later
//! line is one row of numbers. Lines that are empty or start with `#` are comments. Times never
//! decrease; two rows at the same time make a step (the value before it, then the value from it
//! on). Before the first row the first row's values hold, after the last row the last's. Parsing
//! is from a string: reading the file is the caller's.

use std::fmt;

/// Where a recording's times count from (`receiver.recording_time`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingTime {
    /// t = 0 is the receiver's contact t_0 (how hand-over studies align their trials).
    #[default]
    FromContact,
    /// Simulation time (how `handover live` saves a try).
    Absolute,
}

/// One row of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordingRow {
    /// Time [s].
    pub time: f64,
    /// Load term m_r of eq. (6) [kg].
    pub load: f64,
    /// Grip force f_d of eq. (6) [N].
    pub grip_force: f64,
}

/// A bad recording: the line at fault (1-based; None for the whole file) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{message}", .line.map(|l| format!("line {l}: ")).unwrap_or_default())]
pub struct RecordingError {
    /// The line at fault (1-based).
    pub line: Option<usize>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl RecordingError {
    /// The message prefixed by the file name and line, `file:line: message`.
    pub fn in_file(&self, file: &str) -> String {
        match self.line {
            Some(l) => format!("{file}:{l}: {}", self.message),
            None => format!("{file}: {}", self.message),
        }
    }
}

/// A recorded load and grip profile: rows in non-decreasing time, at least one.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    rows: Vec<RecordingRow>,
}

/// The column names, as the header gives them, with their units.
pub const COLUMNS: [(&str, &str); 3] = [("t", "s"), ("load", "kg"), ("grip_force", "N")];

/// The most rows a recording may have (10 minutes at 1 kHz).
pub const MAX_ROWS: usize = 600_000;

impl Recording {
    /// A recording of `rows`: at least one, at most [`MAX_ROWS`], times finite and never
    /// decreasing, loads and grip forces finite and non-negative (an error names the row).
    pub fn new(rows: Vec<RecordingRow>) -> Result<Self, RecordingError> {
        check_rows(&rows).map_err(|(k, message)| RecordingError {
            line: None,
            message: match k {
                Some(k) => format!("row {}: {message}", k + 1),
                None => message,
            },
        })?;
        Ok(Recording { rows })
    }

    /// Parses CSV text (see the module documentation); errors name the line.
    pub fn parse(text: &str) -> Result<Self, RecordingError> {
        // A byte-order mark, as spreadsheet programs write at the start of a UTF-8 CSV.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(k, l)| (k + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((header_line, header)) = lines.next() else {
            return Err(RecordingError {
                line: None,
                message: format!(
                    "the recording is empty: expected a header `{}` and at least one row",
                    header_text()
                ),
            });
        };
        let columns = parse_header(header).map_err(|message| RecordingError {
            line: Some(header_line),
            message,
        })?;
        let mut rows = Vec::new();
        let mut row_lines = Vec::new();
        for (line, text) in lines {
            let fail = |message: String| RecordingError {
                line: Some(line),
                message,
            };
            let fields: Vec<&str> = text.split(',').map(str::trim).collect();
            if fields.len() != columns.len() {
                return Err(fail(format!(
                    "{} fields: expected {} ({})",
                    fields.len(),
                    columns.len(),
                    header_text()
                )));
            }
            let mut values = [0.0; 3];
            for (field, &column) in fields.iter().zip(&columns) {
                let Some(column) = column else { continue };
                let (name, unit) = COLUMNS[column];
                values[column] = field.parse::<f64>().map_err(|_| {
                    fail(format!(
                        "{name} = `{field}`: expected a number of {}",
                        unit_word(unit)
                    ))
                })?;
            }
            rows.push(RecordingRow {
                time: values[0],
                load: values[1],
                grip_force: values[2],
            });
            row_lines.push(line);
            if rows.len() > MAX_ROWS {
                return Err(fail(format!("more than {MAX_ROWS} rows")));
            }
        }
        if rows.is_empty() {
            return Err(RecordingError {
                line: Some(header_line),
                message: "the recording has a header but no rows: expected at least one row".into(),
            });
        }
        check_rows(&rows).map_err(|(k, message)| RecordingError {
            line: k.map(|k| row_lines[k]),
            message,
        })?;
        Ok(Recording { rows })
    }

    /// The rows.
    pub fn rows(&self) -> &[RecordingRow] {
        &self.rows
    }

    /// The recording with every time moved by `offset` [s] (a recording from the contact made
    /// absolute).
    pub fn shifted(&self, offset: f64) -> Recording {
        Recording {
            rows: self
                .rows
                .iter()
                .map(|r| RecordingRow {
                    time: r.time + offset,
                    ..*r
                })
                .collect(),
        }
    }

    /// Appends a row; refused (with the reason) when its time is before the last row's or a
    /// value is not finite and non-negative.
    pub fn push(&mut self, row: RecordingRow) -> Result<(), String> {
        check_row(&row)?;
        let last = self.rows[self.rows.len() - 1];
        if row.time < last.time {
            return Err(format!(
                "t = {} is before the last row's t = {}",
                row.time, last.time
            ));
        }
        if self.rows.len() >= MAX_ROWS {
            return Err(format!("the recording has {MAX_ROWS} rows already"));
        }
        self.rows.push(row);
        Ok(())
    }

    /// The segment the recording follows at time `t`: from row `k` (the last row at or before
    /// `t`; the first row before it) to row `k + 1` (None after the last row, where the last
    /// row's values hold).
    pub fn segment(&self, t: f64) -> (RecordingRow, Option<RecordingRow>) {
        let after = self.rows.partition_point(|r| r.time <= t);
        match after {
            0 => (self.rows[0], None),
            k => (self.rows[k - 1], self.rows.get(k).copied()),
        }
    }

    /// The first row time after `t` (the end of the segment at `t`).
    pub fn next_time(&self, t: f64) -> Option<f64> {
        let after = self.rows.partition_point(|r| r.time <= t);
        self.rows.get(after).map(|r| r.time)
    }

    /// The interpolated (load [kg], grip force [N]) at `t`.
    pub fn value(&self, t: f64) -> (f64, f64) {
        match self.segment(t) {
            (a, None) => (a.load, a.grip_force),
            (a, Some(b)) => {
                let s = (t - a.time) / (b.time - a.time);
                (
                    a.load + (b.load - a.load) * s,
                    a.grip_force + (b.grip_force - a.grip_force) * s,
                )
            }
        }
    }

    /// The recording as CSV text (a header, then one row a line, numbers in their shortest
    /// exact form: parsing it gives back the same rows).
    pub fn to_csv(&self) -> String {
        let mut out = format!("{}\n", header_text());
        for r in &self.rows {
            out.push_str(&format!("{:?},{:?},{:?}\n", r.time, r.load, r.grip_force));
        }
        out
    }
}

/// The first bad row (its index, or None for the whole table) and what is wrong with it.
fn check_rows(rows: &[RecordingRow]) -> Result<(), (Option<usize>, String)> {
    if rows.is_empty() {
        return Err((
            None,
            "the recording has no rows: expected at least one".into(),
        ));
    }
    if rows.len() > MAX_ROWS {
        return Err((
            None,
            format!(
                "the recording has {} rows: expected at most {MAX_ROWS}",
                rows.len()
            ),
        ));
    }
    for (k, r) in rows.iter().enumerate() {
        check_row(r).map_err(|m| (Some(k), m))?;
        if k > 0 && r.time < rows[k - 1].time {
            return Err((
                Some(k),
                format!(
                    "t = {} is before the previous row's t = {}: expected times that never decrease",
                    r.time,
                    rows[k - 1].time
                ),
            ));
        }
    }
    Ok(())
}

fn check_row(r: &RecordingRow) -> Result<(), String> {
    for (k, v) in [r.time, r.load, r.grip_force].into_iter().enumerate() {
        let (name, unit) = COLUMNS[k];
        if !v.is_finite() || (k > 0 && v < 0.0) {
            let bound = if k == 0 { "" } else { ", zero or more" };
            return Err(format!(
                "{name} = {v}: expected a finite number of {}{bound}",
                unit_word(unit)
            ));
        }
    }
    Ok(())
}

fn unit_word(unit: &str) -> &'static str {
    match unit {
        "s" => "seconds",
        "kg" => "kilograms",
        _ => "newtons",
    }
}

/// The header as written: `t [s],load [kg],grip_force [N]`.
fn header_text() -> String {
    COLUMNS
        .iter()
        .map(|(n, u)| format!("{n} [{u}]"))
        .collect::<Vec<_>>()
        .join(",")
}

/// The column index of each header field (None for an extra column, which is ignored).
fn parse_header(header: &str) -> Result<Vec<Option<usize>>, String> {
    let mut columns = Vec::new();
    for field in header.split(',').map(str::trim) {
        let (name, unit) = match field.split_once('[') {
            Some((n, u)) => (n.trim(), Some(u.trim_end_matches(']').trim())),
            None => (field, None),
        };
        let column = COLUMNS.iter().position(|(n, _)| *n == name);
        if let (Some(c), Some(u)) = (column, unit) {
            if u != COLUMNS[c].1 {
                return Err(format!(
                    "column `{field}` is in {u}: expected {name} in {}",
                    COLUMNS[c].1
                ));
            }
        }
        if column.is_some() && columns.contains(&column) {
            return Err(format!("column `{name}` appears twice"));
        }
        columns.push(column);
    }
    for (k, (name, _)) in COLUMNS.iter().enumerate() {
        if !columns.contains(&Some(k)) {
            return Err(format!(
                "the header `{header}` has no column `{name}`: expected the columns {}",
                header_text()
            ));
        }
    }
    Ok(columns)
}

impl fmt::Display for RecordingTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            RecordingTime::FromContact => "from_contact",
            RecordingTime::Absolute => "absolute",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_linearly_and_steps_at_repeated_times() {
        let r = Recording::parse("t [s],load [kg],grip_force [N]\n0,0,0.5\n1,0.1,5.5\n1,0.2,1\n")
            .expect("valid");
        assert_eq!(r.value(-1.0), (0.0, 0.5));
        let (l, g) = r.value(0.25);
        assert!((l - 0.025).abs() < 1e-15 && (g - 1.75).abs() < 1e-15);
        assert_eq!(r.value(1.0), (0.2, 1.0));
        assert_eq!(r.value(3.0), (0.2, 1.0));
        assert_eq!(r.next_time(0.5), Some(1.0));
        assert_eq!(r.next_time(1.0), None);
        assert_eq!(Recording::parse(&r.to_csv()), Ok(r));
    }

    #[test]
    fn a_byte_order_mark_before_the_header_is_skipped() {
        let plain = "t [s],load [kg],grip_force [N]\r\n0,0,0.5\r\n1,0.1,5.5\r\n";
        let marked = format!("\u{feff}{plain}");
        assert_eq!(Recording::parse(&marked), Recording::parse(plain));
        assert!(Recording::parse(plain).is_ok());
    }

    #[test]
    fn bad_rows_name_their_line() {
        let err = |t: &str| Recording::parse(t).expect_err("invalid");
        assert_eq!(
            err("t,load,grip_force\n0,0,1\n\n# c\n-1,0,1\n").line,
            Some(5)
        );
        assert_eq!(err("t,load,grip_force\n0,NaN,1\n").line, Some(2));
        assert_eq!(err("t,load,grip_force\n0,-0.1,1\n").line, Some(2));
        assert_eq!(err("t,load\n0,0\n").line, Some(1));
        assert_eq!(err("t,load,grip_force\n0,0\n").line, Some(2));
        assert_eq!(err("# only a comment\n").line, None);
        assert_eq!(err("t [ms],load,grip_force\n0,0,1\n").line, Some(1));
    }
}
