//! `graspbag categorize DATASET --models models.json`: the haptic categories of a dataset's
//! grasps (docs/design.md §5): each trial's object label predicted from the models its probes
//! visit, from one grasp and from k pooled grasps of one label, with Wilson intervals, the
//! chance baseline and the confusion matrix. The models' labels are the categories.
//!
//! The grasps must not be the ones the models were fitted from (the accuracy would be
//! measured on the training data): fit on one dataset, categorize another.
//!
//! Grasps whose label the models do not know, or with no probe to categorise by, are counted
//! and left out; when no grasp is left, it is an error.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use learn::categories::{Categorizer, CategoryReport, POOLED_GRASPS};
use learn::model::ModelSet;
use learn::offline::{LogCounts, categorize_dataset};
use learn::state::EstimatorSettings;
use serde::Serialize;

use super::Outcome;
use crate::cli::CategorizeArgs;

/// `categorize --json`.
#[derive(Debug, Serialize)]
struct CategorizeSummary<'a> {
    dataset: &'a Path,
    models: &'a Path,
    /// The logged trials read, and left out (no ENDED, aborted, no probe in a segment).
    log: LogCounts,
    /// The accuracies.
    categories: &'a CategoryReport,
}

/// Runs the verb.
pub fn run(args: &CategorizeArgs) -> anyhow::Result<Outcome> {
    let (dataset, models) = (args.dataset.as_path(), args.models.as_path());
    let model_set = ModelSet::read(models)?;
    let categorizer = Categorizer::new(&model_set, EstimatorSettings::default())
        .with_context(|| format!("categorising by the models of {}", models.display()))?;
    let (report, log) = categorize_dataset(dataset, &categorizer, &POOLED_GRASPS)
        .with_context(|| format!("categorising the trials of {}", dataset.display()))?;
    anyhow::ensure!(
        report.categorized > 0,
        "{}: no grasp could be categorised: of {} logged trials ({} left out by the reading), {} \
         have no label among the models' ({}), {} no probe of a controller with models",
        dataset.display(),
        report.grasps,
        log.skipped,
        report.unknown_label,
        report.labels.join(", "),
        report.no_evidence
    );
    let mut stdout = std::io::stdout().lock();
    if args.json {
        let summary = CategorizeSummary {
            dataset,
            models,
            log,
            categories: &report,
        };
        serde_json::to_writer_pretty(&mut stdout, &summary)?;
        writeln!(stdout)?;
        return Ok(Outcome::Success);
    }
    writeln!(
        stdout,
        "{}: {} trials categorised by the {} models of {} (labels: {}); left out: {} with a label \
         the models do not know, {} without a probe to categorise by, {} not read (no ENDED, \
         aborted)",
        dataset.display(),
        report.categorized,
        model_set.models.len(),
        models.display(),
        report.labels.join(", "),
        report.unknown_label,
        report.no_evidence,
        log.skipped
    )?;
    writeln!(stdout)?;
    writeln!(
        stdout,
        "{:>8} {:>8} {:>10} {:>18} {:>8}",
        "grasps", "groups", "accuracy", "95% Wilson", "chance"
    )?;
    for p in &report.pooled {
        writeln!(
            stdout,
            "{:>8} {:>8} {:>9.1}% {:>18} {:>7.1}%",
            p.k,
            p.groups,
            100.0 * p.accuracy,
            format!(
                "[{:.1}, {:.1}]%",
                100.0 * p.accuracy_ci.0,
                100.0 * p.accuracy_ci.1
            ),
            100.0 * p.chance
        )?;
    }
    if let Some(one) = report.pooled.first() {
        writeln!(stdout)?;
        writeln!(stdout, "one grasp: true label (rows) named as (columns)")?;
        write!(stdout, "{:>12}", "")?;
        for l in &report.labels {
            write!(stdout, " {l:>10}")?;
        }
        writeln!(stdout)?;
        for (truth, row) in &one.confusion {
            write!(stdout, "{truth:>12}")?;
            for l in &report.labels {
                write!(stdout, " {:>10}", row[l])?;
            }
            writeln!(stdout)?;
        }
    }
    Ok(Outcome::Success)
}
