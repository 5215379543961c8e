//! Learning a policy from a dataset ([`learn_dataset`], `graspbag learn`): the logged transitions
//! of every logged trial plus the re-probed ones where the recordings can be re-probed, learned
//! in batch, and the policy file with its provenance ([`OfflineRun`]).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use super::reprobe::reprobe_trial;
use super::{
    LogCounts, LoggedSteps, OfflineError, ReprobeCounts, Reprobing, SessionReprober,
    for_each_logged_trial, manifest,
};
use crate::model::ModelSet;
use crate::policy::{FirstController, ModelsSource, PolicyFile, Provenance};
use crate::qlearn::{BatchReport, BatchSettings, LearnSettings, Source, TransitionSet, learn_set};
use crate::qlearn::{Transition, transitions_from_steps};
use crate::state::Estimator;
use crate::{dataset_sha256, models_sha256};
use rayon::prelude::*;

/// Trials learned from at once, in parallel (memory holds one batch of trials and their
/// re-probes).
pub const LEARN_BATCH: usize = 256;

/// What one logged trial teaches: its logged transitions, its re-probed ones, what re-probing
/// did, or why it could not be re-probed.
struct TrialLearning {
    logged: Vec<Transition>,
    reprobed: Vec<Transition>,
    counts: ReprobeCounts,
    refused: Option<&'static str>,
}

/// The transitions of one logged trial, re-probed where `reprobing` can.
fn learn_from_trial(
    trial: LoggedSteps,
    reprobing: Option<Reprobing<'_>>,
    session: Option<&SessionReprober>,
    estimator: &Estimator,
) -> TrialLearning {
    let mut counts = ReprobeCounts::default();
    let mut reprobed = Vec::new();
    let mut refused = None;
    if let Some(reprobing) = reprobing {
        let logged = session.and_then(|s| s.trials.get(&trial.trial_id));
        refused = match (session, logged) {
            (Some(s), Some(logged)) => match &s.reprober {
                Err(e) => Some(e.name()),
                Ok(_) if logged.object.is_none() => Some("unknown_object"),
                Ok(reprober) => {
                    reprobe_trial(
                        &trial.steps,
                        logged,
                        reprober.as_ref(),
                        estimator,
                        reprobing.max_per_trial,
                        &mut counts,
                        &mut reprobed,
                    );
                    None
                }
            },
            _ => Some("no_recording"),
        };
    }
    let logged = transitions_from_steps(trial.steps, trial.score, estimator, Source::Log, 0);
    TrialLearning {
        logged,
        reprobed,
        counts,
        refused,
    }
}

/// What [`learn_dataset`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineRun {
    /// The learned policy (first controller random, controller settings unstated: the caller
    /// adds those it knows, from the dataset's metadata).
    pub policy: PolicyFile,
    /// The trials read.
    pub log: LogCounts,
    /// Transitions from the log.
    pub transitions_log: usize,
    /// Transitions from re-probing.
    pub transitions_reprobe: usize,
    /// Re-probing's counts.
    pub reprobe: ReprobeCounts,
    /// Distinct states in the Q-table.
    pub states: usize,
    /// Batch learning's report.
    pub batch: BatchReport,
}

/// Learns a policy from the logged transitions of the dataset in `dir` under `models`, plus
/// the re-probed ones of the trials `reprobing` can continue (module docs; `None`: logged
/// transitions only); `seed` is recorded in the provenance (batch learning itself draws
/// nothing).
pub fn learn_dataset(
    dir: &Path,
    models: &ModelSet,
    settings: &LearnSettings,
    batch: &BatchSettings,
    seed: u64,
    reprobing: Option<Reprobing<'_>>,
) -> Result<OfflineRun, OfflineError> {
    learn_dataset_with_progress(
        dir,
        models,
        settings,
        batch,
        seed,
        reprobing,
        &crate::silent,
    )
}

/// [`learn_dataset`], reporting its progress (trials learned from, then the batch sweeps) to
/// `progress` (`graspbag learn`'s progress bar).
pub fn learn_dataset_with_progress(
    dir: &Path,
    models: &ModelSet,
    settings: &LearnSettings,
    batch: &BatchSettings,
    seed: u64,
    reprobing: Option<Reprobing<'_>>,
    progress: crate::Report<'_>,
) -> Result<OfflineRun, OfflineError> {
    use crate::Progress;
    let manifest = manifest(dir)?;
    if models.models.is_empty() {
        return Err(OfflineError::Empty {
            dir: dir.to_owned(),
            what: "nothing to learn with: the model set has no model".into(),
        });
    }
    let mut done = 0u64;
    progress(Progress::of("trials learned from", 0, None));
    let estimator = Estimator::new(models, settings.estimator);
    // Kept compactly; the logged ones first, then the re-probed ones, each in trial order.
    let mut transitions = TransitionSet::new();
    let mut reprobed = TransitionSet::new();
    let mut reprobe = ReprobeCounts::default();
    // Trials are read one at a time and learned from in batches, each batch's trials in
    // parallel; their transitions are kept in trial order, so the result does not depend on
    // the number of threads, and memory holds one batch of trials.
    let mut pending: Vec<LoggedSteps> = Vec::with_capacity(LEARN_BATCH);
    // The sessions of the batch before, kept while the next one continues them.
    let mut sessions: HashMap<String, Option<Arc<SessionReprober>>> = HashMap::new();
    let mut learn_from = |pending: &mut Vec<LoggedSteps>| -> Result<(), OfflineError> {
        if let Some(r) = reprobing {
            let mut now = HashMap::new();
            for trial in pending.iter() {
                if now.contains_key(&trial.session) {
                    continue;
                }
                let s = match sessions.remove(&trial.session) {
                    Some(s) => s,
                    None => r.sessions.session(&trial.session).map_err(|reason| {
                        OfflineError::Recording {
                            session: trial.session.clone(),
                            reason,
                        }
                    })?,
                };
                now.insert(trial.session.clone(), s);
            }
            sessions = now;
        }
        let learned: Vec<TrialLearning> = std::mem::take(pending)
            .into_par_iter()
            .map(|trial| {
                let session = sessions.get(&trial.session).cloned().flatten();
                learn_from_trial(trial, reprobing, session.as_deref(), &estimator)
            })
            .collect();
        for t in learned {
            t.logged.iter().for_each(|x| transitions.push(x));
            t.reprobed.iter().for_each(|x| reprobed.push(x));
            reprobe.add(&t.counts);
            if let Some(reason) = t.refused {
                *reprobe.not_reprobable.entry(reason.to_owned()).or_default() += 1;
            }
            done += 1;
        }
        progress(Progress::of("trials learned from", done, None));
        Ok(())
    };
    let log = for_each_logged_trial::<OfflineError>(dir, |trial| {
        pending.push(trial);
        if pending.len() == LEARN_BATCH {
            learn_from(&mut pending)?;
        }
        Ok(())
    })?;
    learn_from(&mut pending)?;
    if log.trials == 0 {
        return Err(OfflineError::Empty {
            dir: dir.to_owned(),
            what: format!(
                "nothing to learn: no trial with an ENDED that was not aborted and a probe in a \
                 segment ({} left out)",
                log.skipped
            ),
        });
    }
    progress(Progress::of("Q-table sweeps (batch learning)", 0, None));
    let n_log = transitions.len();
    let n_reprobe = reprobed.len();
    transitions.append(reprobed);
    let (table, report) = learn_set(&transitions, &settings.q, batch);
    let states = table.len();
    let mut counts = BTreeMap::from([
        ("trials".to_owned(), log.trials as u64),
        ("transitions_log".to_owned(), n_log as u64),
        ("transitions_reprobe".to_owned(), n_reprobe as u64),
        ("states".to_owned(), states as u64),
        ("sources".to_owned(), manifest.sources.len() as u64),
    ]);
    if let Some(r) = reprobing {
        counts.insert("max_reprobes_per_trial".to_owned(), r.max_per_trial as u64);
    }
    let provenance = Provenance {
        method: "offline".into(),
        dataset_sha256: Some(dataset_sha256(manifest.source_ids())),
        seeds: BTreeMap::from([("learn".to_owned(), seed)]),
        counts,
        models: Some(ModelsSource {
            method: "file".into(),
            sha256: models_sha256(models),
            ..ModelsSource::default()
        }),
        world: BTreeMap::new(),
    };
    let policy = PolicyFile::learned(
        FirstController::Random,
        models.clone(),
        settings.estimator,
        table,
        settings.q,
    )
    .with_provenance(provenance);
    Ok(OfflineRun {
        policy,
        log,
        transitions_log: n_log,
        transitions_reprobe: n_reprobe,
        reprobe,
        states,
        batch: report,
    })
}
