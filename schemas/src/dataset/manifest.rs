//! manifest.json.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::MANIFEST_FILE;
use crate::error::Error;
use crate::topics::Topics;

/// manifest.json (docs/design.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The graspbag version that wrote the dataset.
    pub graspbag_version: String,
    /// The recordings in the dataset, in the order they were added.
    pub sources: Vec<SourceEntry>,
    /// Rows per table.
    pub row_counts: RowCounts,
}

impl Default for Manifest {
    fn default() -> Self {
        Manifest {
            graspbag_version: env!("CARGO_PKG_VERSION").to_string(),
            sources: Vec::new(),
            row_counts: RowCounts::default(),
        }
    }
}

impl Manifest {
    /// Reads `dir/manifest.json`; `None` when there is none (an empty dataset).
    pub fn read(dir: &Path) -> Result<Option<Manifest>, Error> {
        let path = dir.join(MANIFEST_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(path, e)),
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|source| Error::Manifest { path, source })
    }

    /// The sources as (session, sha256) pairs, in manifest order.
    pub fn source_ids(&self) -> impl Iterator<Item = (&str, &str)> {
        self.sources
            .iter()
            .map(|s| (s.session.as_str(), s.sha256.as_str()))
    }
}

/// One recording in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceEntry {
    /// The path as given on the command line.
    pub path: String,
    /// The session name (file stem of a bare .mcap, or the bag directory's name).
    pub session: String,
    /// Bytes (a directory: the sum of its .mcap files' sizes).
    pub size: u64,
    /// Lowercase hex sha256 (a directory: of its files' digests, docs/design.md §4).
    pub sha256: String,
    /// The topics the recording was read on (the defaults in a manifest written before they
    /// were recorded).
    #[serde(default)]
    pub topics: Topics,
    /// Damage made ingest drop trials (or could have).
    pub partial: bool,
    /// What ingest had to say about the recording.
    pub warnings: Vec<String>,
    /// The recording's `graspbag` metadata record (each key's JSON), or null.
    pub metadata: Option<serde_json::Value>,
}

/// Rows per table.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RowCounts {
    /// probes.parquet rows.
    pub probes: u64,
    /// segments.parquet rows.
    pub segments: u64,
    /// trials.parquet rows.
    pub trials: u64,
}
