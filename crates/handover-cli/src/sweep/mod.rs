//! `handover sweep SWEEP.toml`: many full simulations of one base scenario with some keys varied
//! (a grid, or seeded random samples), in parallel, streamed to `results.csv` in sample order,
//! resumable, with outcome maps and a text summary; on one machine, or split into shards
//! (`--shard K/N`, `--shard auto` in a SLURM job array) merged by `handover sweep-merge`.
//!
//! A sweep file:
//!
//! ```toml
//! name = "cap-duration"
//! base = { preset = "fig1" }          # or { file = "my-scenario.toml" }, relative to this file
//! mode = "grid"                       # or "random", with `samples` and `seed`
//! [set]                               # fixed overrides of every sample (dotted keys)
//! "contact.friction" = "coulomb"
//! [[vary]]
//! key = "receiver.load_cap"
//! range = { from = 0.0, to = 0.1, count = 6 }   # or values = [...]; random: uniform/normal
//! [[vary]]
//! key = "giver.strategy"
//! values = ["receiver-initiated", "giver-initiated"]
//! [map]
//! x = "receiver.load_cap"
//! y = "timeline.transfer_duration"
//! value = "giver_release_time"        # optional: a numeric column to map too
//! ```
//!
//! Each sample's overrides go through the same loading and validation as `--set`; a sample that
//! is invalid or whose simulation fails is a row with its error, not the end of the sweep.
//! Results are deterministic whatever the number of jobs or shards (random samples draw from a
//! generator seeded by the seed and the sample's index); wall times go to `timings.csv` so that
//! `results.csv` of a resumed or merged sweep is byte for byte that of an uninterrupted one.
//!
//! - [`spec`]: the sweep file and its checks;
//! - [`sample`]: [`Sweep`], its samples by index and its hash;
//! - [`run`]: running a sweep or a shard, resuming;
//! - [`shard`]: which samples a shard owns, and its manifest;
//! - [`merge`]: checking and merging shards;
//! - [`summary`]: [`finish`], every output derived from a complete `results.csv`.

pub mod merge;
pub mod run;
pub mod sample;
pub mod shard;
pub mod spec;
pub mod summary;

pub use merge::{merge, MergeReport};
pub use run::{run_sweep, SweepOptions, SweepReport, RESULT_COLUMNS};
pub use sample::{Sweep, DEFAULT_MAX_SAMPLES, HASH_COLUMN};
pub use shard::{Manifest, Shard};
pub use spec::{Base, MapSpec, Mode, Range, SweepSpec, Vary};
pub use summary::{finish, summarise, Table};

use crate::cli::{SweepArgs, SweepMergeArgs};
use crate::error::CliError;

/// Worker threads: `--jobs`, else `SLURM_CPUS_PER_TASK` when set, else all cores (0).
fn jobs(given: Option<usize>) -> Result<usize, CliError> {
    if let Some(n) = given {
        return Ok(n);
    }
    match std::env::var("SLURM_CPUS_PER_TASK") {
        Ok(text) => match text.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(n),
            _ => Err(CliError::bad_input(format!(
                "SLURM_CPUS_PER_TASK={text}: expected a whole number ≥ 1 (or give --jobs N)"
            ))),
        },
        Err(_) => Ok(0),
    }
}

/// `handover sweep`.
pub fn sweep_command(args: &SweepArgs) -> Result<(), CliError> {
    let shard = match args.shard.as_deref() {
        None => Shard::WHOLE,
        Some("auto") => {
            Shard::from_slurm(|name| std::env::var(name).ok()).map_err(CliError::bad_input)?
        }
        Some(text) => Shard::parse(text).map_err(CliError::bad_input)?,
    };
    let jobs = jobs(args.jobs)?;
    let sweep = Sweep::read(&args.file)?;
    sweep.check_size(args.max_samples.unwrap_or(DEFAULT_MAX_SAMPLES))?;
    let out = match &args.out {
        Some(out) => out.clone(),
        None => {
            // The sweep's name, checked to be a plain directory name, as a run's is.
            let dir = crate::run::default_out(&sweep.name).map_err(|e| match e {
                CliError::BadInput(lines) => CliError::BadInput(
                    lines
                        .into_iter()
                        .map(|l| format!("{}: {l}", args.file.display()))
                        .collect(),
                ),
                other => other,
            })?;
            if shard == Shard::WHOLE {
                dir
            } else {
                dir.join(format!("shard-{}-of-{}", shard.index, shard.count))
            }
        }
    };
    let options = SweepOptions {
        out: out.clone(),
        jobs,
        resume: args.resume,
        no_plots: args.no_plots,
        shard,
    };
    let report = run_sweep(&sweep, &options)?;
    if let Some(summary) = &report.summary {
        print!("{summary}");
    }
    let of = if shard == Shard::WHOLE {
        String::new()
    } else {
        format!(
            "shard {}: {} of its {} samples (of {}) run; ",
            shard.text(),
            report.ran,
            report.owned,
            report.total
        )
    };
    println!(
        "{of}{} of {} runs in {:.2} s ({:.1} runs/s); results in {}",
        report.ran,
        report.owned,
        report.wall_time,
        report.ran as f64 / report.wall_time.max(1e-9),
        out.join("results.csv").display()
    );
    if let Some((t1, used)) = report.transfer_prefix {
        println!(
            "{used} of the runs went on from the base's run up to the start of the transfer (t_start = {} s), simulated once: they differ from it only in what their receiver does from then on",
            handover::scenario::short_number(t1)
        );
    }
    if let Some((t0, used)) = report.shared_prefix {
        println!(
            "{used} of the runs went on from the base's run up to the receiver's arrival (t_0 = {} s), simulated once: they differ from it only in their receiver",
            handover::scenario::short_number(t0)
        );
    }
    if shard != Shard::WHOLE {
        println!(
            "merge the {} shards with `handover sweep-merge DIR... --out DIR`",
            shard.count
        );
    }
    Ok(())
}

/// `handover sweep-merge`.
pub fn merge_command(args: &SweepMergeArgs) -> Result<(), CliError> {
    let report = merge(&args.dirs, &args.out, args.no_plots)?;
    print!("{}", report.summary);
    println!(
        "merged {} shards of sweep {} ({} samples); results in {}",
        report.shards,
        report.name,
        report.samples,
        args.out.join("results.csv").display()
    );
    Ok(())
}
