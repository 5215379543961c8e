//! `graspbag learn DATASET --models models.json --out policy.json`: a switching policy learned
//! offline from a dataset's logged transitions (DESIGN.md §5).
//!
//! The log's choices are read back by DESIGN.md §2a and learned in batch
//! ([`learn::offline::learn_dataset`]). Re-probing the actions the log lacks is not built yet:
//! every transition is a logged one, and the command says so on stderr unless `--no-reprobe`
//! asks for logged transitions only. The policy's first controller is "random"; it states the
//! controller settings the dataset was recorded with when its sources agree on them.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use learn::model::ModelSet;
use learn::offline::{LogCounts, learn_dataset, manifest_controller};
use learn::qlearn::{BatchSettings, LearnSettings};
use serde::Serialize;

use super::Outcome;

/// `learn --json`.
#[derive(Debug, Serialize)]
struct LearnSummary<'a> {
    dataset: &'a Path,
    models: &'a Path,
    out: &'a Path,
    /// Trials read from the log, and those left out.
    log: LogCounts,
    /// Transitions learned from, by source.
    transitions: Transitions,
    /// Distinct states in the Q-table.
    states: usize,
    /// Batch sweeps made.
    sweeps: usize,
    /// Whether re-probing was asked for (it is not built yet).
    reprobe_requested: bool,
    seed: u64,
}

#[derive(Debug, Serialize)]
struct Transitions {
    log: usize,
    reprobe: usize,
}

/// Runs the verb.
pub fn run(
    dataset: &Path,
    models: &Path,
    out: &Path,
    no_reprobe: bool,
    seed: u64,
    json: bool,
) -> anyhow::Result<Outcome> {
    let model_set = ModelSet::read(models)?;
    let settings = LearnSettings::default();
    let run = learn_dataset(
        dataset,
        &model_set,
        &settings,
        &BatchSettings::default(),
        seed,
    )
    .with_context(|| format!("learning from {}", dataset.display()))?;
    if !no_reprobe {
        eprintln!(
            "graspbag: note: re-probing is not built yet; learning from the {} logged transitions only",
            run.transitions_log
        );
    }
    let mut policy = run.policy.clone();
    if let Some(controller) = manifest_controller(dataset)? {
        policy = policy.with_controller(controller);
    }
    policy.write(out)?;

    let mut stdout = std::io::stdout().lock();
    if json {
        let summary = LearnSummary {
            dataset,
            models,
            out,
            log: run.log,
            transitions: Transitions {
                log: run.transitions_log,
                reprobe: run.transitions_reprobe,
            },
            states: run.states,
            sweeps: run.batch.sweeps,
            reprobe_requested: !no_reprobe,
            seed,
        };
        serde_json::to_writer_pretty(&mut stdout, &summary)?;
        writeln!(stdout)?;
        return Ok(Outcome::Success);
    }
    writeln!(
        stdout,
        "{}: {} trials read ({} left out: no end, aborted or no segment), {} probes",
        dataset.display(),
        run.log.trials,
        run.log.skipped,
        run.log.probes
    )?;
    writeln!(
        stdout,
        "transitions: {} logged, {} re-probed; {} states, {} sweeps",
        run.transitions_log, run.transitions_reprobe, run.states, run.batch.sweeps
    )?;
    writeln!(stdout, "wrote {}", out.display())?;
    Ok(Outcome::Success)
}
