//! The `graspbag` binary: parses the command line, runs one verb, maps its outcome to an exit code.
//!
//! Exit codes (docs/design.md §7): 0 success, 1 a check that failed (`replay --require`), 2 bad input
//! or usage. A closed pipe is success. Data goes to stdout, diagnostics to stderr.

mod cli;
mod commands;
mod figures;

use std::process::ExitCode;

use clap::Parser;

use crate::cli::Cli;
use crate::commands::Outcome;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match commands::run(&cli.command) {
        Ok(Outcome::Success) => ExitCode::SUCCESS,
        Ok(Outcome::CheckFailed) => ExitCode::from(1),
        Err(e) if commands::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("graspbag: error: {}", commands::message(&e));
            ExitCode::from(2)
        }
    }
}
