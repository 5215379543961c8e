//! Messages of any `ros2msg` schema as Arrow record batches: one row per message, one column per
//! top-level field, built straight from CDR payloads by following a [`Plan`].
//!
//! [`arrow_schema()`] gives the Arrow schema of a plan; a [`MessageBatchBuilder`] takes payloads
//! with [`append`](MessageBatchBuilder::append) (or decoded [`Value`]s with
//! [`append_value`](MessageBatchBuilder::append_value)) and hands back a [`RecordBatch`] on
//! [`finish`](MessageBatchBuilder::finish). The caller finishes every N rows, so memory stays
//! bounded by one batch.
//!
//! # The type mapping
//!
//! | ROS 2 (`.msg`)                               | Arrow                                   |
//! |----------------------------------------------|-----------------------------------------|
//! | `bool`                                       | `Boolean`                               |
//! | `int8` `int16` `int32` `int64`               | `Int8` `Int16` `Int32` `Int64`          |
//! | `uint8` `uint16` `uint32` `uint64`           | `UInt8` `UInt16` `UInt32` `UInt64`      |
//! | `byte`, `char` (one value)                   | `UInt8`                                 |
//! | `float32` `float64`                          | `Float32` `Float64`                     |
//! | `string`, `wstring`, `string<=N`, `wstring<=N` | `Utf8`                                |
//! | `uint8[]`, `byte[]`, `char[]`, also `[<=N]`  | `Binary`                                |
//! | `uint8[N]`, `byte[N]`, `char[N]`             | `FixedSizeBinary(N)`                    |
//! | a message type                               | `Struct` of its fields in wire order    |
//! | `T[]`, `T[<=N]` (any other `T`)              | `List<T>`                               |
//! | `T[N]` (any other `T`)                       | `FixedSizeList<T, N>`                   |
//!
//! Decisions the contract left open, made here:
//! - **Octet arrays are binary**, not `List<UInt8>`: an image's or a point cloud's `data` stays
//!   one contiguous buffer with one offset per message (not one `UInt8` item per byte), as
//!   [`Value::Bytes`] holds it. `byte`, `char` and `uint8` are all unsigned octets.
//! - **Nothing is nullable**: a ROS message has no nulls, so every field, struct child and list
//!   item is declared non-null (list and fixed-size-list children are named `item`, the arrow-rs
//!   and pyarrow default). NaN and ±inf stay floats.
//! - **Bounds are checked, not typed**: `string<=N` and `T[<=N]` decode with their bounds
//!   enforced and become `Utf8` and `List`; the bound is not part of the Arrow type.
//! - **Offsets are 32-bit** (`Utf8`, `Binary`, `List`, as pyarrow writes by default). A batch
//!   whose string, byte or list data would pass 2³¹−1 in one column is refused with
//!   [`ToArrowError::BatchFull`], the builder unchanged: finish the batch and append again
//!   ([`MessageBatchBuilder::payload_bytes`] lets a caller finish by size as well as by rows).
//! - **wstring** (UTF-16 on the wire) is transcoded to UTF-8, as [`Plan::decode`] does.
//! - A type without fields (`std_msgs/Empty`) is a struct without children; a top-level one
//!   gives a batch without columns that still counts its rows.
//!
//! A payload or value that does not fit leaves the builder exactly as it was: every column keeps
//! the length it had, so a caller may report the message and go on with the next.
//!
//! # Example
//!
//! ```
//! use arrow_array::cast::AsArray;
//! use arrow_array::types::{Float64Type, UInt32Type};
//! use schemas::arrow::MessageBatchBuilder;
//! use schemas::msgs::{Contact, Header, Point, RosMessage, TactileProbe, Vector3};
//!
//! let mut builder = MessageBatchBuilder::new(TactileProbe::plan())?;
//! for probe_index in 0..3 {
//!     let probe = TactileProbe {
//!         header: Header { frame_id: "hand".into(), ..Header::default() },
//!         trial_id: 7,
//!         probe_index,
//!         contacts: vec![Contact {
//!             finger: Contact::FINGER_T,
//!             in_contact: true,
//!             position: Point { x: 0.02, y: 0.0, z: 0.1 },
//!             normal: Vector3 { x: -1.0, y: 0.0, z: 0.0 },
//!             normal_force: 0.05 + 0.01 * f64::from(probe_index),
//!         }],
//!     };
//!     builder.append(&probe.to_cdr())?;
//! }
//! let batch = builder.finish();
//! assert_eq!(batch.num_rows(), 3);
//! assert!(builder.is_empty()); // ready for the next batch
//!
//! let probe_index = batch["probe_index"].as_primitive::<UInt32Type>();
//! assert_eq!(probe_index.values(), &[0, 1, 2]);
//!
//! // contacts: List<Struct<finger, in_contact, position, normal, normal_force>>
//! let contacts = batch["contacts"].as_list::<i32>();
//! let third = contacts.value(2);
//! let force = third.as_struct()["normal_force"].as_primitive::<Float64Type>();
//! assert!((force.value(0) - 0.07).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod columns;

use std::sync::Arc;

use arrow_array::{RecordBatch, RecordBatchOptions, StructArray};
use arrow_schema::{DataType, Schema, SchemaRef};
use thiserror::Error;

use crate::cdr::{CdrReader, DecodeError};
use crate::dynamic::{Value, ValueError};
use crate::ros2msg::Plan;
use columns::Col;

/// Why a schema, a payload or a value could not go into Arrow arrays.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum ToArrowError {
    /// The payload does not decode with the plan (offset and field path inside).
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// A value that does not fit the schema ([`MessageBatchBuilder::append_value`]): of another
    /// type, a fixed array of the wrong length, or over a string or sequence bound.
    #[error(transparent)]
    Value(#[from] ValueError),
    /// The message would take a column's 32-bit offsets past 2³¹−1 (bytes of strings or binary,
    /// or list items, in this batch). The builder is unchanged: finish the batch, append again.
    #[error(
        "column `{column}`: this message would take the batch past {limit} offsets; finish the batch and append it again"
    )]
    BatchFull {
        /// Path of the column in the batch (`contacts.item`, `header.frame_id`).
        column: String,
        /// `i32::MAX`.
        limit: usize,
    },
    /// A fixed array longer than Arrow's `FixedSizeList` and `FixedSizeBinary` sizes (i32) hold.
    #[error("field `{path}`: fixed array length {len} exceeds Arrow's limit of {limit}")]
    FixedArrayTooLong {
        /// Path of the field.
        path: String,
        /// The schema's length.
        len: usize,
        /// `i32::MAX`.
        limit: usize,
    },
}

impl ToArrowError {
    /// Prefixes the field path with `segment` (a field name or `[i]`), as decode errors do.
    fn in_field(self, segment: &str) -> ToArrowError {
        match self {
            ToArrowError::Decode(e) => ToArrowError::Decode(e.in_field(segment)),
            ToArrowError::Value(e) => ToArrowError::Value(e.in_field(segment)),
            other => other,
        }
    }

    fn at_index(self, i: usize) -> ToArrowError {
        self.in_field(&format!("[{i}]"))
    }
}

/// The Arrow schema of the batches that a [`MessageBatchBuilder`] for `plan` makes: one
/// non-null field per top-level field of the message, typed as the module docs' table says.
///
/// Fails only for a fixed array longer than `i32::MAX` ([`ToArrowError::FixedArrayTooLong`]).
pub fn arrow_schema(plan: &Plan) -> Result<Schema, ToArrowError> {
    Ok(MessageBatchBuilder::new(plan)?.schema().as_ref().clone())
}

/// The Arrow type of a whole message of `plan`'s top-level type (a `Struct`), for embedding it
/// as one column of another table.
pub fn arrow_data_type(plan: &Plan) -> Result<DataType, ToArrowError> {
    Ok(DataType::Struct(arrow_schema(plan)?.fields().clone()))
}

/// Builds record batches of one message type: [`append`](Self::append) a payload per row,
/// [`finish`](Self::finish) every N rows.
///
/// Decoding goes straight from the CDR bytes into the column buffers, following the plan, with
/// the same checks and errors as [`Plan::decode`]; no [`Value`] is built.
#[derive(Debug)]
pub struct MessageBatchBuilder {
    schema: SchemaRef,
    root: Col,
    payload_bytes: usize,
}

impl MessageBatchBuilder {
    /// A builder for messages of `plan`'s top-level type. Fails only for a fixed array longer
    /// than `i32::MAX` ([`ToArrowError::FixedArrayTooLong`]).
    pub fn new(plan: &Plan) -> Result<Self, ToArrowError> {
        let root = Col::for_struct(plan, plan.root, "")?;
        let Col::Struct { fields, .. } = &root else {
            unreachable!("for_struct builds a struct column")
        };
        let schema = Arc::new(Schema::new(fields.clone()));
        Ok(MessageBatchBuilder {
            schema,
            root,
            payload_bytes: 0,
        })
    }

    /// The schema of the batches it makes.
    pub fn schema(&self) -> SchemaRef {
        self.schema.clone()
    }

    /// Rows appended since the last [`finish`](Self::finish).
    pub fn len(&self) -> usize {
        self.root.len()
    }

    /// Whether no row was appended since the last [`finish`](Self::finish).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes of the payloads appended since the last [`finish`](Self::finish) (0 for rows added
    /// with [`append_value`](Self::append_value)): a caller with large messages (images, point
    /// clouds) finishes by size as well as by rows.
    pub fn payload_bytes(&self) -> usize {
        self.payload_bytes
    }

    /// Decodes one CDR payload (encapsulation header included) into a new row. On error the
    /// builder is unchanged; the error is [`Plan::decode`]'s for the same payload (byte offset,
    /// field path), or [`ToArrowError::BatchFull`].
    pub fn append(&mut self, payload: &[u8]) -> Result<(), ToArrowError> {
        let rows = self.root.len();
        let result = CdrReader::new(payload)
            .map_err(ToArrowError::from)
            .and_then(|mut r| {
                self.root.read(&mut r)?;
                r.finish()?;
                Ok(())
            });
        match result {
            Ok(()) => {
                self.payload_bytes += payload.len();
                Ok(())
            }
            Err(e) => {
                self.root.truncate(rows);
                Err(e)
            }
        }
    }

    /// Appends a decoded message (a [`Value::Struct`] of the plan's type, e.g. from
    /// [`Plan::decode`]) as a new row. Fields are taken by name, extra fields ignored, as
    /// [`Plan::encode`] does: integer and float widths must match, `uint8`/`byte`/`char` arrays
    /// take [`Value::Bytes`] or an array of [`Value::U8`], bounds are enforced. On error the
    /// builder is unchanged.
    pub fn append_value(&mut self, value: &Value) -> Result<(), ToArrowError> {
        let rows = self.root.len();
        self.root.push_value(value).inspect_err(|_| {
            self.root.truncate(rows);
        })
    }

    /// The rows appended since the last call as a batch; the builder starts the next batch
    /// empty (keeping its buffers' capacity).
    pub fn finish(&mut self) -> RecordBatch {
        self.payload_bytes = 0;
        let rows = self.root.len();
        let array = self.root.finish();
        let columns = match array.as_any().downcast_ref::<StructArray>() {
            Some(s) => s.columns().to_vec(),
            None => unreachable!("the root column is a struct"),
        };
        RecordBatch::try_new_with_options(
            self.schema.clone(),
            columns,
            &RecordBatchOptions::new().with_row_count(Some(rows)),
        )
        .expect("columns are built to the schema, one value per row")
    }
}

#[cfg(test)]
mod tests;
