//! Offline learning from a dataset directory — the Parquet tables of docs/design.md §4 that
//! `graspbag ingest` writes.
//!
//! - [`read_segments`] / [`fit_dataset`] (`graspbag fit`): every **converged** segment of
//!   the segments table becomes a [`SegmentObservations`] of its probes' (ε, ε̇) from
//!   the probes table (pairs with a non-finite ε or ε̇ left out — ε̇ is NaN at a segment's first
//!   probe), labelled with its trial's `object_label` from the trials table ("" and a missing or
//!   null label are unknown); then [`build`].
//! - [`for_each_logged_trial`] / [`learn_dataset`] (`graspbag learn`): every trial with an
//!   ENDED event (a non-null `end_reason`, not "aborted") as its probes' (observation, action)
//!   pairs, the log's choices read back by docs/design.md §2a — after probe k the choice is
//!   `Switch(X)` when a segment of X starts at k + 1, `Terminate` when the trial ended
//!   "terminated" at k (its last probe) before the 50th probe, and `Keep` otherwise; no action
//!   after the last probe. Their transitions ([`transitions_from_steps`], source `log`) are learned
//!   in batch ([`learn_batch`]).
//! - Re-probing ([`Reprobers`], docs/design.md §5): for a logged trial whose recording can be
//!   re-probed (its session has a `graspbag` metadata record and the trial's object is known;
//!   the caller hands in a [`SessionSource`] of each session's [`Reprober`] — replay's
//!   `DatasetReprobers` builds it from the manifest's metadata record as learning reaches the
//!   session — and each trial's [`LoggedTrial`] is rebuilt from the tables
//!   ([`for_each_logged_trial_with_logs`]), so that memory holds the logs of one batch of trials
//!   and no recording is read), at each
//!   decision point of the logged trial ([`DecisionTracker`]) before its last probe, every legal
//!   action the log did not take there (Switch to each other controller; Terminate at a
//!   converged probe; Keep at a q change) is re-probed once, and the continuation's transitions
//!   from that decision on ([`transitions_from_reprobe`], source `reprobe`) join the logged ones.
//!   The continuation policy is the behaviour policy [`Explore`] (seeded per trial by the
//!   re-prober): offline Q-learning is off-policy, so the continuation only has to visit states
//!   the way the log's own behaviour does, and it needs no Q-table while the table is still being
//!   learned. The work is capped at [`Reprobing::max_per_trial`] re-probes per trial, the
//!   earliest decision points first (default [`DEFAULT_MAX_REPROBES_PER_TRIAL`], `graspbag learn
//!   --max-reprobes`), so learning stays fast; a re-probe that fails (the re-prober's
//!   [`grasp::trial::ReprobeError`]) is counted and skipped.
//!
//! Reading is streamed by record batch, and only the columns used are read (the heavy
//! `contacts` column only when re-probing). What is kept is what learning needs: the trials'
//! labels, end reasons and scores (and objects, when re-probing), the segments' controllers and
//! probe ranges, the converged segments' observations (for fitting), one batch of trials' steps
//! and logs at a time (for learning). Columns are found by name and must have the types of §4; an error names
//! the file and the column (and the row, for a bad value).
//!
//! Probes outside every segment (null `segment`: before the first ACTIVATED, or idle between a
//! CONVERGED and the next ACTIVATED) are no observation of any controller and are skipped; the
//! choice after the last probe before such a gap is read from the next segment's start as if the
//! gap were not there.
//!
//! [`SegmentObservations`]: crate::model::SegmentObservations
//! [`build`]: crate::model::build
//! [`transitions_from_steps`]: crate::qlearn::transitions_from_steps
//! [`learn_batch`]: crate::qlearn::learn_batch
//! [`Reprober`]: grasp::trial::Reprober
//! [`LoggedTrial`]: grasp::log::LoggedTrial
//! [`DecisionTracker`]: crate::state::DecisionTracker
//! [`transitions_from_reprobe`]: crate::qlearn::transitions_from_reprobe
//! [`Explore`]: grasp::policies::Explore

use std::path::PathBuf;

use schemas::dataset::MANIFEST_FILE;

mod categorize;
mod learning;
mod logged;
mod manifest;
mod reprobe;
mod segments;
mod trials;

#[cfg(test)]
mod tests;

pub use categorize::categorize_dataset;
pub use learning::{
    LEARN_PART_FORMAT, LEARN_PART_VERSION, LearnPart, OfflineRun, SourceTransitions, learn_dataset,
    learn_dataset_with_progress, learn_part, merge_learn_parts,
};
pub use logged::{LogCounts, LoggedSteps, for_each_logged_trial, for_each_logged_trial_with_logs};
pub use manifest::{agreed_controller, manifest, manifest_controller, source_controller};
pub use reprobe::{
    DEFAULT_MAX_REPROBES_PER_TRIAL, ReprobeCounts, Reprobers, Reprobing, SessionReprober,
    SessionSource,
};
pub use segments::{
    ControllerModels, DatasetSegments, FIT_PART_FORMAT, FIT_PART_VERSION, FitPart, FitReport,
    SegmentCounts, SourceFits, fit_dataset, fit_dataset_with_progress, fit_part, merge_fit_parts,
    read_segments,
};

/// Refuses a part (`fit --part`, `learn --part`) at `path` whose format or version is not
/// `want`.
fn check_part_format(
    path: &std::path::Path,
    (format, version): (&str, u32),
    want: (&str, u32),
) -> Result<(), OfflineError> {
    if (format, version) == want {
        return Ok(());
    }
    Err(OfflineError::Part {
        path: path.to_owned(),
        what: format!(
            "not a {} of version {} (format {format:?}, version {version})",
            want.0, want.1
        ),
    })
}

/// The sessions of the parts of a merge, each with the part that holds it: a session in two
/// parts is refused, naming both.
#[derive(Default)]
struct PartSessions(std::collections::HashMap<String, PathBuf>);

impl PartSessions {
    fn claim<'a>(
        &mut self,
        path: &std::path::Path,
        sessions: impl IntoIterator<Item = &'a str>,
    ) -> Result<(), OfflineError> {
        for session in sessions {
            if let Some(other) = self.0.insert(session.to_owned(), path.to_owned()) {
                return Err(OfflineError::Part {
                    path: path.to_owned(),
                    what: format!(
                        "session {session:?} is also in {}: parts must come from disjoint \
                         datasets",
                        other.display()
                    ),
                });
            }
        }
        Ok(())
    }
}

/// What can go wrong reading a dataset; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    /// A table or the manifest could not be read, or is not of docs/design.md §4's types
    /// (the error names the file, and the column and row where it applies).
    #[error(transparent)]
    Dataset(#[from] schemas::error::Error),
    /// The dataset holds nothing to fit or learn from (or the models nothing to learn with).
    #[error("{}: {what}", dir.display())]
    Empty {
        /// The dataset directory (or the models file).
        dir: PathBuf,
        /// What is missing.
        what: String,
    },
    /// The dataset has no manifest.json.
    #[error("{}: no {MANIFEST_FILE}: not a dataset", dir.display())]
    NoManifest {
        /// The directory.
        dir: PathBuf,
    },
    /// A part to merge (`learn --part`, `fit --part`) does not fit with the others.
    #[error("{}: {what}", path.display())]
    Part {
        /// The part's file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// Re-probing could not read a session's recording ([`SessionSource`]'s error, which names
    /// the file).
    #[error("re-probing the trials of session {session:?}: {reason}")]
    Recording {
        /// The session.
        session: String,
        /// Why (the reader's message).
        reason: String,
    },
}
