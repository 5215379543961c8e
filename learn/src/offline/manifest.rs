//! What offline learning reads of a dataset's manifest.json: the manifest itself ([`manifest`],
//! an error when there is none) and the controller settings its sources were recorded with
//! ([`manifest_controller`]).

use std::path::Path;

use schemas::dataset::{Dataset, Manifest};

use super::OfflineError;

/// The dataset's manifest, checked against its tables (an error when there is none).
pub fn manifest(dir: &Path) -> Result<Manifest, OfflineError> {
    Dataset::open_if_any(dir)?
        .map(Dataset::into_manifest)
        .ok_or_else(|| OfflineError::NoManifest {
            dir: dir.to_owned(),
        })
}

/// The controller settings the dataset's sources were recorded with (their `graspbag` metadata
/// records' `controller`), when every source that has a record states the same ones; `None`
/// when no source has one, or they disagree.
pub fn manifest_controller(
    dir: &Path,
) -> Result<Option<grasp::controller::ControllerSettings>, OfflineError> {
    let manifest = manifest(dir)?;
    Ok(agreed_controller(
        manifest
            .sources
            .iter()
            .map(|s| source_controller(&manifest, s)),
    ))
}

/// A source's `graspbag` metadata record's `controller` (null when it has none).
pub fn source_controller<'a>(
    manifest: &'a Manifest,
    source: &schemas::dataset::SourceEntry,
) -> &'a serde_json::Value {
    static NULL: serde_json::Value = serde_json::Value::Null;
    manifest
        .metadata_of(source)
        .and_then(|m| m.get("controller"))
        .unwrap_or(&NULL)
}

/// The controller settings every source's record states ([`source_controller`], in manifest
/// order), as [`manifest_controller`] decides them.
pub fn agreed_controller<'a>(
    records: impl IntoIterator<Item = &'a serde_json::Value>,
) -> Option<grasp::controller::ControllerSettings> {
    let mut found = None;
    for c in records {
        if c.is_null() {
            continue;
        }
        // The record's values as JSON objects, or as the JSON text the MCAP record holds.
        let parsed = match c.as_str() {
            Some(text) => serde_json::from_str(text),
            None => serde_json::from_value(c.clone()),
        };
        let Ok(c) = parsed else {
            return None;
        };
        match found {
            None => found = Some(c),
            Some(f) if f == c => {}
            Some(_) => return None,
        }
    }
    found
}
