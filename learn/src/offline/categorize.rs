//! `graspbag categorize`: the haptic categories of a dataset's logged trials
//! ([`crate::categories`]).

use std::path::Path;

use super::{LogCounts, OfflineError, for_each_logged_trial};
use crate::categories::{Categorizer, CategoryReport, Tally};

/// Categorises every logged trial of the dataset `dir` (streamed, in (session, trial_id) order:
/// the order grasps of one label pool in), pooled k at a time for each k of `ks`; with what the
/// reading handed on and left out.
pub fn categorize_dataset(
    dir: &Path,
    categorizer: &Categorizer,
    ks: &[usize],
) -> Result<(CategoryReport, LogCounts), OfflineError> {
    let mut tally = Tally::new(categorizer);
    let counts = for_each_logged_trial::<OfflineError>(dir, |trial| {
        tally.add(trial.label.as_deref(), trial.steps.iter().map(|(o, _)| o));
        Ok(())
    })?;
    Ok((tally.report(ks), counts))
}
