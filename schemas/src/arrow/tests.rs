use std::path::Path;
use std::time::Instant;

use arrow_array::cast::AsArray;
use arrow_array::{Array, RecordBatch};
use proptest::prelude::*;

use arrow_array::types::{
    Float32Type, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type, UInt8Type, UInt16Type,
    UInt32Type, UInt64Type,
};
use arrow_schema::{Field, Fields};

use super::columns::push_offset;
use super::*;
use crate::bag::{BagReader, Event, ReadOptions};
use crate::cdr::Endianness;
use crate::dataset::LIST_ITEM;
use crate::dynamic::StructValue;
use crate::interop::{same, to_json};
use crate::msgs::RULE;
use crate::msgs::{
    Contact, ControllerEvent, Header, ObjectDescription, Point, Pose, Quaternion, RosMessage,
    TactileProbe, Time, TrialEvent, TypedDecoder, Vector3,
};
use crate::ros2msg::{Arity, ElemType, PlanField, Primitive};

// ---------------------------------------------------------------------------------------------
// Arrow → Value, to compare a batch's rows with what `Plan::decode` gives.

fn row_value(plan: &Plan, batch: &RecordBatch, row: usize) -> Value {
    let root = StructArray::from(batch.clone());
    struct_value_at(plan, plan.root, &root, row)
}

fn struct_value_at(plan: &Plan, index: usize, array: &StructArray, row: usize) -> Value {
    let s = plan.struct_at(index);
    let names: Vec<&str> = s.fields.iter().map(|f| &*f.name).collect();
    let values = s
        .fields
        .iter()
        .enumerate()
        .map(|(j, f)| field_value_at(plan, f, array.column(j).as_ref(), row))
        .collect();
    Value::Struct(StructValue::new(&s.name, &names, values))
}

fn field_value_at(plan: &Plan, f: &PlanField, array: &dyn Array, row: usize) -> Value {
    let octets = matches!(f.elem, ElemType::Primitive(p) if p.is_octet());
    match (f.arity, octets) {
        (Arity::Single, _) => elem_value_at(plan, f.elem, array, row),
        (Arity::Fixed(_), true) => Value::Bytes(array.as_fixed_size_binary().value(row).to_vec()),
        (Arity::Sequence { .. }, true) => {
            Value::Bytes(array.as_binary::<i32>().value(row).to_vec())
        }
        (Arity::Fixed(_), false) => {
            let items = array.as_fixed_size_list().value(row);
            Value::Array(
                (0..items.len())
                    .map(|j| elem_value_at(plan, f.elem, items.as_ref(), j))
                    .collect(),
            )
        }
        (Arity::Sequence { .. }, false) => {
            let items = array.as_list::<i32>().value(row);
            Value::Array(
                (0..items.len())
                    .map(|j| elem_value_at(plan, f.elem, items.as_ref(), j))
                    .collect(),
            )
        }
    }
}

fn elem_value_at(plan: &Plan, elem: ElemType, a: &dyn Array, i: usize) -> Value {
    match elem {
        ElemType::Primitive(p) => match p {
            Primitive::Bool => Value::Bool(a.as_boolean().value(i)),
            Primitive::Byte | Primitive::Char | Primitive::U8 => {
                Value::U8(a.as_primitive::<UInt8Type>().value(i))
            }
            Primitive::I8 => Value::I8(a.as_primitive::<Int8Type>().value(i)),
            Primitive::I16 => Value::I16(a.as_primitive::<Int16Type>().value(i)),
            Primitive::U16 => Value::U16(a.as_primitive::<UInt16Type>().value(i)),
            Primitive::I32 => Value::I32(a.as_primitive::<Int32Type>().value(i)),
            Primitive::U32 => Value::U32(a.as_primitive::<UInt32Type>().value(i)),
            Primitive::I64 => Value::I64(a.as_primitive::<Int64Type>().value(i)),
            Primitive::U64 => Value::U64(a.as_primitive::<UInt64Type>().value(i)),
            Primitive::F32 => Value::F32(a.as_primitive::<Float32Type>().value(i)),
            Primitive::F64 => Value::F64(a.as_primitive::<Float64Type>().value(i)),
        },
        ElemType::String { .. } | ElemType::WString { .. } => {
            Value::String(a.as_string::<i32>().value(i).to_owned())
        }
        ElemType::Struct(k) => struct_value_at(plan, k, a.as_struct(), i),
    }
}

/// Structural equality with floats compared by bits (NaN payloads included).
fn same_value(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::F32(x), Value::F32(y)) => x.to_bits() == y.to_bits(),
        (Value::F64(x), Value::F64(y)) => x.to_bits() == y.to_bits(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_value(p, q))
        }
        (Value::Struct(x), Value::Struct(y)) => {
            x.type_name() == y.type_name()
                && x.len() == y.len()
                && x.fields()
                    .zip(y.fields())
                    .all(|((na, va), (nb, vb))| na == nb && same_value(va, vb))
        }
        _ => a == b,
    }
}

/// Appends every payload (finishing every `every` rows) and checks each row against
/// `Plan::decode`, and the `append_value` path against the direct one.
fn check_against_decode(plan: &Plan, payloads: &[Vec<u8>], every: usize) -> Result<(), String> {
    let mut direct = MessageBatchBuilder::new(plan).map_err(|e| e.to_string())?;
    let mut via_value = MessageBatchBuilder::new(plan).map_err(|e| e.to_string())?;
    let mut batches = Vec::new();
    for p in payloads {
        direct.append(p).map_err(|e| format!("append: {e}"))?;
        let v = plan.decode(p).map_err(|e| format!("decode: {e}"))?;
        via_value
            .append_value(&v)
            .map_err(|e| format!("append_value: {e}"))?;
        if direct.len() == every {
            batches.push((direct.finish(), via_value.finish()));
        }
    }
    batches.push((direct.finish(), via_value.finish()));
    let schema = arrow_schema(plan).map_err(|e| e.to_string())?;
    let mut i = 0;
    for (a, b) in &batches {
        if a.schema().as_ref() != &schema || b.schema().as_ref() != &schema {
            return Err("batch schema differs from arrow_schema".into());
        }
        if a.num_rows() != b.num_rows() {
            return Err(format!(
                "{} rows direct, {} via values",
                a.num_rows(),
                b.num_rows()
            ));
        }
        for row in 0..a.num_rows() {
            let want = plan.decode(&payloads[i]).unwrap();
            for (how, batch) in [("direct", a), ("via values", b)] {
                let got = row_value(plan, batch, row);
                if !same_value(&want, &got) {
                    return Err(format!("row {i} ({how}):\n want {want:?}\n  got {got:?}"));
                }
            }
            i += 1;
        }
    }
    if i != payloads.len() {
        return Err(format!("{i} rows for {} payloads", payloads.len()));
    }
    Ok(())
}

/// Every column of a builder holds exactly `rows` values, and every offset buffer ends at its
/// child's length.
fn assert_consistent(col: &Col, rows: usize) {
    assert_eq!(col.len(), rows, "{}", col.describe());
    match col {
        Col::Str { var, .. } | Col::Bytes { var, .. } => {
            assert_eq!(*var.offsets.last().unwrap() as usize, var.data.len());
        }
        Col::FixedBytes { n, data, .. } => assert_eq!(data.len(), rows * n),
        Col::List { offsets, item, .. } => {
            assert_consistent(item, *offsets.last().unwrap() as usize)
        }
        Col::FixedList { n, item, .. } => assert_consistent(item, rows * n),
        Col::Struct { children, .. } => children.iter().for_each(|c| assert_consistent(c, rows)),
        _ => {}
    }
}

// ---------------------------------------------------------------------------------------------
// Sample messages.

fn contact(finger: u8, k: f64) -> Contact {
    Contact {
        finger,
        in_contact: finger != 2,
        position: Point {
            x: 0.01 * k,
            y: -0.02,
            z: 0.095,
        },
        normal: Vector3 {
            x: -1.0,
            y: 0.0,
            z: 0.0,
        },
        normal_force: 0.05 + 0.001 * k,
    }
}

fn header(ns: i64) -> Header {
    Header {
        stamp: Time::from_nanos(ns),
        frame_id: "hand".into(),
    }
}

fn probe(i: u32, n_contacts: usize) -> TactileProbe {
    TactileProbe {
        header: header(1_700_000_000_000_000_000 + i64::from(i) * 80_000_000),
        trial_id: i / 10,
        probe_index: i % 10,
        contacts: (0..n_contacts)
            .map(|f| contact(f as u8, f64::from(i)))
            .collect(),
    }
}

fn object(label: &str, dims: &[f64]) -> ObjectDescription {
    ObjectDescription {
        label: label.into(),
        dimensions: dims.to_vec(),
        pose: Pose {
            position: Point {
                x: 0.002,
                y: -0.001,
                z: 0.095,
            },
            orientation: Quaternion::default(),
        },
        mesh_uri: if label == "mesh" {
            "package://objects/mug.stl".into()
        } else {
            String::new()
        },
    }
}

fn payloads_of<M: RosMessage>(msgs: &[M]) -> Vec<Vec<u8>> {
    msgs.iter()
        .flat_map(|m| [m.to_cdr(), m.to_cdr_with(Endianness::Big)])
        .collect()
}

/// Every primitive, strings bounded and not, wstring, octet arrays of each kind, fixed arrays,
/// bounded sequences, nested arrays of structs, an empty struct and a zero-length array.
fn all_kinds_schema() -> String {
    [
        "bool a\nbyte b\nchar c\nint8 d\nuint8 e\nint16 f\nuint16 g\nint32 h\nuint32 i\n\
         int64 j\nuint64 k\nfloat32 l\nfloat64 m\nstring n\nwstring o\nstring<=5 p\nint32[] q\n\
         int32[<=3] r\nfloat64[4] s\nstring<=2[<=3] t\nuint8[3] u\nbyte[] v\nchar[<=4] w\n\
         bool[2] x\nInner[] y\nInner[2] z\nEmpty e0\nint8[0] nothing\nwstring<=3[2] ws\n\
         uint8 CONST=7\n",
        "MSG: p/Inner\nstring label\nPt[] points\nfloat32[2] pair\nuint8[] blob\nPt[<=2] few\n",
        "MSG: p/Pt\nfloat64 x\nfloat64 y\n",
        "MSG: p/Empty\n",
    ]
    .join(&format!("{RULE}\n"))
}

fn sv(type_name: &str, fields: Vec<(&str, Value)>) -> Value {
    let (names, values): (Vec<&str>, Vec<Value>) = fields.into_iter().unzip();
    Value::Struct(StructValue::new(type_name, &names, values))
}

fn pt(x: f64, y: f64) -> Value {
    sv("p/msg/Pt", vec![("x", Value::F64(x)), ("y", Value::F64(y))])
}

fn inner(k: usize) -> Value {
    sv(
        "p/msg/Inner",
        vec![
            ("label", Value::String(format!("inner {k} — ü"))),
            (
                "points",
                Value::Array((0..k).map(|j| pt(j as f64, -(k as f64))).collect()),
            ),
            (
                "pair",
                Value::Array(vec![Value::F32(k as f32), Value::F32(f32::INFINITY)]),
            ),
            ("blob", Value::Bytes((0..k as u8).collect())),
            (
                "few",
                Value::Array((0..k.min(2)).map(|j| pt(0.5, j as f64)).collect()),
            ),
        ],
    )
}

fn all_kinds_value(k: usize) -> Value {
    let ki = k as i64;
    sv(
        "p/msg/All",
        vec![
            ("a", Value::Bool(k % 2 == 1)),
            ("b", Value::U8(k as u8)),
            ("c", Value::U8(b'A' + k as u8)),
            ("d", Value::I8(-(k as i8))),
            ("e", Value::U8(255 - k as u8)),
            ("f", Value::I16(-300 * k as i16)),
            ("g", Value::U16(60_000 + k as u16)),
            ("h", Value::I32(i32::MIN + k as i32)),
            ("i", Value::U32(u32::MAX - k as u32)),
            ("j", Value::I64(i64::MIN + ki)),
            ("k", Value::U64(u64::MAX - k as u64)),
            ("l", Value::F32(1.5 * k as f32)),
            ("m", Value::F64(-0.25 * ki as f64)),
            ("n", Value::String("é".repeat(k))),
            ("o", Value::String(format!("w{k} 𝄞"))),
            ("p", Value::String("abcde"[..k.min(5)].to_string())),
            ("q", Value::Array((0..k as i32).map(Value::I32).collect())),
            (
                "r",
                Value::Array((0..k.min(3) as i32).map(Value::I32).collect()),
            ),
            (
                "s",
                Value::Array((0..4).map(|j| Value::F64(j as f64 + ki as f64)).collect()),
            ),
            (
                "t",
                Value::Array(
                    (0..k.min(3))
                        .map(|j| Value::String("xy"[..j.min(2)].to_string()))
                        .collect(),
                ),
            ),
            ("u", Value::Bytes(vec![k as u8, 0, 255])),
            ("v", Value::Bytes(vec![7; k])),
            ("w", Value::Bytes(b"ROS2"[..k.min(4)].to_vec())),
            (
                "x",
                Value::Array(vec![Value::Bool(true), Value::Bool(k == 0)]),
            ),
            ("y", Value::Array((0..k).map(inner).collect())),
            ("z", Value::Array(vec![inner(0), inner(k + 1)])),
            ("e0", sv("p/msg/Empty", vec![])),
            ("nothing", Value::Array(vec![])),
            (
                "ws",
                Value::Array(vec![Value::String("ab".into()), Value::String("𝄞".into())]),
            ),
        ],
    )
}

fn all_kinds_plan() -> Plan {
    Plan::from_schema("p/msg/All", &all_kinds_schema()).unwrap()
}

fn all_kinds_payloads() -> Vec<Vec<u8>> {
    let plan = all_kinds_plan();
    (0..6)
        .flat_map(|k| {
            let v = all_kinds_value(k);
            [
                plan.encode(&v, Endianness::Little).unwrap(),
                plan.encode(&v, Endianness::Big).unwrap(),
            ]
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Tests.

#[test]
fn tactile_probe_schema() {
    let item = |dt| Arc::new(Field::new(LIST_ITEM, dt, false));
    let xyz = || {
        DataType::Struct(Fields::from(
            ["x", "y", "z"]
                .map(|n| Field::new(n, DataType::Float64, false))
                .to_vec(),
        ))
    };
    let contact = DataType::Struct(Fields::from(vec![
        Field::new("finger", DataType::UInt8, false),
        Field::new("in_contact", DataType::Boolean, false),
        Field::new("position", xyz(), false),
        Field::new("normal", xyz(), false),
        Field::new("normal_force", DataType::Float64, false),
    ]));
    let header = DataType::Struct(Fields::from(vec![
        Field::new(
            "stamp",
            DataType::Struct(Fields::from(vec![
                Field::new("sec", DataType::Int32, false),
                Field::new("nanosec", DataType::UInt32, false),
            ])),
            false,
        ),
        Field::new("frame_id", DataType::Utf8, false),
    ]));
    let want = Schema::new(vec![
        Field::new("header", header, false),
        Field::new("trial_id", DataType::UInt32, false),
        Field::new("probe_index", DataType::UInt32, false),
        Field::new("contacts", DataType::List(item(contact)), false),
    ]);
    assert_eq!(arrow_schema(TactileProbe::plan()).unwrap(), want);
    assert_eq!(
        arrow_data_type(TactileProbe::plan()).unwrap(),
        DataType::Struct(want.fields().clone())
    );
}

#[test]
fn all_kinds_schema_types() {
    let schema = arrow_schema(&all_kinds_plan()).unwrap();
    let ty = |name: &str| schema.field_with_name(name).unwrap().data_type().clone();
    let item = |dt| Arc::new(Field::new(LIST_ITEM, dt, false));
    assert_eq!(ty("b"), DataType::UInt8);
    assert_eq!(ty("c"), DataType::UInt8);
    assert_eq!(ty("o"), DataType::Utf8);
    assert_eq!(ty("p"), DataType::Utf8);
    assert_eq!(ty("r"), DataType::List(item(DataType::Int32)));
    assert_eq!(ty("s"), DataType::FixedSizeList(item(DataType::Float64), 4));
    assert_eq!(ty("t"), DataType::List(item(DataType::Utf8)));
    assert_eq!(ty("u"), DataType::FixedSizeBinary(3));
    assert_eq!(ty("v"), DataType::Binary);
    assert_eq!(ty("w"), DataType::Binary);
    assert_eq!(ty("x"), DataType::FixedSizeList(item(DataType::Boolean), 2));
    assert_eq!(ty("e0"), DataType::Struct(Fields::empty()));
    assert_eq!(
        ty("nothing"),
        DataType::FixedSizeList(item(DataType::Int8), 0)
    );
    let DataType::List(y) = ty("y") else { panic!() };
    let DataType::Struct(inner) = y.data_type() else {
        panic!()
    };
    assert_eq!(inner.len(), 5);
    assert_eq!(inner[3].data_type(), &DataType::Binary);
    assert!(matches!(ty("z"), DataType::FixedSizeList(_, 2)));
    assert!(schema.fields().iter().all(|f| !f.is_nullable()));
    assert_eq!(schema.fields().len(), 29, "the constant is no column");
}

#[test]
fn our_five_types_agree_with_plan_decode() {
    let contacts: Vec<Contact> = (0..3).map(|f| contact(f, 2.0)).collect();
    check_against_decode(Contact::plan(), &payloads_of(&contacts), 4).unwrap();

    let probes: Vec<TactileProbe> = (0..20).map(|i| probe(i, (i % 5) as usize)).collect();
    check_against_decode(TactileProbe::plan(), &payloads_of(&probes), 7).unwrap();

    let events: Vec<ControllerEvent> = ["T1", "T12", "", "12"]
        .iter()
        .enumerate()
        .map(|(i, set)| ControllerEvent {
            header: header(i as i64),
            trial_id: 3,
            probe_index: i as u32,
            event: (i % 2) as u8,
            contact_set: (*set).into(),
        })
        .collect();
    check_against_decode(ControllerEvent::plan(), &payloads_of(&events), 3).unwrap();

    let objects = [
        object("cylinder", &[0.03, 0.12]),
        object("", &[]),
        object("mesh", &[]),
        object("prism", &[0.03, 0.04, 0.05, 0.1]),
    ];
    check_against_decode(ObjectDescription::plan(), &payloads_of(&objects), 100).unwrap();

    let trials: Vec<TrialEvent> = objects
        .iter()
        .enumerate()
        .map(|(i, o)| TrialEvent {
            header: header(-(i as i64)),
            trial_id: i as u32,
            event: (i % 2) as u8,
            object: o.clone(),
            mu0: [f64::NAN, f64::INFINITY, 0.3, -0.0][i],
            score: [f64::NAN, 0.0, 0.7, 1.0][i],
            end_reason: ["", "probe_limit", "terminated", "aborted"][i].into(),
        })
        .collect();
    check_against_decode(TrialEvent::plan(), &payloads_of(&trials), 1).unwrap();
}

#[test]
fn every_kind_of_field_agrees_with_plan_decode() {
    let plan = all_kinds_plan();
    let payloads = all_kinds_payloads();
    check_against_decode(&plan, &payloads, 5).unwrap();

    // A few values read straight off the arrays.
    let mut b = MessageBatchBuilder::new(&plan).unwrap();
    b.append(&payloads[6]).unwrap(); // k = 3, little-endian
    let batch = b.finish();
    assert_eq!(batch["o"].as_string::<i32>().value(0), "w3 𝄞");
    assert_eq!(batch["u"].as_fixed_size_binary().value(0), &[3, 0, 255]);
    assert_eq!(batch["w"].as_binary::<i32>().value(0), b"ROS");
    assert_eq!(batch["e0"].len(), 1);
    let y = batch["y"].as_list::<i32>().value(0);
    let points = y.as_struct()["points"].as_list::<i32>();
    assert_eq!(points.value(2).len(), 2);
    assert_eq!(batch["nothing"].as_fixed_size_list().value(0).len(), 0);
}

#[test]
fn big_endian_payloads_give_the_same_batch() {
    let plan = TactileProbe::plan();
    let probes: Vec<TactileProbe> = (0..12).map(|i| probe(i, 3)).collect();
    let mut le = MessageBatchBuilder::new(plan).unwrap();
    let mut be = MessageBatchBuilder::new(plan).unwrap();
    for p in &probes {
        le.append(&p.to_cdr()).unwrap();
        be.append(&p.to_cdr_with(Endianness::Big)).unwrap();
    }
    assert_eq!(le.finish(), be.finish());

    let all = all_kinds_plan();
    let payloads = all_kinds_payloads();
    let mut le = MessageBatchBuilder::new(&all).unwrap();
    let mut be = MessageBatchBuilder::new(&all).unwrap();
    for pair in payloads.chunks(2) {
        le.append(&pair[0]).unwrap();
        be.append(&pair[1]).unwrap();
    }
    assert_eq!(le.finish(), be.finish());
}

/// Every way a payload can fail — each strict prefix of a good one, a bad bool, an exceeded
/// bound, trailing bytes, another encapsulation — leaves every column as long as before, gives
/// `Plan::decode`'s error, and the next batch holds only the good rows.
#[test]
fn a_payload_that_fails_leaves_the_builder_unchanged() {
    let plan = all_kinds_plan();
    let good = all_kinds_payloads();
    let mut reference = MessageBatchBuilder::new(&plan).unwrap();
    let mut b = MessageBatchBuilder::new(&plan).unwrap();
    for p in &good[..4] {
        reference.append(p).unwrap();
        b.append(p).unwrap();
    }
    let victim = &good[9]; // k = 4, big-endian: every kind of field is non-empty
    let mut bad: Vec<Vec<u8>> = (0..victim.len()).map(|n| victim[..n].to_vec()).collect();
    let mut flipped_bool = victim.clone();
    flipped_bool[4] = 2;
    bad.push(flipped_bool);
    let mut trailing = victim.clone();
    trailing.extend_from_slice(&[0; 4]);
    bad.push(trailing);
    let mut xcdr2 = victim.clone();
    xcdr2[1] = 0x07;
    bad.push(xcdr2);
    for (i, p) in bad.iter().enumerate() {
        let e = b.append(p).unwrap_err();
        assert_eq!(
            e,
            ToArrowError::Decode(plan.decode(p).unwrap_err()),
            "bad payload {i}"
        );
        assert_eq!(b.len(), 4);
        assert_consistent(&b.root, 4);
    }
    // A bound exceeded: `string<=5 p` holding 6 bytes, made with a plan without the bound.
    let unbounded = Plan::from_schema(
        "p/msg/All",
        &all_kinds_schema().replace("string<=5 p", "string p"),
    )
    .unwrap();
    let mut over = all_kinds_value(4);
    if let Value::Struct(s) = &mut over {
        let Value::Struct(rebuilt) = sv(
            "p/msg/All",
            s.fields()
                .map(|(n, v)| {
                    let v = if n == "p" {
                        Value::String("abcdef".into())
                    } else {
                        v.clone()
                    };
                    (n, v)
                })
                .collect(),
        ) else {
            unreachable!()
        };
        *s = rebuilt;
    }
    let payload = unbounded.encode(&over, Endianness::Little).unwrap();
    let e = b.append(&payload).unwrap_err();
    assert!(e.to_string().contains("in field `p`"), "{e}");
    assert_consistent(&b.root, 4);

    b.append(&good[4]).unwrap();
    reference.append(&good[4]).unwrap();
    assert_eq!(b.finish(), reference.finish());
}

#[test]
fn append_value_errors_name_the_field_and_leave_the_builder_unchanged() {
    let plan = TactileProbe::plan();
    let mut b = MessageBatchBuilder::new(plan).unwrap();
    b.append(&probe(0, 3).to_cdr()).unwrap();
    let good = plan.decode(&probe(1, 3).to_cdr()).unwrap();
    let json = serde_json::to_string(&good).unwrap();

    // contacts[1].finger as a uint32: the first contact and half the second are appended, then
    // undone.
    let Value::Struct(root) = &good else { panic!() };
    let rebuilt = sv(
        "graspbag_msgs/msg/TactileProbe",
        root.fields()
            .map(|(n, v)| {
                if n != "contacts" {
                    return (n, v.clone());
                }
                let items = v.as_array().unwrap();
                let mut items = items.to_vec();
                let Value::Struct(c) = &items[1] else {
                    panic!()
                };
                items[1] = sv(
                    c.type_name(),
                    c.fields()
                        .map(|(n, v)| {
                            let v = if n == "finger" {
                                Value::U32(1)
                            } else {
                                v.clone()
                            };
                            (n, v)
                        })
                        .collect(),
                );
                (n, Value::Array(items))
            })
            .collect(),
    );
    let e = b.append_value(&rebuilt).unwrap_err();
    assert_eq!(
        e,
        ToArrowError::Value(ValueError::Mismatch {
            path: "contacts[1].finger".into(),
            expected: "uint8".into(),
            got: "uint32".into()
        })
    );
    assert_consistent(&b.root, 1);

    let missing = sv(
        "graspbag_msgs/msg/TactileProbe",
        root.fields()
            .filter(|(n, _)| *n != "probe_index")
            .map(|(n, v)| (n, v.clone()))
            .collect(),
    );
    let e = b.append_value(&missing).unwrap_err();
    assert_eq!(
        e.to_string(),
        "field `probe_index`: expected uint32, got nothing"
    );
    assert_consistent(&b.root, 1);
    assert!(b.append_value(&Value::U8(3)).is_err());
    assert_consistent(&b.root, 1);

    // Fixed array of the wrong length, sequence over its bound.
    let all = all_kinds_plan();
    let mut ab = MessageBatchBuilder::new(&all).unwrap();
    let base = all_kinds_value(2);
    let replace = |field: &str, v: Value| {
        let Value::Struct(s) = &base else { panic!() };
        sv(
            "p/msg/All",
            s.fields()
                .map(|(n, x)| (n, if n == field { v.clone() } else { x.clone() }))
                .collect(),
        )
    };
    let e = ab
        .append_value(&replace("u", Value::Bytes(vec![1, 2])))
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "field `u`: fixed array length must be 3, is 2"
    );
    let e = ab
        .append_value(&replace("r", Value::Array(vec![Value::I32(0); 4])))
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "field `r`: sequence length must be at most 3, is 4"
    );
    let e = ab
        .append_value(&replace(
            "w",
            Value::Array(vec![Value::U8(1), Value::I8(2)]),
        ))
        .unwrap_err();
    assert_eq!(e.to_string(), "field `w[1]`: expected uint8, got int8");
    assert!(ab.is_empty());
    assert_consistent(&ab.root, 0);
    // Octet arrays also take arrays of uint8.
    ab.append_value(&replace("v", Value::Array(vec![Value::U8(9); 2])))
        .unwrap();
    assert_eq!(ab.finish()["v"].as_binary::<i32>().value(0), &[9, 9]);

    b.append_value(&good).unwrap();
    let batch = b.finish();
    assert_eq!(batch.num_rows(), 2);
    assert_eq!(
        serde_json::to_string(&row_value(plan, &batch, 1)).unwrap(),
        json
    );
}

#[test]
fn the_rosbags_fixture_converts_to_batches_equal_to_its_json() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/rosbags");
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("rosbags_session.json")).unwrap())
            .unwrap();
    let topics = expected["topics"].as_object().unwrap();
    let reader = BagReader::open(dir.join("rosbags_session"), ReadOptions::default()).unwrap();

    struct Topic {
        plan: Plan,
        builder: MessageBatchBuilder,
        batches: Vec<RecordBatch>,
    }
    let mut by_topic: std::collections::BTreeMap<String, Topic> = Default::default();
    for event in reader {
        let Event::Message(m) = event.unwrap() else {
            panic!("the fixture is damaged")
        };
        let t = by_topic.entry(m.topic().to_owned()).or_insert_with(|| {
            let plan = Plan::from_schema(m.type_name(), m.schema_text()).unwrap();
            let builder = MessageBatchBuilder::new(&plan).unwrap();
            Topic {
                plan,
                builder,
                batches: Vec::new(),
            }
        });
        t.builder
            .append(&m.data)
            .unwrap_or_else(|e| panic!("{} at {}: {e}", m.topic(), m.offset));
        if t.builder.len() == 16 {
            t.batches.push(t.builder.finish());
        }
    }
    assert_eq!(by_topic.len(), topics.len());
    for (topic, t) in &mut by_topic {
        t.batches.push(t.builder.finish());
        let want = topics[topic]["messages"].as_array().unwrap();
        let rows: Vec<serde_json::Value> = t
            .batches
            .iter()
            .flat_map(|b| (0..b.num_rows()).map(|r| to_json(&row_value(&t.plan, b, r))))
            .collect();
        assert_eq!(rows.len(), want.len(), "{topic}: rows");
        for (i, (w, got)) in want.iter().zip(&rows).enumerate() {
            assert!(
                same(&w["fields"], got),
                "{topic}[{i}]:\n want {}\n  got {got}",
                w["fields"]
            );
        }
    }
    // The unrelated topics take the types the mapping promises.
    let joints = by_topic["/joint_states"].batches[0].schema();
    assert_eq!(
        joints.field_with_name("name").unwrap().data_type(),
        &DataType::List(Arc::new(Field::new(LIST_ITEM, DataType::Utf8, false)))
    );
    assert_eq!(
        joints.field_with_name("effort").unwrap().data_type(),
        &DataType::List(Arc::new(Field::new(LIST_ITEM, DataType::Float64, false)))
    );
    let note = &by_topic["/operator/note"].batches[0];
    assert!(
        note["data"]
            .as_string::<i32>()
            .value(0)
            .contains("Zylinder ø 30 mm")
    );
}

#[test]
fn a_message_without_fields_counts_its_rows() {
    let plan = Plan::from_schema("std_msgs/msg/Empty", "").unwrap();
    let mut b = MessageBatchBuilder::new(&plan).unwrap();
    for _ in 0..3 {
        b.append(&[0, 1, 0, 0, 0]).unwrap();
    }
    assert!(b.append(&[0, 1, 0, 0]).is_err());
    let batch = b.finish();
    assert_eq!((batch.num_rows(), batch.num_columns()), (3, 0));
}

#[test]
fn a_fixed_array_too_long_for_arrow_is_an_error() {
    let plan =
        Plan::from_schema("p/A", "Inner x\n===\nMSG: p/Inner\nint8[3000000000] big").unwrap();
    assert_eq!(
        arrow_schema(&plan).unwrap_err(),
        ToArrowError::FixedArrayTooLong {
            path: "x.big".into(),
            len: 3_000_000_000,
            limit: i32::MAX as usize
        }
    );
}

#[test]
fn offsets_past_i32_are_batch_full() {
    let mut offsets = vec![0];
    let e = push_offset(&mut offsets, i32::MAX as usize + 1, "header.frame_id").unwrap_err();
    assert!(matches!(e, ToArrowError::BatchFull { ref column, .. } if column == "header.frame_id"));
    assert_eq!(offsets, [0]);
    push_offset(&mut offsets, i32::MAX as usize, "x").unwrap();
}

#[test]
fn payload_bytes_and_finish_reset() {
    let mut b = MessageBatchBuilder::new(TactileProbe::plan()).unwrap();
    let p = probe(3, 3).to_cdr();
    b.append(&p).unwrap();
    b.append(&p).unwrap();
    assert_eq!(b.payload_bytes(), 2 * p.len());
    assert_eq!(b.finish().num_rows(), 2);
    assert_eq!((b.len(), b.payload_bytes()), (0, 0));
    assert_eq!(b.finish().num_rows(), 0);
}

const _: fn() = || {
    fn send<T: Send>() {}
    send::<MessageBatchBuilder>();
    send::<ToArrowError>();
};

// ---------------------------------------------------------------------------------------------
// Property tests.

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1.0f64..1.0,
        1 => proptest::num::f64::ANY,
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0]),
    ]
}

fn any_probe() -> impl Strategy<Value = TactileProbe> {
    let xyz = || (any_f64(), any_f64(), any_f64());
    let contact = (any::<u8>(), any::<bool>(), xyz(), xyz(), any_f64()).prop_map(
        |(finger, in_contact, (px, py, pz), (nx, ny, nz), normal_force)| Contact {
            finger,
            in_contact,
            position: Point {
                x: px,
                y: py,
                z: pz,
            },
            normal: Vector3 {
                x: nx,
                y: ny,
                z: nz,
            },
            normal_force,
        },
    );
    (
        any::<i32>(),
        0u32..1_000_000_000,
        "\\PC{0,10}",
        any::<u32>(),
        any::<u32>(),
        prop::collection::vec(contact, 0..12),
    )
        .prop_map(
            |(sec, nanosec, frame_id, trial_id, probe_index, contacts)| TactileProbe {
                header: Header {
                    stamp: Time { sec, nanosec },
                    frame_id,
                },
                trial_id,
                probe_index,
                contacts,
            },
        )
}

proptest! {
    /// Random TactileProbes (NaN and ±inf, multibyte frames, no to many contacts, either byte
    /// order), in batches of random size, give through Arrow the values `Plan::decode` gives.
    #[test]
    fn random_tactile_probes_agree_with_plan_decode(
        probes in prop::collection::vec((any_probe(), any::<bool>()), 1..40),
        every in 1usize..16,
    ) {
        let payloads: Vec<Vec<u8>> = probes
            .iter()
            .map(|(p, big)| p.to_cdr_with(if *big { Endianness::Big } else { Endianness::Little }))
            .collect();
        check_against_decode(TactileProbe::plan(), &payloads, every).map_err(TestCaseError::fail)?;
        // And the typed fast path reads the same probes back from the batch's rows.
        let mut b = MessageBatchBuilder::new(TactileProbe::plan()).unwrap();
        for p in &payloads {
            b.append(p).unwrap();
        }
        let batch = b.finish();
        for (i, (p, _)) in probes.iter().enumerate() {
            let row = row_value(TactileProbe::plan(), &batch, i);
            let bytes = TactileProbe::plan().encode(&row, Endianness::Little).unwrap();
            let back = TypedDecoder::<TactileProbe>::native().decode(&bytes).unwrap();
            prop_assert_eq!(back.to_cdr(), p.to_cdr());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Throughput (run by hand):
// cargo test --release -p schemas --lib -- --ignored --nocapture arrow_throughput

#[test]
#[ignore = "a measurement, not a check: run it with --ignored --nocapture"]
fn arrow_throughput() {
    use std::hint::black_box;
    let plan = TactileProbe::plan();
    let payloads: Vec<Vec<u8>> = (0..200_000).map(|i| probe(i, 3).to_cdr()).collect();
    let bytes: usize = payloads.iter().map(Vec::len).sum();
    const EVERY: usize = 8192;
    let report = |what: &str, secs: f64| {
        println!(
            "{what:<42} {:>8.2} M msg/s {:>8.1} MB/s  ({} msgs of {} B, {:.3} s)",
            payloads.len() as f64 / secs / 1e6,
            bytes as f64 / secs / 1e6,
            payloads.len(),
            payloads[0].len(),
            secs
        )
    };
    for round in 0..3 {
        println!("-- round {round}");
        let t = Instant::now();
        for p in &payloads {
            black_box(plan.decode(black_box(p)).unwrap());
        }
        report("Plan::decode (Values only)", t.elapsed().as_secs_f64());

        let typed = TypedDecoder::<TactileProbe>::native();
        let t = Instant::now();
        for p in &payloads {
            black_box(typed.decode(black_box(p)).unwrap());
        }
        report(
            "TypedDecoder fast path (Rust structs)",
            t.elapsed().as_secs_f64(),
        );

        let mut b = MessageBatchBuilder::new(plan).unwrap();
        let t = Instant::now();
        let mut rows = 0;
        for p in &payloads {
            b.append(black_box(p)).unwrap();
            if b.len() == EVERY {
                rows += black_box(b.finish()).num_rows();
            }
        }
        rows += b.finish().num_rows();
        report(
            "MessageBatchBuilder::append (CDR → Arrow)",
            t.elapsed().as_secs_f64(),
        );
        assert_eq!(rows, payloads.len());

        let mut b = MessageBatchBuilder::new(plan).unwrap();
        let t = Instant::now();
        for p in &payloads {
            b.append_value(&plan.decode(black_box(p)).unwrap()).unwrap();
            if b.len() == EVERY {
                black_box(b.finish());
            }
        }
        black_box(b.finish());
        report(
            "Plan::decode + append_value (via Value)",
            t.elapsed().as_secs_f64(),
        );
    }
}

/// Random schemas (every primitive, bounded strings, wstring, nested types, fixed arrays,
/// bounded and unbounded sequences, nested up to 3 deep) with random values in either byte
/// order: through Arrow, the values `Plan::decode` gives.
mod random_schemas {
    use super::*;
    use crate::test_support::{random_schema, struct_value};

    fn plan_and_payloads() -> impl Strategy<Value = (String, Plan, Vec<Vec<u8>>)> {
        random_schema().prop_flat_map(|(text, plan)| {
            let values =
                prop::collection::vec((struct_value(&plan, plan.root), any::<bool>()), 1..8);
            (Just(text), Just(plan), values).prop_map(|(text, plan, values)| {
                let payloads = values
                    .iter()
                    .map(|(v, big)| {
                        let e = if *big {
                            Endianness::Big
                        } else {
                            Endianness::Little
                        };
                        plan.encode(v, e).unwrap()
                    })
                    .collect();
                (text, plan, payloads)
            })
        })
    }

    proptest! {
        #[test]
        fn random_schemas_agree_with_plan_decode(
            (text, plan, payloads) in plan_and_payloads(),
            every in 1usize..5,
        ) {
            check_against_decode(&plan, &payloads, every)
                .map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
            // A failed payload (a strict prefix) in the middle changes nothing.
            let mut b = MessageBatchBuilder::new(&plan).unwrap();
            let mut reference = MessageBatchBuilder::new(&plan).unwrap();
            for p in &payloads {
                b.append(p).unwrap();
                reference.append(p).unwrap();
                let cut = &p[..p.len() / 2];
                prop_assert!(b.append(cut).is_err());
                assert_consistent(&b.root, reference.len());
            }
            let (got, want) = (b.finish(), reference.finish());
            for row in 0..want.num_rows() {
                prop_assert!(same_value(&row_value(&plan, &got, row), &row_value(&plan, &want, row)));
            }
        }
    }
}
