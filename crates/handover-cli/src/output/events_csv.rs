//! `events.csv`: one row per event (phase change, contact-mode change, impact, drop) with the
//! contact forces right after it.

use super::{float_text, write_file, Output, RunRecord};
use handover::model::FINGERS;
use handover::sim::{Event, EventKind};
use std::path::Path;

/// The header of `events.csv`.
pub const EVENTS_HEADER: [&str; 3 + 2 * FINGERS] = [
    "t [s]",
    "kind",
    "detail",
    "normal_force_1 [N]",
    "normal_force_2 [N]",
    "normal_force_3 [N]",
    "normal_force_4 [N]",
    "tangential_force_1 [N]",
    "tangential_force_2 [N]",
    "tangential_force_3 [N]",
    "tangential_force_4 [N]",
];

/// The event file.
pub struct EventsCsv;

/// The `kind` column: `phase`, `contact`, `feature`, `impact`, `overlap`, `sleep` or `dropped`.
pub fn event_kind(kind: &EventKind) -> &'static str {
    kind.name()
}

/// The `detail` column, e.g. `finger 3: rolling -> sliding+ (cone-exceeded)`, impulses in the
/// CSV files' number form.
pub fn event_detail(kind: &EventKind) -> String {
    kind.detail(|v| float_text(Some(v)))
}

fn record(e: &Event) -> Vec<String> {
    let mut r = vec![
        float_text(Some(e.time)),
        event_kind(&e.kind).into(),
        event_detail(&e.kind),
    ];
    r.extend(
        e.normal_force
            .iter()
            .chain(&e.tangential_force)
            .map(|&f| float_text(Some(f))),
    );
    r
}

impl Output for EventsCsv {
    fn file_name(&self) -> String {
        "events.csv".into()
    }

    fn write(&self, run: &RunRecord, path: &Path) -> anyhow::Result<()> {
        write_file(path, |w| {
            let mut csv = csv::Writer::from_writer(w);
            csv.write_record(EVENTS_HEADER)?;
            for e in run.events {
                csv.write_record(record(e))?;
            }
            csv.flush()?;
            Ok(())
        })
    }
}
