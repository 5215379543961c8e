//! Table builders (rows in, `RecordBatch` out) and the Parquet table writer.
//!
//! A builder accumulates rows column by column; [`TableWriter`] hands a batch to Parquet every
//! [`BATCH_ROWS`] rows, so memory stays bounded by a few batches (one inline, three with an
//! encoder thread) plus Parquet's open row group.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{
    ArrayBuilder, BooleanBuilder, Float64Builder, Int32Builder, Int64Builder, StringBuilder,
    UInt32Builder,
};
use arrow_array::{
    ArrayRef, BooleanArray, FixedSizeListArray, Float64Array, ListArray, RecordBatch, StructArray,
    UInt8Array,
};
use arrow_buffer::{NullBuffer, OffsetBuffer};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::{ArrowSchemaConverter, ArrowWriter};
use parquet::basic::{Compression, Encoding as ParquetEncoding, Type as PhysicalType, ZstdLevel};
use parquet::file::properties::WriterProperties;
use parquet::schema::types::ColumnPath;
use schemas::dataset;

use crate::assemble::{ProbeRow, SegmentRow, TrialRow};
use crate::error::Error;
use crate::options::Pipeline;

/// Rows per batch handed to Parquet.
pub const BATCH_ROWS: usize = 8192;
/// Rows per Parquet row group: what the writer holds (encoded) before it writes one out, so the
/// memory of one part stays bounded whatever the size of its recording.
pub const ROW_GROUP_ROWS: usize = 65_536;

/// Builds one table's batches from rows.
pub trait TableBuilder: Default {
    /// The row type.
    type Row;
    /// The table's Arrow schema (docs/design.md §4).
    fn schema() -> SchemaRef;
    /// Appends a row of `session`.
    fn append(&mut self, session: &str, row: &Self::Row);
    /// Rows appended since the last `finish`.
    fn len(&self) -> usize;
    /// Whether no rows are pending.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The pending rows as a batch; the builder is empty afterwards.
    fn finish(&mut self) -> RecordBatch;
}

fn fixed_list(values: Vec<f64>, n: i32) -> ArrayRef {
    let DataType::FixedSizeList(item, _) = dataset::fixed_doubles(n) else {
        unreachable!("fixed_doubles is a fixed-size list")
    };
    Arc::new(FixedSizeListArray::new(
        item,
        n,
        Arc::new(Float64Array::from(values)),
        None,
    ))
}

fn item_field(list: DataType) -> Arc<Field> {
    match list {
        DataType::List(item) => item,
        _ => unreachable!("a list type"),
    }
}

/// Builds batches of the probes table.
#[derive(Default)]
pub struct ProbesBuilder {
    session: StringBuilder,
    trial_id: UInt32Builder,
    probe_index: UInt32Builder,
    stamp_ns: Int64Builder,
    segment: Int32Builder,
    contact_set: StringBuilder,
    offsets: Vec<i32>,
    finger: Vec<u8>,
    in_contact: Vec<bool>,
    position: Vec<f64>,
    normal: Vec<f64>,
    normal_force: Vec<f64>,
    epsilon: Float64Builder,
    epsilon_dot: Float64Builder,
    converged: BooleanBuilder,
}

impl TableBuilder for ProbesBuilder {
    type Row = ProbeRow;

    fn schema() -> SchemaRef {
        dataset::probes_schema()
    }

    fn append(&mut self, session: &str, row: &ProbeRow) {
        if self.offsets.is_empty() {
            // A batch begins: room for three contacts a probe, the hand's fingers.
            let contacts = 3 * BATCH_ROWS;
            self.offsets.reserve(BATCH_ROWS + 1);
            self.finger.reserve(contacts);
            self.in_contact.reserve(contacts);
            self.position.reserve(3 * contacts);
            self.normal.reserve(3 * contacts);
            self.normal_force.reserve(contacts);
            self.offsets.push(0);
        }
        self.session.append_value(session);
        self.trial_id.append_value(row.trial_id);
        self.probe_index.append_value(row.probe_index);
        self.stamp_ns.append_value(row.stamp_ns);
        self.segment.append_option(row.segment);
        self.contact_set
            .append_option(row.contact_set.map(|c| c.as_str()));
        for c in &row.contacts {
            self.finger.push(c.finger);
            self.in_contact.push(c.in_contact);
            self.position.extend_from_slice(&c.position);
            self.normal.extend_from_slice(&c.normal);
            self.normal_force.push(c.normal_force);
        }
        self.offsets.push(self.finger.len() as i32);
        self.epsilon.append_value(row.epsilon);
        self.epsilon_dot.append_value(row.epsilon_dot);
        self.converged.append_value(row.converged);
    }

    fn len(&self) -> usize {
        self.trial_id.len()
    }

    fn finish(&mut self) -> RecordBatch {
        let mut offsets = std::mem::take(&mut self.offsets);
        if offsets.is_empty() {
            offsets.push(0);
        }
        let contacts = StructArray::new(
            dataset::contact_fields(),
            vec![
                Arc::new(UInt8Array::from(std::mem::take(&mut self.finger))) as ArrayRef,
                Arc::new(BooleanArray::from(std::mem::take(&mut self.in_contact))),
                fixed_list(std::mem::take(&mut self.position), 3),
                fixed_list(std::mem::take(&mut self.normal), 3),
                Arc::new(Float64Array::from(std::mem::take(&mut self.normal_force))),
            ],
            None,
        );
        let contacts = ListArray::new(
            item_field(dataset::contacts_type()),
            OffsetBuffer::new(offsets.into()),
            Arc::new(contacts),
            None,
        );
        RecordBatch::try_new(
            Self::schema(),
            vec![
                Arc::new(self.session.finish()),
                Arc::new(self.trial_id.finish()),
                Arc::new(self.probe_index.finish()),
                Arc::new(self.stamp_ns.finish()),
                Arc::new(self.segment.finish()),
                Arc::new(self.contact_set.finish()),
                Arc::new(contacts),
                Arc::new(self.epsilon.finish()),
                Arc::new(self.epsilon_dot.finish()),
                Arc::new(self.converged.finish()),
            ],
        )
        .expect("the probes columns match their schema")
    }
}

/// Builds batches of the segments table.
#[derive(Default)]
pub struct SegmentsBuilder {
    session: StringBuilder,
    trial_id: UInt32Builder,
    segment: Int32Builder,
    contact_set: StringBuilder,
    first_probe: UInt32Builder,
    last_probe: UInt32Builder,
    n_probes: UInt32Builder,
    converged: BooleanBuilder,
    epsilon_final: Float64Builder,
}

impl TableBuilder for SegmentsBuilder {
    type Row = SegmentRow;

    fn schema() -> SchemaRef {
        dataset::segments_schema()
    }

    fn append(&mut self, session: &str, row: &SegmentRow) {
        self.session.append_value(session);
        self.trial_id.append_value(row.trial_id);
        self.segment.append_value(row.segment);
        self.contact_set.append_value(row.contact_set.as_str());
        self.first_probe.append_value(row.first_probe);
        self.last_probe.append_value(row.last_probe);
        self.n_probes.append_value(row.n_probes);
        self.converged.append_value(row.converged);
        self.epsilon_final.append_value(row.epsilon_final);
    }

    fn len(&self) -> usize {
        self.trial_id.len()
    }

    fn finish(&mut self) -> RecordBatch {
        RecordBatch::try_new(
            Self::schema(),
            vec![
                Arc::new(self.session.finish()),
                Arc::new(self.trial_id.finish()),
                Arc::new(self.segment.finish()),
                Arc::new(self.contact_set.finish()),
                Arc::new(self.first_probe.finish()),
                Arc::new(self.last_probe.finish()),
                Arc::new(self.n_probes.finish()),
                Arc::new(self.converged.finish()),
                Arc::new(self.epsilon_final.finish()),
            ],
        )
        .expect("the segments columns match their schema")
    }
}

/// Builds batches of the trials table.
#[derive(Default)]
pub struct TrialsBuilder {
    session: StringBuilder,
    trial_id: UInt32Builder,
    object_label: StringBuilder,
    dim_offsets: Vec<i32>,
    dims: Vec<f64>,
    has_object: Vec<bool>,
    pose: Vec<f64>,
    mesh_uri: StringBuilder,
    n_probes: UInt32Builder,
    end_reason: StringBuilder,
    mu0: Float64Builder,
    score: Float64Builder,
    mu0_source: StringBuilder,
}

impl TableBuilder for TrialsBuilder {
    type Row = TrialRow;

    fn schema() -> SchemaRef {
        dataset::trials_schema()
    }

    fn append(&mut self, session: &str, row: &TrialRow) {
        if self.dim_offsets.is_empty() {
            self.dim_offsets.push(0);
        }
        self.session.append_value(session);
        self.trial_id.append_value(row.trial_id);
        match &row.object {
            Some(o) => {
                self.object_label.append_value(&o.label);
                self.dims.extend_from_slice(&o.dimensions);
                self.pose.extend_from_slice(&o.pose);
                self.mesh_uri.append_value(&o.mesh_uri);
            }
            None => {
                self.object_label.append_null();
                self.pose.extend_from_slice(&[0.0; 7]);
                self.mesh_uri.append_null();
            }
        }
        self.has_object.push(row.object.is_some());
        self.dim_offsets.push(self.dims.len() as i32);
        self.n_probes.append_value(row.n_probes);
        self.end_reason.append_option(row.end_reason.as_deref());
        self.mu0.append_value(row.mu0);
        self.score.append_value(row.score);
        self.mu0_source.append_option(row.mu0_source);
    }

    fn len(&self) -> usize {
        self.trial_id.len()
    }

    fn finish(&mut self) -> RecordBatch {
        let mut offsets = std::mem::take(&mut self.dim_offsets);
        if offsets.is_empty() {
            offsets.push(0);
        }
        let nulls = NullBuffer::from(std::mem::take(&mut self.has_object));
        let nulls = (nulls.null_count() > 0).then_some(nulls);
        let dims = ListArray::new(
            item_field(dataset::dimensions_type()),
            OffsetBuffer::new(offsets.into()),
            Arc::new(Float64Array::from(std::mem::take(&mut self.dims))),
            nulls.clone(),
        );
        let DataType::FixedSizeList(item, _) = dataset::fixed_doubles(7) else {
            unreachable!("fixed_doubles is a fixed-size list")
        };
        let pose = FixedSizeListArray::new(
            item,
            7,
            Arc::new(Float64Array::from(std::mem::take(&mut self.pose))),
            nulls,
        );
        RecordBatch::try_new(
            Self::schema(),
            vec![
                Arc::new(self.session.finish()),
                Arc::new(self.trial_id.finish()),
                Arc::new(self.object_label.finish()),
                Arc::new(dims),
                Arc::new(pose),
                Arc::new(self.mesh_uri.finish()),
                Arc::new(self.n_probes.finish()),
                Arc::new(self.end_reason.finish()),
                Arc::new(self.mu0.finish()),
                Arc::new(self.score.finish()),
                Arc::new(self.mu0_source.finish()),
            ],
        )
        .expect("the trials columns match their schema")
    }
}

/// Writes one table to a Parquet file (zstd), from rows, in the order given. Close it with
/// [`TableWriter::close`]; a writer dropped unclosed leaves an unreadable file, which the caller
/// then deletes (it is a temporary file).
///
/// With [`Pipeline::Apart`], the Parquet encoding and compression of its batches run on a
/// thread of the writer's own, one batch queued at most: the rows of a batch are built while
/// the batch before is encoded, so a lone recording uses a second core, and memory holds at
/// most three batches besides Parquet's open row group (docs/decisions.md §4).
pub struct TableWriter<B: TableBuilder> {
    path: PathBuf,
    builder: B,
    encoder: Encoder,
    rows: u64,
}

type Closed = Result<(), parquet::errors::ParquetError>;

/// A [`TableWriter`]'s Parquet writer, inline or on its own thread.
enum Encoder {
    Inline(Box<ArrowWriter<File>>),
    Apart(EncoderThread),
    /// Closed, or stopped at an error already returned.
    Done,
}

/// The encoder thread: it takes batches until their sender is dropped, then closes the file;
/// it stops at its first error.
struct EncoderThread {
    batches: Option<std::sync::mpsc::SyncSender<RecordBatch>>,
    thread: Option<std::thread::JoinHandle<Closed>>,
}

impl EncoderThread {
    fn finish(&mut self) -> Closed {
        self.batches = None;
        match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(closed)) => closed,
            Some(Err(panic)) => std::panic::resume_unwind(panic),
            None => Err(stopped()),
        }
    }
}

impl Drop for EncoderThread {
    fn drop(&mut self) {
        // An unclosed writer's thread ends before the writer does (it has at most one batch
        // to encode); what it wrote is a temporary file the caller deletes.
        self.batches = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Encoder {
    fn new(writer: ArrowWriter<File>, pipeline: Pipeline) -> Encoder {
        if pipeline == Pipeline::Inline {
            return Encoder::Inline(Box::new(writer));
        }
        let (batches, queue) = std::sync::mpsc::sync_channel::<RecordBatch>(1);
        // The writer is handed over once the thread is there, so that it stays here when the
        // system gives no thread (an address-space or thread limit): then it encodes inline.
        let (hand, handed) = std::sync::mpsc::sync_channel::<ArrowWriter<File>>(1);
        let spawned = std::thread::Builder::new().spawn(move || {
            let Ok(mut writer) = handed.recv() else {
                return Ok(());
            };
            for batch in queue {
                writer.write(&batch)?;
            }
            writer.into_inner().map(drop)
        });
        let Ok(thread) = spawned else {
            return Encoder::Inline(Box::new(writer));
        };
        if let Err(unsent) = hand.send(writer) {
            return Encoder::Inline(Box::new(unsent.0));
        }
        Encoder::Apart(EncoderThread {
            batches: Some(batches),
            thread: Some(thread),
        })
    }

    /// Encodes `batch`, or queues it; an error of the encoder thread shows here or at
    /// [`Encoder::finish`].
    fn write(&mut self, batch: RecordBatch) -> Result<(), parquet::errors::ParquetError> {
        match self {
            Encoder::Inline(writer) => writer.write(&batch),
            Encoder::Apart(t) => {
                if t.batches.as_ref().is_some_and(|b| b.send(batch).is_ok()) {
                    return Ok(());
                }
                // The thread has stopped: its error.
                self.finish()
            }
            Encoder::Done => Err(stopped()),
        }
    }

    /// Writes what is queued and closes the file.
    fn finish(&mut self) -> Closed {
        match std::mem::replace(self, Encoder::Done) {
            Encoder::Inline(writer) => writer.into_inner().map(drop),
            Encoder::Apart(mut t) => t.finish(),
            Encoder::Done => Err(stopped()),
        }
    }
}

fn stopped() -> parquet::errors::ParquetError {
    parquet::errors::ParquetError::General("the writer had stopped at an error".into())
}

/// The Parquet writer properties of a table of `schema`: zstd; dictionary encoding only where
/// values repeat (names); every double (the measurements) in BYTE_STREAM_SPLIT, whose byte
/// planes zstd compresses better and faster than plain doubles (docs/decisions.md §4);
/// everything else plain.
///
/// Public so that the output's own cost can be measured apart
/// (`cargo run --release -p ingest --example mcap_floor -- --output DATASET RECORDING…`).
pub fn writer_properties(
    schema: &Schema,
) -> Result<WriterProperties, parquet::errors::ParquetError> {
    let mut props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::default()))
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_dictionary_enabled(false);
    for name in [
        "session",
        "contact_set",
        "object_label",
        "object_mesh_uri",
        "end_reason",
        "mu0_source",
    ] {
        props = props.set_column_dictionary_enabled(ColumnPath::from(name), true);
    }
    for column in ArrowSchemaConverter::new().convert(schema)?.columns() {
        if column.physical_type() == PhysicalType::DOUBLE {
            props = props
                .set_column_encoding(column.path().clone(), ParquetEncoding::BYTE_STREAM_SPLIT);
        }
    }
    Ok(props.build())
}

impl<B: TableBuilder> TableWriter<B> {
    /// Writes a table of `B`'s schema into `file`, which is at `path` (named in errors), its
    /// batches encoded as `pipeline` says.
    pub fn new(file: File, path: &Path, pipeline: Pipeline) -> Result<Self, Error> {
        let parquet = |source| Error::Parquet {
            path: path.to_owned(),
            source,
        };
        let props = writer_properties(&B::schema()).map_err(parquet)?;
        let writer = ArrowWriter::try_new(file, B::schema(), Some(props)).map_err(parquet)?;
        Ok(TableWriter {
            path: path.to_owned(),
            builder: B::default(),
            encoder: Encoder::new(writer, pipeline),
            rows: 0,
        })
    }

    fn parquet(&self, source: parquet::errors::ParquetError) -> Error {
        Error::Parquet {
            path: self.path.clone(),
            source,
        }
    }

    fn flush_rows(&mut self) -> Result<(), Error> {
        if !self.builder.is_empty() {
            let batch = self.builder.finish();
            self.encoder.write(batch).map_err(|e| self.parquet(e))?;
        }
        Ok(())
    }

    /// Appends one row.
    pub fn append(&mut self, session: &str, row: &B::Row) -> Result<(), Error> {
        self.builder.append(session, row);
        self.rows += 1;
        if self.builder.len() >= BATCH_ROWS {
            self.flush_rows()?;
        }
        Ok(())
    }

    /// Writes what is pending and closes the file; returns the row count. The file is not
    /// synced: the commit syncs every new part at once ([`crate::dataset`]).
    pub fn close(mut self) -> Result<u64, Error> {
        self.flush_rows()?;
        self.encoder.finish().map_err(|e| self.parquet(e))?;
        Ok(self.rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{ContactItem, ObjectMsg};
    use arrow_array::Array;
    use grasp::contact::ContactSet;

    fn probe_row(trial_id: u32, k: u32, segment: Option<i32>) -> ProbeRow {
        ProbeRow {
            trial_id,
            probe_index: k,
            stamp_ns: 7,
            segment,
            contact_set: segment.map(|_| ContactSet::T12),
            contacts: vec![
                ContactItem {
                    finger: 2,
                    in_contact: true,
                    position: [1.0, 2.0, 3.0],
                    normal: [0.0, 0.0, 1.0],
                    normal_force: 0.08,
                };
                (k % 3) as usize
            ],
            epsilon: 0.5,
            epsilon_dot: f64::NAN,
            converged: false,
        }
    }

    #[test]
    fn probes_batch_has_the_schema_and_nulls() {
        let mut b = ProbesBuilder::default();
        b.append("s", &probe_row(1, 0, None));
        b.append("s", &probe_row(1, 1, Some(0)));
        b.append("s", &probe_row(1, 2, Some(0)));
        let batch = b.finish();
        assert_eq!(batch.schema(), dataset::probes_schema());
        assert_eq!(batch.num_rows(), 3);
        assert!(batch.column(4).is_null(0) && batch.column(5).is_null(0));
        assert!(batch.column(4).is_valid(1));
        let contacts = batch
            .column(6)
            .as_any()
            .downcast_ref::<ListArray>()
            .unwrap();
        assert_eq!(contacts.value_length(2), 2);
        assert_eq!(contacts.value_length(0), 0);
        assert!(b.is_empty());
        assert_eq!(b.finish().num_rows(), 0);
    }

    #[test]
    fn trials_without_started_have_null_object_fields() {
        let mut b = TrialsBuilder::default();
        let row = |object| TrialRow {
            trial_id: 1,
            object,
            n_probes: 3,
            end_reason: None,
            mu0: f64::NAN,
            score: f64::NAN,
            mu0_source: None,
        };
        b.append("s", &row(None));
        b.append(
            "s",
            &row(Some(ObjectMsg {
                label: String::new(),
                dimensions: vec![0.1, 0.2],
                pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                mesh_uri: String::new(),
            })),
        );
        let batch = b.finish();
        assert_eq!(batch.schema(), dataset::trials_schema());
        for col in 2..6 {
            assert!(batch.column(col).is_null(0), "column {col}");
            assert!(batch.column(col).is_valid(1), "column {col}");
        }
        assert!(batch.column(7).is_null(1) && batch.column(10).is_null(1));
    }

    #[test]
    fn a_part_encoded_apart_is_the_part_encoded_inline() {
        let dir = tempfile::tempdir().unwrap();
        let write = |pipeline: Pipeline| {
            let path = dir.path().join(format!("{pipeline:?}.parquet"));
            let file = File::create(&path).unwrap();
            let mut w = TableWriter::<ProbesBuilder>::new(file, &path, pipeline).unwrap();
            // Several batches and two row groups.
            for k in 0..(ROW_GROUP_ROWS as u32 + 3 * BATCH_ROWS as u32 + 7) {
                w.append("s", &probe_row(k / 50, k % 50, Some(0))).unwrap();
            }
            w.close().unwrap();
            std::fs::read(&path).unwrap()
        };
        assert!(write(Pipeline::Inline) == write(Pipeline::Apart));
    }

    /// A write that fails on the encoder thread is an error of the writer, naming its file:
    /// never a part that ends early.
    #[test]
    #[cfg(target_os = "linux")]
    fn a_failed_write_apart_is_an_error_naming_the_part() {
        let path = PathBuf::from("/dev/full");
        for pipeline in [Pipeline::Inline, Pipeline::Apart] {
            let file = File::options().write(true).open(&path).unwrap();
            let mut w = TableWriter::<ProbesBuilder>::new(file, &path, pipeline).unwrap();
            // Past a row group: the writer writes (and fails) before it is closed.
            let rows = ROW_GROUP_ROWS as u32 + 2 * BATCH_ROWS as u32;
            let err = (0..rows)
                .try_for_each(|k| w.append("s", &probe_row(k / 50, k % 50, Some(0))))
                .and_then(|()| w.close().map(|_| ()))
                .unwrap_err();
            // The whole chain, as the CLI prints it: the part, then what went wrong.
            let mut chain = err.to_string();
            let mut source = std::error::Error::source(&err);
            while let Some(s) = source {
                chain += &format!(": {s}");
                source = s.source();
            }
            assert!(
                matches!(err, Error::Parquet { .. }),
                "{pipeline:?}: {chain}"
            );
            assert!(chain.contains("/dev/full"), "{pipeline:?}: {chain}");
            assert!(chain.contains("No space left"), "{pipeline:?}: {chain}");
        }
    }

    #[test]
    fn writer_flushes_batches_and_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.parquet");
        let file = File::create(&path).unwrap();
        let mut w = TableWriter::<ProbesBuilder>::new(file, &path, Pipeline::Apart).unwrap();
        for k in 0..(BATCH_ROWS as u32 + 10) {
            w.append("s", &probe_row(k / 50, k % 50, Some(0))).unwrap();
        }
        assert_eq!(w.close().unwrap(), BATCH_ROWS as u64 + 10);
        let file = File::open(&path).unwrap();
        let reader =
            parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
        assert_eq!(reader.schema().as_ref(), dataset::probes_schema().as_ref());
        let rows: usize = reader.build().unwrap().map(|b| b.unwrap().num_rows()).sum();
        assert_eq!(rows, BATCH_ROWS + 10);
    }
}
