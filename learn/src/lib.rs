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
//! let models = ModelSet::build(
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

use std::path::{Path, PathBuf};

pub mod figures;
pub mod model;
pub mod offline;
pub mod policy;
mod progress;
pub mod qlearn;
pub mod state;
pub mod study;

pub use progress::{Progress, Report, silent};

static_assertions::assert_impl_all!(policy::LearnedPolicy: Send, Sync);
static_assertions::assert_impl_all!(policy::FallbackCounter: Send, Sync);
static_assertions::assert_impl_all!(policy::CountingPolicy<'static>: Send);
static_assertions::assert_impl_all!(model::ModelSet: Send, Sync);
static_assertions::assert_impl_all!(qlearn::QTable: Send, Sync);

/// What can go wrong reading or writing learn's files.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not the JSON expected.
    #[error("{}invalid JSON: {source}", at(path))]
    Json {
        /// The file, when known.
        path: Option<PathBuf>,
        /// Where and why serde_json gave up.
        source: serde_json::Error,
    },
    /// The JSON parsed but does not make a usable file.
    #[error("{}{reason}", at(path))]
    Invalid {
        /// The file, when known.
        path: Option<PathBuf>,
        /// What is wrong.
        reason: String,
    },
}

fn at(path: &Option<PathBuf>) -> String {
    path.as_ref()
        .map(|p| format!("{}: ", p.display()))
        .unwrap_or_default()
}

impl Error {
    /// The error, naming `path` when it did not name a file yet.
    pub fn at(self, path: &Path) -> Error {
        match self {
            Error::Json { path: None, source } => Error::Json {
                path: Some(path.to_owned()),
                source,
            },
            Error::Invalid { path: None, reason } => Error::Invalid {
                path: Some(path.to_owned()),
                reason,
            },
            e => e,
        }
    }
}

/// The most bytes a models.json or policy.json may have (a guard against reading anything huge).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

pub(crate) fn read_text(path: &Path) -> Result<String, Error> {
    // A FIFO or a device is refused by kind; the bytes are counted as they are read, so that
    // /dev/zero or a file growing under us stops at the cap (issue 17.10).
    schemas::input::read_to_string_capped(path, MAX_FILE_BYTES).map_err(|source| {
        if source.kind() == std::io::ErrorKind::FileTooLarge {
            Error::Invalid {
                path: Some(path.to_owned()),
                reason: format!("{source} (the most a policy or model file may have)"),
            }
        } else {
            Error::Io {
                path: path.to_owned(),
                source,
            }
        }
    })
}

/// `text`, the JSON of a `what` ("policy", "model set") that `validated` says is valid, when its
/// readers will accept it: at most `max_bytes` long, and read back by `reread` (which parses and
/// re-serialises it) as the same text. Otherwise an [`Error::Invalid`] that says why it would be
/// refused, so that no writer leaves a file that its readers reject.
pub(crate) fn checked_json(
    what: &str,
    validated: Result<(), String>,
    text: String,
    max_bytes: u64,
    reread: impl FnOnce(&str) -> Result<String, Error>,
) -> Result<String, Error> {
    let invalid = |reason| Error::Invalid { path: None, reason };
    if let Err(reason) = validated {
        return Err(invalid(format!(
            "the {what} is not valid ({reason}): not written"
        )));
    }
    if text.len() as u64 > max_bytes {
        return Err(invalid(format!(
            "the {what} would be {} bytes, more than the {max_bytes} its readers accept: not \
             written",
            text.len()
        )));
    }
    match reread(&text) {
        Ok(again) if again == text => Ok(text),
        Ok(_) => Err(invalid(format!(
            "the {what} would not read back as written: not written"
        ))),
        Err(e) => Err(invalid(format!(
            "its readers would refuse the {what} ({e}): not written"
        ))),
    }
}

/// The files learn reads, by the `format` field they start with: what a person calls them.
const KINDS: [(&str, &str); 2] = [
    (policy::POLICY_FORMAT, "policy"),
    (model::MODELS_FORMAT, "models file"),
];

fn kind_name(format: &str) -> &'static str {
    KINDS
        .iter()
        .find(|(f, _)| *f == format)
        .map_or("file", |(_, name)| name)
}

/// Parses `text` as the file of format `format` (one of [`KINDS`]): first its `format` field,
/// so that another kind of file is named as such ("a models file, not a policy") rather than
/// reported by the first field the parser trips on; then the whole document, a failure naming
/// the field ("invalid policy: q_table[3].state: …"). Text that is not JSON at all is
/// [`Error::Json`].
pub(crate) fn from_json<T: serde::de::DeserializeOwned>(
    text: &str,
    format: &str,
) -> Result<T, Error> {
    #[derive(serde::Deserialize)]
    struct Head {
        #[serde(default)]
        format: Option<serde_json::Value>,
    }
    let kind = kind_name(format);
    let invalid = |reason: String| Error::Invalid { path: None, reason };
    let head: Head = match serde_json::from_str(text) {
        Ok(head) => head,
        Err(e) if e.is_syntax() || e.is_eof() || e.is_io() => {
            return Err(Error::Json {
                path: None,
                source: e,
            });
        }
        Err(e) => return Err(invalid(format!("not a {kind}: {e}"))),
    };
    match head.format {
        Some(serde_json::Value::String(f)) if f == format => {}
        Some(serde_json::Value::String(f)) if KINDS.iter().any(|(k, _)| *k == f) => {
            return Err(invalid(format!(
                "a {} (format {f:?}), not a {kind}",
                kind_name(&f)
            )));
        }
        Some(other) => {
            return Err(invalid(format!(
                "not a {kind}: format is {}, expected {format:?}",
                grasp::show::echo(&other.to_string())
            )));
        }
        None => {
            return Err(invalid(format!(
                "not a {kind}: no \"format\" field (a {kind} has \"format\": {format:?})"
            )));
        }
    }
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let at = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_syntax() || inner.is_eof() || inner.is_io() {
            Error::Json {
                path: None,
                source: inner,
            }
        } else if at == "." || inner.to_string().starts_with(&format!("{at} ")) {
            // at the root, or the message names the field itself
            invalid(format!("invalid {kind}: {inner}"))
        } else {
            invalid(format!("invalid {kind}: {at}: {inner}"))
        }
    })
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
}
