//! A typed, streaming column reader of one dataset table.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{
    Array, BooleanArray, FixedSizeListArray, Float64Array, Int32Array, ListArray, RecordBatch,
    StringArray, StructArray, UInt8Array, UInt32Array,
};
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};

use arrow_schema::{Schema, SchemaRef};

use super::TableKind;
use crate::error::Error;

/// Rows per record batch read.
const BATCH_ROWS: usize = 8192;

/// One table of a dataset opened for streaming, only the columns asked for read: the parts
/// of its sources one after the other, in manifest (session) order. A fault names the part and
/// the row within it.
///
/// ```no_run
/// use arrow_array::UInt32Array;
/// use schemas::dataset::{Table, TableKind};
/// let mut trials = Table::open("dataset".as_ref(), TableKind::Trials, &["trial_id"])?;
/// while let Some(batch) = trials.next_batch() {
///     let batch = batch?;
///     let id = batch.column::<UInt32Array>("trial_id", "uint32")?;
///     for i in 0..batch.rows() {
///         println!("{}", id.get(i)?);
///     }
/// }
/// # Ok::<(), schemas::error::Error>(())
/// ```
pub struct Table {
    kind: TableKind,
    /// The parts not opened yet, the next last.
    parts: Vec<PathBuf>,
    columns: Vec<&'static str>,
    /// The part being read.
    current: Option<Part>,
}

struct Part {
    path: PathBuf,
    reader: ParquetRecordBatchReader,
    /// The contract's types of the columns read, in the part's order ([`super::conform`]).
    expected: SchemaRef,
    /// Rows of the part read before the current batch.
    offset: u64,
}

impl Table {
    /// Opens `table` of the dataset in `dir` ([`super::Dataset::open`]: the manifest and the
    /// tables checked), reading only `columns` (each must exist in every part).
    pub fn open(dir: &Path, table: TableKind, columns: &[&'static str]) -> Result<Table, Error> {
        super::Dataset::open(dir)?.table(table, columns)
    }

    /// Streams the Parquet files `parts` of table `kind`, in order, as one table. A part may be
    /// one that pyarrow or polars wrote back: the columns read must hold the contract's types
    /// ([`super::check_schema`]), and are read in them ([`super::conform`]).
    pub fn from_parts(
        kind: TableKind,
        parts: Vec<PathBuf>,
        columns: &[&'static str],
    ) -> Result<Table, Error> {
        let mut parts = parts;
        parts.reverse();
        let mut table = Table {
            kind,
            parts,
            columns: columns.to_vec(),
            current: None,
        };
        table.open_next()?;
        Ok(table)
    }

    /// Opens the next part, if any, as the current one.
    fn open_next(&mut self) -> Result<(), Error> {
        self.current = None;
        let Some(path) = self.parts.pop() else {
            return Ok(());
        };
        let f = File::open(&path).map_err(|e| Error::io(&path, e))?;
        let parquet = |source| Error::Parquet {
            path: path.clone(),
            source,
        };
        let builder = ParquetRecordBatchReaderBuilder::try_new(f).map_err(parquet)?;
        let mut roots = Vec::with_capacity(self.columns.len());
        for &column in &self.columns {
            let i = builder
                .schema()
                .index_of(column)
                .map_err(|_| Error::Column {
                    path: path.clone(),
                    column,
                    what: "missing".into(),
                })?;
            roots.push(i);
        }
        // The columns in the part's order, as the projection reads them.
        roots.sort_unstable();
        let contract = self.kind.schema();
        let mut got = Vec::with_capacity(roots.len());
        let mut expected = Vec::with_capacity(roots.len());
        for &i in &roots {
            let field = builder.schema().field(i);
            got.push(field.clone());
            let Ok(want) = contract.field_with_name(field.name()) else {
                return Err(Error::Column {
                    path: path.clone(),
                    column: self
                        .columns
                        .iter()
                        .copied()
                        .find(|c| c == field.name())
                        .unwrap_or(""),
                    what: format!("not a column of the {} table", self.kind),
                });
            };
            expected.push(want.clone());
        }
        let expected: SchemaRef = Arc::new(Schema::new(expected));
        super::check_schema(&path, &Schema::new(got), &expected)?;
        let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
        let reader = builder
            .with_projection(mask)
            .with_batch_size(BATCH_ROWS)
            .build()
            .map_err(parquet)?;
        self.current = Some(Part {
            path,
            reader,
            expected,
            offset: 0,
        });
        Ok(())
    }

    /// The next batch, with typed access to its columns.
    pub fn next_batch(&mut self) -> Option<Result<Batch<'_>, Error>> {
        let batch = loop {
            let part = self.current.as_mut()?;
            match part.reader.next() {
                Some(batch) => break batch,
                None => {
                    if let Err(e) = self.open_next() {
                        return Some(Err(e));
                    }
                }
            }
        };
        let part = self.current.as_mut()?;
        let offset = part.offset;
        let batch = batch.map(|b| super::conform(&part.path, &b, &part.expected));
        Some(match batch {
            Ok(Err(e)) => Err(e),
            Ok(Ok(batch)) => {
                part.offset += batch.num_rows() as u64;
                Ok(Batch {
                    path: &part.path,
                    batch,
                    offset,
                })
            }
            Err(source) => Err(Error::TableBatch {
                path: part.path.clone(),
                source,
            }),
        })
    }
}

/// A record batch of a [`Table`].
pub struct Batch<'a> {
    path: &'a Path,
    batch: RecordBatch,
    offset: u64,
}

impl Batch<'_> {
    /// Rows in the batch.
    pub fn rows(&self) -> usize {
        self.batch.num_rows()
    }

    /// The part the batch is of.
    pub fn path(&self) -> &Path {
        self.path
    }

    /// The row within its part of the batch's row `i`.
    pub fn row(&self, i: usize) -> u64 {
        self.offset + i as u64
    }

    /// Column `column` as an array of type `T` (`expected` names the type for the error).
    pub fn column<T: Array + 'static>(
        &self,
        column: &'static str,
        expected: &str,
    ) -> Result<Col<'_, T>, Error> {
        let array = self
            .batch
            .column_by_name(column)
            .ok_or_else(|| Error::Column {
                path: self.path.to_owned(),
                column,
                what: "missing".into(),
            })?;
        let typed = array
            .as_any()
            .downcast_ref::<T>()
            .ok_or_else(|| Error::Column {
                path: self.path.to_owned(),
                column,
                what: format!("type {}, expected {expected}", array.data_type()),
            })?;
        Ok(Col {
            array: typed,
            column,
            path: self.path,
            offset: self.offset,
        })
    }
}

/// A typed column of a [`Batch`]: values by row, errors that name the file, row and column.
pub struct Col<'a, T> {
    array: &'a T,
    column: &'static str,
    path: &'a Path,
    offset: u64,
}

impl<T: Array> Col<'_, T> {
    /// An error about row `i` of this column.
    pub fn error(&self, i: usize, what: impl Into<String>) -> Error {
        Error::Value {
            path: self.path.to_owned(),
            row: self.offset + i as u64,
            column: self.column,
            what: what.into(),
        }
    }

    fn present(&self, i: usize) -> Result<(), Error> {
        if self.array.is_null(i) {
            Err(self.error(i, "null in a non-null column"))
        } else {
            Ok(())
        }
    }
}

impl Col<'_, StringArray> {
    /// The value at row `i` of a non-null column.
    pub fn str(&self, i: usize) -> Result<&str, Error> {
        self.present(i)?;
        Ok(self.array.value(i))
    }
    /// The value at row `i`, `None` when null.
    pub fn opt(&self, i: usize) -> Option<&str> {
        (!self.array.is_null(i)).then(|| self.array.value(i))
    }
    /// The value at row `i` of a non-null column, parsed (a `FromStr` error names the row).
    pub fn parse<V>(&self, i: usize) -> Result<V, Error>
    where
        V: std::str::FromStr,
        V::Err: std::fmt::Display,
    {
        let s = self.str(i)?;
        s.parse().map_err(|e: V::Err| self.error(i, e.to_string()))
    }
}

macro_rules! non_null_values {
    ($($array:ty => $value:ty),*) => {$(
        impl Col<'_, $array> {
            /// The value at row `i` of a non-null column.
            pub fn get(&self, i: usize) -> Result<$value, Error> {
                self.present(i)?;
                Ok(self.array.value(i))
            }
            /// The value at row `i`, `None` when null.
            pub fn opt(&self, i: usize) -> Option<$value> {
                (!self.array.is_null(i)).then(|| self.array.value(i))
            }
        }
    )*};
}

non_null_values!(UInt32Array => u32, Int32Array => i32, Float64Array => f64, BooleanArray => bool);

/// One item of the probes' `contacts` column ([`super::contact_fields`]): a `graspbag_msgs/Contact`
/// as recorded (hand frame, metres, newtons).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactItem {
    /// FINGER_T=0, FINGER_1=1, FINGER_2=2 (other values are kept in the table, ignored by ε).
    pub finger: u8,
    /// Whether the fingertip touches the object.
    pub in_contact: bool,
    /// Fingertip position (metres).
    pub position: [f64; 3],
    /// Outward surface normal (zeros when not in contact).
    pub normal: [f64; 3],
    /// Normal load (newtons).
    pub normal_force: f64,
}

/// The `N` doubles of item `j` of a `fixed_size_list<double, N>` array; `None` when the item or
/// one of its values is null, or the array is not of `N` doubles.
fn fixed_doubles_at<const N: usize>(list: &FixedSizeListArray, j: usize) -> Option<[f64; N]> {
    if j >= list.len() || list.is_null(j) || list.value_length() as usize != N {
        return None;
    }
    let values = list.values().as_any().downcast_ref::<Float64Array>()?;
    let start = list.value_offset(j) as usize;
    let mut out = [0.0; N];
    for (c, v) in out.iter_mut().enumerate() {
        let at = start.checked_add(c).filter(|&at| at < values.len())?;
        if values.is_null(at) {
            return None;
        }
        *v = values.value(at);
    }
    Some(out)
}

/// Field `name` of `structs` as an array of type `T`, if it is one.
fn struct_field<'a, T: Array + 'static>(structs: &'a StructArray, name: &str) -> Option<&'a T> {
    structs.column_by_name(name)?.as_any().downcast_ref::<T>()
}

impl Col<'_, FixedSizeListArray> {
    /// The `N` doubles at row `i` of a non-null `fixed_size_list<double, N>` column; a null
    /// among them is an error naming the row.
    pub fn doubles<const N: usize>(&self, i: usize) -> Result<[f64; N], Error> {
        self.present(i)?;
        fixed_doubles_at(self.array, i)
            .ok_or_else(|| self.error(i, format!("not {N} non-null doubles")))
    }
}

impl Col<'_, ListArray> {
    /// The range of row `i`'s items in the list's values (a non-null row).
    fn items(&self, i: usize) -> Result<std::ops::Range<usize>, Error> {
        self.present(i)?;
        let offsets = self.array.value_offsets();
        let (start, end) = (offsets[i] as usize, offsets[i + 1] as usize);
        if start > end || end > self.array.values().len() {
            return Err(self.error(i, "list offsets beyond its values"));
        }
        Ok(start..end)
    }

    /// The doubles at row `i` of a non-null `list<double>` column; a null among them is an
    /// error naming the row.
    pub fn doubles(&self, i: usize) -> Result<Vec<f64>, Error> {
        let items = self.items(i)?;
        let first = items.start;
        let values = self
            .array
            .values()
            .as_any()
            .downcast_ref::<Float64Array>()
            .ok_or_else(|| self.error(i, "not a list of doubles"))?;
        items
            .map(|j| match values.is_null(j) {
                true => Err(self.error(i, format!("item {} is null", j - first))),
                false => Ok(values.value(j)),
            })
            .collect()
    }

    /// The contacts at row `i` of a non-null column of the probes' `contacts` type
    /// ([`super::contacts_type`]), appended to `out`; a null field is an error naming the row
    /// and the item.
    pub fn contacts(&self, i: usize, out: &mut Vec<ContactItem>) -> Result<(), Error> {
        let items = self.items(i)?;
        let first = items.start;
        let not_contacts = || self.error(i, "not a list of Contact structs");
        let structs = self
            .array
            .values()
            .as_any()
            .downcast_ref::<StructArray>()
            .ok_or_else(not_contacts)?;
        let finger = struct_field::<UInt8Array>(structs, "finger").ok_or_else(not_contacts)?;
        let in_contact =
            struct_field::<BooleanArray>(structs, "in_contact").ok_or_else(not_contacts)?;
        let position =
            struct_field::<FixedSizeListArray>(structs, "position").ok_or_else(not_contacts)?;
        let normal =
            struct_field::<FixedSizeListArray>(structs, "normal").ok_or_else(not_contacts)?;
        let normal_force =
            struct_field::<Float64Array>(structs, "normal_force").ok_or_else(not_contacts)?;
        for j in items {
            let item = (|| {
                let valid = |a: &dyn Array| j < a.len() && !a.is_null(j);
                if structs.is_null(j)
                    || !valid(finger)
                    || !valid(in_contact)
                    || !valid(normal_force)
                {
                    return None;
                }
                Some(ContactItem {
                    finger: finger.value(j),
                    in_contact: in_contact.value(j),
                    position: fixed_doubles_at(position, j)?,
                    normal: fixed_doubles_at(normal, j)?,
                    normal_force: normal_force.value(j),
                })
            })();
            out.push(
                item.ok_or_else(|| {
                    self.error(i, format!("contact {} has a null field", j - first))
                })?,
            );
        }
        Ok(())
    }
}
