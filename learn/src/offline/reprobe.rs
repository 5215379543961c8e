//! Re-probing logged trials (docs/design.md §5): the re-probers a caller hands in per session
//! ([`Reprobers`], [`SessionReprober`]), how much to re-probe ([`Reprobing`]), what it did
//! ([`ReprobeCounts`]), and the re-probed transitions of one logged trial — every legal action
//! the log did not take at a decision point, continued by [`grasp::policies::Explore`].

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use grasp::log::LoggedTrial;
use grasp::policies::Explore;
use grasp::trial::{Action, Observation, ReprobeError, Reprober};
use serde::Serialize;

use crate::qlearn::{Transition, transitions_from_reprobe};
use crate::state::{DecisionTracker, Estimator};

/// The default cap on re-probes per logged trial (module docs); see docs/results.md (Offline
/// learning).
pub const DEFAULT_MAX_REPROBES_PER_TRIAL: usize = 12;

/// Where and how much to re-probe (module docs).
#[derive(Clone, Copy)]
pub struct Reprobing<'a> {
    /// The sessions that can be re-probed.
    pub sessions: &'a dyn SessionSource,
    /// At most this many re-probes per logged trial, the earliest decision points first.
    pub max_per_trial: usize,
}

/// One session's re-prober, or why it has none. The trials it continues are the dataset's, their
/// logs rebuilt from the tables ([`super::for_each_logged_trial_with_logs`]).
pub struct SessionReprober {
    /// The re-prober (the session's world), or why the session cannot be re-probed.
    pub reprober: Result<Box<dyn Reprober>, ReprobeError>,
}

/// The sessions that can be re-probed, by session name, all in memory.
pub type Reprobers = HashMap<String, Arc<SessionReprober>>;

/// Where re-probing finds a session's re-prober, as learning reaches the session's trials (in
/// the dataset's order): all in memory ([`Reprobers`]), or built from the dataset's manifest on
/// demand (replay's `DatasetReprobers`).
pub trait SessionSource: Sync {
    /// The session's re-prober; `None` when the dataset holds no such recording; why not when it
    /// cannot be had (naming the file).
    fn session(&self, name: &str) -> Result<Option<Arc<SessionReprober>>, String>;
}

impl SessionSource for Reprobers {
    fn session(&self, name: &str) -> Result<Option<Arc<SessionReprober>>, String> {
        Ok(self.get(name).cloned())
    }
}

/// What re-probing did.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct ReprobeCounts {
    /// Logged trials that could be re-probed.
    pub trials: usize,
    /// Logged trials that could not, by reason: a [`ReprobeError::name`] ("no_world",
    /// "unknown_object", …), or "no_recording" when the session has no re-prober.
    pub not_reprobable: BTreeMap<String, usize>,
    /// Re-probes run.
    pub reprobes: usize,
    /// Re-probes the re-prober refused.
    pub failed: usize,
    /// Re-probes left out by the per-trial cap.
    pub capped: usize,
}

impl ReprobeCounts {
    /// Adds another trial's counts.
    pub fn add(&mut self, other: &ReprobeCounts) {
        self.trials += other.trials;
        for (reason, n) in &other.not_reprobable {
            *self.not_reprobable.entry(reason.clone()).or_default() += n;
        }
        self.reprobes += other.reprobes;
        self.failed += other.failed;
        self.capped += other.capped;
    }
}

/// The re-probed transitions of one logged trial (module docs).
pub(super) fn reprobe_trial(
    steps: &[(Observation, Option<Action>)],
    logged: &LoggedTrial,
    reprober: &dyn Reprober,
    estimator: &Estimator,
    max_reprobes: usize,
    counts: &mut ReprobeCounts,
    out: &mut Vec<Transition>,
) {
    counts.trials += 1;
    let mut tracker = DecisionTracker::new();
    let mut done = 0;
    for (obs, action) in steps {
        let decision = tracker.observe(estimator, obs);
        if let Some(Action::Switch(_)) = action {
            tracker.switched();
        }
        let (Some(decision), Some(taken)) = (decision, action) else {
            continue;
        };
        for alternative in decision.legal_actions() {
            if alternative == *taken {
                continue;
            }
            if done == max_reprobes {
                counts.capped += 1;
                continue;
            }
            done += 1;
            let mut policy = Explore::new();
            match reprober.reprobe(logged, obs.probe_index, alternative, &mut policy) {
                Ok(record) => {
                    counts.reprobes += 1;
                    out.extend(transitions_from_reprobe(
                        &record,
                        obs.probe_index,
                        estimator,
                    ));
                }
                Err(_) => counts.failed += 1,
            }
        }
    }
}
