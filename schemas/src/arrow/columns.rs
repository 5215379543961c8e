//! The column builders of [`MessageBatchBuilder`](super::MessageBatchBuilder): one [`Col`] per
//! field of a [`Plan`], which reads its values straight from CDR (or takes them from a decoded
//! [`Value`]), can be cut back to a row count when a payload fails halfway, and finishes into an
//! Arrow array of the type the module docs' mapping gives.

use std::mem;
use std::sync::Arc;

use arrow_array::types::{
    Float32Type, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type, UInt8Type, UInt16Type,
    UInt32Type, UInt64Type,
};
use arrow_array::{
    ArrayRef, BinaryArray, BooleanArray, FixedSizeBinaryArray, FixedSizeListArray, ListArray,
    PrimitiveArray, StringArray, StructArray,
};
use arrow_buffer::{BooleanBufferBuilder, Buffer, OffsetBuffer, ScalarBuffer};
use arrow_schema::{DataType, Field, FieldRef, Fields};

use super::ToArrowError;
use crate::cdr::{CdrReader, join_field_path};
use crate::dataset::LIST_ITEM;
use crate::dynamic::{Value, ValueError};
use crate::ros2msg::{Arity, ElemType, Plan, PlanField, Primitive};

/// One column being built, with what it needs to decode its values.
#[derive(Debug)]
pub(super) enum Col {
    Bool(BooleanBufferBuilder),
    I8(Vec<i8>),
    /// `uint8`, `byte` or `char` (which one, for error messages).
    U8(Vec<u8>, Primitive),
    I16(Vec<i16>),
    U16(Vec<u16>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    I64(Vec<i64>),
    U64(Vec<u64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
    Str {
        wide: bool,
        bound: Option<usize>,
        var: VarBytes,
    },
    /// An octet sequence.
    Bytes {
        prim: Primitive,
        bound: Option<usize>,
        var: VarBytes,
    },
    /// An octet fixed array.
    FixedBytes {
        prim: Primitive,
        n: usize,
        len: usize,
        data: Vec<u8>,
    },
    List {
        bound: Option<usize>,
        min_elem: usize,
        item_field: FieldRef,
        offsets: Vec<i32>,
        item: Box<Col>,
        path: Arc<str>,
    },
    FixedList {
        n: usize,
        min_elem: usize,
        item_field: FieldRef,
        len: usize,
        item: Box<Col>,
    },
    Struct {
        type_name: Arc<str>,
        names: Vec<Arc<str>>,
        fields: Fields,
        children: Vec<Col>,
        len: usize,
    },
}

fn fixed_size(n: usize, path: &str) -> Result<i32, ToArrowError> {
    i32::try_from(n).map_err(|_| ToArrowError::FixedArrayTooLong {
        path: path.to_string(),
        len: n,
        limit: i32::MAX as usize,
    })
}

pub(super) fn push_offset(
    offsets: &mut Vec<i32>,
    end: usize,
    path: &str,
) -> Result<(), ToArrowError> {
    let end = i32::try_from(end).map_err(|_| ToArrowError::BatchFull {
        column: path.to_string(),
        limit: i32::MAX as usize,
    })?;
    offsets.push(end);
    Ok(())
}

/// The bytes and row offsets of a string or binary column.
#[derive(Debug)]
pub(super) struct VarBytes {
    pub(super) offsets: Vec<i32>,
    pub(super) data: Vec<u8>,
    /// Path of the column, for [`ToArrowError::BatchFull`].
    path: Arc<str>,
}

impl VarBytes {
    fn new(path: &str) -> VarBytes {
        VarBytes {
            offsets: vec![0],
            data: Vec::new(),
            path: path.into(),
        }
    }

    pub(super) fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Ends the row being appended at the data's current end.
    fn end_row(&mut self) -> Result<(), ToArrowError> {
        push_offset(&mut self.offsets, self.data.len(), &self.path)
    }

    /// Keeps the first `rows` rows, dropping the bytes of a row not ended.
    pub(super) fn truncate(&mut self, rows: usize) {
        self.offsets.truncate(rows + 1);
        self.data.truncate(self.offsets[rows] as usize);
    }

    /// The offsets and bytes for an array; starts over empty.
    fn take(&mut self) -> (OffsetBuffer<i32>, Buffer) {
        (
            take_offsets(&mut self.offsets),
            Buffer::from_vec(take(&mut self.data)),
        )
    }
}

fn min_elem_size(plan: &Plan, elem: ElemType) -> usize {
    match elem {
        ElemType::Primitive(p) => p.size(),
        ElemType::String { .. } | ElemType::WString { .. } => 4,
        ElemType::Struct(i) => plan.struct_at(i).min_size,
    }
}

/// Takes a buffer out, leaving an empty one with the same capacity for the next batch.
fn take<T>(v: &mut Vec<T>) -> Vec<T> {
    let cap = v.len();
    mem::replace(v, Vec::with_capacity(cap))
}

fn take_offsets(v: &mut Vec<i32>) -> OffsetBuffer<i32> {
    let mut next = Vec::with_capacity(v.len());
    next.push(0);
    OffsetBuffer::new(ScalarBuffer::from(mem::replace(v, next)))
}

macro_rules! prim_array {
    ($ty:ty, $v:expr) => {
        Arc::new(PrimitiveArray::<$ty>::new(
            ScalarBuffer::from(take($v)),
            None,
        )) as ArrayRef
    };
}

/// Reads `n` primitives into `v` in one loop, naming the index of a failing one.
macro_rules! read_prims {
    ($v:expr, $r:expr, $n:expr, $read:ident) => {{
        let v = $v;
        v.reserve($n);
        for i in 0..$n {
            match $r.$read() {
                Ok(x) => v.push(x),
                Err(e) => return Err(ToArrowError::from(e).at_index(i)),
            }
        }
    }};
}

impl Col {
    pub(super) fn for_struct(plan: &Plan, index: usize, path: &str) -> Result<Col, ToArrowError> {
        let s = plan.struct_at(index);
        let mut children = Vec::with_capacity(s.fields.len());
        let mut fields = Vec::with_capacity(s.fields.len());
        let mut names = Vec::with_capacity(s.fields.len());
        for f in &s.fields {
            let child = Col::for_field(plan, f, &join_field_path(path, &f.name))?;
            fields.push(Field::new(&*f.name, child.data_type(), false));
            names.push(f.name.clone());
            children.push(child);
        }
        Ok(Col::Struct {
            type_name: s.name.clone(),
            names,
            fields: Fields::from(fields),
            children,
            len: 0,
        })
    }

    pub(super) fn for_field(plan: &Plan, f: &PlanField, path: &str) -> Result<Col, ToArrowError> {
        let octet = match f.elem {
            ElemType::Primitive(p) if p.is_octet() => Some(p),
            _ => None,
        };
        let item_path = || format!("{path}.{LIST_ITEM}");
        Ok(match (f.arity, octet) {
            (Arity::Single, _) => Col::for_elem(plan, f.elem, path)?,
            (Arity::Sequence { bound }, Some(prim)) => Col::Bytes {
                prim,
                bound,
                var: VarBytes::new(path),
            },
            (Arity::Fixed(n), Some(prim)) => {
                fixed_size(n, path)?;
                Col::FixedBytes {
                    prim,
                    n,
                    len: 0,
                    data: Vec::new(),
                }
            }
            (Arity::Sequence { bound }, None) => {
                let item = Col::for_elem(plan, f.elem, &item_path())?;
                Col::List {
                    bound,
                    min_elem: min_elem_size(plan, f.elem),
                    item_field: Arc::new(Field::new(LIST_ITEM, item.data_type(), false)),
                    offsets: vec![0],
                    item: Box::new(item),
                    path: item_path().into(),
                }
            }
            (Arity::Fixed(n), None) => {
                fixed_size(n, path)?;
                let item = Col::for_elem(plan, f.elem, &item_path())?;
                Col::FixedList {
                    n,
                    min_elem: min_elem_size(plan, f.elem),
                    item_field: Arc::new(Field::new(LIST_ITEM, item.data_type(), false)),
                    len: 0,
                    item: Box::new(item),
                }
            }
        })
    }

    fn for_elem(plan: &Plan, elem: ElemType, path: &str) -> Result<Col, ToArrowError> {
        let string = |wide, bound| Col::Str {
            wide,
            bound,
            var: VarBytes::new(path),
        };
        Ok(match elem {
            ElemType::Primitive(p) => match p {
                Primitive::Bool => Col::Bool(BooleanBufferBuilder::new(0)),
                Primitive::Byte | Primitive::Char | Primitive::U8 => Col::U8(Vec::new(), p),
                Primitive::I8 => Col::I8(Vec::new()),
                Primitive::I16 => Col::I16(Vec::new()),
                Primitive::U16 => Col::U16(Vec::new()),
                Primitive::I32 => Col::I32(Vec::new()),
                Primitive::U32 => Col::U32(Vec::new()),
                Primitive::I64 => Col::I64(Vec::new()),
                Primitive::U64 => Col::U64(Vec::new()),
                Primitive::F32 => Col::F32(Vec::new()),
                Primitive::F64 => Col::F64(Vec::new()),
            },
            ElemType::String { bound } => string(false, bound),
            ElemType::WString { bound } => string(true, bound),
            ElemType::Struct(i) => Col::for_struct(plan, i, path)?,
        })
    }

    pub(super) fn data_type(&self) -> DataType {
        match self {
            Col::Bool(_) => DataType::Boolean,
            Col::I8(_) => DataType::Int8,
            Col::U8(..) => DataType::UInt8,
            Col::I16(_) => DataType::Int16,
            Col::U16(_) => DataType::UInt16,
            Col::I32(_) => DataType::Int32,
            Col::U32(_) => DataType::UInt32,
            Col::I64(_) => DataType::Int64,
            Col::U64(_) => DataType::UInt64,
            Col::F32(_) => DataType::Float32,
            Col::F64(_) => DataType::Float64,
            Col::Str { .. } => DataType::Utf8,
            Col::Bytes { .. } => DataType::Binary,
            // Sizes were checked against i32 when the column was made.
            Col::FixedBytes { n, .. } => DataType::FixedSizeBinary(*n as i32),
            Col::List { item_field, .. } => DataType::List(item_field.clone()),
            Col::FixedList { n, item_field, .. } => {
                DataType::FixedSizeList(item_field.clone(), *n as i32)
            }
            Col::Struct { fields, .. } => DataType::Struct(fields.clone()),
        }
    }

    /// The `.msg`-style type, for error messages.
    pub(super) fn describe(&self) -> String {
        match self {
            Col::Bool(_) => "bool".into(),
            Col::I8(_) => "int8".into(),
            Col::U8(_, p) => p.name().into(),
            Col::I16(_) => "int16".into(),
            Col::U16(_) => "uint16".into(),
            Col::I32(_) => "int32".into(),
            Col::U32(_) => "uint32".into(),
            Col::I64(_) => "int64".into(),
            Col::U64(_) => "uint64".into(),
            Col::F32(_) => "float32".into(),
            Col::F64(_) => "float64".into(),
            Col::Str { wide, bound, .. } => {
                let base = if *wide { "wstring" } else { "string" };
                match bound {
                    Some(n) => format!("{base}<={n}"),
                    None => base.into(),
                }
            }
            Col::Bytes { prim, bound, .. } => seq_name(prim.name(), *bound),
            Col::FixedBytes { prim, n, .. } => format!("{}[{n}]", prim.name()),
            Col::List { bound, item, .. } => seq_name(&item.describe(), *bound),
            Col::FixedList { n, item, .. } => format!("{}[{n}]", item.describe()),
            Col::Struct { type_name, .. } => type_name.to_string(),
        }
    }

    pub(super) fn len(&self) -> usize {
        match self {
            Col::Bool(b) => b.len(),
            Col::I8(v) => v.len(),
            Col::U8(v, _) => v.len(),
            Col::I16(v) => v.len(),
            Col::U16(v) => v.len(),
            Col::I32(v) => v.len(),
            Col::U32(v) => v.len(),
            Col::I64(v) => v.len(),
            Col::U64(v) => v.len(),
            Col::F32(v) => v.len(),
            Col::F64(v) => v.len(),
            Col::Str { var, .. } | Col::Bytes { var, .. } => var.len(),
            Col::List { offsets, .. } => offsets.len() - 1,
            Col::FixedBytes { len, .. } | Col::FixedList { len, .. } | Col::Struct { len, .. } => {
                *len
            }
        }
    }

    /// Drops every value after the first `rows`, including the parts of a value that was being
    /// appended when an error stopped it (children appended, offset not yet pushed).
    pub(super) fn truncate(&mut self, rows: usize) {
        match self {
            Col::Bool(b) => b.truncate(rows.min(b.len())),
            Col::I8(v) => v.truncate(rows),
            Col::U8(v, _) => v.truncate(rows),
            Col::I16(v) => v.truncate(rows),
            Col::U16(v) => v.truncate(rows),
            Col::I32(v) => v.truncate(rows),
            Col::U32(v) => v.truncate(rows),
            Col::I64(v) => v.truncate(rows),
            Col::U64(v) => v.truncate(rows),
            Col::F32(v) => v.truncate(rows),
            Col::F64(v) => v.truncate(rows),
            Col::Str { var, .. } | Col::Bytes { var, .. } => var.truncate(rows),
            Col::FixedBytes { n, len, data, .. } => {
                *len = rows;
                data.truncate(rows * *n);
            }
            Col::List { offsets, item, .. } => {
                offsets.truncate(rows + 1);
                item.truncate(offsets[rows] as usize);
            }
            Col::FixedList { n, len, item, .. } => {
                *len = rows;
                item.truncate(rows * *n);
            }
            Col::Struct { children, len, .. } => {
                *len = rows;
                for c in children {
                    c.truncate(rows);
                }
            }
        }
    }

    /// Decodes one value from `r` into the column: [`Plan::decode`]'s reads, checks and errors.
    pub(super) fn read(&mut self, r: &mut CdrReader<'_>) -> Result<(), ToArrowError> {
        match self {
            Col::Bool(b) => b.append(r.read_bool()?),
            Col::I8(v) => v.push(r.read_i8()?),
            Col::U8(v, _) => v.push(r.read_u8()?),
            Col::I16(v) => v.push(r.read_i16()?),
            Col::U16(v) => v.push(r.read_u16()?),
            Col::I32(v) => v.push(r.read_i32()?),
            Col::U32(v) => v.push(r.read_u32()?),
            Col::I64(v) => v.push(r.read_i64()?),
            Col::U64(v) => v.push(r.read_u64()?),
            Col::F32(v) => v.push(r.read_f32()?),
            Col::F64(v) => v.push(r.read_f64()?),
            Col::Str { wide, bound, var } => {
                if *wide {
                    var.data
                        .extend_from_slice(r.read_wstring(*bound)?.as_bytes());
                } else {
                    var.data.extend_from_slice(r.read_str(*bound)?.as_bytes());
                }
                var.end_row()?;
            }
            Col::Bytes { bound, var, .. } => {
                let n = r.read_seq_len(1, *bound)?;
                var.data.extend_from_slice(r.read_bytes(n)?);
                var.end_row()?;
            }
            Col::FixedBytes { n, len, data, .. } => {
                r.check_fits(r.position(), "fixed array length", *n as u64, 1)?;
                data.extend_from_slice(r.read_bytes(*n)?);
                *len += 1;
            }
            Col::List {
                bound,
                min_elem,
                offsets,
                item,
                path,
                ..
            } => {
                let n = r.read_seq_len(*min_elem, *bound)?;
                item.read_n(r, n)?;
                push_offset(offsets, item.len(), path)?;
            }
            Col::FixedList {
                n,
                min_elem,
                len,
                item,
                ..
            } => {
                r.check_fits(r.position(), "fixed array length", *n as u64, *min_elem)?;
                item.read_n(r, *n)?;
                *len += 1;
            }
            Col::Struct {
                names,
                children,
                len,
                ..
            } => {
                if children.is_empty() {
                    // ROS 2 gives an empty message one placeholder uint8.
                    r.read_u8()?;
                }
                for (name, child) in names.iter().zip(children.iter_mut()) {
                    child.read(r).map_err(|e| e.in_field(name))?;
                }
                *len += 1;
            }
        }
        Ok(())
    }

    /// Decodes `n` consecutive values (the elements of an array), in one tight loop for
    /// primitives.
    fn read_n(&mut self, r: &mut CdrReader<'_>, n: usize) -> Result<(), ToArrowError> {
        match self {
            Col::I8(v) => read_prims!(v, r, n, read_i8),
            Col::I16(v) => read_prims!(v, r, n, read_i16),
            Col::U16(v) => read_prims!(v, r, n, read_u16),
            Col::I32(v) => read_prims!(v, r, n, read_i32),
            Col::U32(v) => read_prims!(v, r, n, read_u32),
            Col::I64(v) => read_prims!(v, r, n, read_i64),
            Col::U64(v) => read_prims!(v, r, n, read_u64),
            Col::F32(v) => read_prims!(v, r, n, read_f32),
            Col::F64(v) => read_prims!(v, r, n, read_f64),
            _ => {
                for i in 0..n {
                    self.read(r).map_err(|e| e.at_index(i))?;
                }
            }
        }
        Ok(())
    }

    /// Appends one value, checked against the column's type.
    pub(super) fn push_value(&mut self, value: &Value) -> Result<(), ToArrowError> {
        let mismatch = |col: &Col| ValueError::Mismatch {
            path: String::new(),
            expected: col.describe(),
            got: value.kind().to_string(),
        };
        match (&mut *self, value) {
            (Col::Bool(b), Value::Bool(x)) => b.append(*x),
            (Col::I8(v), Value::I8(x)) => v.push(*x),
            (Col::U8(v, _), Value::U8(x)) => v.push(*x),
            (Col::I16(v), Value::I16(x)) => v.push(*x),
            (Col::U16(v), Value::U16(x)) => v.push(*x),
            (Col::I32(v), Value::I32(x)) => v.push(*x),
            (Col::U32(v), Value::U32(x)) => v.push(*x),
            (Col::I64(v), Value::I64(x)) => v.push(*x),
            (Col::U64(v), Value::U64(x)) => v.push(*x),
            (Col::F32(v), Value::F32(x)) => v.push(*x),
            (Col::F64(v), Value::F64(x)) => v.push(*x),
            (Col::Str { wide, bound, var }, Value::String(s)) => {
                if bound.is_some() {
                    let len = if *wide {
                        s.encode_utf16().count()
                    } else {
                        s.len()
                    };
                    ValueError::check_bound("", "string length", len, *bound)?;
                }
                var.data.extend_from_slice(s.as_bytes());
                var.end_row()?;
            }
            (Col::Bytes { bound, var, .. }, Value::Bytes(_) | Value::Array(_)) => {
                let start = var.data.len();
                let len = push_octets(&mut var.data, value)?;
                if let Err(e) = ValueError::check_bound("", "sequence length", len, *bound) {
                    var.data.truncate(start);
                    return Err(e.into());
                }
                var.end_row()?;
            }
            (Col::FixedBytes { n, len, data, .. }, Value::Bytes(_) | Value::Array(_)) => {
                let start = data.len();
                let got = push_octets(data, value)?;
                if let Err(e) = ValueError::check_fixed("", *n, got) {
                    data.truncate(start);
                    return Err(e.into());
                }
                *len += 1;
            }
            (
                Col::List {
                    bound,
                    offsets,
                    item,
                    path,
                    ..
                },
                Value::Array(items),
            ) => {
                ValueError::check_bound("", "sequence length", items.len(), *bound)?;
                for (i, v) in items.iter().enumerate() {
                    item.push_value(v).map_err(|e| e.at_index(i))?;
                }
                push_offset(offsets, item.len(), path)?;
            }
            (Col::FixedList { n, len, item, .. }, Value::Array(items)) => {
                ValueError::check_fixed("", *n, items.len())?;
                for (i, v) in items.iter().enumerate() {
                    item.push_value(v).map_err(|e| e.at_index(i))?;
                }
                *len += 1;
            }
            (
                Col::Struct {
                    names,
                    children,
                    len,
                    ..
                },
                Value::Struct(sv),
            ) => {
                // Fields by name; the value's own order is tried first (it is the plan's when
                // the value was decoded with it).
                let mut in_order = sv.fields();
                for (name, child) in names.iter().zip(children.iter_mut()) {
                    let v = match in_order.next() {
                        Some((n, v)) if n == &**name => v,
                        _ => sv.get(name).ok_or_else(|| ValueError::Mismatch {
                            path: name.to_string(),
                            expected: child.describe(),
                            got: "nothing".into(),
                        })?,
                    };
                    child.push_value(v).map_err(|e| e.in_field(name))?;
                }
                *len += 1;
            }
            (col, _) => return Err(mismatch(col).into()),
        }
        Ok(())
    }

    /// The column's values as an array; the column starts over empty.
    pub(super) fn finish(&mut self) -> ArrayRef {
        match self {
            Col::Bool(b) => Arc::new(BooleanArray::new(b.finish(), None)),
            Col::I8(v) => prim_array!(Int8Type, v),
            Col::U8(v, _) => prim_array!(UInt8Type, v),
            Col::I16(v) => prim_array!(Int16Type, v),
            Col::U16(v) => prim_array!(UInt16Type, v),
            Col::I32(v) => prim_array!(Int32Type, v),
            Col::U32(v) => prim_array!(UInt32Type, v),
            Col::I64(v) => prim_array!(Int64Type, v),
            Col::U64(v) => prim_array!(UInt64Type, v),
            Col::F32(v) => prim_array!(Float32Type, v),
            Col::F64(v) => prim_array!(Float64Type, v),
            Col::Str { var, .. } => {
                let (offsets, data) = var.take();
                Arc::new(StringArray::new(offsets, data, None))
            }
            Col::Bytes { var, .. } => {
                let (offsets, data) = var.take();
                Arc::new(BinaryArray::new(offsets, data, None))
            }
            Col::FixedBytes { n, len, data, .. } => Arc::new(
                FixedSizeBinaryArray::try_new_with_len(
                    *n as i32,
                    Buffer::from_vec(take(data)),
                    None,
                    mem::take(len),
                )
                .expect("n bytes per row"),
            ),
            Col::List {
                item_field,
                offsets,
                item,
                ..
            } => {
                let offsets = take_offsets(offsets);
                Arc::new(ListArray::new(
                    item_field.clone(),
                    offsets,
                    item.finish(),
                    None,
                ))
            }
            Col::FixedList {
                n,
                item_field,
                len,
                item,
                ..
            } => Arc::new(
                FixedSizeListArray::try_new_with_length(
                    item_field.clone(),
                    *n as i32,
                    item.finish(),
                    None,
                    mem::take(len),
                )
                .expect("n items per row"),
            ),
            Col::Struct {
                fields,
                children,
                len,
                ..
            } => {
                let len = mem::take(len);
                if children.is_empty() {
                    Arc::new(StructArray::new_empty_fields(len, None))
                } else {
                    let arrays = children.iter_mut().map(Col::finish).collect();
                    Arc::new(StructArray::new(fields.clone(), arrays, None))
                }
            }
        }
    }
}

fn seq_name(elem: &str, bound: Option<usize>) -> String {
    match bound {
        Some(n) => format!("{elem}[<={n}]"),
        None => format!("{elem}[]"),
    }
}

/// Appends the octets of a [`Value::Bytes`] or an array of [`Value::U8`]; returns how many.
/// On error nothing is appended.
fn push_octets(data: &mut Vec<u8>, value: &Value) -> Result<usize, ValueError> {
    match value {
        Value::Bytes(b) => {
            data.extend_from_slice(b);
            Ok(b.len())
        }
        Value::Array(items) => {
            let start = data.len();
            for (i, item) in items.iter().enumerate() {
                match item {
                    Value::U8(x) => data.push(*x),
                    other => {
                        data.truncate(start);
                        return Err(ValueError::Mismatch {
                            path: format!("[{i}]"),
                            expected: "uint8".into(),
                            got: other.kind().to_string(),
                        });
                    }
                }
            }
            Ok(items.len())
        }
        _ => unreachable!("called for bytes and arrays only"),
    }
}
