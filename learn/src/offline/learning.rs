//! Learning a policy from a dataset ([`learn_dataset`], `graspbag learn`): the logged transitions
//! of every logged trial plus the re-probed ones where the recordings can be re-probed, learned
//! in batch, and the policy file with its provenance ([`OfflineRun`]).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use super::reprobe::reprobe_trial;
use super::{
    LogCounts, LoggedSteps, OfflineError, ReprobeCounts, Reprobing, SessionReprober,
    for_each_logged_trial, for_each_logged_trial_with_logs, manifest,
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
    session: String,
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
        refused = match (session, &trial.log) {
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
        session: trial.session,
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
    let manifest = manifest(dir)?;
    // Summarised as they come (their order does not matter).
    let mut transitions = TransitionSet::new();
    let (log, reprobe) = read_transitions(dir, models, settings, reprobing, progress, |t| {
        t.logged
            .iter()
            .chain(&t.reprobed)
            .for_each(|x| transitions.push(x));
    })?;
    let sources: Vec<(&str, &str)> = manifest.source_ids().collect();
    let read = Read {
        log,
        reprobe,
        max_per_trial: reprobing.map(|r| r.max_per_trial),
    };
    learn_read(
        dir,
        models,
        settings,
        batch,
        seed,
        &sources,
        read,
        transitions,
        progress,
    )
}

/// What reading a dataset (or the parts of one) for learning counted.
struct Read {
    log: LogCounts,
    reprobe: ReprobeCounts,
    max_per_trial: Option<usize>,
}

/// Reads the trials of the dataset in `dir` in order, in batches, re-probing each where
/// `reprobing` can, and hands each trial's learning to `sink` in trial order.
fn read_transitions(
    dir: &Path,
    models: &ModelSet,
    settings: &LearnSettings,
    reprobing: Option<Reprobing<'_>>,
    progress: crate::Report<'_>,
    mut sink: impl FnMut(TrialLearning),
) -> Result<(LogCounts, ReprobeCounts), OfflineError> {
    use crate::Progress;
    if models.models.is_empty() {
        return Err(OfflineError::Empty {
            dir: dir.to_owned(),
            what: "nothing to learn with: the model set has no model".into(),
        });
    }
    let mut done = 0u64;
    progress(Progress::of("trials learned from", 0, None));
    let estimator = Estimator::new(models, settings.estimator);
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
            reprobe.add(&t.counts);
            if let Some(reason) = t.refused {
                *reprobe.not_reprobable.entry(reason.to_owned()).or_default() += 1;
            }
            sink(t);
            done += 1;
        }
        progress(Progress::of("trials learned from", done, None));
        Ok(())
    };
    let each = |trial: LoggedSteps| {
        pending.push(trial);
        if pending.len() == LEARN_BATCH {
            learn_from(&mut pending)?;
        }
        Ok(())
    };
    // Re-probing continues each trial from its log, rebuilt from the tables.
    let log = match reprobing {
        Some(_) => for_each_logged_trial_with_logs::<OfflineError>(dir, each)?,
        None => for_each_logged_trial::<OfflineError>(dir, each)?,
    };
    learn_from(&mut pending)?;
    Ok((log, reprobe))
}

/// Batch learning on what was read, and the policy file with its provenance: the one ending of
/// [`learn_dataset`] and [`merge_learn_parts`].
#[allow(clippy::too_many_arguments)]
fn learn_read(
    dir: &Path,
    models: &ModelSet,
    settings: &LearnSettings,
    batch: &BatchSettings,
    seed: u64,
    sources: &[(&str, &str)],
    read: Read,
    transitions: TransitionSet,
    progress: crate::Report<'_>,
) -> Result<OfflineRun, OfflineError> {
    let Read {
        log,
        reprobe,
        max_per_trial,
    } = read;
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
    progress(crate::Progress::of(
        "Q-table sweeps (batch learning)",
        0,
        None,
    ));
    let n_log = transitions.count_of(Source::Log);
    let n_reprobe = transitions.count_of(Source::Reprobe);
    let (table, report) = learn_set(&transitions, &settings.q, batch);
    let states = table.len();
    let mut counts = BTreeMap::from([
        ("trials".to_owned(), log.trials as u64),
        ("transitions_log".to_owned(), n_log as u64),
        ("transitions_reprobe".to_owned(), n_reprobe as u64),
        ("states".to_owned(), states as u64),
        ("sources".to_owned(), sources.len() as u64),
    ]);
    if let Some(max_per_trial) = max_per_trial {
        counts.insert("max_reprobes_per_trial".to_owned(), max_per_trial as u64);
    }
    let provenance = Provenance {
        method: "offline".into(),
        dataset_sha256: Some(dataset_sha256(sources.iter().copied())),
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

/// `graspbag learn --part`'s file format name.
pub const LEARN_PART_FORMAT: &str = "graspbag.learn-part";
/// Its version.
pub const LEARN_PART_VERSION: u32 = 1;

/// What learning read of one dataset, kept for a merge ([`learn_part`], [`merge_learn_parts`]):
/// each source's transitions, logged and re-probed, in trial order, and the counts. Parts of
/// disjoint datasets merge into the policy learned from the dataset of all their sources, byte
/// for byte (docs/design.md §5 Shards).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnPart {
    /// [`LEARN_PART_FORMAT`].
    pub format: String,
    /// [`LEARN_PART_VERSION`].
    pub version: u32,
    /// The sha256 of the models learned with ([`models_sha256`]).
    pub models_sha256: String,
    /// The cap on re-probes per trial; `None`: logged transitions only.
    pub max_reprobes_per_trial: Option<usize>,
    /// The trials read.
    pub log: LogCounts,
    /// What re-probing did.
    pub reprobe: ReprobeCounts,
    /// Per source, in the dataset's order.
    pub sources: Vec<SourceTransitions>,
}

/// One source's transitions in a [`LearnPart`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SourceTransitions {
    /// The session.
    pub session: String,
    /// The recording's sha256.
    pub sha256: String,
    /// Its `graspbag` metadata record's `controller` (null when none).
    pub controller: serde_json::Value,
    /// Its logged transitions, in trial order.
    pub logged: Vec<Transition>,
    /// Its re-probed transitions, in trial order.
    pub reprobed: Vec<Transition>,
}

/// What learning reads of the dataset in `dir`, for a later [`merge_learn_parts`] (arguments as
/// [`learn_dataset`]'s). Memory holds the part's transitions.
pub fn learn_part(
    dir: &Path,
    models: &ModelSet,
    settings: &LearnSettings,
    reprobing: Option<Reprobing<'_>>,
    progress: crate::Report<'_>,
) -> Result<LearnPart, OfflineError> {
    let manifest = manifest(dir)?;
    let mut sources: Vec<SourceTransitions> = manifest
        .sources
        .iter()
        .map(|s| SourceTransitions {
            session: s.session.clone(),
            sha256: s.sha256.clone(),
            controller: super::manifest::source_controller(&manifest, s).clone(),
            logged: Vec::new(),
            reprobed: Vec::new(),
        })
        .collect();
    let index: HashMap<String, usize> = sources
        .iter()
        .enumerate()
        .map(|(i, s)| (s.session.clone(), i))
        .collect();
    let mut unlisted = None;
    let (log, reprobe) =
        read_transitions(
            dir,
            models,
            settings,
            reprobing,
            progress,
            |t| match index.get(&t.session) {
                Some(&i) => {
                    sources[i].logged.extend(t.logged);
                    sources[i].reprobed.extend(t.reprobed);
                }
                None => {
                    unlisted.get_or_insert(t.session);
                }
            },
        )?;
    if let Some(session) = unlisted {
        return Err(OfflineError::Part {
            path: dir.to_owned(),
            what: format!("the tables hold session {session:?}, which the manifest does not list"),
        });
    }
    Ok(LearnPart {
        format: LEARN_PART_FORMAT.to_owned(),
        version: LEARN_PART_VERSION,
        models_sha256: models_sha256(models),
        max_reprobes_per_trial: reprobing.map(|r| r.max_per_trial),
        log,
        reprobe,
        sources,
    })
}

/// Learns from parts ([`learn_part`]) of disjoint datasets as [`learn_dataset`] learns from the
/// dataset of all their sources: the same policy, byte for byte. Each part comes with its file,
/// named in errors; the parts must have been read with `models` and one re-probing cap, and no
/// session may come twice. Returns the policy's run and the controller settings the sources
/// agree on ([`manifest_controller`](super::manifest_controller)).
pub fn merge_learn_parts(
    parts: Vec<(std::path::PathBuf, LearnPart)>,
    models: &ModelSet,
    settings: &LearnSettings,
    batch: &BatchSettings,
    seed: u64,
    progress: crate::Report<'_>,
) -> Result<(OfflineRun, Option<grasp::controller::ControllerSettings>), OfflineError> {
    let sha = models_sha256(models);
    let Some((dir, cap)) = parts
        .first()
        .map(|(path, part)| (path.clone(), part.max_reprobes_per_trial))
    else {
        return Err(OfflineError::Part {
            path: std::path::PathBuf::new(),
            what: "no part to merge".into(),
        });
    };
    let mut read = Read {
        log: LogCounts::default(),
        reprobe: ReprobeCounts::default(),
        max_per_trial: cap,
    };
    let mut sources: Vec<SourceTransitions> = Vec::new();
    let mut sessions = super::PartSessions::default();
    for (path, part) in parts {
        super::check_part_format(
            &path,
            (&part.format, part.version),
            (LEARN_PART_FORMAT, LEARN_PART_VERSION),
        )?;
        let what = if part.models_sha256 != sha {
            Some(format!(
                "read with other models (sha256 {}, these are {sha})",
                part.models_sha256
            ))
        } else if part.max_reprobes_per_trial != cap {
            Some(format!(
                "read with a re-probing cap of {:?}, the first part with {cap:?}",
                part.max_reprobes_per_trial
            ))
        } else {
            None
        };
        if let Some(what) = what {
            return Err(OfflineError::Part { path, what });
        }
        sessions.claim(&path, part.sources.iter().map(|s| s.session.as_str()))?;
        read.log.add(&part.log);
        read.reprobe.add(&part.reprobe);
        sources.extend(part.sources);
    }
    // The order of a dataset of all of them: by session (the manifest's order).
    sources.sort_by(|a, b| a.session.cmp(&b.session));
    let mut transitions = TransitionSet::new();
    for s in &sources {
        s.logged
            .iter()
            .chain(&s.reprobed)
            .for_each(|x| transitions.push(x));
    }
    let controller = super::manifest::agreed_controller(sources.iter().map(|s| &s.controller));
    let ids: Vec<(&str, &str)> = sources
        .iter()
        .map(|s| (s.session.as_str(), s.sha256.as_str()))
        .collect();
    let run = learn_read(
        &dir,
        models,
        settings,
        batch,
        seed,
        &ids,
        read,
        transitions,
        progress,
    )?;
    Ok((run, controller))
}
