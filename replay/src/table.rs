//! The per-trial rows (`--out FILE.parquet`), one row per replayed trial, in input order:
//!
//! ```text
//! session utf8, trial_id uint32, object_label utf8,
//! logged_score double (NaN when unknown), logged_end_reason utf8 (null without ENDED),
//! source utf8 ("log" | "reprobe" | "not_evaluable"),
//! policy_score double (null when not evaluable), policy_end_reason utf8 (null likewise),
//! policy_n_probes uint32 (null likewise),
//! first_disagreement int32 (null when the policy agreed throughout; −1 for the first
//!                           controller, k for the action after probe k),
//! logged_choice utf8, policy_choice utf8 (at the first disagreement: "T12", "keep",
//!                                         "terminate", "switch:T1"; null without one),
//! decisions_agreed uint32, decisions_reprobed uint32, decisions_not_evaluable uint32,
//! fallbacks uint32, not_evaluable_reason utf8 (null when evaluable),
//! calibration_score double (the log's own choice at the first disagreement, re-probed; null
//!                           when not tried or not scored),
//! calibration_failure utf8 (why it was not scored: "behaviour_unknown", "reprobe_…"; null else),
//! is_weight double (the trial's importance weight W_T; null without off-policy terms),
//! dr_score double, dr_above double (its doubly-robust terms; null likewise),
//! off_policy_failure utf8 (why it has no terms: "behaviour_unknown", "log_…"; null else)
//! ```
//!
//! Written atomically: a temporary file in the destination's directory, renamed into place when
//! complete; nothing is left behind on failure.

use std::path::Path;

use schemas::atomic::AtomicFile;
use std::sync::Arc;

use arrow_array::builder::{Float64Builder, Int32Builder, StringBuilder, UInt32Builder};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;

use crate::error::Error;
use crate::walk::TrialResult;

/// The Arrow schema of the rows.
pub fn schema() -> Schema {
    let f = |name: &str, t: DataType, nullable: bool| Field::new(name, t, nullable);
    Schema::new(vec![
        f("session", DataType::Utf8, false),
        f("trial_id", DataType::UInt32, false),
        f("object_label", DataType::Utf8, false),
        f("logged_score", DataType::Float64, false),
        f("logged_end_reason", DataType::Utf8, true),
        f("source", DataType::Utf8, false),
        f("policy_score", DataType::Float64, true),
        f("policy_end_reason", DataType::Utf8, true),
        f("policy_n_probes", DataType::UInt32, true),
        f("first_disagreement", DataType::Int32, true),
        f("logged_choice", DataType::Utf8, true),
        f("policy_choice", DataType::Utf8, true),
        f("decisions_agreed", DataType::UInt32, false),
        f("decisions_reprobed", DataType::UInt32, false),
        f("decisions_not_evaluable", DataType::UInt32, false),
        f("fallbacks", DataType::UInt32, false),
        f("not_evaluable_reason", DataType::Utf8, true),
        f("calibration_score", DataType::Float64, true),
        f("calibration_failure", DataType::Utf8, true),
        f("is_weight", DataType::Float64, true),
        f("dr_score", DataType::Float64, true),
        f("dr_above", DataType::Float64, true),
        f("off_policy_failure", DataType::Utf8, true),
    ])
}

fn u32_of(n: u64) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The rows as one batch.
pub fn batch(results: &[TrialResult]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let n = results.len();
    let mut session = StringBuilder::new();
    let mut trial_id = UInt32Builder::with_capacity(n);
    let mut label = StringBuilder::new();
    let mut logged_score = Float64Builder::with_capacity(n);
    let mut logged_end = StringBuilder::new();
    let mut source = StringBuilder::new();
    let mut policy_score = Float64Builder::with_capacity(n);
    let mut policy_end = StringBuilder::new();
    let mut policy_probes = UInt32Builder::with_capacity(n);
    let mut first = Int32Builder::with_capacity(n);
    let mut logged_choice = StringBuilder::new();
    let mut policy_choice = StringBuilder::new();
    let mut agreed = UInt32Builder::with_capacity(n);
    let mut reprobed = UInt32Builder::with_capacity(n);
    let mut not_evaluable = UInt32Builder::with_capacity(n);
    let mut fallbacks = UInt32Builder::with_capacity(n);
    let mut reason = StringBuilder::new();
    let mut calibration = Float64Builder::with_capacity(n);
    let mut calibration_failure = StringBuilder::new();
    let mut is_weight = Float64Builder::with_capacity(n);
    let mut dr_score = Float64Builder::with_capacity(n);
    let mut dr_above = Float64Builder::with_capacity(n);
    let mut off_policy_failure = StringBuilder::new();
    for r in results {
        session.append_value(&r.session);
        trial_id.append_value(r.trial_id);
        label.append_value(&r.label);
        logged_score.append_value(r.logged_score);
        logged_end.append_option(r.logged_end_reason.as_deref());
        source.append_value(r.source.as_str());
        let evaluable = r.policy_score().and(r.policy);
        policy_score.append_option(evaluable.map(|p| p.score));
        policy_end.append_option(evaluable.map(|p| p.end_reason.as_str()));
        policy_probes.append_option(evaluable.map(|p| p.n_probes));
        first.append_option(
            r.disagreement
                .map(|d| d.after_probe.map_or(-1, |k| k as i32)),
        );
        logged_choice.append_option(r.disagreement.map(|d| d.logged.to_string()));
        policy_choice.append_option(r.disagreement.map(|d| d.policy.to_string()));
        agreed.append_value(u32_of(r.decisions.agreed));
        reprobed.append_value(u32_of(r.decisions.reprobed));
        not_evaluable.append_value(u32_of(r.decisions.not_evaluable));
        fallbacks.append_value(u32_of(r.fallbacks));
        reason.append_option(r.reason.as_ref().map(ToString::to_string));
        calibration.append_option(
            r.calibration
                .as_ref()
                .and_then(|c| c.as_ref().ok().copied()),
        );
        calibration_failure.append_option(
            r.calibration
                .as_ref()
                .and_then(|c| c.as_ref().err().cloned()),
        );
        let terms = r.off_policy.as_ref().ok();
        is_weight.append_option(terms.map(|t| t.weight));
        dr_score.append_option(terms.map(|t| t.dr_score));
        dr_above.append_option(terms.map(|t| t.dr_above));
        off_policy_failure.append_option(r.off_policy.as_ref().err().cloned());
    }
    let columns: Vec<ArrayRef> = vec![
        Arc::new(session.finish()),
        Arc::new(trial_id.finish()),
        Arc::new(label.finish()),
        Arc::new(logged_score.finish()),
        Arc::new(logged_end.finish()),
        Arc::new(source.finish()),
        Arc::new(policy_score.finish()),
        Arc::new(policy_end.finish()),
        Arc::new(policy_probes.finish()),
        Arc::new(first.finish()),
        Arc::new(logged_choice.finish()),
        Arc::new(policy_choice.finish()),
        Arc::new(agreed.finish()),
        Arc::new(reprobed.finish()),
        Arc::new(not_evaluable.finish()),
        Arc::new(fallbacks.finish()),
        Arc::new(reason.finish()),
        Arc::new(calibration.finish()),
        Arc::new(calibration_failure.finish()),
        Arc::new(is_weight.finish()),
        Arc::new(dr_score.finish()),
        Arc::new(dr_above.finish()),
        Arc::new(off_policy_failure.finish()),
    ];
    RecordBatch::try_new(Arc::new(schema()), columns)
}

/// Writes the rows to `path` atomically.
pub fn write(path: &Path, results: &[TrialResult]) -> Result<(), Error> {
    let batch = batch(results).map_err(|source| Error::Arrow {
        path: path.to_owned(),
        source,
    })?;
    let out = AtomicFile::create(path).map_err(|e| Error::io(path, e))?;
    let parquet = |source| Error::Parquet {
        path: path.to_owned(),
        source,
    };
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::default()))
        .build();
    let file = out.reopen().map_err(|e| Error::io(path, e))?;
    let mut writer = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(parquet)?;
    writer.write(&batch).map_err(parquet)?;
    writer.close().map_err(parquet)?;
    out.commit().map_err(|e| Error::io(path, e))
}
