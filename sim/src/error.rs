//! The simulator's errors.

/// What can go wrong building a simulator or re-probing a trial.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A metadata key the world needs is absent.
    #[error("the graspbag metadata record has no {key:?} key")]
    MissingKey {
        /// The key.
        key: &'static str,
    },
    /// A metadata key's JSON does not describe its settings.
    #[error("the graspbag metadata record's {key:?} settings are not valid: {source}")]
    BadSettings {
        /// The key.
        key: &'static str,
        /// What serde said.
        source: serde_json::Error,
    },
    /// A world document cannot be read.
    #[error("cannot read the world {}: {source}", path.display())]
    WorldIo {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A world document does not describe a world.
    #[error("the world {} is not valid: {what}", path.display())]
    BadWorldFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The settings parse but do not describe a world.
    #[error("invalid simulator settings: {what}")]
    InvalidSettings {
        /// What is wrong.
        what: String,
    },
}
