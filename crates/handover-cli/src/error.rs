//! The tool's errors and their exit codes.

use std::process::ExitCode;

/// Exit code of bad input: a scenario or option the tool cannot use.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code of a simulation that failed (diverged, non-finite, constraint violation).
pub const EXIT_SIMULATION_FAILED: u8 = 3;
/// Exit code of a run that completed but could not write some of its output files (each listed
/// on stderr and, unless it is the summary itself, in `summary.json`'s `failed_outputs`).
pub const EXIT_OUTPUTS_FAILED: u8 = 4;
/// Exit code of an equilibrium check with a failing relation, or of any other failure.
pub const EXIT_FAILURE: u8 = 1;

/// An error of the tool. Its `Display` is the whole message, one problem a line.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: every line names where (file, line and column, or `--set`), the key, the value
    /// and what was expected.
    #[error("{}", .0.join("\n"))]
    BadInput(Vec<String>),
    /// The simulation failed; the outputs recorded up to then were written.
    #[error("{0}")]
    SimulationFailed(String),
    /// Some output files could not be written; the others were.
    #[error("{0}")]
    OutputsFailed(String),
    /// The equilibrium check found relations that do not hold.
    #[error("{0}")]
    CheckFailed(String),
    /// Anything else (writing the outputs, say).
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl CliError {
    /// Bad input with a single message.
    pub fn bad_input(message: impl Into<String>) -> Self {
        CliError::BadInput(vec![message.into()])
    }

    /// The process exit code for this error.
    pub fn exit_code(&self) -> ExitCode {
        ExitCode::from(match self {
            CliError::BadInput(_) => EXIT_BAD_INPUT,
            CliError::SimulationFailed(_) => EXIT_SIMULATION_FAILED,
            CliError::OutputsFailed(_) => EXIT_OUTPUTS_FAILED,
            CliError::CheckFailed(_) | CliError::Other(_) => EXIT_FAILURE,
        })
    }
}
