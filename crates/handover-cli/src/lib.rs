//! The `handover` command-line tool, as a library: the `main` of `src/main.rs` only parses the
//! command line and calls [`execute`].
//!
//! - [`load`]: scenario files, presets and `--set` overrides, with located error messages;
//! - [`presets`]: the embedded presets (the files of `scenarios/`);
//! - [`record`]: the observer that records a run;
//! - [`summary`]: the result of a run (`summary.json`, the screen summary);
//! - [`output`]: the output files, one format per file behind the [`output::Output`] trait;
//! - [`run`], [`check`], [`sweep`] (with `sweep-merge`; its maps in [`sweep_map`] and its page
//!   in [`sweep_report`]), [`live`] (the web server of `handover live`): the subcommands.

pub mod check;
pub mod cli;
pub mod error;
pub mod live;
pub mod load;
pub mod output;
pub mod presets;
pub mod record;
pub mod run;
pub mod summary;
pub mod sweep;
pub mod sweep_map;
pub mod sweep_report;

use cli::{Cli, Command};
use error::CliError;

/// Carries out a parsed command line.
pub fn execute(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Run(args) => run::run(args),
        Command::Check(args) => check::check(args),
        Command::Sweep(args) => sweep::sweep_command(args),
        Command::SweepMerge(args) => sweep::merge_command(args),
        Command::Live(args) => live::live(args),
        Command::Presets => {
            let width = presets::PRESETS
                .iter()
                .map(|p| p.name.len())
                .max()
                .unwrap_or(0);
            for p in &presets::PRESETS {
                println!("{:<width$}  {}", p.name, p.description());
            }
            Ok(())
        }
        Command::Show(args) => {
            let preset = presets::find(&args.name).ok_or_else(|| {
                CliError::bad_input(format!(
                    "unknown preset `{}`: expected one of {}",
                    args.name,
                    presets::names()
                ))
            })?;
            if args.full {
                let loaded = load::load(load::source(None, Some(preset.name))?, &[])?;
                let text = toml::to_string_pretty(&loaded.scenario)
                    .map_err(|e| CliError::Other(e.into()))?;
                print!("{text}");
            } else {
                print!("{}", preset.text);
            }
            Ok(())
        }
    }
}
