//! # learn — models of control dynamics, membership state and Q-learning
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md; "the paper" is
//! docs/paper.md.
//!
//! The learning half of the paper (its §5.2 and §6; docs/design.md §5), in its terms:
//!
//! 1. **Generative models** ([`model`]). Each converged segment of a grasp controller π_c ∈
//!    {π_T1, π_T2, π_12, π_T12} gives observations o = (ε, ε̇) — ε the squared wrench residual,
//!    ε̇ its change per probe. Its model is the closed-form maximum-likelihood fit
//!    θ = [σ², K, ε0] of ε̇ = −K(ε − ε0) with Gaussian residuals, P(o | M) = N(ε̇; −K(ε − ε0), σ²)/L,
//!    L the width of the controller's ε range. Redundant models of one controller are merged
//!    greedily by a likelihood-ratio test (χ²(3) at 0.999, or down to a target count); a
//!    [`model::ModelSet`] is models.json.
//! 2. **Membership state** ([`state`]). Under π_c the posterior P(M_k | o) over π_c's models
//!    (priors ∝ support) gives the membership pattern q = the models with posterior ≥ 0.1 (the
//!    most probable always in); the state is (π_c, q). The agent decides only at **decision
//!    points**: when π_c converged (terminate or switch) and when q changed (keep or switch).
//! 3. **Q-learning** ([`qlearn`]). Tabular Q(s, a), reward = the final grasp's score 1 − μ0 and
//!    nothing else, discount γ = 0.9 per decision, rate n^(−0.6), Boltzmann exploration from
//!    T = 0.4, halving towards 0.01 every 400 trials, the first controller at random. Online
//!    through a [`grasp::trial::Environment`] ([`qlearn::learn_online`]), or in batch from
//!    [`qlearn::Transition`]s that carry their source, `log` or `reprobe`
//!    ([`qlearn::learn_batch`]).
//! 4. **The learned policy** ([`policy`]): greedy, ties broken T1, T2, 12, T12, then Keep or
//!    Terminate; where the Q-table knows nothing it keeps at a q change and terminates at
//!    convergence, and counts it. policy.json ([`policy::PolicyFile`]) carries everything it
//!    needs.
//! 5. **Offline** ([`offline`]): a dataset's Parquet tables give the converged segments for
//!    `graspbag fit` and the logged trials with their choices read back by docs/design.md §2a for
//!    `graspbag learn`, which learns in batch ([`qlearn::learn_batch`]) from the logged
//!    transitions ([`qlearn::transitions_from_steps`]) and the re-probed ones of the actions the
//!    log lacks ([`qlearn::transitions_from_reprobe`]), wherever a recording can be re-probed
//!    ([`offline::Reprobing`]; docs/design.md §5).
//! 6. **The study** ([`study`], `graspbag experiment`): models, online learning, and native,
//!    learned, best-single and oracle policies on the same evaluation objects.
//! 7. **The figures' data** ([`figures`]): the learning curves, score histograms and phase
//!    portraits of a study as points, bins and axis ranges, for `graspbag experiment` to draw.
//!
//! ```
//! use grasp::contact::ContactSet;
//! use learn::model::{FitSettings, MergeSettings, ModelSet, SegmentObservations};
//! use learn::state::{Estimator, EstimatorSettings};
//! use learn::policy::{LearnedPolicy, PolicyFile};
//!
//! // Two segments of π_T12 that approach ε0 = 0.1 at K = 0.5, one that creeps to 0.9 at 0.1.
//! let segment = |k: f64, e0: f64| SegmentObservations {
//!     controller: ContactSet::T12,
//!     label: Some("cube".into()),
//!     observations: (0..10)
//!         .map(|i| {
//!             let e = 0.2 + 0.1 * i as f64;
//!             (e, -k * (e - e0) + if i % 2 == 0 { 0.003 } else { -0.003 })
//!         })
//!         .collect(),
//! };
//! let models = learn::model::build(
//!     &[segment(0.5, 0.1), segment(0.5, 0.1), segment(0.1, 0.9)],
//!     &FitSettings::default(),
//!     &MergeSettings::default(),
//! );
//! assert_eq!((models.counts.before, models.counts.after), (3, 2));
//!
//! // A fast approach is the fast model's: q = {it}.
//! let estimator = Estimator::new(&models, EstimatorSettings::default());
//! let q = estimator.pattern(ContactSet::T12, 0.5, -0.2).unwrap();
//! assert_eq!(q.ids().len(), 1);
//! assert!(models.models[q.ids()[0] as usize].theta.k > 0.4);
//!
//! // "Always π_T12" is a policy file without a Q-table.
//! let always = PolicyFile::from_json(
//!     r#"{"format": "graspbag-policy", "version": 1, "first_controller": "T12"}"#,
//! )
//! .unwrap();
//! let _policy = LearnedPolicy::new(&always);
//! ```

#![deny(missing_docs)]

use std::path::Path;

pub mod categories;
pub mod figures;
pub mod model;
pub mod offline;
mod progress;
pub mod qlearn;
pub mod study;

pub use progress::{Progress, Report, silent};

pub use runtime::{Error, MAX_FILE_BYTES, policy, state};

/// The `dataset_sha256` of [`policy::Provenance`]: the lowercase hex sha256 of the dataset's sources as
/// `session`, a tab, the source's sha256 (as the manifest has it), and a newline each, sorted by
/// (session, sha256).
pub fn dataset_sha256<'a>(sources: impl IntoIterator<Item = (&'a str, &'a str)>) -> String {
    let mut pairs: Vec<(&str, &str)> = sources.into_iter().collect();
    pairs.sort_unstable();
    let text: String = pairs
        .into_iter()
        .map(|(session, sha)| format!("{session}\t{sha}\n"))
        .collect();
    sha256_hex(text.as_bytes())
}

/// The `sha256` of [`policy::ModelsSource`]: the lowercase hex sha256 of the models as models.json
/// holds them ([`model::ModelSet::to_json`], the bytes `graspbag fit` writes).
pub fn models_sha256(models: &model::ModelSet) -> String {
    sha256_hex(models.to_json().as_bytes())
}

/// The lowercase hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Writes policy.json atomically ([`write_atomic`]), after checking that its readers will accept
/// it ([`policy::PolicyFile::checked_json`]).
pub fn write_policy(policy: &policy::PolicyFile, path: &Path) -> Result<(), Error> {
    let text = policy
        .checked_json(MAX_FILE_BYTES)
        .map_err(|e| e.at(path))?;
    write_atomic(path, text.as_bytes())
}

/// Writes models.json atomically ([`write_atomic`]), after checking that its readers will
/// accept it ([`model::ModelSet::checked_json`]).
pub fn write_models(models: &model::ModelSet, path: &Path) -> Result<(), Error> {
    let text = models
        .checked_json(MAX_FILE_BYTES)
        .map_err(|e| e.at(path))?;
    write_atomic(path, text.as_bytes())
}

/// Writes `bytes` to `path` through the one atomic writer, [`schemas::atomic`]: a temporary
/// file beside it, synced, renamed into place; on failure `path` is left as it was. learn's files
/// and the binary's go through it (policy.json, models.json, the study's summary.json and
/// figures).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    if path.file_name().is_none() {
        return Err(Error::Invalid {
            path: Some(path.to_owned()),
            reason: "not a file name".into(),
        });
    }
    schemas::atomic::write(path, bytes).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp::contact::ContactSet;
    use grasp::trial::Action;
    use policy::PolicyFile;
    use qlearn::QTable;

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn finding_10_policies_and_models_from_special_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("policy.json");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        for path in [Path::new("/dev/zero"), fifo.as_path()] {
            let e = crate::policy::PolicyFile::read(path)
                .unwrap_err()
                .to_string();
            assert!(e.contains("not a regular file"), "{e}");
            assert!(e.contains(&path.display().to_string()), "{e}");
            let e = crate::model::ModelSet::read(path).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
    }

    #[test]
    fn write_atomic_replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(names(dir.path()), ["out.json"]);
    }

    #[test]
    fn write_atomic_into_a_missing_directory_fails_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("absent").join("out.json");
        let e = write_atomic(&path, b"x").unwrap_err();
        assert!(matches!(&e, Error::Io { path: p, .. } if p == &path), "{e}");
        assert!(e.to_string().contains("out.json"), "{e}");
        assert!(names(dir.path()).is_empty());
        assert!(
            write_atomic(Path::new("/"), b"x").is_err(),
            "not a file name"
        );
    }

    #[test]
    fn the_dataset_hash_is_the_sha256_of_the_sorted_pairs() {
        let a = dataset_sha256([("s1", "aa"), ("s0", "bb")]);
        assert_eq!(
            a,
            dataset_sha256([("s0", "bb"), ("s1", "aa")]),
            "order does not matter"
        );
        assert_ne!(a, dataset_sha256([("s0", "bb")]));
        // sha256("") for no sources.
        assert_eq!(
            dataset_sha256([]),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        // sha256("s0\tbb\n") computed independently (`printf 's0\tbb\n' | sha256sum`).
        assert_eq!(
            dataset_sha256([("s0", "bb")]),
            "0f20da853edc89f90db54cf281e333a327109cfe71bcb6f75c03cbba6869403b"
        );
    }

    #[test]
    fn finding_13_a_policy_its_readers_would_refuse_is_not_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("policy.json");
        let state: crate::state::State = "T1:".parse().unwrap();
        for value in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let mut table = QTable::new();
            table.set(&state, Action::Terminate, value, 3);
            let mut file = PolicyFile::always(ContactSet::T1);
            file.q_table = Some(table);
            let e = write_policy(&file, &path).unwrap_err().to_string();
            assert!(
                e.contains("policy.json") && e.contains("not finite") && e.contains("not written"),
                "{e}"
            );
            assert!(!path.exists());
        }
        // Over the readers' size cap (here a small one): refused before writing.
        let mut table = QTable::new();
        table.set(&state, Action::Terminate, 0.5, 3);
        let mut file = PolicyFile::always(ContactSet::T1);
        file.q_table = Some(table);
        let text = file.checked_json(MAX_FILE_BYTES).unwrap();
        let e = file
            .checked_json(text.len() as u64 - 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bytes, more than the"), "{e}");
        write_policy(&file, &path).unwrap();
        assert_eq!(PolicyFile::read(&path).unwrap(), file);
    }
}
