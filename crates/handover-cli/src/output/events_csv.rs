//! `events.csv`: one row per event (phase change, contact-mode change, impact, drop) with the
//! contact forces right after it.

use super::{float_text, write_file, Output, RunRecord};
use handover::model::FINGERS;
use handover::sim::{Event, EventKind};
use handover::strategy::PhaseChange;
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

/// The `kind` column: `phase`, `contact`, `impact`, `overlap`, `sleep` or `dropped`.
pub fn event_kind(kind: &EventKind) -> &'static str {
    match kind {
        EventKind::Phase(_) => "phase",
        EventKind::Contact { .. } => "contact",
        EventKind::Impact { .. } => "impact",
        EventKind::Overlap { .. } => "overlap",
        EventKind::Sleep { .. } => "sleep",
        EventKind::Dropped => "dropped",
    }
}

/// The `detail` column, e.g. `finger 3: rolling -> sliding+ (cone-exceeded)`.
pub fn event_detail(kind: &EventKind) -> String {
    match kind {
        EventKind::Phase(PhaseChange::Giver(p)) => format!("giver: {}", phase_name(p)),
        EventKind::Phase(PhaseChange::Receiver(p)) => format!("receiver: {}", phase_name(p)),
        EventKind::Contact {
            finger,
            from,
            to,
            reason,
        } => format!(
            "finger {}: {} -> {} ({})",
            finger + 1,
            from.name(),
            to.name(),
            reason.name()
        ),
        EventKind::Impact {
            finger,
            normal_impulse,
            tangential_impulse,
        } => format!(
            "finger {}: normal impulse {} N s, tangential impulse {} N s",
            finger + 1,
            float_text(Some(*normal_impulse)),
            float_text(Some(*tangential_impulse))
        ),
        EventKind::Overlap { finger } => format!(
            "finger {}: the tip overlaps the object off its face (an end or a corner: not modelled as a contact)",
            finger + 1
        ),
        EventKind::Sleep { finger, change } => format!("finger {}: {}", finger + 1, change.name()),
        EventKind::Dropped => "the object left the hands".into(),
    }
}

/// A phase's kebab-case name, from its serde form.
fn phase_name<T: serde::Serialize + std::fmt::Debug>(p: &T) -> String {
    serde_json::to_value(p)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{p:?}").to_lowercase())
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
