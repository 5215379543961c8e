//! manifest.json: the dataset's sources, the part each one has in every table, and the commit
//! point of every change (docs/design.md §4).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{MANIFEST_FILE, TableKind};
use crate::error::Error;
use crate::topics::Topics;

/// The `format` of a dataset manifest.
pub const MANIFEST_FORMAT: &str = "graspbag-dataset";
/// The layout version this graspbag writes and reads: 2 = one Parquet part per source in each
/// table's directory. (Version 1, unversioned, was one file per table.)
pub const MANIFEST_VERSION: u32 = 2;

/// The largest manifest.json read (a manifest of a million sources is a few hundred MB less).
const MANIFEST_CAP: u64 = 1 << 30;

/// manifest.json (docs/design.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`MANIFEST_FORMAT`].
    pub format: String,
    /// The layout version, [`MANIFEST_VERSION`].
    pub version: u32,
    /// The graspbag version that last wrote the dataset.
    pub graspbag_version: String,
    /// The recordings in the dataset, sorted by session (so that a dataset does not depend on
    /// the order its recordings were added in).
    pub sources: Vec<SourceEntry>,
    /// Rows per table: the sums of the sources' rows.
    pub row_counts: RowCounts,
}

impl Default for Manifest {
    fn default() -> Self {
        Manifest {
            format: MANIFEST_FORMAT.to_string(),
            version: MANIFEST_VERSION,
            graspbag_version: env!("CARGO_PKG_VERSION").to_string(),
            sources: Vec::new(),
            row_counts: RowCounts::default(),
        }
    }
}

impl Manifest {
    /// Reads `dir/manifest.json`; `None` when there is none. A manifest of another format or
    /// layout version is an error that says so; the manifest's own consistency and its
    /// agreement with the tables are checked by [`super::Dataset::open`].
    pub fn read(dir: &Path) -> Result<Option<Manifest>, Error> {
        let path = dir.join(MANIFEST_FILE);
        let text = match crate::input::read_to_string_capped(&path, MANIFEST_CAP) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(path, e)),
        };
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|source| Error::Manifest {
                path: path.clone(),
                source,
            })?;
        let format = value.get("format").and_then(|f| f.as_str());
        let version = value.get("version").and_then(|v| v.as_u64());
        match (format, version) {
            (Some(MANIFEST_FORMAT), Some(v)) if v == u64::from(MANIFEST_VERSION) => {}
            (None, None) if value.get("sources").is_some() => {
                return Err(Error::Dataset {
                    path,
                    what: "a dataset of the single-file layout that graspbag 0.1 wrote \
                           (version 1); this graspbag reads layout version 2 (one part per \
                           source): ingest its recordings into a new dataset"
                        .into(),
                });
            }
            (Some(MANIFEST_FORMAT), v) => {
                return Err(Error::Dataset {
                    path,
                    what: format!(
                        "layout version {}, this graspbag reads version {MANIFEST_VERSION}",
                        v.map_or("(none)".to_string(), |v| v.to_string())
                    ),
                });
            }
            _ => {
                return Err(Error::Dataset {
                    path,
                    what: format!(
                        "not a dataset manifest (its \"format\" is not {MANIFEST_FORMAT:?})"
                    ),
                });
            }
        }
        serde_json::from_value(value)
            .map(Some)
            .map_err(|source| Error::Manifest { path, source })
    }

    /// The sources as (session, sha256) pairs, in manifest order.
    pub fn source_ids(&self) -> impl Iterator<Item = (&str, &str)> {
        self.sources
            .iter()
            .map(|s| (s.session.as_str(), s.sha256.as_str()))
    }

    /// The manifest as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let mut json = serde_json::to_string_pretty(self).expect("a manifest serialises");
        json.push('\n');
        json
    }
}

/// One recording in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceEntry {
    /// Where the recording is, relative to the dataset directory (as `ingest` resolved the path
    /// it was given; absolute when no relative path leads there).
    pub path: String,
    /// The session name (file stem of a bare .mcap, or the bag directory's name).
    pub session: String,
    /// Bytes (a directory: the sum of its .mcap files' sizes).
    pub size: u64,
    /// Lowercase hex sha256 (a directory: of its files' digests, docs/design.md §4).
    pub sha256: String,
    /// The sha256 of each of its .mcap files (a bare .mcap: its own), so that a file is known
    /// whether it comes alone or inside a bag directory.
    pub files: Vec<String>,
    /// The topics the recording was read on.
    pub topics: Topics,
    /// Damage made ingest drop trials (or could have).
    pub partial: bool,
    /// What ingest had to say about the recording.
    pub warnings: Vec<String>,
    /// The recording's `graspbag` metadata record (each key's JSON), or null.
    pub metadata: Option<serde_json::Value>,
    /// Its rows in each table.
    pub rows: RowCounts,
}

impl SourceEntry {
    /// The file name of this source's part in every table: `<session>-<sha256 prefix>.parquet`
    /// (content-addressed: a part is written once and never changes).
    pub fn part_name(&self) -> String {
        part_name(&self.session, &self.sha256)
    }

    /// Its rows in `table`.
    pub fn rows_in(&self, table: TableKind) -> u64 {
        self.rows.get(table)
    }
}

/// The part file name of the source (`session`, `sha256`): see [`SourceEntry::part_name`].
pub fn part_name(session: &str, sha256: &str) -> String {
    let prefix = sha256.get(..16).unwrap_or(sha256);
    format!("{session}-{prefix}.parquet")
}

/// Rows per table.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowCounts {
    /// probes rows.
    pub probes: u64,
    /// segments rows.
    pub segments: u64,
    /// trials rows.
    pub trials: u64,
}

impl RowCounts {
    /// The rows of `table`.
    pub fn get(&self, table: TableKind) -> u64 {
        match table {
            TableKind::Probes => self.probes,
            TableKind::Segments => self.segments,
            TableKind::Trials => self.trials,
        }
    }
}

impl std::ops::Add for RowCounts {
    type Output = RowCounts;

    /// The element-wise sum (saturating).
    fn add(self, other: RowCounts) -> RowCounts {
        RowCounts {
            probes: self.probes.saturating_add(other.probes),
            segments: self.segments.saturating_add(other.segments),
            trials: self.trials.saturating_add(other.trials),
        }
    }
}
