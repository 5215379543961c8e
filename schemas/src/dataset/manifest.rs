//! manifest.json: the dataset's sources, the part each one has in every table, and the commit
//! point of every change (docs/design.md §4).
//!
//! The sources' `graspbag` metadata records (a recording's world, hand and simulator settings,
//! several KB each) are kept once each in the manifest's `metadata`, by their sha256
//! ([`metadata_key`]); a source names its record by that key. A fleet's recordings share a few
//! records, so the manifest, and the memory of whoever reads it, grow by a few hundred bytes a
//! source, not by its record (issue 14).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{MANIFEST_FILE, TableKind};
use crate::error::Error;
use crate::topics::Topics;

/// The `format` of a dataset manifest.
pub const MANIFEST_FORMAT: &str = "graspbag-dataset";
/// The layout version this graspbag writes: 3 = one Parquet part per source in each table's
/// directory, and the sources' metadata records kept once each. (Version 2, each source's record
/// inline, is read too and written as 3; version 1, unversioned, was one file per table.)
pub const MANIFEST_VERSION: u32 = 3;
/// The layout version whose sources hold their metadata records inline.
const INLINE_METADATA_VERSION: u64 = 2;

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
    /// The sources' `graspbag` metadata records, each once, by [`metadata_key`].
    pub metadata: BTreeMap<String, serde_json::Value>,
}

impl Default for Manifest {
    fn default() -> Self {
        Manifest {
            format: MANIFEST_FORMAT.to_string(),
            version: MANIFEST_VERSION,
            graspbag_version: env!("CARGO_PKG_VERSION").to_string(),
            sources: Vec::new(),
            row_counts: RowCounts::default(),
            metadata: BTreeMap::new(),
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
        let mut value: serde_json::Value =
            serde_json::from_str(&text).map_err(|source| Error::Manifest {
                path: path.clone(),
                source,
            })?;
        let format = value.get("format").and_then(|f| f.as_str());
        let version = value.get("version").and_then(|v| v.as_u64());
        match (format, version) {
            (Some(MANIFEST_FORMAT), Some(v)) if v == u64::from(MANIFEST_VERSION) => {}
            (Some(MANIFEST_FORMAT), Some(INLINE_METADATA_VERSION)) => {
                value = records_apart(value);
            }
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
                        "layout version {}, this graspbag reads versions \
                         {INLINE_METADATA_VERSION} and {MANIFEST_VERSION}",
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

    /// The metadata record of `source`, if it has one.
    pub fn metadata_of(&self, source: &SourceEntry) -> Option<&serde_json::Value> {
        source.metadata.as_ref().and_then(|k| self.metadata.get(k))
    }

    /// The manifest as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let mut json = Vec::new();
        self.write_json(&mut json).expect("a manifest serialises");
        String::from_utf8(json).expect("JSON is UTF-8")
    }

    /// Writes [`Manifest::to_json`] to `out` as it serialises, without holding the text (a
    /// manifest of many sources is megabytes of it).
    pub fn write_json(&self, mut out: impl std::io::Write) -> std::io::Result<()> {
        serde_json::to_writer_pretty(&mut out, self)?;
        out.write_all(b"\n")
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
    /// The [`metadata_key`] of the recording's `graspbag` metadata record (each key's JSON),
    /// kept in the manifest's `metadata`; null when it has none.
    pub metadata: Option<String>,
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

/// The key of a `graspbag` metadata record in the manifest's `metadata`: the lowercase hex
/// sha256 of its compact JSON.
pub fn metadata_key(record: &serde_json::Value) -> String {
    let json = serde_json::to_vec(record).expect("a JSON value serialises");
    Sha256::digest(&json)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A version 2 manifest (each source's record inline) as version 3 has it: each record moved
/// to `metadata`, once, and named by its key in the source.
fn records_apart(mut value: serde_json::Value) -> serde_json::Value {
    let mut records = serde_json::Map::new();
    if let Some(sources) = value.get_mut("sources").and_then(|s| s.as_array_mut()) {
        for source in sources {
            let Some(slot) = source.get_mut("metadata") else {
                continue;
            };
            if slot.is_null() {
                continue;
            }
            let record = slot.take();
            let key = metadata_key(&record);
            *slot = serde_json::Value::String(key.clone());
            records.entry(key).or_insert(record);
        }
    }
    if let Some(object) = value.as_object_mut() {
        object.insert("version".into(), MANIFEST_VERSION.into());
        object.insert("metadata".into(), records.into());
    }
    value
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

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // test set-up writes its inputs plainly
mod tests {
    use super::*;

    fn source(session: &str, metadata: serde_json::Value) -> serde_json::Value {
        serde_json::json!({
            "path": format!("../{session}"), "session": session, "size": 1,
            "sha256": format!("{session:0>64}"), "files": [], "partial": false,
            "topics": {"probe": "/tactile/probe", "controller": "/grasp/controller",
                       "trial": "/grasp/trial"},
            "warnings": [], "metadata": metadata,
            "rows": {"probes": 0, "segments": 0, "trials": 0}
        })
    }

    /// A metadata record's numbers are the f64s they were when the manifest is read back
    /// (re-probing builds a recording's world from them): 20,000 doubles of every magnitude,
    /// by their bits (serde_json's `float_roundtrip`; without it some come back one ulp off).
    #[test]
    fn metadata_numbers_read_back_to_the_bit() {
        use proptest::prelude::Rng;
        use proptest::test_runner::{RngAlgorithm, TestRng};
        // Random bit patterns, the finite ones kept.
        let mut rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
        let numbers: Vec<f64> = std::iter::repeat_with(|| f64::from_bits(rng.next_u64()))
            .filter(|x| x.is_finite())
            .take(20_000)
            .collect();
        let record = serde_json::json!({ "noise": { "sigmas": numbers } });
        let mut manifest = Manifest::default();
        manifest.metadata.insert(metadata_key(&record), record);
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(MANIFEST_FILE), manifest.to_json()).unwrap();
        let back = Manifest::read(dir.path()).unwrap().unwrap();
        let values = back.metadata.values().next().unwrap()["noise"]["sigmas"].clone();
        let got: Vec<u64> = serde_json::from_value::<Vec<f64>>(values)
            .unwrap()
            .iter()
            .map(|x| x.to_bits())
            .collect();
        let want: Vec<u64> = numbers.iter().map(|x| x.to_bits()).collect();
        assert!(got == want, "some numbers came back changed");
    }

    /// A version 2 manifest (each source's record inline) reads as version 3: each distinct
    /// record once, named by its sha256 in every source that has it; written and read again,
    /// it is the same manifest.
    #[test]
    fn a_version_2_manifest_reads_with_each_record_once() {
        let world = serde_json::json!({"controller": {"delta": 0.01}, "hand": {"model": "x"}});
        let other = serde_json::json!({"controller": {"delta": 0.02}});
        let v2 = serde_json::json!({
            "format": MANIFEST_FORMAT, "version": 2, "graspbag_version": "0.1.0",
            "sources": [source("a", world.clone()), source("b", serde_json::Value::Null),
                        source("c", other.clone()), source("d", world.clone())],
            "row_counts": {"probes": 0, "segments": 0, "trials": 0}
        });
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(MANIFEST_FILE), v2.to_string()).unwrap();
        let m = Manifest::read(dir.path()).unwrap().unwrap();
        assert_eq!(m.version, MANIFEST_VERSION);
        assert_eq!(m.metadata.len(), 2);
        let records: Vec<_> = m.sources.iter().map(|s| m.metadata_of(s)).collect();
        assert_eq!(records, [Some(&world), None, Some(&other), Some(&world)]);
        assert_eq!(
            m.sources[0].metadata.as_deref(),
            Some(metadata_key(&world).as_str())
        );
        assert_eq!(metadata_key(&world).len(), 64);
        assert_ne!(metadata_key(&world), metadata_key(&other));

        std::fs::write(dir.path().join(MANIFEST_FILE), m.to_json()).unwrap();
        let again = Manifest::read(dir.path()).unwrap().unwrap();
        assert_eq!(again, m);
        let text = m.to_json();
        assert_eq!(text.matches("\"hand\"").count(), 1, "{text}");
    }
}
