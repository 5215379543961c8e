//! # runtime — a learned grasp policy on the hand
//!
//! Section numbers (§N) in this crate's docs are those of docs/design.md; "the paper" is
//! docs/paper.md.
//!
//! What a robot runs, and what the simulator, learning and replay run too, so that what goes on
//! the hardware is, line for line, what was validated (issue 11):
//!
//! - **policy.json** ([`policy::PolicyFile`]): the generative models ([`model`]), the membership
//!   estimator ([`state`]), the Q-table ([`qlearn`]), the first controller and the controller
//!   settings; [`policy::LearnedPolicy`] is greedy in it, with fallbacks counted.
//! - **The trial loop** ([`trial::Runtime`]): one trial at a time, each probe's measured contacts
//!   in; ε and ε̇ of the active controller, convergence, the policy's decision, the next contact
//!   set, the commanded fingertip displacements and the §2a events out. After a trial starts a
//!   step allocates nothing.
//!
//! It depends on `grasp` (contact sets, ε, the controllers, μ0) and serde; no simulator, no
//! recordings, no tables.
//!
//! ```
//! use grasp::contact::{Contact, Finger};
//! use grasp::math::{Point, Vector};
//! use runtime::trial::{Runtime, RuntimePolicy};
//!
//! let mut hand = Runtime::new(RuntimePolicy::by_name("native").unwrap());
//! let begun = hand.begin(7, 42, None);
//! let contact = |finger, a: f64| Contact {
//!     finger,
//!     in_contact: true,
//!     position: Point::new(0.03 * a.cos(), 0.03 * a.sin(), 0.0),
//!     normal: Vector::new(a.cos(), a.sin(), 0.0),
//!     normal_force: 0.07,
//! };
//! let probe = [contact(Finger::T, -1.4), contact(Finger::F1, 1.2), contact(Finger::F2, 2.0)];
//! let step = hand.step(&probe).unwrap();
//! assert_eq!(step.observation.probe_index, 0);
//! assert!(step.observation.epsilon_dot.is_nan()); // a segment's first probe
//! assert_eq!(step.commands.len(), begun.contact_set.fingers().len());
//! ```

#![deny(missing_docs)]

use std::path::{Path, PathBuf};

pub mod model;
pub mod policy;
pub mod qlearn;
pub mod state;
pub mod trial;
pub mod wire;

static_assertions::assert_impl_all!(policy::LearnedPolicy: Send, Sync);
static_assertions::assert_impl_all!(policy::FallbackCounter: Send, Sync);
static_assertions::assert_impl_all!(policy::CountingPolicy<'static>: Send);
static_assertions::assert_impl_all!(model::ModelSet: Send, Sync);
static_assertions::assert_impl_all!(qlearn::QTable: Send, Sync);

/// What can go wrong reading a policy or model file (and, in `learn`, writing one).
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

/// The text of `path`, a regular file of at most [`MAX_FILE_BYTES`], read as every input is
/// ([`input::read_to_string_capped`]): a FIFO or a device is refused by its kind before it is
/// opened, and the bytes are counted as they are read.
pub(crate) fn read_text(path: &Path) -> Result<String, Error> {
    input::read_to_string_capped(path, MAX_FILE_BYTES).map_err(|source| match source.kind() {
        std::io::ErrorKind::InvalidInput | std::io::ErrorKind::InvalidData => Error::Invalid {
            path: Some(path.to_owned()),
            reason: source.to_string(),
        },
        std::io::ErrorKind::FileTooLarge => Error::Invalid {
            path: Some(path.to_owned()),
            reason: format!("more than the {MAX_FILE_BYTES} bytes a policy or model file may have"),
        },
        _ => Error::Io {
            path: path.to_owned(),
            source,
        },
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
