//! The `handover` command-line tool: parses the command line, runs it, prints an error once and
//! exits with its code (2 bad input, 3 a failed simulation, 4 outputs that could not be written, 1 a failed check
//! or anything else).

use clap::Parser;
use handover_cli::cli::Cli;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match handover_cli::execute(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", format!("{e:#}").replace('\n', "\nerror: "));
            e.exit_code()
        }
    }
}
