//! `graspbag replay`: predict how a policy does on recorded trials, and gate on it (docs/design.md §6).
//!
//! The requirements are parsed before anything is read (a bad EXPR is bad input, exit 2), the
//! replay runs ([`replay::replay`]), the per-trial rows go to `--out`, the summary to stdout (a
//! table, or `--json`), notes and the requirements' verdicts to stderr. An unknown PATH is bad
//! input too (exit 2, nothing printed); a requirement that does not hold makes the exit code 1.

use std::io::Write;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use learn::policy::{LearnedPolicy, PolicyFile};
use replay::{ReplayOptions, Requirement};
use schemas::topics::Topics;

use super::Outcome;
use crate::cli::ReplayArgs;

/// Runs the verb.
pub fn run(args: &ReplayArgs) -> anyhow::Result<Outcome> {
    let policy = args.policy.as_path();
    let requirements = args
        .require
        .iter()
        .map(|e| Requirement::parse(e))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(out) = &args.out {
        let mut given: Vec<&std::path::Path> = args.inputs.iter().map(|p| p.as_path()).collect();
        given.push(policy);
        let inputs = super::with_dataset_sources(&given);
        let inputs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
        super::refuse_out_file(out, &inputs)?;
    }
    let file =
        PolicyFile::read(policy).with_context(|| format!("--policy {}", policy.display()))?;
    let options = ReplayOptions::default()
        .with_topics(Topics::from(&args.topics))
        .with_controller(file.controller.unwrap_or_default())
        .with_seed(args.seed)
        .with_min_evaluable(args.min_evaluable)
        .with_replicates(args.replicates)
        .with_world(
            args.world
                .as_deref()
                .map(sim::WorldDoc::load)
                .transpose()
                .context("--world")?,
        );
    let options = match &args.behaviour {
        None => options,
        Some(path) => {
            let file = PolicyFile::read(path)
                .with_context(|| format!("--behaviour {}", path.display()))?;
            let bytes =
                std::fs::read(path).with_context(|| format!("--behaviour {}", path.display()))?;
            options.with_behaviour(replay::BehaviourFile {
                sha256: learn::sha256_hex(&bytes),
                file,
            })
        }
    };

    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} {pos} trials replayed {elapsed}")
            .expect("a valid template"),
    );
    let run = replay::replay(&LearnedPolicy::new(&file), &args.inputs, &options, &|n| {
        bar.set_position(n)
    })?;
    bar.finish_and_clear();

    let summary = run.summary(&options);
    let value = summary.to_json();
    let checked = requirements
        .iter()
        .map(|r| r.check(&value, options.min_evaluable))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(out) = &args.out {
        replay::table::write(out, &run.results)?;
    }

    let mut stderr = std::io::stderr().lock();
    for note in &summary.notes {
        writeln!(stderr, "note: {note}")?;
    }
    let mut stdout = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut stdout, &value)?;
        writeln!(stdout)?;
    } else {
        writeln!(
            stdout,
            "policy {} replayed against {} recordings",
            policy.display(),
            summary.recordings
        )?;
        write!(stdout, "{}", summary.to_table())?;
    }
    stdout.flush()?;
    let mut failed = false;
    for c in &checked {
        writeln!(stderr, "{c}")?;
        failed |= !c.holds;
    }
    Ok(if failed {
        Outcome::CheckFailed
    } else {
        Outcome::Success
    })
}
