//! `handover run`: simulate, record, write the outputs, print the summary.

use crate::cli::RunArgs;
use crate::error::CliError;
use crate::load::{load, Source};
use crate::output::{outputs, write_atomically, RunRecord};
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
fn default_out(name: &str) -> Result<PathBuf, CliError> {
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
             `-`, `_`, `.`), or give --out DIR"
        )))
    }
}

/// Runs `handover run`.
pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let a = &args.scenario;
    let loaded = load(
        Source::new(a.scenario.as_deref(), a.preset.as_deref())?,
        &a.set,
    )?;
    let scenario = &loaded.scenario;
    let mut sim = loaded.build()?;
    let instants = scenario.timeline.end / scenario.simulation.record_interval;
    if instants > MAX_RECORDED_INSTANTS {
        return Err(loaded.bad_value(
            "simulation.record_interval",
            scenario.simulation.record_interval,
            &format!(
                "an interval of at least {:e} s: the run records every instant in memory \
                 (about 1 kB each) and at most {MAX_RECORDED_INSTANTS:e} of them \
                 (timeline.end / simulation.record_interval)",
                scenario.timeline.end / MAX_RECORDED_INSTANTS
            ),
        ));
    }
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => default_out(&scenario.name)?,
    };
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    // A summary left by an earlier run would make this run's partial outputs look complete.
    match std::fs::remove_file(dir.join("summary.json")) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(anyhow::Error::from(e)
                .context(format!(
                    "cannot replace {}",
                    dir.join("summary.json").display()
                ))
                .into())
        }
        _ => {}
    }
    let progress = progress_bar(scenario.timeline.end);
    let mut recorder = Recorder::new(sim.model, progress.clone());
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
    let files = outputs(!args.no_plots);
    let writing = Instant::now();
    for output in &files {
        write_atomically(&dir, output.as_ref(), &record)?;
    }
    let plots = files.len() - 3;
    let listing = format!(
        "{}/ (summary.json, events.csv, trajectory.csv{})",
        dir.display(),
        if plots > 0 {
            format!(", {plots} plots")
        } else {
            String::new()
        }
    );
    println!("{}", summary.screen(&listing));
    println!(
        "  total wall time         {:.3} s (writing the outputs {:.3} s)",
        started.elapsed().as_secs_f64(),
        writing.elapsed().as_secs_f64()
    );
    match &report.termination {
        Termination::Failed(_) => Err(CliError::SimulationFailed(format!(
            "{}; the outputs recorded up to then are in {}",
            summary.error.unwrap_or_default(),
            dir.display()
        ))),
        _ => Ok(()),
    }
}
