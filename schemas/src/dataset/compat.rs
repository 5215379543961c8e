//! Which table schemas the dataset readers accept, and the batches of an accepted table in the
//! exact types of docs/design.md §4 ([`check_schema`], [`conform`]).
//!
//! A table that pyarrow or polars read and wrote back holds the same data in types that differ
//! only in what those libraries spell their own way:
//!
//! - the child of a list is named `element` (the Parquet spec's name, pyarrow's and polars'
//!   default) rather than arrow-rs's `item`, and its nullability, like that of the fields of the
//!   contact struct, may differ;
//! - polars writes strings as `large_utf8` (or `utf8_view`), lists as `large_list`, and every
//!   column nullable (it has no non-null columns): a nullable column where §4 says non-null is
//!   accepted, and a null found in it is refused where it is read.
//!
//! Anything else — another type, a missing, extra or reordered column — is refused with one
//! short sentence naming the first column that differs, never a dump of both schemas.

use std::path::Path;
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::{
    Array, ArrayRef, FixedSizeListArray, ListArray, RecordBatch, StringArray, StructArray,
};
use arrow_buffer::{OffsetBuffer, ScalarBuffer};
use arrow_schema::{DataType, Field, Schema, SchemaRef};

use crate::error::Error;

/// Checks that a table whose schema is `got` (as the Parquet reader gives it) holds the table
/// of schema `expected` (module docs); the error names `path` and the first column that differs.
pub fn check_schema(path: &Path, got: &Schema, expected: &Schema) -> Result<(), Error> {
    let fail = |column: &str, what: String| Error::TableSchema {
        path: path.to_owned(),
        column: column.to_owned(),
        what,
    };
    for (i, e) in expected.fields().iter().enumerate() {
        let Some(g) = got.fields().get(i) else {
            return Err(fail(e.name(), "missing".to_owned()));
        };
        if g.name() != e.name() {
            return Err(match got.index_of(e.name()) {
                Ok(at) => fail(e.name(), format!("is column {at}, expected column {i}")),
                Err(_) => fail(e.name(), format!("missing (column {i} is {:?})", g.name())),
            });
        }
        if let Some((inner, what)) = difference(g.data_type(), e.data_type()) {
            let column = if inner.is_empty() {
                e.name().to_owned()
            } else {
                format!("{}.{inner}", e.name())
            };
            return Err(fail(&column, what));
        }
    }
    if let Some(extra) = got.fields().get(expected.fields().len()) {
        return Err(fail(
            extra.name(),
            "not a column of this table (docs/design.md §4)".to_owned(),
        ));
    }
    Ok(())
}

/// The first difference between the types `got` and `expected` that [`check_schema`] does not
/// accept: the dotted path below the column (empty for the column itself) and what differs.
fn difference(got: &DataType, expected: &DataType) -> Option<(String, String)> {
    let differs = || {
        Some((
            String::new(),
            format!("type {}, expected {}", name(got), name(expected)),
        ))
    };
    let below = |child: &str, d: Option<(String, String)>| {
        d.map(|(inner, what)| {
            if inner.is_empty() {
                (child.to_owned(), what)
            } else {
                (format!("{child}.{inner}"), what)
            }
        })
    };
    match (got, expected) {
        _ if got == expected => None,
        (DataType::LargeUtf8 | DataType::Utf8View, DataType::Utf8) => None,
        (DataType::List(g) | DataType::LargeList(g), DataType::List(e)) => {
            below("item", difference(g.data_type(), e.data_type()))
        }
        (DataType::FixedSizeList(g, n), DataType::FixedSizeList(e, m)) if n == m => {
            below("item", difference(g.data_type(), e.data_type()))
        }
        (DataType::Struct(g), DataType::Struct(e)) => {
            for (i, ef) in e.iter().enumerate() {
                match g.get(i) {
                    Some(gf) if gf.name() == ef.name() => {
                        if let Some(d) =
                            below(ef.name(), difference(gf.data_type(), ef.data_type()))
                        {
                            return Some(d);
                        }
                    }
                    _ => return Some((ef.name().to_owned(), "missing".to_owned())),
                }
            }
            g.get(e.len())
                .map(|extra| (extra.name().to_owned(), "not a field here".to_owned()))
        }
        _ => differs(),
    }
}

/// A short name of a type: `utf8`, `list<double>`, `fixed_size_list<double, 3>`,
/// `struct<finger: uint8, …>`.
fn name(t: &DataType) -> String {
    match t {
        DataType::Utf8 => "utf8".into(),
        DataType::LargeUtf8 => "large_utf8".into(),
        DataType::Utf8View => "utf8_view".into(),
        DataType::Boolean => "bool".into(),
        DataType::Int8 => "int8".into(),
        DataType::Int16 => "int16".into(),
        DataType::Int32 => "int32".into(),
        DataType::Int64 => "int64".into(),
        DataType::UInt8 => "uint8".into(),
        DataType::UInt16 => "uint16".into(),
        DataType::UInt32 => "uint32".into(),
        DataType::UInt64 => "uint64".into(),
        DataType::Float32 => "float".into(),
        DataType::Float64 => "double".into(),
        DataType::List(f) => format!("list<{}>", name(f.data_type())),
        DataType::LargeList(f) => format!("large_list<{}>", name(f.data_type())),
        DataType::FixedSizeList(f, n) => format!("fixed_size_list<{}, {n}>", name(f.data_type())),
        DataType::Struct(fields) => {
            let inner: Vec<String> = fields
                .iter()
                .map(|f| format!("{}: {}", f.name(), name(f.data_type())))
                .collect();
            format!("struct<{}>", inner.join(", "))
        }
        other => {
            let mut s = other.to_string().to_lowercase();
            if s.chars().count() > 60 {
                s = s.chars().take(60).collect::<String>() + "…";
            }
            s
        }
    }
}

/// `batch`, read from the table at `path` whose schema passed [`check_schema`], in the exact
/// types of `expected` (list children named `item`, strings `utf8`, lists `list`), so that it
/// can be read with the typed accessors and written beside batches ingest makes. A null in a
/// column `expected` has non-null is an error naming the column.
pub fn conform(
    path: &Path,
    batch: &RecordBatch,
    expected: &SchemaRef,
) -> Result<RecordBatch, Error> {
    if batch.schema() == *expected {
        return Ok(batch.clone());
    }
    let mut columns = Vec::with_capacity(expected.fields().len());
    for (i, field) in expected.fields().iter().enumerate() {
        let fail = |what: String| Error::TableSchema {
            path: path.to_owned(),
            column: field.name().to_owned(),
            what,
        };
        let Some(array) = batch.columns().get(i) else {
            return Err(fail("missing".to_owned()));
        };
        if !field.is_nullable() && array.null_count() > 0 {
            let row = (0..array.len()).find(|&r| array.is_null(r)).unwrap_or(0);
            return Err(fail(format!(
                "a null in a non-null column (row {row} of a batch)"
            )));
        }
        columns.push(retype(array, field.data_type()).map_err(fail)?);
    }
    RecordBatch::try_new(expected.clone(), columns).map_err(|e| Error::TableSchema {
        path: path.to_owned(),
        column: String::from("(all)"),
        what: e.to_string(),
    })
}

/// Offsets of a large list or string, as the 32-bit offsets of their small kind.
fn small_offsets(offsets: &OffsetBuffer<i64>) -> Result<OffsetBuffer<i32>, String> {
    let small = offsets
        .iter()
        .map(|&o| i32::try_from(o))
        .collect::<Result<Vec<i32>, _>>()
        .map_err(|_| "more than 2 GiB of values in one batch".to_owned())?;
    Ok(OffsetBuffer::new(ScalarBuffer::from(small)))
}

fn retype(array: &ArrayRef, to: &DataType) -> Result<ArrayRef, String> {
    if array.data_type() == to {
        return Ok(array.clone());
    }
    let arrow = |e: arrow_schema::ArrowError| e.to_string();
    let item = |f: &Arc<Field>| f.clone();
    Ok(match (array.data_type(), to) {
        (DataType::LargeUtf8, DataType::Utf8) => {
            let (offsets, values, nulls) = array.as_string::<i64>().clone().into_parts();
            Arc::new(StringArray::try_new(small_offsets(&offsets)?, values, nulls).map_err(arrow)?)
        }
        (DataType::Utf8View, DataType::Utf8) => {
            Arc::new(array.as_string_view().iter().collect::<StringArray>())
        }
        (DataType::List(_), DataType::List(f)) => {
            let (_, offsets, values, nulls) = array.as_list::<i32>().clone().into_parts();
            let values = retype(&values, f.data_type())?;
            Arc::new(ListArray::try_new(item(f), offsets, values, nulls).map_err(arrow)?)
        }
        (DataType::LargeList(_), DataType::List(f)) => {
            let (_, offsets, values, nulls) = array.as_list::<i64>().clone().into_parts();
            let values = retype(&values, f.data_type())?;
            Arc::new(
                ListArray::try_new(item(f), small_offsets(&offsets)?, values, nulls)
                    .map_err(arrow)?,
            )
        }
        (DataType::FixedSizeList(_, n), DataType::FixedSizeList(f, m)) if n == m => {
            let (_, size, values, nulls) = array.as_fixed_size_list().clone().into_parts();
            let values = retype(&values, f.data_type())?;
            Arc::new(FixedSizeListArray::try_new(item(f), size, values, nulls).map_err(arrow)?)
        }
        (DataType::Struct(_), DataType::Struct(fields)) => {
            let (_, children, nulls) = array.as_struct().clone().into_parts();
            if children.len() != fields.len() {
                return Err(format!(
                    "{} struct fields, expected {}",
                    children.len(),
                    fields.len()
                ));
            }
            let children = children
                .iter()
                .zip(fields.iter())
                .map(|(c, f)| retype(c, f.data_type()))
                .collect::<Result<Vec<_>, _>>()?;
            Arc::new(
                StructArray::try_new_with_length(fields.clone(), children, nulls, array.len())
                    .map_err(arrow)?,
            )
        }
        (got, _) => return Err(format!("type {}, expected {}", name(got), name(to))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Table, TableKind, probes_schema, trials_schema};
    use arrow_array::builder::{
        FixedSizeListBuilder, Float64Builder, LargeListBuilder, ListBuilder, StructBuilder,
    };
    use arrow_array::{
        BooleanArray, Float64Array, Int32Array, Int64Array, LargeStringArray, UInt32Array,
    };
    use arrow_schema::Fields;
    use parquet::arrow::ArrowWriter;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    use parquet::basic::Compression;
    use parquet::file::properties::WriterProperties;

    /// `t` with every list child named `element` and nullable, and every column nullable: the
    /// schema pyarrow (`use_compliant_nested_type`) and polars write back.
    fn as_pyarrow_writes(t: &DataType) -> DataType {
        let element = |f: &Arc<Field>| {
            Arc::new(Field::new(
                "element",
                as_pyarrow_writes(f.data_type()),
                true,
            ))
        };
        match t {
            DataType::List(f) => DataType::List(element(f)),
            DataType::FixedSizeList(f, n) => DataType::FixedSizeList(element(f), *n),
            DataType::Struct(fields) => DataType::Struct(Fields::from(
                fields
                    .iter()
                    .map(|f| Field::new(f.name(), as_pyarrow_writes(f.data_type()), true))
                    .collect::<Vec<_>>(),
            )),
            other => other.clone(),
        }
    }

    fn pyarrow_schema(schema: &Schema) -> SchemaRef {
        Arc::new(Schema::new(
            schema
                .fields()
                .iter()
                .map(|f| Field::new(f.name(), as_pyarrow_writes(f.data_type()), true))
                .collect::<Vec<_>>(),
        ))
    }

    /// Two probe rows in pyarrow's types: contacts with one and no contact.
    fn pyarrow_probes() -> RecordBatch {
        let schema = pyarrow_schema(&probes_schema());
        let DataType::List(contact) = schema.field_with_name("contacts").unwrap().data_type()
        else {
            unreachable!()
        };
        let DataType::Struct(fields) = contact.data_type() else {
            unreachable!()
        };
        let triple = |fields: &Fields, i: usize| {
            let DataType::FixedSizeList(f, _) = fields[i].data_type() else {
                unreachable!()
            };
            FixedSizeListBuilder::new(Float64Builder::new(), 3).with_field(f.clone())
        };
        let mut contacts = ListBuilder::new(StructBuilder::new(
            fields.clone(),
            vec![
                Box::new(arrow_array::builder::UInt8Builder::new()),
                Box::new(arrow_array::builder::BooleanBuilder::new()),
                Box::new(triple(fields, 2)),
                Box::new(triple(fields, 3)),
                Box::new(Float64Builder::new()),
            ],
        ))
        .with_field(contact.clone());
        {
            let s = contacts.values();
            s.field_builder::<arrow_array::builder::UInt8Builder>(0)
                .unwrap()
                .append_value(1);
            s.field_builder::<arrow_array::builder::BooleanBuilder>(1)
                .unwrap()
                .append_value(true);
            for k in [2, 3] {
                let b = s
                    .field_builder::<FixedSizeListBuilder<Float64Builder>>(k)
                    .unwrap();
                b.values().append_slice(&[0.0, 0.5, 1.0]);
                b.append(true);
            }
            s.field_builder::<Float64Builder>(4)
                .unwrap()
                .append_value(2.5);
            s.append(true);
        }
        contacts.append(true);
        contacts.append(true);
        RecordBatch::try_new(
            schema,
            vec![
                Arc::new(StringArray::from(vec!["s", "s"])),
                Arc::new(UInt32Array::from(vec![0, 0])),
                Arc::new(UInt32Array::from(vec![0, 1])),
                Arc::new(Int64Array::from(vec![10, 20])),
                Arc::new(Int32Array::from(vec![Some(0), None])),
                Arc::new(StringArray::from(vec![Some("T12"), None])),
                Arc::new(contacts.finish()),
                Arc::new(Float64Array::from(vec![0.1, 0.2])),
                Arc::new(Float64Array::from(vec![0.0, -0.1])),
                Arc::new(BooleanArray::from(vec![false, true])),
            ],
        )
        .unwrap()
    }

    fn write_snappy(path: &Path, batch: &RecordBatch) {
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .build();
        let mut w = ArrowWriter::try_new(
            std::fs::File::create(path).unwrap(),
            batch.schema(),
            Some(props),
        )
        .unwrap();
        w.write(batch).unwrap();
        w.close().unwrap();
    }

    fn read_back(path: &Path) -> (SchemaRef, Vec<RecordBatch>) {
        let b =
            ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path).unwrap()).unwrap();
        let schema = b.schema().clone();
        (schema, b.build().unwrap().map(Result::unwrap).collect())
    }

    /// Issue 17.17: a probes table as pyarrow writes it back — snappy pages ("Disabled feature
    /// at compile time: snap"), list children named `element`, every column nullable — is read,
    /// accepted, and conformed to docs/design.md §4's exact types with its values.
    #[test]
    fn finding_17_tables_rewritten_by_pyarrow_are_accepted() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("probes.parquet");
        let written = pyarrow_probes();
        write_snappy(&path, &written);

        let (schema, batches) = read_back(&path);
        let expected = probes_schema();
        assert_ne!(schema, expected, "the test writes the other spelling");
        check_schema(&path, &schema, &expected).unwrap();
        let batch = conform(&path, &batches[0], &expected).unwrap();
        assert_eq!(batch.schema(), expected);
        assert_eq!(batch.num_rows(), 2);
        let contacts = batch.column(6).as_list::<i32>();
        assert_eq!(contacts.value_length(0), 1);
        assert_eq!(contacts.value_length(1), 0);
        let normal_force = contacts
            .values()
            .as_struct()
            .column(4)
            .as_primitive::<arrow_array::types::Float64Type>();
        assert_eq!(normal_force.value(0), 2.5);
        assert_eq!(
            batch
                .column(4)
                .as_primitive::<arrow_array::types::Int32Type>()
                .value(0),
            0
        );
        assert!(batch.column(4).is_null(1));

        // The dataset's column reader opens the snappy file too, and reads it in the
        // contract's types (the list column and the nullable int32 included).
        let mut table = Table::from_parts(
            TableKind::Probes,
            vec![path.clone()],
            &["session", "segment", "contacts", "epsilon"],
        )
        .unwrap();
        let batch = table.next_batch().unwrap().unwrap();
        assert_eq!(batch.rows(), 2);
        let segment = batch
            .column::<arrow_array::Int32Array>("segment", "int32")
            .unwrap();
        assert_eq!(segment.opt(0), Some(0));
    }

    /// Issue 17.17: polars writes strings as large_utf8 and lists as large_list; both are the
    /// same data and conform to utf8 and list.
    #[test]
    fn finding_17_tables_rewritten_by_polars_are_accepted() {
        let expected = trials_schema();
        let mut dims = LargeListBuilder::new(Float64Builder::new())
            .with_field(Arc::new(Field::new("element", DataType::Float64, true)));
        dims.values().append_slice(&[0.1, 0.2, 0.3]);
        dims.append(true);
        let dims = dims.finish();
        let mut fields: Vec<Field> = pyarrow_schema(&expected)
            .fields()
            .iter()
            .map(|f| f.as_ref().clone())
            .collect();
        let mut columns: Vec<ArrayRef> = Vec::new();
        for f in fields.iter_mut() {
            let column: ArrayRef = match (f.name().as_str(), f.data_type()) {
                ("object_dimensions", _) => {
                    *f = Field::new(f.name(), dims.data_type().clone(), true);
                    Arc::new(dims.clone())
                }
                (_, DataType::Utf8) => {
                    *f = Field::new(f.name(), DataType::LargeUtf8, true);
                    Arc::new(LargeStringArray::from(vec!["x"]))
                }
                (_, DataType::UInt32) => Arc::new(UInt32Array::from(vec![3])),
                (_, DataType::Float64) => Arc::new(Float64Array::from(vec![0.5])),
                (_, DataType::FixedSizeList(item, 7)) => {
                    let mut b = FixedSizeListBuilder::new(Float64Builder::new(), 7)
                        .with_field(item.clone());
                    b.values().append_slice(&[0.0; 7]);
                    b.append(true);
                    Arc::new(b.finish())
                }
                (name, t) => panic!("{name}: {t}"),
            };
            columns.push(column);
        }
        let polars = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trials.parquet");
        write_snappy(&path, &polars);
        let (schema, batches) = read_back(&path);
        check_schema(&path, &schema, &expected).unwrap();
        let batch = conform(&path, &batches[0], &expected).unwrap();
        assert_eq!(batch.schema(), expected);
        assert_eq!(batch.column(0).as_string::<i32>().value(0), "x");
        assert_eq!(batch.column(3).as_list::<i32>().value_length(0), 3);
    }

    /// Issue 17.17: a genuinely different type is refused in one short sentence naming the
    /// column (it was a 3 KB Debug dump of both schemas), and so are missing, extra and nested
    /// differences and a null in a non-null column.
    #[test]
    fn finding_17_a_different_type_is_refused_naming_the_column() {
        let path = Path::new("D/probes.parquet");
        let expected = probes_schema();
        let mut fields: Vec<Field> = expected
            .fields()
            .iter()
            .map(|f| f.as_ref().clone())
            .collect();
        fields[1] = Field::new("trial_id", DataType::Int64, false);
        let e = check_schema(path, &Schema::new(fields.clone()), &expected).unwrap_err();
        let msg = e.to_string();
        assert_eq!(
            msg,
            "D/probes.parquet: column trial_id: type int64, expected uint32"
        );

        fields[1] = expected.field(1).clone();
        let DataType::List(contact) = expected.field(6).data_type() else {
            unreachable!()
        };
        let DataType::Struct(inner) = contact.data_type() else {
            unreachable!()
        };
        let mut inner: Vec<Field> = inner.iter().map(|f| f.as_ref().clone()).collect();
        inner[4] = Field::new("normal_force", DataType::Float32, true);
        fields[6] = Field::new(
            "contacts",
            DataType::List(Arc::new(Field::new(
                "element",
                DataType::Struct(Fields::from(inner)),
                true,
            ))),
            false,
        );
        let msg = check_schema(path, &Schema::new(fields.clone()), &expected)
            .unwrap_err()
            .to_string();
        assert_eq!(
            msg,
            "D/probes.parquet: column contacts.item.normal_force: type float, expected double"
        );
        assert!(msg.len() < 200);

        let short = Schema::new(expected.fields()[..9].to_vec());
        let msg = check_schema(path, &short, &expected)
            .unwrap_err()
            .to_string();
        assert_eq!(msg, "D/probes.parquet: column converged: missing");
        let mut long: Vec<Field> = expected
            .fields()
            .iter()
            .map(|f| f.as_ref().clone())
            .collect();
        long.push(Field::new("note", DataType::Utf8, true));
        let msg = check_schema(path, &Schema::new(long), &expected)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("column note: not a column"), "{msg}");

        let mut batch = pyarrow_probes();
        let mut columns = batch.columns().to_vec();
        columns[2] = Arc::new(UInt32Array::from(vec![Some(0), None]));
        batch = RecordBatch::try_new(batch.schema(), columns).unwrap();
        let msg = conform(path, &batch, &expected).unwrap_err().to_string();
        assert!(
            msg.contains("column probe_index: a null in a non-null column"),
            "{msg}"
        );
    }
}
