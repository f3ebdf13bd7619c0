//! The command line (clap).

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Exact planar simulation and control of object hand-overs between two dual-fingered robot
/// hands (Psomopoulou & Doulgeri, "Human-inspired object load transfer in hand-over tasks").
#[derive(Debug, Parser)]
#[command(name = "handover", version)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a scenario and write its summary, events, trajectory and plots.
    Run(RunArgs),
    /// Settle a scenario's stages and check the paper's equilibrium relations (9)-(23).
    Check(ScenarioArgs),
    /// List the embedded presets.
    Presets,
    /// Print a preset as TOML.
    Show(ShowArgs),
    /// Run many simulations of a base scenario with keys varied (grid or random), in parallel,
    /// streamed to results.csv; resumable; with outcome maps.
    Sweep(SweepArgs),
    /// Merge the shards of a sweep (`sweep --shard K/N`) into the outputs of the whole sweep,
    /// after checking that each shard is there once, complete and of the same sweep.
    SweepMerge(SweepMergeArgs),
    /// Serve a page on 127.0.0.1 where you are the receiver: the simulation runs in real time
    /// and your mouse or keys set the receiver's load and grip; each try can be saved as a
    /// recording.
    Live(LiveArgs),
}

/// Arguments of `live`.
#[derive(Debug, Args)]
pub struct LiveArgs {
    /// The port on 127.0.0.1 (0: a free one, chosen by the system).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// The preset a new page starts with (one with a receiver; the page can choose another).
    #[arg(long, value_name = "NAME", default_value = "fig1")]
    pub preset: String,
}

/// Arguments of `sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The sweep file (TOML): base scenario, varied keys, map.
    #[arg(value_name = "SWEEP.toml")]
    pub file: PathBuf,
    /// Output directory [default: handover-out/<sweep name>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads [default: SLURM_CPUS_PER_TASK when set, else all cores].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Continue an interrupted sweep (or shard): skip the runs already in results.csv; refuse
    /// a results.csv of another sweep.
    #[arg(long)]
    pub resume: bool,
    /// Skip the maps (PNG and SVG) and report.html.
    #[arg(long)]
    pub no_plots: bool,
    /// Run only shard K of N: the samples i with i mod N = K - 1, into their own directory
    /// [default: handover-out/<sweep name>/shard-K-of-N]. `auto`: K and N of a SLURM job-array
    /// task (SLURM_ARRAY_TASK_ID relative to SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_COUNT).
    #[arg(long, value_name = "K/N|auto")]
    pub shard: Option<String>,
    /// Refuse sweeps of more samples than this [default: 1000000]; `1e7` is accepted.
    #[arg(long, value_name = "N", value_parser = parse_count)]
    pub max_samples: Option<usize>,
}

/// A count: a whole number, also written as `1e7`.
fn parse_count(text: &str) -> Result<usize, String> {
    let expected = || format!("`{text}`: expected a whole number ≥ 1, such as 5000000 or 5e6");
    if let Ok(n) = text.parse::<usize>() {
        return if n >= 1 { Ok(n) } else { Err(expected()) };
    }
    match text.parse::<f64>() {
        Ok(x) if x >= 1.0 && x.fract() == 0.0 && x < 1.8e19 => Ok(x as usize),
        _ => Err(expected()),
    }
}

/// Arguments of `sweep-merge`.
#[derive(Debug, Args)]
pub struct SweepMergeArgs {
    /// The shards' output directories (each with manifest.json and results.csv).
    #[arg(value_name = "DIR", required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where to write the merged sweep.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Skip the maps (PNG and SVG).
    #[arg(long)]
    pub no_plots: bool,
}

/// Which scenario: a file, a preset, or (neither) the paper's Fig. 1; then overrides.
#[derive(Debug, Args)]
pub struct ScenarioArgs {
    /// A scenario file (TOML). Without it and without --preset: the paper's Fig. 1 (`fig1`).
    #[arg(value_name = "SCENARIO.toml")]
    pub scenario: Option<PathBuf>,
    /// An embedded preset (see `handover presets`).
    #[arg(long, value_name = "NAME", conflicts_with = "scenario")]
    pub preset: Option<String>,
    /// Override a scenario key by its dotted path, e.g. `object.mass=0.1`,
    /// `giver.strategy=giver-initiated`, `giver.placements[0].contact_height=-0.006`. VALUE is
    /// read as a TOML value, or else as a string. Repeatable; applied in order.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Arguments of `run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory [default: handover-out/<scenario name>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Skip the plots (PNG and SVG), the poses figure and report.html.
    #[arg(long)]
    pub no_plots: bool,
    /// Skip report.html (the animated, self-contained page of the run).
    #[arg(long)]
    pub no_report: bool,
}

/// Arguments of `show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// The preset's name.
    pub name: String,
    /// Print the complete scenario, every key with its value, instead of the preset's file.
    #[arg(long)]
    pub full: bool,
}
