//! The JSON shape in which the interop fixtures state every message's values
//! (`fixtures/rosbags/README.md`), so that Python `rosbags` and graspbag can check each other:
//!
//! ```text
//! {"topics": {"<topic>": {"type": "pkg/msg/Type",
//!    "messages": [{"log_time_ns": <int>, "fields": {<every field by .msg name>}} …]}}}
//! ```
//!
//! Messages are objects, arrays (byte arrays too) lists, integers JSON integers, floats
//! round-trip numbers or the strings "NaN", "Infinity", "-Infinity".

use serde_json::{Map, Number, Value as Json};

use crate::dynamic::Value;

fn float(v: f64) -> Json {
    if v.is_nan() {
        Json::from("NaN")
    } else if v == f64::INFINITY {
        Json::from("Infinity")
    } else if v == f64::NEG_INFINITY {
        Json::from("-Infinity")
    } else {
        Number::from_f64(v).map_or(Json::Null, Json::Number)
    }
}

/// A decoded message value in the fixtures' JSON shape.
pub fn to_json(value: &Value) -> Json {
    match value {
        Value::Bool(v) => Json::from(*v),
        Value::I8(v) => Json::from(*v),
        Value::U8(v) => Json::from(*v),
        Value::I16(v) => Json::from(*v),
        Value::U16(v) => Json::from(*v),
        Value::I32(v) => Json::from(*v),
        Value::U32(v) => Json::from(*v),
        Value::I64(v) => Json::from(*v),
        Value::U64(v) => Json::from(*v),
        Value::F32(v) => float(f64::from(*v)),
        Value::F64(v) => float(*v),
        Value::String(v) => Json::from(v.as_str()),
        Value::Bytes(v) => Json::Array(v.iter().map(|b| Json::from(*b)).collect()),
        Value::Array(v) => Json::Array(v.iter().map(to_json).collect()),
        Value::Struct(s) => {
            let map: Map<String, Json> = s
                .fields()
                .map(|(k, v)| (k.to_owned(), to_json(v)))
                .collect();
            Json::Object(map)
        }
    }
}

/// Whether a fixture's JSON value equals a decoded one, comparing floats by bits (so NaN equals
/// NaN and −0 differs from 0) and integers by value.
pub fn same(expected: &Json, got: &Json) -> bool {
    match (expected, got) {
        (Json::Number(a), Json::Number(b)) if a.is_f64() || b.is_f64() => {
            match (a.is_f64() && b.is_f64(), a.as_f64(), b.as_f64()) {
                (true, Some(x), Some(y)) => x.to_bits() == y.to_bits(),
                _ => false,
            }
        }
        (Json::Array(a), Json::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same(x, y))
        }
        (Json::Object(a), Json::Object(b)) => {
            a.len() == b.len() && a.iter().all(|(k, x)| b.get(k).is_some_and(|y| same(x, y)))
        }
        _ => expected == got,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_compare_by_bits() {
        assert!(same(&float(f64::NAN), &float(f64::NAN)));
        assert!(!same(&float(-0.0), &float(0.0)));
        assert!(same(&Json::from(3u32), &Json::from(3i64)));
        assert!(!same(&Json::from(3u32), &float(3.0)));
    }
}
