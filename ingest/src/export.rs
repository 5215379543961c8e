//! Any topic of a recording as a Parquet table (`graspbag export`): one row per message, the
//! message's log and publish times, then one column per top-level field of its type, built
//! straight from the CDR payloads by the schema's decoding plan ([`schemas::arrow`]).
//!
//! A robot's recording carries more than the protocol topics — joint states, wrist wrenches,
//! operator notes — and a lab wants them beside the observation tables in pandas, polars or
//! DuckDB. Export is strict: a schema it cannot plan, a message that does not decode, or damage
//! the reader reports (a truncated tail, a bad chunk) is an error naming the file and where;
//! nothing is written then. The output appears whole or not at all ([`schemas::atomic`]).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, RecordBatch, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;
use schemas::arrow::MessageBatchBuilder;
use schemas::atomic::AtomicFile;
use schemas::bag::{self, BagReader, ReadOptions};
use schemas::ros2msg::Plan;

use crate::error::Error;

/// Rows per record batch (and Parquet row group at most).
const BATCH_ROWS: usize = 8192;
/// A batch is finished early when its payloads pass this many bytes (images, point clouds).
const BATCH_BYTES: usize = 64 << 20;

/// What [`export_topic`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportReport {
    /// The Parquet file.
    pub out: PathBuf,
    /// The topic's message type.
    pub type_name: String,
    /// Rows (messages) written.
    pub rows: u64,
}

/// The columns every exported table starts with: the MCAP log and publish times (ns).
fn time_fields() -> [Field; 2] {
    [
        Field::new("log_time_ns", DataType::UInt64, false),
        Field::new("publish_time_ns", DataType::UInt64, false),
    ]
}

struct Output {
    tmp: AtomicFile,
    writer: ArrowWriter<File>,
    schema: SchemaRef,
}

/// Writes every message of `topic` in `recording` (a bare .mcap or a rosbag2 directory) to the
/// Parquet file `out`, in the reader's order (log time).
pub fn export_topic(recording: &Path, topic: &str, out: &Path) -> Result<ExportReport, Error> {
    let reader = BagReader::open(
        recording,
        ReadOptions::default().with_topics([topic.to_owned()]),
    )
    .map_err(|source| Error::Read { source })?;
    let Some(info) = reader.info().topics.iter().find(|t| t.name == topic) else {
        return Err(Error::NoSuchTopic {
            path: recording.to_owned(),
            topic: topic.to_owned(),
            found: reader
                .info()
                .topics
                .iter()
                .map(|t| format!("{} ({})", t.name, t.type_name))
                .collect(),
        });
    };
    let type_name = info.type_name.clone();

    let mut plan: Option<(String, Plan)> = None;
    let mut builder: Option<MessageBatchBuilder> = None;
    let mut times: (Vec<u64>, Vec<u64>) = (Vec::new(), Vec::new());
    let mut output: Option<Output> = None;
    let mut rows = 0u64;
    for item in reader {
        let m = match item.map_err(|source| Error::Read { source })? {
            bag::Event::Message(m) => m,
            bag::Event::Problem(p) => {
                return Err(Error::ExportDamaged {
                    path: recording.to_owned(),
                    what: p.to_string(),
                });
            }
        };
        let schema_error = |problem: String| Error::Schema {
            path: recording.to_owned(),
            topic: topic.to_owned(),
            type_name: m.channel.type_name.clone(),
            field: String::new(),
            problem,
        };
        if m.channel.message_encoding != bag::MESSAGE_ENCODING
            || m.channel.schema_encoding != bag::SCHEMA_ENCODING
        {
            return Err(schema_error(format!(
                "message encoding {:?} with schema encoding {:?}, expected {:?} with {:?}",
                m.channel.message_encoding,
                m.channel.schema_encoding,
                bag::MESSAGE_ENCODING,
                bag::SCHEMA_ENCODING
            )));
        }
        // One plan for the topic: a split bag repeats the schema in every file.
        match &plan {
            Some((text, _)) if *text == m.channel.schema_text => {}
            Some(_) => {
                return Err(schema_error(
                    "the schema changes within the recording; export one file at a time".into(),
                ));
            }
            None => {
                let p = Plan::from_schema(&m.channel.type_name, &m.channel.schema_text)
                    .map_err(|e| schema_error(e.to_string()))?;
                let b = MessageBatchBuilder::new(&p).map_err(|e| schema_error(e.to_string()))?;
                builder = Some(b);
                plan = Some((m.channel.schema_text.clone(), p));
            }
        }
        let b = builder.as_mut().expect("planned above");
        b.append(&m.data).map_err(|e| Error::Undecodable {
            path: m.file.to_path_buf(),
            offset: m.offset,
            topic: topic.to_owned(),
            log_time: m.log_time,
            what: e.to_string(),
        })?;
        times.0.push(m.log_time);
        times.1.push(m.publish_time);
        rows += 1;
        if b.len() >= BATCH_ROWS || b.payload_bytes() >= BATCH_BYTES {
            flush(out, &mut output, b, &mut times)?;
        }
    }
    let Some(mut b) = builder else {
        return Err(Error::NoMessages {
            path: recording.to_owned(),
            topic: topic.to_owned(),
        });
    };
    if !b.is_empty() {
        flush(out, &mut output, &mut b, &mut times)?;
    }
    let output = output.expect("a batch was flushed");
    let parquet = |source| Error::Parquet {
        path: out.to_owned(),
        source,
    };
    output.writer.close().map_err(parquet)?;
    output.tmp.commit().map_err(|e| Error::io(out, e))?;
    Ok(ExportReport {
        out: out.to_owned(),
        type_name,
        rows,
    })
}

/// Writes the builder's batch, with its times, to the output (created at the first batch).
fn flush(
    out: &Path,
    output: &mut Option<Output>,
    builder: &mut MessageBatchBuilder,
    times: &mut (Vec<u64>, Vec<u64>),
) -> Result<(), Error> {
    let parquet = |source| Error::Parquet {
        path: out.to_owned(),
        source,
    };
    let messages = builder.finish();
    if output.is_none() {
        let tmp = AtomicFile::create(out).map_err(|e| Error::io(out, e))?;
        let fields: Vec<Field> = time_fields()
            .into_iter()
            .chain(
                messages
                    .schema()
                    .fields()
                    .iter()
                    .map(|f| f.as_ref().clone()),
            )
            .collect();
        let schema = Arc::new(Schema::new(fields));
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(ZstdLevel::default()))
            .set_max_row_group_row_count(Some(BATCH_ROWS))
            .build();
        let file = tmp.reopen().map_err(|e| Error::io(out, e))?;
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(parquet)?;
        *output = Some(Output {
            tmp,
            writer,
            schema,
        });
    }
    let o = output.as_mut().expect("created above");
    let mut columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from(std::mem::take(&mut times.0))),
        Arc::new(UInt64Array::from(std::mem::take(&mut times.1))),
    ];
    columns.extend(messages.columns().iter().cloned());
    let batch = RecordBatch::try_new(o.schema.clone(), columns).map_err(|source| Error::Arrow {
        path: out.to_owned(),
        source,
    })?;
    o.writer.write(&batch).map_err(parquet)
}
