//! the trials table as offline learning reads it: each trial's object label, end reason and score,
//! by (session, trial id) — what both the fit's segments ([`super::read_segments`]) and the
//! logged trials ([`super::for_each_logged_trial`]) need of a trial.

use std::collections::HashMap;
use std::path::Path;

use arrow_array::{Float64Array, StringArray, UInt32Array};
use schemas::dataset::{Table, TableKind};

use super::OfflineError;

/// A trial's row of the trials table, as learning needs it.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TrialOutcome {
    pub(super) label: Option<String>,
    pub(super) end_reason: Option<String>,
    pub(super) score: f64,
}

/// (session, trial id) → what is known of the trial.
pub(super) type Trials = HashMap<String, HashMap<u32, TrialOutcome>>;

pub(super) fn read_trials(dir: &Path) -> Result<Trials, OfflineError> {
    let mut table = Table::open(
        dir,
        TableKind::Trials,
        &["session", "trial_id", "object_label", "end_reason", "score"],
    )?;
    let mut trials: Trials = HashMap::new();
    while let Some(batch) = table.next_batch() {
        let batch = batch?;
        let session = batch.column::<StringArray>("session", "utf8")?;
        let trial = batch.column::<UInt32Array>("trial_id", "uint32")?;
        let label = batch.column::<StringArray>("object_label", "utf8")?;
        let end = batch.column::<StringArray>("end_reason", "utf8")?;
        let score = batch.column::<Float64Array>("score", "double")?;
        for i in 0..batch.rows() {
            let s = session.str(i)?;
            let row = TrialOutcome {
                label: label.opt(i).filter(|l| !l.is_empty()).map(str::to_owned),
                end_reason: end.opt(i).map(str::to_owned),
                score: score.get(i)?,
            };
            let id = trial.get(i)?;
            match trials.get_mut(s) {
                Some(m) => {
                    m.insert(id, row);
                }
                None => {
                    trials.insert(s.to_owned(), HashMap::from([(id, row)]));
                }
            }
        }
    }
    Ok(trials)
}
