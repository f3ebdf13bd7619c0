//! `handover run`: simulate, record, write the outputs, print the summary.

use crate::cli::RunArgs;
use crate::error::CliError;
use crate::load::load;
use crate::output::{outputs_with, write_outputs, RunRecord, TrajectoryCsv};
use crate::record::Recorder;
use crate::summary::Summary;
use anyhow::Context;
use handover::sim::Termination;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Most instants a run records (timeline.end / simulation.record_interval): each is kept in
/// memory (about 0.8 kB) for the plots and written to the trajectory (about 1.3 kB).
pub const MAX_RECORDED_INSTANTS: f64 = 1e6;

/// A progress bar over the simulated time in ms, drawn only when stderr is a terminal.
fn progress_bar(end_time: f64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new((end_time * 1e3).max(1.0) as u64);
    let style = ProgressStyle::with_template(
        "simulating [{bar:30.cyan/blue}] {pos:>5}/{len} ms of simulated time ({elapsed})",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    bar.set_style(style);
    bar
}

/// The default output directory of a scenario: `handover-out/<name>`, the name checked to be a
/// plain directory name.
pub(crate) fn default_out(name: &str) -> Result<PathBuf, CliError> {
    let plain = !name.is_empty()
        && name != "."
        && name != ".."
        && name
            .chars()
            .all(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | '.' | '+'));
    if plain {
        Ok(Path::new("handover-out").join(name))
    } else {
        Err(CliError::bad_input(format!(
            "name = {name:?}: expected a name usable as a directory name (letters, digits, \
             `-`, `_`, `.`, `+`), or give --out DIR"
        )))
    }
}

/// Runs `handover run`.
pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let a = &args.scenario;
    let loaded = load(
        crate::load::source(a.scenario.as_deref(), a.preset.as_deref())?,
        &a.set,
    )?;
    let scenario = &loaded.scenario;
    let mut sim = loaded.build()?;
    let instants = scenario.timeline.end / scenario.simulation.record_interval;
    if instants > MAX_RECORDED_INSTANTS {
        return Err(CliError::from(loaded.bad_value(
            "simulation.record_interval",
            scenario.simulation.record_interval,
            &format!(
                "an interval of at least {:e} s: the run records every instant in memory \
                 (about 1 kB each) and at most {MAX_RECORDED_INSTANTS:e} of them \
                 (timeline.end / simulation.record_interval)",
                scenario.timeline.end / MAX_RECORDED_INSTANTS
            ),
        )));
    }
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => default_out(&scenario.name)?,
    };
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    // The outputs of an earlier run (a summary left there would make this run's partial
    // outputs look complete), deleted while the run goes on.
    let earlier = crate::output::remove_earlier_outputs(&dir)?;
    let progress = progress_bar(scenario.timeline.end);
    // trajectory.csv is formatted and written while the simulation runs; the rows are kept for
    // the plots and the report only.
    let stream = crate::output::TrajectoryStream::start(&dir);
    let mut recorder = Recorder::streaming(progress.clone(), stream, !args.no_plots);
    let clock = Instant::now();
    let report = sim.run(&mut recorder);
    let wall_time = clock.elapsed().as_secs_f64();
    progress.finish_and_clear();
    let summary = Summary::new(scenario, &sim, &report, wall_time);
    let record = RunRecord {
        summary: &summary,
        rows: &recorder.rows,
        events: &recorder.events,
    };
    let trajectory = match recorder.trajectory.take() {
        Some(stream) => TrajectoryCsv::streamed(stream),
        None => TrajectoryCsv::default(),
    };
    let files = outputs_with(trajectory, !args.no_plots, !args.no_report);
    let writing = Instant::now();
    let written = write_outputs(&dir, &files, &record);
    let writing = writing.elapsed().as_secs_f64();
    earlier.finish();
    let plots = written
        .written
        .iter()
        .filter(|f| f.ends_with(".png") || f.ends_with(".svg"))
        .count();
    // The summary first, then the data files in writing order, then the count of plots.
    let mut listed: Vec<String> = written
        .written
        .iter()
        .filter(|f| !(f.ends_with(".png") || f.ends_with(".svg")))
        .cloned()
        .collect();
    listed.sort_by_key(|f| f != "summary.json");
    if plots > 0 {
        listed.push(format!("{plots} plots"));
    }
    let mut listing = format!("{}/ ({})", dir.display(), listed.join(", "));
    let failed = written.failed_names();
    if !failed.is_empty() {
        listing.push_str(&format!("; NOT WRITTEN: {}", failed.join(", ")));
    }
    println!("{}", crate::summary::screen(&summary, &listing));
    println!(
        "  total wall time         {:.3} s (writing the outputs {writing:.3} s)",
        started.elapsed().as_secs_f64(),
    );
    let unwritten = || {
        format!(
            "{} of the outputs could not be written ({}; each error above{})",
            failed.len(),
            failed.join(", "),
            if failed.contains(&"summary.json") {
                ""
            } else {
                " and in summary.json's failed_outputs"
            }
        )
    };
    match &report.termination {
        Termination::Failed(_) => Err(CliError::SimulationFailed(format!(
            "{}; the outputs recorded up to then are in {}{}",
            summary.error.clone().unwrap_or_default(),
            dir.display(),
            if failed.is_empty() {
                String::new()
            } else {
                format!(" ({})", unwritten())
            }
        ))),
        _ if !failed.is_empty() => Err(CliError::OutputsFailed(format!(
            "{}, in {}",
            unwritten(),
            dir.display()
        ))),
        _ => Ok(()),
    }
}
