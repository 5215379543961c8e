//! `graspbag learn DATASET --models models.json --out policy.json`: a switching policy learned
//! offline from a dataset's logged transitions (docs/design.md §5).
//!
//! The log's choices are read back by docs/design.md §2a and learned in batch
//! ([`learn::offline::learn_dataset`]), with the re-probed transitions of the actions the log
//! lacks wherever the recording can be re-probed (`--no-reprobe`: logged transitions only;
//! `--max-reprobes N`: at most N re-probes a trial).
//! Re-probing continues each trial from its log as the tables hold it, in the world of its
//! recording's metadata record as the manifest keeps it ([`replay::input::DatasetReprobers`]):
//! the recordings themselves are not read, and may have moved (a mesh object's file is looked
//! for beside the recording, where the manifest says it is). Trials that cannot be re-probed
//! are counted by reason. The policy's first controller is "random";
//! it states the controller settings the dataset was recorded with when its sources agree on
//! them.
//!
//! In shards (docs/design.md §5 Shards): `learn DATASET --models M --part FILE` writes what
//! learning read of one dataset (its logged and re-probed transitions) instead of a policy, and
//! `learn --merge FILE... --models M --out policy.json` learns from the parts of disjoint
//! datasets: byte for byte the policy of one dataset of all their sources.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use learn::model::ModelSet;
use learn::offline::{
    LearnPart, LogCounts, ReprobeCounts, Reprobing, learn_dataset_with_progress, learn_part,
    manifest_controller, merge_learn_parts,
};
use learn::qlearn::{BatchSettings, LearnSettings};
use serde::Serialize;

use super::Outcome;
use crate::cli::LearnArgs;

/// `learn --json`.
#[derive(Debug, Serialize)]
struct LearnSummary<'a> {
    /// The dataset, or the first part merged.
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
    let models = args.models.as_path();
    let (mut max_reprobes, seed, json) = (args.max_reprobes_per_trial(), args.seed, args.json);
    let model_set = ModelSet::read(models)?;
    let settings = LearnSettings::default();
    let bar = super::ProgressLine::new();
    let (dataset, run, controller) = match &args.dataset {
        Some(dataset) => {
            let out = args.out.as_deref().or(args.part.as_deref());
            let inputs = super::with_dataset_sources(&[dataset, models]);
            super::refuse_out_file(
                out.expect("clap: --out or --part"),
                &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
            )?;
            let reprobers = match max_reprobes {
                None => None,
                Some(_) => {
                    let world = args
                        .world
                        .as_deref()
                        .map(sim::WorldDoc::load)
                        .transpose()
                        .context("--world")?;
                    Some(
                        replay::input::DatasetReprobers::open(dataset, world).with_context(
                            || format!("re-probing the dataset {}", dataset.display()),
                        )?,
                    )
                }
            };
            let reprobing =
                reprobers
                    .as_ref()
                    .zip(max_reprobes)
                    .map(|(sessions, max_per_trial)| Reprobing {
                        sessions: sessions as &dyn learn::offline::SessionSource,
                        max_per_trial,
                    });
            if let Some(part) = &args.part {
                let read = learn_part(dataset, &model_set, &settings, reprobing, &|p| {
                    bar.report(p)
                })
                .with_context(|| format!("learning from {}", dataset.display()))?;
                drop(bar);
                super::write_part(&read, part)?;
                let mut stdout = std::io::stdout().lock();
                writeln!(
                    stdout,
                    "{}: {} trials read, {} re-probes; wrote {}",
                    dataset.display(),
                    read.log.trials,
                    read.reprobe.reprobes,
                    part.display()
                )?;
                return Ok(Outcome::Success);
            }
            let run = learn_dataset_with_progress(
                dataset,
                &model_set,
                &settings,
                &BatchSettings::default(),
                seed,
                reprobing,
                &|p| bar.report(p),
            )
            .with_context(|| format!("learning from {}", dataset.display()))?;
            (dataset.as_path(), run, manifest_controller(dataset)?)
        }
        None => {
            let out = args.out.as_deref().expect("clap: --out with --merge");
            let mut inputs: Vec<&Path> = args.merge.iter().map(PathBuf::as_path).collect();
            inputs.push(models);
            super::refuse_out_file(out, &inputs)?;
            let mut parts = Vec::new();
            for path in &args.merge {
                parts.push((path.clone(), super::read_part::<LearnPart>(path)?));
            }
            max_reprobes = parts[0].1.max_reprobes_per_trial;
            let (run, controller) = merge_learn_parts(
                parts,
                &model_set,
                &settings,
                &BatchSettings::default(),
                seed,
                &|p| bar.report(p),
            )
            .context("merging the parts of `learn --part`")?;
            (inputs[0], run, controller)
        }
    };
    drop(bar);
    let out = args.out.as_deref().expect("clap: --out unless --part");
    let mut policy = run.policy.clone();
    if let Some(controller) = controller {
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
