//! Running many trials in parallel.

use grasp::trial::{Environment, Policy, TrialRecord, TrialSpec};
use rayon::prelude::*;

/// Runs `specs` on `env` in parallel with rayon, a fresh policy from `make_policy` per trial,
/// and returns the records in the order of `specs`.
///
/// Deterministic whatever the thread count: each trial's object, noise and policy seed are
/// functions of (seed, index) alone (the policy is seeded at `begin_trial`), so a trial's
/// record does not depend on which thread ran it or what ran before.
pub fn run_trials<E, P, F>(env: &E, specs: &[TrialSpec], make_policy: F) -> Vec<TrialRecord>
where
    E: Environment + ?Sized,
    P: Policy,
    F: Fn(&TrialSpec) -> P + Sync,
{
    specs
        .par_iter()
        .map(|spec| {
            let mut policy = make_policy(spec);
            env.run_trial(*spec, &mut policy)
        })
        .collect()
}
