//! One handler per verb; each is a thin call into a library crate.

use std::io;

use crate::cli::Command;

mod experiment;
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
pub fn run(command: Command) -> anyhow::Result<Outcome> {
    match command {
        Command::Experiment {
            trials,
            model_trials,
            eval_trials,
            seed,
            out,
            json,
        } => experiment::run(trials, model_trials, eval_trials, seed, &out, json),
        Command::Simulate {
            trials,
            policy,
            seed,
            trials_per_session,
            out,
            json,
        } => simulate::run(trials, &policy, seed, trials_per_session, &out, json),
        Command::Inspect {
            recording,
            json,
            topics,
        } => inspect::run(&recording, &topics.into(), json),
        Command::Ingest {
            recordings,
            out,
            strict,
            topics,
        } => ingest::run(&recordings, &out, strict, topics.into()),
        Command::Fit {
            dataset,
            out,
            target_models,
            json,
        } => fit::run(&dataset, &out, target_models, json),
        Command::Learn {
            dataset,
            models,
            out,
            no_reprobe,
            max_reprobes,
            seed,
            json,
        } => learn::run(
            &dataset,
            &models,
            &out,
            (!no_reprobe).then_some(max_reprobes),
            seed,
            json,
        ),
        Command::Replay {
            policy,
            inputs,
            out,
            require,
            seed,
            json,
            topics,
        } => replay::run(
            &policy,
            &inputs,
            out.as_deref(),
            &require,
            seed,
            json,
            topics.into(),
        ),
        Command::Quality { file } => quality::run(&file),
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
