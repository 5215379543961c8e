//! The hand crate's error.

use std::path::PathBuf;

/// What can go wrong reading or building a hand.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    /// A URDF file could not be read.
    #[error("cannot read the hand's URDF {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A URDF file larger than a hand's.
    #[error("the hand's URDF {} is larger than {limit} bytes", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The limit.
        limit: u64,
    },
    /// The URDF text does not parse.
    #[error("the hand's URDF does not parse: {what}")]
    Urdf {
        /// What the parser said.
        what: String,
    },
    /// The description parses but does not describe a hand of three finger chains.
    #[error("invalid hand: {what}")]
    Invalid {
        /// What is wrong.
        what: String,
    },
}

impl HandError {
    pub(crate) fn invalid(what: impl Into<String>) -> HandError {
        HandError::Invalid { what: what.into() }
    }
}
