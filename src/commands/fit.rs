//! `graspbag fit DATASET --out models.json`: the generative models of each controller's (ε, ε̇)
//! dynamics from a dataset's converged segments (docs/design.md §5), merged, written atomically.
//!
//! Prints the models before and after merging, per controller; `--json` prints the same as JSON.
//!
//! In shards (docs/design.md §5 Shards): `fit DATASET --part FILE` writes what fitting read of
//! one dataset (each converged segment's sufficient statistics) instead of models, and
//! `fit --merge FILE... --out models.json` fits the models of the parts of disjoint datasets,
//! byte for byte those of one dataset of all their sources.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use learn::model::{FitSettings, MergeSettings};
use learn::offline::{
    ControllerModels, FitPart, SegmentCounts, fit_dataset_with_progress, fit_part, merge_fit_parts,
};
use serde::Serialize;

use super::Outcome;
use crate::cli::FitArgs;

/// `fit --json`.
#[derive(Debug, Serialize)]
struct FitSummary<'a> {
    /// The dataset, or the first part merged.
    dataset: &'a Path,
    out: &'a Path,
    /// What the dataset held.
    dataset_counts: SegmentCounts,
    /// Segments given to the builder, skipped (too few finite observations), models before and
    /// after merging.
    models: learn::model::ModelCounts,
    /// Models before and after merging, per controller.
    per_controller: BTreeMap<String, ControllerModels>,
    /// The merge rule used.
    merge: MergeSettings,
}

/// Runs the verb.
pub fn run(args: &FitArgs) -> anyhow::Result<Outcome> {
    let fit = FitSettings::default().with_regressor(args.regressor.regressor());
    if let (Some(dataset), Some(part)) = (&args.dataset, &args.part) {
        super::refuse_out_file(part, &[dataset])?;
        let read = fit_part(dataset, &fit)
            .with_context(|| format!("reading the segments of {}", dataset.display()))?;
        super::write_part(&read, part)?;
        let mut stdout = std::io::stdout().lock();
        writeln!(
            stdout,
            "{}: {} converged segments of {} sources; wrote {}",
            dataset.display(),
            read.counts.converged,
            read.sources.len(),
            part.display()
        )?;
        return Ok(Outcome::Success);
    }
    let out = args.out.as_deref().expect("clap: --out unless --part");
    let mut merge = MergeSettings::default();
    if let Some(n) = args.target_models {
        anyhow::ensure!(n > 0, "--target-models must be at least 1");
        merge = merge.with_target_models(n);
    }
    let bar = super::ProgressLine::new();
    let (dataset, report) = match &args.dataset {
        Some(dataset) => {
            super::refuse_out_file(out, &[dataset])?;
            let report = fit_dataset_with_progress(dataset, &fit, &merge, &|p| bar.report(p))
                .with_context(|| format!("fitting the models of {}", dataset.display()))?;
            (dataset.as_path(), report)
        }
        None => {
            let inputs: Vec<&Path> = args.merge.iter().map(PathBuf::as_path).collect();
            super::refuse_out_file(out, &inputs)?;
            let mut parts = Vec::new();
            for path in &args.merge {
                parts.push((path.clone(), super::read_part::<FitPart>(path)?));
            }
            let report = merge_fit_parts(parts, &fit, &merge, &|p| bar.report(p))
                .context("merging the parts of `fit --part`")?;
            (inputs[0], report)
        }
    };
    drop(bar);
    learn::write_models(&report.models, out)?;

    let counts = report.models.counts;
    let per_controller: BTreeMap<String, ControllerModels> = report
        .per_controller
        .iter()
        .map(|(c, m)| (c.as_str().to_owned(), *m))
        .collect();
    let mut stdout = std::io::stdout().lock();
    if args.json {
        let summary = FitSummary {
            dataset,
            out,
            dataset_counts: report.counts,
            models: counts,
            per_controller,
            merge,
        };
        serde_json::to_writer_pretty(&mut stdout, &summary)?;
        writeln!(stdout)?;
        return Ok(Outcome::Success);
    }
    let d = &report.counts;
    writeln!(
        stdout,
        "{}: {} trials, {} segments, {} converged ({} with an object label)",
        dataset.display(),
        d.trials,
        d.segments,
        d.converged,
        d.labelled
    )?;
    writeln!(
        stdout,
        "models: {} before merging ({} converged segments with fewer than {} finite observations skipped), {} after",
        counts.before, counts.skipped, fit.min_observations, counts.after
    )?;
    writeln!(
        stdout,
        "{:<10} {:>7} {:>7}",
        "controller", "before", "after"
    )?;
    for (c, m) in &report.per_controller {
        writeln!(stdout, "{:<10} {:>7} {:>7}", c.as_str(), m.before, m.after)?;
    }
    writeln!(stdout, "wrote {}", out.display())?;
    Ok(Outcome::Success)
}
