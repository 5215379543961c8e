//! One handler per verb, `<verb>::run(&<Verb>Args)`; each is a thin call into a library crate.

use std::io;

use crate::cli::Command;

mod experiment;
mod export;
mod fit;
mod ingest;
mod inspect;
mod learn;
mod quality;
mod replay;
mod simulate;

/// What a verb that did not fail reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything ran and every check held.
    Success,
    /// A check failed (`replay --require`): exit 1.
    CheckFailed,
}

/// Runs one verb.
pub fn run(command: &Command) -> anyhow::Result<Outcome> {
    match command {
        Command::Experiment(args) => experiment::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Ingest(args) => ingest::run(args),
        Command::Export(args) => export::run(args),
        Command::Fit(args) => fit::run(args),
        Command::Learn(args) => learn::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Quality(args) => quality::run(args),
    }
}

/// True when the error is a write to a closed pipe (`graspbag inspect … | head`): success.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        let io_kind = c.downcast_ref::<io::Error>().map(io::Error::kind);
        // serde_json's writer errors hide the io::Error from `source()`.
        let json_kind = c
            .downcast_ref::<serde_json::Error>()
            .and_then(serde_json::Error::io_error_kind);
        io_kind.or(json_kind) == Some(io::ErrorKind::BrokenPipe)
    })
}
