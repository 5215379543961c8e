//! # replay — validate a policy against recordings before it goes on the hardware
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md; "the paper" is
//! docs/paper.md.
//!
//! Walks every recorded trial under a policy (docs/design.md §6): while the policy's choice — the
//! first controller, then the action after each probe, given the observation the log makes
//! (ε, ε̇ from the recorded contacts, convergence from the CONVERGED events) — agrees with the
//! log's, replay follows the log; at the first disagreement it re-probes: the scene is rebuilt
//! from the recording (its object and the `graspbag` metadata record's world; the measured
//! contacts projected onto the object; the segment's probes replayed into the controller's
//! memory) and the policy runs on to the end in the simulator, through
//! [`grasp::trial::Reprober`]. Where a recording cannot be re-probed (no metadata record, an
//! unknown object) the trial is counted not evaluable from that point: replay never guesses.
//!
//! The result is one [`TrialResult`] per trial ([`table`] writes them as Parquet) and a
//! [`Summary`]: the policy's predicted fraction above 0.8 and mean score (over evaluable
//! trials) beside the log's, with Wilson intervals, per object family too, each with the trials
//! and decisions it rests on; the same figures estimated from the log alone by importance
//! sampling and doubly robust ([`Estimate`], from the recording's behaviour policy); the
//! calibration of the re-prober's world against the recordings ([`Calibration`]: the recorded
//! contacts against its measurement model, the log's own choices re-probed); the decisions by
//! how they were made (agreed with the log, re-probed, not evaluable); the fallbacks.
//! [`Requirement`] checks `--require` expressions against it.
//!
//! ```no_run
//! use learn::policy::{LearnedPolicy, PolicyFile};
//! let file = PolicyFile::read("policy.json".as_ref())?;
//! let options = replay::ReplayOptions::default()
//!     .with_controller(file.controller.unwrap_or_default());
//! let run = replay::replay(&LearnedPolicy::new(&file), &["sessions/explore-s1-0000".into()],
//!                          &options, &|_| {})?;
//! let summary = run.summary(&options);
//! println!("{}", summary.to_table());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Decisions the contract left open are written where the code makes them (and gathered in
//! docs/decisions.md): [`input`] (what a dataset stands for), `walk.rs` (the first controller,
//! illegal Terminates, the log running out, seeds), `summary.rs` (what the figures cover, the
//! intervals), `require.rs` (the grammar, thin evidence). Also made here:
//!
//! - **Controllers.** The observations use the policy's ℓ and re-probing runs the policy's
//!   controllers (δ, ℓ, gains, curvature prior; the defaults when the file states none), in the
//!   world — hand, objects, noise, seed — of the recording's metadata record. When the
//!   recording's controllers differ on δ or ℓ, the summary's `notes` say so (the logged
//!   CONVERGED events stay the truth for the log's probes).
//! - **Seeds.** `seed` seeds only the policy's trial seeds in recordings without a world. The
//!   policy's trial seeds otherwise come from the
//!   recording's simulator seed and the trial id (what `simulate` handed the policy), so a
//!   policy replayed against recordings it made agrees at every decision; re-probed
//!   continuations draw their noise from a stream of (recording seed, trial, probe, action).
//! - **Work.** Recordings are read one after the other, each streamed a batch of trials at a
//!   time ([`ingest::TrialReader`]) on a thread of its own, so that memory holds three batches of
//!   trials and their results, not the recording; the trials of a batch are walked in parallel
//!   (rayon); the output does not depend on the number of threads.

#![deny(missing_docs)]

mod error;
pub mod input;
mod require;
mod summary;
pub mod table;
mod walk;

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use grasp::controller::ControllerSettings;
use grasp::show::real;
use rayon::prelude::*;
use schemas::topics::Topics;

pub use crate::error::{Error, RequireError};
pub use crate::require::{MIN_EVALUABLE, Requirement};
pub use crate::summary::{
    BEYOND_REACH_TOLERANCE, Calibration, ContactCalibration, ControllerNote, Decisions, Estimate,
    FamilyFigures, Figures, RESIDUAL_BIAS_TOLERANCE, RESIDUAL_RMS_TOLERANCE, SCORE_BIAS_TOLERANCE,
    Summary, Trials, ks_distance,
};
pub use crate::walk::{
    Behaviour, Choice, DecisionCounts, Disagreement, NotEvaluable, OffPolicyTrial, PolicyOutcome,
    ReplayPolicy, Source, TrialResult,
};

use crate::walk::RecordingContext;

/// How to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// The topics of the recording protocol, for recordings named directly (a dataset's
    /// sources are read on the topics they were ingested with).
    pub topics: Topics,
    /// The controller settings the policy assumes (observations' ℓ, re-probing's controllers).
    pub controller: ControllerSettings,
    /// Seeds the policy's trial seeds in recordings without a world.
    pub seed: u64,
    /// The fewest evaluable trials a requirement may rest on ([`MIN_EVALUABLE`]).
    pub min_evaluable: u64,
    /// Whether to compute the off-policy estimates (`is`, `dr`; the DR's re-probes cost time)
    /// and the contact residuals. Without them every trial's terms fail as `not_asked`.
    pub off_policy: bool,
    /// Re-probes averaged into each V̂ of the doubly-robust estimate ([`DR_REPLICATES`]): more
    /// lower its variance, at a re-probe each.
    pub replicates: u32,
    /// The policy file that made the recordings whose metadata record names one (by sha256).
    pub behaviour: Option<BehaviourFile>,
    /// The world to re-probe in, in place of each recording's own (`--world`): a robot's
    /// recording without a metadata record becomes re-probable with it.
    pub world: Option<sim::WorldDoc>,
}

/// A policy file handed to replay as the behaviour policy of the recordings that name it
/// (`graspbag replay --behaviour FILE`): the metadata record carries only its name and sha256.
#[derive(Debug, Clone, PartialEq)]
pub struct BehaviourFile {
    /// The lowercase hex sha256 of the file's bytes.
    pub sha256: String,
    /// The policy.
    pub file: learn::policy::PolicyFile,
}

/// The behaviour policy of a recording, rebuilt from its description, with `file` for one
/// that names a policy file; why not otherwise.
fn behaviour_of(
    described: &Result<grasp::policies::Behaviour, String>,
    file: Option<&BehaviourFile>,
) -> Result<Behaviour, String> {
    match described.as_ref().map_err(Clone::clone)? {
        grasp::policies::Behaviour::File { name, sha256 } => match file {
            Some(f) if &f.sha256 == sha256 => Ok(Behaviour::File(Box::new(
                learn::policy::LearnedPolicy::new(&f.file),
            ))),
            Some(f) => Err(format!(
                "the behaviour policy is the policy file {name:?} with sha256 {sha256}, and \
                 --behaviour's has sha256 {}",
                f.sha256
            )),
            None => Err(format!(
                "the behaviour policy is the policy file {name:?}, which the recording does not \
                 carry: hand it to replay with --behaviour"
            )),
        },
        builtin => builtin.policy().map(Behaviour::Builtin),
    }
}

/// The default of [`ReplayOptions::replicates`].
pub const DR_REPLICATES: u32 = 1;

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            topics: Topics::default(),
            controller: ControllerSettings::default(),
            seed: 0,
            min_evaluable: MIN_EVALUABLE,
            off_policy: true,
            replicates: DR_REPLICATES,
            behaviour: None,
            world: None,
        }
    }
}

impl ReplayOptions {
    /// Re-probes in `world` instead of each recording's own (when `Some`).
    pub fn with_world(mut self, world: Option<sim::WorldDoc>) -> Self {
        self.world = world;
        self
    }
    /// Reads the recordings on these topics.
    pub fn with_topics(mut self, topics: Topics) -> Self {
        self.topics = topics;
        self
    }
    /// The policy's controller settings.
    pub fn with_controller(mut self, controller: ControllerSettings) -> Self {
        self.controller = controller;
        self
    }
    /// The seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// The fewest evaluable trials a requirement may rest on.
    pub fn with_min_evaluable(mut self, min_evaluable: u64) -> Self {
        self.min_evaluable = min_evaluable;
        self
    }
    /// Re-probes averaged into each V̂ of the doubly-robust estimate (at least 1).
    pub fn with_replicates(mut self, replicates: u32) -> Self {
        self.replicates = replicates.max(1);
        self
    }
    /// The policy file that made recordings naming one.
    pub fn with_behaviour(mut self, behaviour: BehaviourFile) -> Self {
        self.behaviour = Some(behaviour);
        self
    }
    /// Whether to compute the off-policy estimates and the contact residuals.
    pub fn with_off_policy(mut self, off_policy: bool) -> Self {
        self.off_policy = off_policy;
        self
    }
}

/// A finished replay: the per-trial results in input order, and what was noted on the way.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// One per trial.
    pub results: Vec<TrialResult>,
    /// Recordings read.
    pub recordings: u64,
    /// Notes (controller settings that differ, recordings without a world, reader warnings).
    pub notes: Vec<String>,
}

impl Replay {
    /// The summary under `options`.
    pub fn summary(&self, options: &ReplayOptions) -> Summary {
        Summary::of(
            &self.results,
            options.min_evaluable,
            self.recordings,
            ControllerNote {
                delta: options.controller.delta,
                ell: options.controller.ell,
            },
            self.notes.clone(),
        )
    }
}

/// The note on a recording whose controllers differ from the policy's on δ or ℓ.
fn controller_note(
    path: &std::path::Path,
    recorded: &ControllerSettings,
    policy: &ControllerSettings,
) -> Option<String> {
    (recorded.delta != policy.delta || recorded.ell != policy.ell).then(|| {
        format!(
            "{}: the recording's controllers ran with δ = {}, ℓ = {}; the policy assumes δ = {}, \
             ℓ = {}: observations use the policy's ℓ, re-probing the policy's controllers, the \
             logged convergences stand",
            path.display(),
            real(recorded.delta),
            real(recorded.ell),
            real(policy.delta),
            real(policy.ell)
        )
    })
}

/// Replays `policy` against `inputs` (recordings, or dataset directories standing for their
/// recordings). `progress` is called with the number of trials done so far.
pub fn replay<P: ReplayPolicy>(
    policy: &P,
    inputs: &[PathBuf],
    options: &ReplayOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Replay, Error> {
    let inputs = input::expand_inputs(inputs)?;
    let mut results = Vec::new();
    let mut notes = Vec::new();
    let done = std::sync::atomic::AtomicU64::new(0);
    for input in &inputs {
        let path = &input.path;
        let topics = input.topics.as_ref().unwrap_or(&options.topics);
        let opened = input::open_recording(path, topics, options.world.as_ref())?;
        // This recording's notes, after what reading it has to say.
        let mut own_notes = Vec::new();
        let reprober = match &opened.world {
            Ok(world) => {
                if let Some(note) = controller_note(path, &world.controller, &options.controller) {
                    own_notes.push(note);
                }
                input::reprober(world.clone(), Some(options.controller), &opened.path)
            }
            Err(why) => Err(why.clone()),
        };
        if let Err(why) = &reprober {
            own_notes.push(format!(
                "{}: cannot be re-probed ({why}); its trials are not evaluable from their first \
                 disagreement",
                path.display()
            ));
        }
        let cx = RecordingContext {
            session: opened.session.clone(),
            reprober,
            ell: options.controller.ell,
            seed: options.seed,
            behaviour: behaviour_of(&opened.behaviour, options.behaviour.as_ref()),
            off_policy: options.off_policy,
            replicates: options.replicates,
        };
        // The trials are read on a thread of their own, a batch ahead, and walked in parallel
        // as they come: memory holds three batches of trials (walked, queued, being read), not
        // the recording. Without a thread to read on, each batch is walked as it is read.
        let mut batch: Vec<TrialResult> = Vec::new();
        let mut walk_batches = |delivery| match delivery {
            ingest::Delivery::Trials(trials) => {
                let walked: Vec<TrialResult> = trials
                    .par_iter()
                    .map(|trial| {
                        let r = walk::walk(policy, trial, &cx);
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                        r
                    })
                    .collect();
                batch.extend(walked);
            }
            ingest::Delivery::Restart => {
                done.fetch_sub(batch.len() as u64, Ordering::Relaxed);
                batch.clear();
            }
        };
        // Taken by the thread that reads it, or here when no thread could be had.
        let opened = std::sync::Mutex::new(Some(opened));
        let take = || {
            opened
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .take()
                .expect("a recording is read once")
        };
        let warnings = std::thread::scope(|scope| {
            let (tx, rx) = std::sync::mpsc::sync_channel(1);
            let reading = std::thread::Builder::new()
                .name("replay-read".into())
                .spawn_scoped(scope, move || {
                    take().read(&mut |delivery| {
                        // A walk that panicked has hung up: the panic is what counts.
                        let _ = tx.send(delivery);
                    })
                });
            match reading {
                Ok(reading) => {
                    for delivery in rx {
                        walk_batches(delivery);
                    }
                    reading
                        .join()
                        .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
                }
                Err(_) => take().read(&mut walk_batches),
            }
        })?;
        notes.extend(warnings.iter().map(|w| format!("{}: {w}", path.display())));
        notes.append(&mut own_notes);
        // Only where calibration was wanted (a trial disagreed) and the behaviour is unknown.
        if let Err(why) = &cx.behaviour {
            let wanted = batch.iter().any(
                |r| matches!(&r.calibration, Some(Err(reason)) if reason == "behaviour_unknown"),
            );
            if wanted {
                notes.push(format!(
                    "{}: no calibration ({why}): the log's own choices cannot be re-probed",
                    path.display()
                ));
            }
        }
        results.extend(batch);
    }
    Ok(Replay {
        results,
        recordings: inputs.len() as u64,
        notes,
    })
}

static_assertions::assert_impl_all!(TrialResult: Send, Sync);
static_assertions::assert_impl_all!(learn::policy::LearnedPolicy: ReplayPolicy);

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 17.18: a policy assuming δ = 1e300 got a note with δ written in 301 digits.
    #[test]
    fn finding_18_huge_settings_are_noted_in_short_form() {
        let recorded = ControllerSettings::default();
        let policy = ControllerSettings::default().with_delta(1e300);
        let note = controller_note(std::path::Path::new("S/x"), &recorded, &policy).unwrap();
        assert!(note.contains("δ = 1e300"), "{note}");
        assert!(note.len() < 300, "{note}");
    }
}
