//! `graspbag learn DATASET --models models.json --out policy.json`: a switching policy learned
//! offline from a dataset's logged transitions (DESIGN.md §5).
//!
//! The log's choices are read back by DESIGN.md §2a and learned in batch
//! ([`learn::offline::learn_dataset`]), with the re-probed transitions of the actions the log
//! lacks wherever the recording can be re-probed (`--no-reprobe`: logged transitions only;
//! `--max-reprobes N`: at most N re-probes a trial).
//! Re-probing reads the dataset's recordings (the manifest's sources, as `graspbag replay`
//! does, [`replay::input`]): a recording whose `graspbag` metadata record describes a world
//! gets a [`sim::Simulator`] of it as its re-prober, and its trials with a known object are
//! handed to learning as [`grasp::trial::LoggedTrial`]s. When the recordings cannot be read
//! (moved, changed), the command says so on stderr and learns from the logged transitions. The policy's first controller is "random"; it states the
//! controller settings the dataset was recorded with when its sources agree on them.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use learn::model::ModelSet;
use learn::offline::{
    LogCounts, ReprobeCounts, Reprobers, Reprobing, SessionReprober, learn_dataset,
    manifest_controller,
};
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
pub fn run(
    dataset: &Path,
    models: &Path,
    out: &Path,
    max_reprobes: Option<usize>,
    seed: u64,
    json: bool,
) -> anyhow::Result<Outcome> {
    let model_set = ModelSet::read(models)?;
    let settings = LearnSettings::default();
    let reprobers = if max_reprobes.is_none() {
        None
    } else {
        match reprobers_of(dataset) {
            Ok(r) => Some(r),
            Err(e) => {
                eprintln!(
                    "graspbag: warning: cannot re-probe ({e:#}); learning from the logged transitions only"
                );
                None
            }
        }
    };
    let run = learn_dataset(
        dataset,
        &model_set,
        &settings,
        &BatchSettings::default(),
        seed,
        reprobers
            .as_ref()
            .zip(max_reprobes)
            .map(|(sessions, max_per_trial)| Reprobing {
                sessions,
                max_per_trial,
            }),
    )
    .with_context(|| format!("learning from {}", dataset.display()))?;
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
    }
    writeln!(stdout, "wrote {}", out.display())?;
    Ok(Outcome::Success)
}

/// The re-probers of the dataset's recordings (module docs).
fn reprobers_of(dataset: &Path) -> anyhow::Result<Reprobers> {
    let mut reprobers = Reprobers::new();
    let topics = schemas::topics::Topics::default();
    for path in replay::input::expand_inputs(&[dataset.to_owned()])? {
        let recording = replay::input::read_recording(&path, &topics)?;
        let Ok(world) = recording.world else { continue };
        let simulator = sim::Simulator::new(world)?;
        let trials = recording
            .trials
            .into_iter()
            .filter(|t| t.log.object.is_some())
            .map(|t| (t.trial_id, t.log))
            .collect();
        reprobers.insert(
            recording.session,
            SessionReprober {
                reprober: Box::new(simulator),
                trials,
            },
        );
    }
    Ok(reprobers)
}
