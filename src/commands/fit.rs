//! `graspbag fit DATASET --out models.json`: the generative models of each controller's (ε, ε̇)
//! dynamics from a dataset's converged segments (docs/design.md §5), merged, written atomically.
//!
//! Prints the models before and after merging, per controller; `--json` prints the same as JSON.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use anyhow::Context;
use learn::model::{FitSettings, MergeSettings};
use learn::offline::{ControllerModels, SegmentCounts, fit_dataset_with_progress};
use serde::Serialize;

use super::Outcome;
use crate::cli::FitArgs;

/// `fit --json`.
#[derive(Debug, Serialize)]
struct FitSummary<'a> {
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
    let (dataset, out) = (args.dataset.as_path(), args.out.as_path());
    super::refuse_out_file(out, &[dataset])?;
    let fit = FitSettings::default().with_regressor(args.regressor.regressor());
    let mut merge = MergeSettings::default();
    if let Some(n) = args.target_models {
        anyhow::ensure!(n > 0, "--target-models must be at least 1");
        merge = merge.with_target_models(n);
    }
    let bar = super::ProgressLine::new();
    let report = fit_dataset_with_progress(dataset, &fit, &merge, &|p| bar.report(p))
        .with_context(|| format!("fitting the models of {}", dataset.display()))?;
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
