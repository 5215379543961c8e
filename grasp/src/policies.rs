//! The behaviour policies of docs/design.md §5: `native` (the paper's baseline) and `explore` (for
//! collecting logs; needs no models).
//!
//! Both are seeded from [`TrialContext::seed`] at [`Policy::begin_trial`], so a trial's choices
//! depend only on the trial (its seed), never on which thread runs it or what ran before.
//!
//! ```
//! use grasp::policies::Native;
//! use grasp::trial::{Policy, TrialContext};
//! let mut a = Native::new();
//! let mut b = Native::new();
//! let ctx = TrialContext { trial_id: 7, seed: 42 };
//! assert_eq!(a.begin_trial(&ctx), b.begin_trial(&ctx));
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::contact::ContactSet;
use crate::trial::{Action, Observation, Outcome, Policy, TrialContext};

/// A uniformly drawn contact set of the basis.
fn random_set(rng: &mut ChaCha8Rng) -> ContactSet {
    ContactSet::ALL[rng.random_range(0..ContactSet::ALL.len())]
}

/// One of the three contact sets other than `current`, uniformly.
fn other_set(rng: &mut ChaCha8Rng, current: ContactSet) -> ContactSet {
    let others = current.others();
    others[rng.random_range(0..others.len())]
}

/// Run the controller to convergence, then terminate.
fn to_convergence(observation: &Observation) -> Action {
    if observation.converged {
        Action::Terminate
    } else {
        Action::Keep
    }
}

/// The native baseline: one controller drawn uniformly at random, run to convergence, then
/// terminate.
#[derive(Debug, Clone, Copy, Default)]
pub struct Native;

impl Native {
    /// A native policy (seeded at each trial's start).
    pub fn new() -> Self {
        Native
    }
}

impl Policy for Native {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        random_set(&mut ChaCha8Rng::seed_from_u64(context.seed))
    }

    fn act(&mut self, observation: &Observation) -> Action {
        to_convergence(observation)
    }

    fn end_trial(&mut self, _outcome: &Outcome) {}
}

/// One given controller for every trial, run to convergence, then terminate: the "best single
/// controller" and per-family oracle baselines of docs/design.md §5 are made of these.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Always(pub ContactSet);

impl Policy for Always {
    fn begin_trial(&mut self, _context: &TrialContext) -> ContactSet {
        self.0
    }

    fn act(&mut self, observation: &Observation) -> Action {
        to_convergence(observation)
    }

    fn end_trial(&mut self, _outcome: &Outcome) {}
}

/// The exploration policy: the first controller uniformly at random; at a converged probe it
/// terminates with probability ¼, else switches to one of the other three controllers
/// uniformly; at any other probe it switches with probability 0.1 to one of the other three
/// uniformly, else keeps.
#[derive(Debug, Clone)]
pub struct Explore {
    rng: ChaCha8Rng,
    /// Probability of terminating at a converged probe (¼).
    pub terminate_probability: f64,
    /// Probability of switching at a probe that did not converge (0.1).
    pub switch_probability: f64,
}

impl Default for Explore {
    fn default() -> Self {
        Explore {
            rng: ChaCha8Rng::seed_from_u64(0),
            terminate_probability: 0.25,
            switch_probability: 0.1,
        }
    }
}

impl Explore {
    /// The exploration policy of docs/design.md §5 (seeded at each trial's start).
    pub fn new() -> Self {
        Explore::default()
    }

    /// The probability that it answers `action` after `observation` (off-policy evaluation's
    /// behaviour probabilities): at a converged probe Terminate with
    /// [`Explore::terminate_probability`], each other controller with the rest shared out, Keep
    /// never; at any other probe Keep with 1 − [`Explore::switch_probability`], each other
    /// controller with the rest shared out, Terminate never.
    pub fn probability(&self, observation: &Observation, action: Action) -> f64 {
        let others = (ContactSet::ALL.len() - 1) as f64;
        let current = observation.contact_set;
        let (t, s) = (self.terminate_probability, self.switch_probability);
        match (observation.converged, action) {
            (true, Action::Terminate) => t,
            (true, Action::Switch(c)) if c != current => (1.0 - t) / others,
            (false, Action::Keep) => 1.0 - s,
            (false, Action::Switch(c)) if c != current => s / others,
            _ => 0.0,
        }
    }
}

/// The probability that a policy drawing its first controller uniformly begins with any one.
pub const UNIFORM_FIRST: f64 = 1.0 / ContactSet::ALL.len() as f64;

impl Policy for Explore {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        self.rng = ChaCha8Rng::seed_from_u64(context.seed);
        random_set(&mut self.rng)
    }

    fn act(&mut self, observation: &Observation) -> Action {
        let current = observation.contact_set;
        if observation.converged {
            if self.rng.random_bool(self.terminate_probability) {
                Action::Terminate
            } else {
                Action::Switch(other_set(&mut self.rng, current))
            }
        } else if self.rng.random_bool(self.switch_probability) {
            Action::Switch(other_set(&mut self.rng, current))
        } else {
            Action::Keep
        }
    }

    fn end_trial(&mut self, _outcome: &Outcome) {}
}

/// The behaviour policy a recording was made with, as its `graspbag` metadata record's
/// `behaviour` key says (docs/design.md §2, §6): `{"policy": "native"}`, `{"policy": "explore",
/// "terminate_probability": 0.25, "switch_probability": 0.1}`, or `{"policy": "file", "name":
/// …, "sha256": …}` for a policy file (the sha256 of its bytes). Replay re-probes the log's own
/// actions with it (calibration), which needs a policy it can rebuild: native or explore.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "policy", rename_all = "snake_case", deny_unknown_fields)]
pub enum Behaviour {
    /// [`Native`].
    Native,
    /// [`Explore`] with its probabilities.
    Explore {
        /// [`Explore::terminate_probability`].
        terminate_probability: f64,
        /// [`Explore::switch_probability`].
        switch_probability: f64,
    },
    /// A policy file.
    File {
        /// Its file stem.
        name: String,
        /// The lowercase hex sha256 of its bytes.
        sha256: String,
    },
}

impl Behaviour {
    /// The default [`Explore`]'s description.
    pub fn explore() -> Behaviour {
        let e = Explore::default();
        Behaviour::Explore {
            terminate_probability: e.terminate_probability,
            switch_probability: e.switch_probability,
        }
    }

    /// The policy, when it can be rebuilt from the description (native, explore with
    /// probabilities in [0, 1]); why not otherwise.
    pub fn policy(&self) -> Result<BehaviourPolicy, String> {
        match self {
            Behaviour::Native => Ok(BehaviourPolicy::Native(Native)),
            Behaviour::Explore {
                terminate_probability: t,
                switch_probability: s,
            } => {
                if !((0.0..=1.0).contains(t) && (0.0..=1.0).contains(s)) {
                    return Err(format!(
                        "explore's probabilities {t} and {s} are not in [0, 1]"
                    ));
                }
                Ok(BehaviourPolicy::Explore(Box::new(Explore {
                    terminate_probability: *t,
                    switch_probability: *s,
                    ..Explore::default()
                })))
            }
            Behaviour::File { name, .. } => Err(format!(
                "the behaviour policy is the policy file {name:?}, which the recording does not \
                 carry"
            )),
        }
    }
}

/// A behaviour policy rebuilt from its [`Behaviour`].
#[derive(Debug, Clone)]
pub enum BehaviourPolicy {
    /// Native.
    Native(Native),
    /// Explore (boxed: its generator is large).
    Explore(Box<Explore>),
}

impl Policy for BehaviourPolicy {
    fn begin_trial(&mut self, context: &TrialContext) -> ContactSet {
        match self {
            BehaviourPolicy::Native(p) => p.begin_trial(context),
            BehaviourPolicy::Explore(p) => p.begin_trial(context),
        }
    }

    fn act(&mut self, observation: &Observation) -> Action {
        match self {
            BehaviourPolicy::Native(p) => p.act(observation),
            BehaviourPolicy::Explore(p) => p.act(observation),
        }
    }

    fn end_trial(&mut self, outcome: &Outcome) {
        match self {
            BehaviourPolicy::Native(p) => p.end_trial(outcome),
            BehaviourPolicy::Explore(p) => p.end_trial(outcome),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_behaviour_reads_back_and_rebuilds_its_policy() {
        for (b, json) in [
            (Behaviour::Native, r#"{"policy":"native"}"#),
            (
                Behaviour::explore(),
                r#"{"policy":"explore","terminate_probability":0.25,"switch_probability":0.1}"#,
            ),
        ] {
            assert_eq!(serde_json::to_string(&b).unwrap(), json);
            assert_eq!(serde_json::from_str::<Behaviour>(json).unwrap(), b);
            assert!(b.policy().is_ok());
        }
        let file: Behaviour =
            serde_json::from_str(r#"{"policy":"file","name":"p","sha256":"ab"}"#).unwrap();
        assert!(file.policy().unwrap_err().contains("policy file \"p\""));
        let bad = Behaviour::Explore {
            terminate_probability: 2.0,
            switch_probability: 0.1,
        };
        assert!(bad.policy().is_err());
        assert!(serde_json::from_str::<Behaviour>(r#"{"policy":"oracle"}"#).is_err());
        // The rebuilt explore draws what the original draws.
        let ctx = TrialContext {
            trial_id: 3,
            seed: 99,
        };
        let (mut a, mut b) = (Explore::new(), Behaviour::explore().policy().unwrap());
        assert_eq!(a.begin_trial(&ctx), b.begin_trial(&ctx));
    }

    fn obs(k: u32, set: ContactSet, converged: bool) -> Observation {
        Observation {
            probe_index: k,
            contact_set: set,
            epsilon: 0.1,
            epsilon_dot: if converged { 0.0 } else { -0.5 },
            converged,
        }
    }

    #[test]
    fn native_draws_every_controller_and_terminates_only_at_convergence() {
        let mut seen = [0usize; 4];
        let mut p = Native::new();
        for seed in 0..400 {
            let set = p.begin_trial(&TrialContext { trial_id: 0, seed });
            seen[set.index()] += 1;
            assert_eq!(p.act(&obs(1, set, false)), Action::Keep);
            assert_eq!(p.act(&obs(2, set, true)), Action::Terminate);
        }
        assert!(seen.iter().all(|&n| n > 70), "{seen:?}");
    }

    #[test]
    fn explore_is_deterministic_per_seed_and_has_the_documented_rates() {
        let run = |seed| {
            let mut p = Explore::new();
            let set = p.begin_trial(&TrialContext { trial_id: 3, seed });
            let acts: Vec<Action> = (0..20).map(|k| p.act(&obs(k, set, k % 2 == 0))).collect();
            (set, acts)
        };
        assert_eq!(run(11), run(11));
        let (mut terminate, mut converged_switch, mut plain_switch, mut n) = (0, 0, 0, 0);
        let mut p = Explore::new();
        for seed in 0..2000 {
            let set = p.begin_trial(&TrialContext { trial_id: 0, seed });
            match p.act(&obs(1, set, true)) {
                Action::Terminate => terminate += 1,
                Action::Switch(s) => {
                    assert_ne!(s, set);
                    converged_switch += 1
                }
                Action::Keep => panic!("explore keeps at convergence"),
            }
            match p.act(&obs(2, set, false)) {
                Action::Switch(s) => {
                    assert_ne!(s, set);
                    plain_switch += 1
                }
                Action::Keep => {}
                Action::Terminate => panic!("explore terminates without convergence"),
            }
            n += 1;
        }
        let frac = |k: i32| k as f64 / n as f64;
        assert!((frac(terminate) - 0.25).abs() < 0.04);
        assert!((frac(converged_switch) - 0.75).abs() < 0.04);
        assert!((frac(plain_switch) - 0.1).abs() < 0.03);
    }

    /// Off-policy evaluation rests on these: over every action explore's probabilities sum to
    /// one, and never name the current controller.
    #[test]
    fn explore_probabilities_sum_to_one() {
        let explore = Explore::new();
        let mut actions = vec![Action::Keep, Action::Terminate];
        actions.extend(ContactSet::ALL.map(Action::Switch));
        for set in ContactSet::ALL {
            for converged in [false, true] {
                let o = obs(3, set, converged);
                let total: f64 = actions.iter().map(|&a| explore.probability(&o, a)).sum();
                assert!((total - 1.0).abs() < 1e-12, "{o:?}: {total}");
                assert_eq!(explore.probability(&o, Action::Switch(set)), 0.0);
            }
        }
        let o = obs(1, ContactSet::ALL[0], true);
        assert_eq!(explore.probability(&o, Action::Terminate), 0.25);
        assert_eq!(explore.probability(&o, Action::Keep), 0.0);
        let o = obs(1, ContactSet::ALL[0], false);
        assert!((explore.probability(&o, Action::Keep) - 0.9).abs() < 1e-12);
        let switch = explore.probability(&o, Action::Switch(ContactSet::ALL[1]));
        assert!((switch - 0.1 / 3.0).abs() < 1e-12);
    }
}
