//! Dynamic values: what a [`Plan`] decodes a CDR payload into when no Rust type is at hand.
//!
//! Integers and floats keep their ROS width; `uint8`, `byte` and `char` arrays and sequences
//! become [`Value::Bytes`]; other arrays and sequences become [`Value::Array`]; messages become
//! [`Value::Struct`], whose field names are shared with the plan (no allocation per name).
//! [`Plan::encode`] is the inverse, for writing topics that have no Rust type.

use std::sync::Arc;

use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::cdr::{CdrReader, CdrWriter, DecodeError, Endianness, join_field_path};
use crate::ros2msg::{Arity, ElemType, Plan, PlanField, Primitive};

/// A decoded value of any ROS 2 type.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `bool`.
    Bool(bool),
    /// `int8`.
    I8(i8),
    /// `uint8`, `byte` or `char`.
    U8(u8),
    /// `int16`.
    I16(i16),
    /// `uint16`.
    U16(u16),
    /// `int32`.
    I32(i32),
    /// `uint32`.
    U32(u32),
    /// `int64`.
    I64(i64),
    /// `uint64`.
    U64(u64),
    /// `float32`.
    F32(f32),
    /// `float64`.
    F64(f64),
    /// `string` or `wstring`.
    String(String),
    /// An array or sequence of `uint8`, `byte` or `char`.
    Bytes(Vec<u8>),
    /// Any other array or sequence.
    Array(Vec<Value>),
    /// A message.
    Struct(StructValue),
}

impl Value {
    /// The value as a float64, when it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::F64(v) => Some(*v),
            _ => None,
        }
    }

    /// The value as a bool, when it is one.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Value::Bool(v) => Some(*v),
            _ => None,
        }
    }

    /// Any unsigned integer, widened to u64.
    pub fn as_u64(&self) -> Option<u64> {
        match self {
            Value::U8(v) => Some(u64::from(*v)),
            Value::U16(v) => Some(u64::from(*v)),
            Value::U32(v) => Some(u64::from(*v)),
            Value::U64(v) => Some(*v),
            _ => None,
        }
    }

    /// Any signed integer, widened to i64.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::I8(v) => Some(i64::from(*v)),
            Value::I16(v) => Some(i64::from(*v)),
            Value::I32(v) => Some(i64::from(*v)),
            Value::I64(v) => Some(*v),
            _ => None,
        }
    }

    /// The elements of an array or sequence (not of a [`Value::Bytes`]).
    pub fn as_array(&self) -> Option<&[Value]> {
        match self {
            Value::Array(v) => Some(v),
            _ => None,
        }
    }

    /// The bytes of a `uint8`/`byte`/`char` array or sequence.
    pub fn as_bytes(&self) -> Option<&[u8]> {
        match self {
            Value::Bytes(v) => Some(v),
            _ => None,
        }
    }

    /// The value as a message, when it is one.
    pub fn as_struct(&self) -> Option<&StructValue> {
        match self {
            Value::Struct(s) => Some(s),
            _ => None,
        }
    }

    /// The value as a string, when it is one.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => Some(s),
            _ => None,
        }
    }

    /// A short name of the value's kind, for error messages (`"float64"`, `"array"`, …).
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Bool(_) => "bool",
            Value::I8(_) => "int8",
            Value::U8(_) => "uint8",
            Value::I16(_) => "int16",
            Value::U16(_) => "uint16",
            Value::I32(_) => "int32",
            Value::U32(_) => "uint32",
            Value::I64(_) => "int64",
            Value::U64(_) => "uint64",
            Value::F32(_) => "float32",
            Value::F64(_) => "float64",
            Value::String(_) => "string",
            Value::Bytes(_) => "uint8 array",
            Value::Array(_) => "array",
            Value::Struct(_) => "message",
        }
    }
}

/// A message type's name and field names, shared by every decoded value of the type.
#[derive(Debug, PartialEq, Eq)]
pub struct StructMeta {
    /// The type's full name, `pkg/msg/Type`.
    pub type_name: Box<str>,
    /// The field names in wire order.
    pub field_names: Box<[Box<str>]>,
}

/// A decoded message: its type name and its fields in wire order.
#[derive(Debug, Clone, PartialEq)]
pub struct StructValue {
    meta: Arc<StructMeta>,
    values: Vec<Value>,
}

impl StructValue {
    /// Builds a message value; `names` and `values` pair up by position.
    ///
    /// # Panics
    /// If they differ in length.
    pub fn new(type_name: &str, names: &[&str], values: Vec<Value>) -> Self {
        assert_eq!(names.len(), values.len(), "one value per field name");
        StructValue {
            meta: Arc::new(StructMeta {
                type_name: type_name.into(),
                field_names: names.iter().map(|n| (*n).into()).collect(),
            }),
            values,
        }
    }

    /// The type's full name, `pkg/msg/Type`.
    pub fn type_name(&self) -> &str {
        &self.meta.type_name
    }

    /// The field named `name`.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.meta
            .field_names
            .iter()
            .position(|n| &**n == name)
            .map(|i| &self.values[i])
    }

    /// The fields in wire order.
    pub fn fields(&self) -> impl Iterator<Item = (&str, &Value)> {
        self.meta.field_names.iter().map(|n| &**n).zip(&self.values)
    }

    /// Number of fields.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether the type has no fields.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

/// Serializes as JSON-like data: a message as a map of its fields in wire order, arrays and
/// byte arrays as sequences, floats as floats (serde_json writes NaN and ±inf as `null`).
impl Serialize for Value {
    fn serialize<S: Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        match self {
            Value::Bool(v) => ser.serialize_bool(*v),
            Value::I8(v) => ser.serialize_i8(*v),
            Value::U8(v) => ser.serialize_u8(*v),
            Value::I16(v) => ser.serialize_i16(*v),
            Value::U16(v) => ser.serialize_u16(*v),
            Value::I32(v) => ser.serialize_i32(*v),
            Value::U32(v) => ser.serialize_u32(*v),
            Value::I64(v) => ser.serialize_i64(*v),
            Value::U64(v) => ser.serialize_u64(*v),
            Value::F32(v) => ser.serialize_f32(*v),
            Value::F64(v) => ser.serialize_f64(*v),
            Value::String(v) => ser.serialize_str(v),
            Value::Bytes(v) => ser.collect_seq(v),
            Value::Array(v) => ser.collect_seq(v),
            Value::Struct(v) => v.serialize(ser),
        }
    }
}

impl Serialize for StructValue {
    fn serialize<S: Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        let mut map = ser.serialize_map(Some(self.values.len()))?;
        for (name, value) in self.fields() {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

impl Plan {
    /// Decodes one CDR payload (encapsulation header included) into a [`Value::Struct`] of the
    /// plan's top-level type. Errors carry the byte offset and the path of the field at fault;
    /// up to 3 trailing padding bytes are accepted, more are an error.
    pub fn decode(&self, payload: &[u8]) -> Result<Value, DecodeError> {
        let mut r = CdrReader::new(payload)?;
        let v = self.decode_struct(self.root, &mut r)?;
        r.finish()?;
        Ok(v)
    }

    /// Decodes one value of the plan's top-level type from a reader positioned at it, leaving
    /// the reader after it (for callers that embed a message in a larger payload).
    pub fn decode_from(&self, r: &mut CdrReader<'_>) -> Result<Value, DecodeError> {
        self.decode_struct(self.root, r)
    }

    fn decode_struct(&self, index: usize, r: &mut CdrReader<'_>) -> Result<Value, DecodeError> {
        let s = &self.structs[index];
        if s.fields.is_empty() {
            // ROS 2 gives an empty message one placeholder uint8.
            r.read_u8()?;
        }
        let mut values = Vec::with_capacity(s.fields.len());
        for field in &s.fields {
            let v = self
                .decode_field(field, r)
                .map_err(|e| e.in_field(&field.name))?;
            values.push(v);
        }
        Ok(Value::Struct(StructValue {
            meta: s.meta.clone(),
            values,
        }))
    }

    fn min_elem_size(&self, elem: ElemType) -> usize {
        match elem {
            ElemType::Primitive(p) => p.size(),
            ElemType::String { .. } | ElemType::WString { .. } => 4,
            ElemType::Struct(i) => self.structs[i].min_size,
        }
    }

    fn decode_field(&self, field: &PlanField, r: &mut CdrReader<'_>) -> Result<Value, DecodeError> {
        let count = match field.arity {
            Arity::Single => return self.decode_elem(field.elem, r),
            Arity::Fixed(n) => {
                let min = self.min_elem_size(field.elem);
                r.check_fits(r.position(), "fixed array length", n as u64, min)?;
                n
            }
            Arity::Sequence { bound } => r.read_seq_len(self.min_elem_size(field.elem), bound)?,
        };
        if let ElemType::Primitive(p) = field.elem
            && p.is_octet()
        {
            return Ok(Value::Bytes(r.read_bytes(count)?.to_vec()));
        }
        let mut items = Vec::with_capacity(count);
        for i in 0..count {
            let v = self
                .decode_elem(field.elem, r)
                .map_err(|e| e.in_field(&format!("[{i}]")))?;
            items.push(v);
        }
        Ok(Value::Array(items))
    }

    fn decode_elem(&self, elem: ElemType, r: &mut CdrReader<'_>) -> Result<Value, DecodeError> {
        Ok(match elem {
            ElemType::Primitive(p) => match p {
                Primitive::Bool => Value::Bool(r.read_bool()?),
                Primitive::Byte | Primitive::Char | Primitive::U8 => Value::U8(r.read_u8()?),
                Primitive::I8 => Value::I8(r.read_i8()?),
                Primitive::I16 => Value::I16(r.read_i16()?),
                Primitive::U16 => Value::U16(r.read_u16()?),
                Primitive::I32 => Value::I32(r.read_i32()?),
                Primitive::U32 => Value::U32(r.read_u32()?),
                Primitive::I64 => Value::I64(r.read_i64()?),
                Primitive::U64 => Value::U64(r.read_u64()?),
                Primitive::F32 => Value::F32(r.read_f32()?),
                Primitive::F64 => Value::F64(r.read_f64()?),
            },
            ElemType::String { bound } => Value::String(r.read_string(bound)?),
            ElemType::WString { bound } => Value::String(r.read_wstring(bound)?),
            ElemType::Struct(i) => self.decode_struct(i, r)?,
        })
    }
}

/// Why a [`Value`] does not fit a [`Plan`]'s type: what [`Plan::encode`] refuses, and
/// [`MessageBatchBuilder::append_value`](crate::arrow::MessageBatchBuilder::append_value) too
/// (as [`ToArrowError::Value`](crate::arrow::ToArrowError::Value)).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ValueError {
    /// The value is not of the field's type.
    #[error("field `{path}`: expected {expected}, got {got}")]
    Mismatch {
        /// Dotted path of the field, with indices (`contacts[2].finger`).
        path: String,
        /// The schema's type.
        expected: String,
        /// The value's kind (`"float64"`, `"message"`, …), or `"nothing"` for a missing field.
        got: String,
    },
    /// A fixed array of the wrong length, or a bounded string or sequence over its bound.
    #[error("field `{path}`: {what} must be {expected}, is {got}")]
    Length {
        /// Dotted path of the field, with indices.
        path: String,
        /// `"fixed array length"`, `"sequence length"` or `"string length"`.
        what: &'static str,
        /// The required length or bound (`"3"`, `"at most 8"`).
        expected: String,
        /// The value's length.
        got: usize,
    },
}

impl ValueError {
    /// `Err(Length)` when `len` is over `bound` (`what`: `"sequence length"` or
    /// `"string length"`).
    pub(crate) fn check_bound(
        path: &str,
        what: &'static str,
        len: usize,
        bound: Option<usize>,
    ) -> Result<(), ValueError> {
        match bound {
            Some(b) if len > b => Err(ValueError::Length {
                path: path.to_string(),
                what,
                expected: format!("at most {b}"),
                got: len,
            }),
            _ => Ok(()),
        }
    }

    /// `Err(Length)` when a fixed array of `n` elements is given `len`.
    pub(crate) fn check_fixed(path: &str, n: usize, len: usize) -> Result<(), ValueError> {
        if n == len {
            return Ok(());
        }
        Err(ValueError::Length {
            path: path.to_string(),
            what: "fixed array length",
            expected: n.to_string(),
            got: len,
        })
    }

    /// Prefixes the field path with `segment` (a field name or `[i]`), for errors found below
    /// the field and passed up.
    pub(crate) fn in_field(self, segment: &str) -> ValueError {
        let join = |path: String| join_field_path(segment, &path);
        match self {
            ValueError::Mismatch {
                path,
                expected,
                got,
            } => ValueError::Mismatch {
                path: join(path),
                expected,
                got,
            },
            ValueError::Length {
                path,
                what,
                expected,
                got,
            } => ValueError::Length {
                path: join(path),
                what,
                expected,
                got,
            },
        }
    }
}

impl Plan {
    /// Encodes a [`Value::Struct`] of the plan's top-level type as a CDR payload (header
    /// included): the inverse of [`Plan::decode`]. Fields are taken by name, in the plan's
    /// order; extra fields of the value are ignored. Integer and float widths must match the
    /// schema exactly; `uint8`/`byte`/`char` arrays take [`Value::Bytes`] (or an array of
    /// [`Value::U8`]).
    pub fn encode(&self, value: &Value, endianness: Endianness) -> Result<Vec<u8>, ValueError> {
        let mut w = CdrWriter::new(endianness);
        self.encode_struct(self.root, value, "", &mut w)?;
        Ok(w.finish())
    }

    fn encode_struct(
        &self,
        index: usize,
        value: &Value,
        path: &str,
        w: &mut CdrWriter,
    ) -> Result<(), ValueError> {
        let s = &self.structs[index];
        let Value::Struct(sv) = value else {
            return Err(ValueError::Mismatch {
                path: path.to_string(),
                expected: s.name.to_string(),
                got: value.kind().to_string(),
            });
        };
        if s.fields.is_empty() {
            w.write_u8(0);
        }
        for field in &s.fields {
            let fpath = join_field_path(path, &field.name);
            let v = sv.get(&field.name).ok_or_else(|| ValueError::Mismatch {
                path: fpath.clone(),
                expected: self.describe(field),
                got: "nothing".into(),
            })?;
            self.encode_field(field, v, &fpath, w)?;
        }
        Ok(())
    }

    fn encode_field(
        &self,
        field: &PlanField,
        v: &Value,
        path: &str,
        w: &mut CdrWriter,
    ) -> Result<(), ValueError> {
        if field.arity == Arity::Single {
            return self.encode_elem(field.elem, v, path, w);
        }
        let mismatch = || ValueError::Mismatch {
            path: path.to_string(),
            expected: self.describe(field),
            got: v.kind().to_string(),
        };
        let octets = matches!(field.elem, ElemType::Primitive(p) if p.is_octet());
        let len = match v {
            Value::Bytes(b) if octets => b.len(),
            Value::Array(a) => a.len(),
            _ => return Err(mismatch()),
        };
        match field.arity {
            Arity::Fixed(n) => ValueError::check_fixed(path, n, len)?,
            Arity::Sequence { bound } => {
                ValueError::check_bound(path, "sequence length", len, bound)?;
                w.write_seq_len(len);
            }
            Arity::Single => unreachable!("returned above"),
        }
        match v {
            Value::Bytes(b) => w.write_bytes(b),
            Value::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    self.encode_elem(
                        field.elem,
                        item,
                        &join_field_path(path, &format!("[{i}]")),
                        w,
                    )?;
                }
            }
            _ => unreachable!("checked above"),
        }
        Ok(())
    }

    fn encode_elem(
        &self,
        elem: ElemType,
        v: &Value,
        path: &str,
        w: &mut CdrWriter,
    ) -> Result<(), ValueError> {
        let mismatch = |expected: String| ValueError::Mismatch {
            path: path.to_string(),
            expected,
            got: v.kind().to_string(),
        };
        let check_bound = |bound, len| ValueError::check_bound(path, "string length", len, bound);
        match (elem, v) {
            (ElemType::Primitive(p), _) => match (p, v) {
                (Primitive::Bool, Value::Bool(x)) => w.write_bool(*x),
                (Primitive::Byte | Primitive::Char | Primitive::U8, Value::U8(x)) => w.write_u8(*x),
                (Primitive::I8, Value::I8(x)) => w.write_i8(*x),
                (Primitive::I16, Value::I16(x)) => w.write_i16(*x),
                (Primitive::U16, Value::U16(x)) => w.write_u16(*x),
                (Primitive::I32, Value::I32(x)) => w.write_i32(*x),
                (Primitive::U32, Value::U32(x)) => w.write_u32(*x),
                (Primitive::I64, Value::I64(x)) => w.write_i64(*x),
                (Primitive::U64, Value::U64(x)) => w.write_u64(*x),
                (Primitive::F32, Value::F32(x)) => w.write_f32(*x),
                (Primitive::F64, Value::F64(x)) => w.write_f64(*x),
                _ => return Err(mismatch(p.name().to_string())),
            },
            (ElemType::String { bound }, Value::String(s)) => {
                check_bound(bound, s.len())?;
                w.write_string(s);
            }
            (ElemType::WString { bound }, Value::String(s)) => {
                let units: Vec<u16> = s.encode_utf16().collect();
                check_bound(bound, units.len())?;
                w.write_seq_len(units.len());
                for u in units {
                    w.write_u16(u);
                }
            }
            (ElemType::Struct(i), _) => self.encode_struct(i, v, path, w)?,
            (ElemType::String { .. }, _) => return Err(mismatch("string".into())),
            (ElemType::WString { .. }, _) => return Err(mismatch("wstring".into())),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_a_hand_computed_layout() {
        // uint8 a; float64 b; string c; int16[] d; uint8[2] e; Inner f (bool g)
        let text = "uint8 a\nfloat64 b\nstring c\nint16[] d\nuint8[2] e\nInner f\n\
                    ===\nMSG: p/Inner\nbool g\n";
        let plan = Plan::from_schema("p/msg/Outer", text).unwrap();
        let mut bytes = vec![0x00, 0x01, 0x00, 0x00];
        bytes.extend_from_slice(&[9, 0, 0, 0, 0, 0, 0, 0]); // a + pad to 8
        bytes.extend_from_slice(&2.5f64.to_le_bytes()); // b at body offset 8
        bytes.extend_from_slice(&[3, 0, 0, 0, b'h', b'i', 0]); // c at 16
        bytes.push(0); // pad to 24
        bytes.extend_from_slice(&[2, 0, 0, 0, 0xff, 0xff, 7, 0]); // d = [-1, 7]
        bytes.extend_from_slice(&[4, 5]); // e
        bytes.push(1); // f.g
        bytes.push(0); // one byte of trailing padding
        let v = plan.decode(&bytes).unwrap();
        let s = v.as_struct().unwrap();
        assert_eq!(s.type_name(), "p/msg/Outer");
        assert_eq!(s.get("a"), Some(&Value::U8(9)));
        assert_eq!(s.get("b"), Some(&Value::F64(2.5)));
        assert_eq!(s.get("c"), Some(&Value::String("hi".into())));
        assert_eq!(
            s.get("d"),
            Some(&Value::Array(vec![Value::I16(-1), Value::I16(7)]))
        );
        assert_eq!(s.get("e"), Some(&Value::Bytes(vec![4, 5])));
        let f = s.get("f").unwrap().as_struct().unwrap();
        assert_eq!(f.get("g"), Some(&Value::Bool(true)));
    }

    #[test]
    fn big_endian_decodes_the_same_values() {
        let plan = Plan::from_schema("p/A", "bool a\nfloat64 b\nint32[] c").unwrap();
        let mut w = CdrWriter::new(Endianness::Big);
        w.write_bool(true);
        w.write_f64(-0.25);
        w.write_seq_len(1);
        w.write_i32(-5);
        let bytes = w.finish();
        assert_eq!(&bytes[..4], &[0, 0, 0, 0]);
        assert_eq!(&bytes[4..12], &[1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&bytes[12..20], &(-0.25f64).to_be_bytes());
        let v = plan.decode(&bytes).unwrap();
        let s = v.as_struct().unwrap();
        assert_eq!(s.get("b"), Some(&Value::F64(-0.25)));
        assert_eq!(s.get("c"), Some(&Value::Array(vec![Value::I32(-5)])));
    }

    #[test]
    fn errors_carry_the_field_path() {
        let plan =
            Plan::from_schema("p/A", "Inner[] items\n===\nMSG: p/Inner\nint8 x\nbool ok").unwrap();
        let bytes = [0, 1, 0, 0, 2, 0, 0, 0, 1, 1, 2, 5];
        let e = plan.decode(&bytes).unwrap_err();
        assert_eq!(
            e.to_string(),
            "in field `items[1].ok`: at byte 11: bool must be 0 or 1, got 5"
        );
    }

    #[test]
    fn huge_lengths_are_errors() {
        let plan = Plan::from_schema("p/A", "float64[] a").unwrap();
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend_from_slice(&(1u32 << 31).to_le_bytes());
        bytes.extend_from_slice(&[0; 16]);
        assert!(matches!(
            plan.decode(&bytes).unwrap_err(),
            DecodeError::InField { ref source, .. }
                if matches!(**source, DecodeError::LengthExceedsData { len, .. } if len == 1 << 31)
        ));
        let plan = Plan::from_schema("p/A", "float64[4000000000] a").unwrap();
        assert!(plan.decode(&[0, 1, 0, 0, 1, 2, 3]).is_err());
    }

    #[test]
    fn values_serialize_as_json() {
        let plan = Plan::from_schema(
            "p/A",
            "uint8[] a\nfloat64 b\nInner c\n===\nMSG: p/Inner\nstring s",
        )
        .unwrap();
        let mut w = CdrWriter::new(Endianness::Little);
        w.write_seq_len(2);
        w.write_bytes(&[1, 2]);
        w.write_f64(f64::NAN);
        w.write_string("é");
        let v = plan.decode(&w.finish()).unwrap();
        assert_eq!(
            serde_json::to_string(&v).unwrap(),
            r#"{"a":[1,2],"b":null,"c":{"s":"é"}}"#
        );
    }

    #[test]
    fn empty_message_is_one_placeholder_byte() {
        let plan = Plan::from_schema("std_msgs/msg/Empty", "").unwrap();
        let v = plan.decode(&[0, 1, 0, 0, 0]).unwrap();
        assert!(v.as_struct().unwrap().is_empty());
        assert!(plan.decode(&[0, 1, 0, 0]).is_err());
    }

    mod random_schemas {
        use super::*;
        use crate::test_support::{random_schema, struct_value};
        use proptest::prelude::*;

        fn plan_and_value() -> impl Strategy<Value = (String, Plan, Value, Endianness)> {
            random_schema().prop_flat_map(|(text, plan)| {
                let value = struct_value(&plan, plan.root);
                let endianness = prop_oneof![Just(Endianness::Little), Just(Endianness::Big)];
                (Just(text), Just(plan), value, endianness)
            })
        }

        proptest! {
            /// Random schemas: encode → decode → encode gives the same bytes (NaN by bits), and
            /// every strict prefix of a payload is an error, never a panic.
            #[test]
            fn random_schemas_round_trip((text, plan, value, e) in plan_and_value()) {
                let bytes = plan.encode(&value, e).unwrap();
                let decoded = plan.decode(&bytes)
                    .map_err(|err| TestCaseError::fail(format!("{err}\n{text}")))?;
                prop_assert_eq!(plan.encode(&decoded, e).unwrap(), bytes.clone());
                for n in 0..bytes.len() {
                    prop_assert!(plan.decode(&bytes[..n]).is_err(), "{} of {} bytes\n{}", n, bytes.len(), text);
                }
            }
        }
    }
}
