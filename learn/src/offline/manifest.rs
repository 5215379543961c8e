//! What offline learning reads of a dataset's manifest.json: the manifest itself ([`manifest`],
//! an error when there is none) and the controller settings its sources were recorded with
//! ([`manifest_controller`]).

use std::path::Path;

use schemas::dataset::{Dataset, Manifest};

use super::OfflineError;

/// The dataset's manifest, checked against its tables (an error when there is none).
pub fn manifest(dir: &Path) -> Result<Manifest, OfflineError> {
    Dataset::open_if_any(dir)?
        .map(|d| d.manifest().clone())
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
    let mut found = None;
    for source in &manifest(dir)?.sources {
        let c = source
            .metadata
            .as_ref()
            .and_then(|m| m.get("controller"))
            .unwrap_or(&serde_json::Value::Null);
        if c.is_null() {
            continue;
        }
        // The record's values as JSON objects, or as the JSON text the MCAP record holds.
        let parsed = match c.as_str() {
            Some(text) => serde_json::from_str(text),
            None => serde_json::from_value(c.clone()),
        };
        let Ok(c) = parsed else {
            return Ok(None);
        };
        match found {
            None => found = Some(c),
            Some(f) if f == c => {}
            Some(_) => return Ok(None),
        }
    }
    Ok(found)
}
