//! `graspbag learn DATASET --models models.json --out policy.json`: a switching policy learned
//! offline from a dataset's logged transitions (docs/design.md §5).
//!
//! The log's choices are read back by docs/design.md §2a and learned in batch
//! ([`learn::offline::learn_dataset`]), with the re-probed transitions of the actions the log
//! lacks wherever the recording can be re-probed (`--no-reprobe`: logged transitions only;
//! `--max-reprobes N`: at most N re-probes a trial).
//! Re-probing reads the dataset's recordings on the topics they were ingested with
//! ([`replay::input::DatasetReprobers`], one recording at a time as learning reaches its trials);
//! when they cannot be read (moved, changed) the command fails (exit 2) and says so:
//! `--no-reprobe` learns from the logged transitions alone. Trials
//! that cannot be re-probed are counted by reason. The policy's first controller is "random";
//! it states the controller settings the dataset was recorded with when its sources agree on
//! them.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use learn::model::ModelSet;
use learn::offline::{
    LogCounts, ReprobeCounts, Reprobing, learn_dataset_with_progress, manifest_controller,
};
use learn::qlearn::{BatchSettings, LearnSettings};
use serde::Serialize;

use super::Outcome;
use crate::cli::LearnArgs;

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
    /// Whether re-probing was asked for.
    reprobe_requested: bool,
    /// What re-probing did.
    reprobe: ReprobeCounts,
    /// The cap on re-probes per logged trial (`None` with `--no-reprobe`).
    max_reprobes_per_trial: Option<usize>,
    seed: u64,
}

#[derive(Debug, Serialize)]
struct Transitions {
    log: usize,
    reprobe: usize,
}

/// Runs the verb.
pub fn run(args: &LearnArgs) -> anyhow::Result<Outcome> {
    let (dataset, models, out) = (
        args.dataset.as_path(),
        args.models.as_path(),
        args.out.as_path(),
    );
    let (max_reprobes, seed, json) = (args.max_reprobes_per_trial(), args.seed, args.json);
    let inputs = super::with_dataset_sources(&[dataset, models]);
    super::refuse_out_file(
        out,
        &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let model_set = ModelSet::read(models)?;
    let settings = LearnSettings::default();
    let reprobers = match max_reprobes {
        None => None,
        Some(_) => Some(
            replay::input::DatasetReprobers::open(dataset).with_context(|| {
                format!(
                    "re-probing reads the recordings of {} (or learn with --no-reprobe)",
                    dataset.display()
                )
            })?,
        ),
    };
    let bar = super::ProgressLine::new();
    let run = learn_dataset_with_progress(
        dataset,
        &model_set,
        &settings,
        &BatchSettings::default(),
        seed,
        reprobers
            .as_ref()
            .zip(max_reprobes)
            .map(|(sessions, max_per_trial)| Reprobing {
                sessions: sessions as &dyn learn::offline::SessionSource,
                max_per_trial,
            }),
        &|p| bar.report(p),
    )
    .with_context(|| format!("learning from {}", dataset.display()))?;
    drop(bar);
    let mut policy = run.policy.clone();
    if let Some(controller) = manifest_controller(dataset)? {
        policy = policy.with_controller(controller);
    }
    learn::write_policy(&policy, out)?;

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
            reprobe_requested: max_reprobes.is_some(),
            reprobe: run.reprobe,
            max_reprobes_per_trial: max_reprobes,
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
    if let Some(max_reprobes) = max_reprobes {
        writeln!(
            stdout,
            "re-probing: {} trials re-probable, {} re-probes ({} refused, {} over the cap of {} a trial)",
            run.reprobe.trials,
            run.reprobe.reprobes,
            run.reprobe.failed,
            run.reprobe.capped,
            max_reprobes
        )?;
        for (reason, n) in &run.reprobe.not_reprobable {
            writeln!(stdout, "  {n} trials not re-probable: {reason}")?;
        }
    }
    writeln!(stdout, "wrote {}", out.display())?;
    Ok(Outcome::Success)
}
