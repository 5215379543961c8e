//! The trial loop of the recording protocol (docs/design.md §2a) for one hand, one trial at a
//! time: [`Runtime`].
//!
//! A trial is [`Runtime::begin`] (the first controller and the events STARTED, ACTIVATED), then
//! one [`Runtime::step`] per probe with every finger's measured contact, then
//! [`Runtime::finish`] (the event ENDED with μ0 and score). A step returns ε and ε̇ of the
//! active controller, whether it converged (|ε̇| < δ), the policy's action (an illegal
//! `Terminate` is taken as `Keep`, as §2a says), the contact set active after it, the fingertip
//! displacements the controller commands for the next probe, and the events to publish: CONVERGED
//! at this probe, ACTIVATED at the next after a switch. After probe 49 (the 50th) no action is
//! asked and the trial ends "terminated" if it converged there, "probe_limit" otherwise.
//!
//! **Real time.** `begin` and `step` allocate nothing (a counting-allocator test holds them to
//! it, for every policy kind): the controller keeps its memory inline, the learned policy its
//! patterns in buffers sized when it was made. `finish` may allocate: μ0 is a conic program
//! (clarabel), solved once per trial when the hand is no longer moving.
//!
//! **One loop.** The simulator's trials and re-probed continuations run through this type, and
//! replay decides through the same policies, so what the hand runs is what was validated.
//!
//! ```
//! use grasp::contact::ContactSet;
//! use runtime::trial::{Event, Runtime, RuntimePolicy};
//! let mut hand = Runtime::new(RuntimePolicy::by_name("always:T12").unwrap());
//! let begun = hand.begin(0, 1, None);
//! assert_eq!(begun.contact_set, ContactSet::T12);
//! assert!(matches!(begun.events[1], Event::Activated { probe_index: 0, .. }));
//! ```

use grasp::contact::{Contact, ContactSet, Enlisted, enlisted};
use grasp::controller::{Command, Controller, ControllerSettings};
use grasp::log::legal;
use grasp::math::Real;
use grasp::policies::{Always, Explore, Native};
use grasp::trial::{Action, EndReason, MAX_PROBES, Observation, Outcome, Policy, TrialContext};

use crate::policy::{Fallbacks, LearnedPolicy, PolicyFile};

/// A policy the run time runs: a built-in by name, or a policy file.
// One per hand, never in a collection: the size of the explore policy's generator is no cost.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum RuntimePolicy {
    /// "native": one controller at random, to convergence.
    Native(Native),
    /// "explore": the exploration policy of docs/design.md §5.
    Explore(Explore),
    /// "always:X": controller X to convergence.
    Always(Always),
    /// A policy.json.
    Learned(LearnedPolicy),
}

impl RuntimePolicy {
    /// The built-in policy `name`: "native", "explore", or "always:T1" … "always:T12".
    pub fn by_name(name: &str) -> Option<RuntimePolicy> {
        match name {
            "native" => Some(RuntimePolicy::Native(Native::new())),
            "explore" => Some(RuntimePolicy::Explore(Explore::new())),
            _ => name
                .strip_prefix("always:")
                .and_then(|c| c.parse().ok())
                .map(|c| RuntimePolicy::Always(Always(c))),
        }
    }

    /// The policy of a policy file.
    pub fn from_file(file: &PolicyFile) -> RuntimePolicy {
        RuntimePolicy::Learned(LearnedPolicy::new(file))
    }

    /// The fallbacks a learned policy took (none for the built-ins).
    pub fn fallbacks(&self) -> Fallbacks {
        match self {
            RuntimePolicy::Learned(p) => p.fallbacks(),
            _ => Fallbacks::default(),
        }
    }
}

impl Policy for RuntimePolicy {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        match self {
            RuntimePolicy::Native(p) => p.begin_trial(context),
            RuntimePolicy::Explore(p) => p.begin_trial(context),
            RuntimePolicy::Always(p) => p.begin_trial(context),
            RuntimePolicy::Learned(p) => p.begin_trial(context),
        }
    }

    fn act(&mut self, observation: &Observation) -> Action {
        match self {
            RuntimePolicy::Native(p) => p.act(observation),
            RuntimePolicy::Explore(p) => p.act(observation),
            RuntimePolicy::Always(p) => p.act(observation),
            RuntimePolicy::Learned(p) => p.act(observation),
        }
    }

    fn end_trial(&mut self, outcome: &Outcome) {
        match self {
            RuntimePolicy::Native(p) => p.end_trial(outcome),
            RuntimePolicy::Explore(p) => p.end_trial(outcome),
            RuntimePolicy::Always(p) => p.end_trial(outcome),
            RuntimePolicy::Learned(p) => p.end_trial(outcome),
        }
    }
}

/// An event of the recording protocol (docs/design.md §2a) for the recorder to publish:
/// TrialEvent STARTED and ENDED, ControllerEvent ACTIVATED and CONVERGED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// TrialEvent STARTED (the recorder adds the object).
    Started {
        /// The trial.
        trial_id: u32,
    },
    /// ControllerEvent ACTIVATED: `contact_set` is active from `probe_index` on.
    Activated {
        /// The first probe of the new controller.
        probe_index: u32,
        /// Its contact set.
        contact_set: ContactSet,
    },
    /// ControllerEvent CONVERGED: |ε̇| < δ at `probe_index`.
    Converged {
        /// The probe.
        probe_index: u32,
        /// The active contact set.
        contact_set: ContactSet,
    },
    /// TrialEvent ENDED.
    Ended {
        /// The trial.
        trial_id: u32,
        /// The trial's last probe.
        probe_index: u32,
        /// How it ended.
        end_reason: EndReason,
        /// μ0 of the final grasp; `None` when infinite.
        mu0: Option<Real>,
        /// max(0, 1 − μ0); NaN when μ0 could not be computed.
        score: Real,
    },
}

impl Event {
    /// Whether the recorder publishes it as a TrialEvent (else a ControllerEvent).
    pub fn is_trial_event(&self) -> bool {
        matches!(self, Event::Started { .. } | Event::Ended { .. })
    }

    /// Its name in the messages: "STARTED", "ACTIVATED", "CONVERGED", "ENDED".
    pub fn name(&self) -> &'static str {
        match self {
            Event::Started { .. } => "STARTED",
            Event::Activated { .. } => "ACTIVATED",
            Event::Converged { .. } => "CONVERGED",
            Event::Ended { .. } => "ENDED",
        }
    }
}

/// The events of one call, at most two, held inline: a slice by deref.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Events {
    events: [Event; 2],
    len: usize,
}

impl Events {
    const NONE: Events = Events {
        events: [Event::Started { trial_id: 0 }; 2],
        len: 0,
    };

    fn push(&mut self, event: Event) {
        self.events[self.len] = event;
        self.len += 1;
    }
}

impl std::ops::Deref for Events {
    type Target = [Event];
    fn deref(&self) -> &[Event] {
        &self.events[..self.len]
    }
}

/// What [`Runtime::begin`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Begun {
    /// The trial.
    pub trial_id: u32,
    /// The first controller.
    pub contact_set: ContactSet,
    /// STARTED and ACTIVATED at probe 0.
    pub events: Events,
}

/// What [`Runtime::step`] returns for one probe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// What the policy saw: the probe index, the controller active at the probe, ε, ε̇ (NaN when
    /// undefined) and whether it converged.
    pub observation: Observation,
    /// The action taken after the probe; `None` after the last probe (none is asked).
    pub action: Option<Action>,
    /// The contact set active after the action (for the next probe).
    pub contact_set: ContactSet,
    /// The fingertip displacements for the next probe (metres, hand frame), one per enlisted
    /// finger of `contact_set`; none when the trial ended or an enlisted contact is undefined.
    pub commands: Command,
    /// CONVERGED at this probe, ACTIVATED at the next after a switch.
    pub events: Events,
    /// How the trial ended, when it did at this probe: then call [`Runtime::finish`].
    pub end: Option<EndReason>,
}

/// A call out of order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StepError {
    /// No trial was begun.
    #[error("no trial has begun")]
    NoTrial,
    /// The trial ended at an earlier probe: finish it, then begin the next.
    #[error("trial {trial_id} ended at probe {probe_index}: no more probes are taken")]
    Ended {
        /// The trial.
        trial_id: u32,
        /// Its last probe.
        probe_index: u32,
    },
    /// The trial has not ended: it takes probes until it does.
    #[error("trial {trial_id} has not ended (its next probe is {next_probe})")]
    NotEnded {
        /// The trial.
        trial_id: u32,
        /// The probe it expects.
        next_probe: u32,
    },
}

/// The state of the running trial (no heap).
#[derive(Debug, Clone)]
struct Trial {
    trial_id: u32,
    controller: Controller,
    next_probe: u32,
    end: Option<EndReason>,
    /// The enlisted contacts of the active set at the last probe (the final grasp, when the
    /// trial ends there); `None` when one was undefined.
    last_grasp: Option<Enlisted>,
}

/// The trial loop of one hand under policy `P` (module docs).
#[derive(Debug, Clone)]
pub struct Runtime<P: Policy = RuntimePolicy> {
    policy: P,
    settings: ControllerSettings,
    trial: Option<Trial>,
}

/// The built-in policies a policy spec may name.
pub const BUILTINS: &str = "native, explore, always:T1, always:T2, always:12, always:T12";

impl Runtime<RuntimePolicy> {
    /// The run time of the policy `spec` names: a built-in by name ([`RuntimePolicy::by_name`],
    /// also spelled "builtin:NAME", which names the built-in whatever files exist), else a
    /// policy.json with the controller settings it states (the defaults when it states none).
    /// The one reading of a policy spec: `graspbag drive` and the bindings go through it.
    pub fn load(spec: &str) -> Result<Runtime<RuntimePolicy>, crate::Error> {
        let name = spec.strip_prefix("builtin:").unwrap_or(spec);
        if let Some(policy) = RuntimePolicy::by_name(name) {
            return Ok(Runtime::new(policy));
        }
        if spec.starts_with("builtin:") || spec.starts_with("always:") {
            return Err(crate::Error::Invalid {
                path: None,
                reason: format!("{spec}: no such built-in policy ({BUILTINS})"),
            });
        }
        let file = PolicyFile::read(spec.as_ref())?;
        let settings = file.controller.unwrap_or_default();
        Ok(Runtime::with_settings(
            RuntimePolicy::from_file(&file),
            settings,
        ))
    }
}

impl<P: Policy> Runtime<P> {
    /// A run time with the default controller settings.
    pub fn new(policy: P) -> Runtime<P> {
        Runtime::with_settings(policy, ControllerSettings::default())
    }

    /// A run time with these controller settings (a policy file's, or the simulator's).
    pub fn with_settings(policy: P, settings: ControllerSettings) -> Runtime<P> {
        Runtime {
            policy,
            settings,
            trial: None,
        }
    }

    /// The policy.
    pub fn policy(&self) -> &P {
        &self.policy
    }

    /// The controller settings.
    pub fn settings(&self) -> &ControllerSettings {
        &self.settings
    }

    /// Begins trial `trial_id`: the policy chooses the first controller from the trial's
    /// context (`seed` seeds a random choice; [`TrialContext::in_session`] derives it as the
    /// simulator does), or `first` imposes one (an operator, a test). A trial still running is
    /// abandoned.
    pub fn begin(&mut self, trial_id: u32, seed: u64, first: Option<ContactSet>) -> Begun {
        let chosen = self.policy.begin_trial(&TrialContext { trial_id, seed });
        let contact_set = first.unwrap_or(chosen);
        self.resume(trial_id, Controller::new(contact_set, self.settings), 0);
        let mut events = Events::NONE;
        events.push(Event::Started { trial_id });
        events.push(Event::Activated {
            probe_index: 0,
            contact_set,
        });
        Begun {
            trial_id,
            contact_set,
            events,
        }
    }

    /// Takes up trial `trial_id` at probe `next_probe` with `controller` (its memory rebuilt
    /// from the log, by a re-prober), without telling the policy: the caller has brought it up
    /// to date.
    pub fn resume(&mut self, trial_id: u32, controller: Controller, next_probe: u32) {
        self.trial = Some(Trial {
            trial_id,
            controller,
            next_probe,
            end: None,
            last_grasp: None,
        });
    }

    /// The next probe of the running trial: every finger's measured contact (module docs).
    pub fn step(&mut self, contacts: &[Contact]) -> Result<StepOutput, StepError> {
        let trial = self.trial.as_mut().ok_or(StepError::NoTrial)?;
        if trial.end.is_some() {
            return Err(StepError::Ended {
                trial_id: trial.trial_id,
                probe_index: trial.next_probe - 1,
            });
        }
        let k = trial.next_probe;
        let report = trial.controller.observe(contacts);
        let set = trial.controller.contact_set();
        let observation = Observation {
            probe_index: k,
            contact_set: set,
            epsilon: report.epsilon,
            epsilon_dot: report.epsilon_dot,
            converged: report.converged,
        };
        trial.next_probe = k + 1;
        trial.last_grasp = enlisted(contacts, set);
        let mut events = Events::NONE;
        if report.converged {
            events.push(Event::Converged {
                probe_index: k,
                contact_set: set,
            });
        }
        let action = if k + 1 >= MAX_PROBES {
            None
        } else {
            Some(legal(self.policy.act(&observation), &observation))
        };
        let end = match action {
            None if report.converged => Some(EndReason::Terminated),
            None => Some(EndReason::ProbeLimit),
            Some(Action::Terminate) => Some(EndReason::Terminated),
            Some(Action::Switch(next)) => {
                trial.controller = Controller::new(next, self.settings);
                events.push(Event::Activated {
                    probe_index: k + 1,
                    contact_set: next,
                });
                None
            }
            Some(Action::Keep) => None,
        };
        trial.end = end;
        let commands = if end.is_none() {
            trial.controller.command(contacts)
        } else {
            Command::NONE
        };
        Ok(StepOutput {
            observation,
            action,
            contact_set: trial.controller.contact_set(),
            commands,
            events,
            end,
        })
    }

    /// Ends the trial after its last step: the event ENDED with μ0 and score of the final grasp
    /// — `quality` when the caller knows it (the simulator knows the true contacts), else those
    /// of the measured contacts at the last probe (`None` and NaN when they were undefined or the
    /// solver failed) — and tells the policy the outcome. May allocate (module docs).
    pub fn finish(&mut self, quality: Option<(Option<Real>, Real)>) -> Result<Outcome, StepError> {
        let trial = self.trial.as_ref().ok_or(StepError::NoTrial)?;
        let Some(end_reason) = trial.end else {
            return Err(StepError::NotEnded {
                trial_id: trial.trial_id,
                next_probe: trial.next_probe,
            });
        };
        let (mu0, score) = quality.unwrap_or_else(|| match &trial.last_grasp {
            Some(points) => match grasp::mu0::mu0(points) {
                Ok(mu0) => (mu0, grasp::mu0::score(mu0)),
                Err(_) => (None, Real::NAN),
            },
            None => (None, Real::NAN),
        });
        let outcome = Outcome {
            trial_id: trial.trial_id,
            end_reason,
            mu0,
            score,
            n_probes: trial.next_probe,
        };
        self.trial = None;
        self.policy.end_trial(&outcome);
        Ok(outcome)
    }

    /// The event ENDED of `outcome` (what [`Runtime::finish`] returned).
    pub fn ended(outcome: &Outcome) -> Event {
        Event::Ended {
            trial_id: outcome.trial_id,
            probe_index: outcome.n_probes.saturating_sub(1),
            end_reason: outcome.end_reason,
            mu0: outcome.mu0,
            score: outcome.score,
        }
    }
}
