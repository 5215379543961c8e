//! What the hand-written codecs of [`super::types`] share: taking a field from a dynamic value
//! by name and type, and reading sequences on the fast path.

use super::RosMessage;
use crate::cdr::{CdrReader, DecodeError};
use crate::dynamic::{StructValue, Value};

pub(super) fn mismatch(type_name: &str, field: &str, expected: &str, got: &Value) -> DecodeError {
    DecodeError::FieldMismatch {
        type_name: type_name.to_string(),
        field: field.to_string(),
        expected: expected.to_string(),
        got: got.kind().to_string(),
    }
}

pub(super) fn field<'a>(
    s: &'a StructValue,
    ty: &str,
    name: &str,
    expected: &str,
) -> Result<&'a Value, DecodeError> {
    s.get(name).ok_or_else(|| DecodeError::FieldMismatch {
        type_name: ty.to_string(),
        field: name.to_string(),
        expected: expected.to_string(),
        got: "nothing".to_string(),
    })
}

macro_rules! scalar_getter {
    ($fn_name:ident, $ty:ty, $variant:ident, $expected:literal) => {
        pub(super) fn $fn_name(s: &StructValue, ty: &str, name: &str) -> Result<$ty, DecodeError> {
            match field(s, ty, name, $expected)? {
                Value::$variant(v) => Ok(*v),
                other => Err(mismatch(ty, name, $expected, other)),
            }
        }
    };
}

scalar_getter!(get_bool, bool, Bool, "bool");
scalar_getter!(get_u8, u8, U8, "uint8");
scalar_getter!(get_i32, i32, I32, "int32");
scalar_getter!(get_u32, u32, U32, "uint32");
scalar_getter!(get_f64, f64, F64, "float64");

pub(super) fn get_string(s: &StructValue, ty: &str, name: &str) -> Result<String, DecodeError> {
    match field(s, ty, name, "string")? {
        Value::String(v) => Ok(v.clone()),
        other => Err(mismatch(ty, name, "string", other)),
    }
}

pub(super) fn get_f64_seq(s: &StructValue, ty: &str, name: &str) -> Result<Vec<f64>, DecodeError> {
    match field(s, ty, name, "float64[]")? {
        Value::Array(items) => items
            .iter()
            .map(|v| v.as_f64().ok_or_else(|| mismatch(ty, name, "float64[]", v)))
            .collect(),
        other => Err(mismatch(ty, name, "float64[]", other)),
    }
}

/// A sequence of `string` or `bool`, as the dynamic decoder gives it.
pub(super) fn get_seq<T>(
    s: &StructValue,
    ty: &str,
    name: &str,
    expected: &str,
    item: impl Fn(&Value) -> Option<T>,
) -> Result<Vec<T>, DecodeError> {
    match field(s, ty, name, expected)? {
        Value::Array(items) => items
            .iter()
            .map(|v| item(v).ok_or_else(|| mismatch(ty, name, expected, v)))
            .collect(),
        other => Err(mismatch(ty, name, expected, other)),
    }
}

pub(super) fn get_msg<M: RosMessage>(
    s: &StructValue,
    ty: &str,
    name: &str,
) -> Result<M, DecodeError> {
    match field(s, ty, name, M::TYPE_NAME)? {
        Value::Struct(inner) => M::from_struct(inner).map_err(|e| e.in_field(name)),
        other => Err(mismatch(ty, name, M::TYPE_NAME, other)),
    }
}

pub(super) fn get_msg_seq<M: RosMessage>(
    s: &StructValue,
    ty: &str,
    name: &str,
) -> Result<Vec<M>, DecodeError> {
    let expected = format!("{}[]", M::TYPE_NAME);
    match field(s, ty, name, &expected)? {
        Value::Array(items) => items
            .iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Struct(inner) => {
                    M::from_struct(inner).map_err(|e| e.in_field(&format!("[{i}]")).in_field(name))
                }
                other => Err(mismatch(ty, name, &expected, other)),
            })
            .collect(),
        other => Err(mismatch(ty, name, &expected, other)),
    }
}

/// Reads a field on the fast path, putting its name on any error.
macro_rules! read {
    ($name:literal, $e:expr) => {
        $e.map_err(|e: DecodeError| e.in_field($name))?
    };
}
pub(super) use read;

pub(super) fn read_msg_seq<M: RosMessage>(r: &mut CdrReader<'_>) -> Result<Vec<M>, DecodeError> {
    let n = r.read_seq_len(M::plan().root().min_size, None)?;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        out.push(M::read_fields(r).map_err(|e| e.in_field(&format!("[{i}]")))?);
    }
    Ok(out)
}

pub(super) fn read_f64_seq(r: &mut CdrReader<'_>) -> Result<Vec<f64>, DecodeError> {
    let n = r.read_seq_len(8, None)?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        out.push(r.read_f64()?);
    }
    Ok(out)
}
