//! Random `ros2msg` schemas and random values of them, for the property tests of
//! [`Plan::decode`](crate::ros2msg::Plan::decode) / [`Plan::encode`](crate::ros2msg::Plan::encode)
//! and of [`crate::arrow`].
//!
//! Every primitive, bounded and unbounded strings, wstring, nested types (up to 3 deep), fixed
//! arrays and bounded and unbounded sequences.

use proptest::prelude::*;

use crate::dynamic::{StructValue, Value};
use crate::msgs::RULE;
use crate::ros2msg::{Arity, ElemType, Plan, PlanField, Primitive};

#[derive(Debug, Clone)]
enum GenElem {
    Prim(&'static str),
    Str(Option<usize>),
    WStr,
    Nested(Vec<(GenElem, Arity)>),
}

const PRIMS: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64",
];

// No `T[0]` here: a type whose only fields are zero-length arrays takes no bytes, and
// `Plan::decode` refuses an array of it (every element is taken to need a byte); rosidl does
// not accept zero-length arrays. The arrow tests' `all_kinds_schema` has one beside other fields.
fn gen_arity() -> impl Strategy<Value = Arity> {
    prop_oneof![
        3 => Just(Arity::Single),
        1 => (1usize..4).prop_map(Arity::Fixed),
        1 => Just(Arity::Sequence { bound: None }),
        1 => (0usize..4).prop_map(|b| Arity::Sequence { bound: Some(b) }),
    ]
}

fn gen_field() -> impl Strategy<Value = (GenElem, Arity)> {
    let leaf = prop_oneof![
        4 => prop::sample::select(PRIMS).prop_map(GenElem::Prim),
        1 => prop::option::of(1usize..6).prop_map(GenElem::Str),
        1 => Just(GenElem::WStr),
    ];
    let elem = leaf.prop_recursive(3, 12, 4, |inner| {
        prop::collection::vec((inner, gen_arity()), 0..4).prop_map(GenElem::Nested)
    });
    (elem, gen_arity())
}

/// Renders fields as .msg lines; nested types become sections `p/T<n>`.
fn render(fields: &[(GenElem, Arity)], sections: &mut Vec<String>) -> String {
    let mut out = String::new();
    for (i, (elem, arity)) in fields.iter().enumerate() {
        let base = match elem {
            GenElem::Prim(p) => (*p).to_string(),
            GenElem::Str(None) => "string".into(),
            GenElem::Str(Some(n)) => format!("string<={n}"),
            GenElem::WStr => "wstring".into(),
            GenElem::Nested(inner) => {
                let slot = sections.len();
                sections.push(String::new());
                let body = render(inner, sections);
                sections[slot] = format!("MSG: p/T{slot}\n{body}");
                format!("T{slot}")
            }
        };
        let suffix = match arity {
            Arity::Single => String::new(),
            Arity::Fixed(n) => format!("[{n}]"),
            Arity::Sequence { bound: None } => "[]".into(),
            Arity::Sequence { bound: Some(n) } => format!("[<={n}]"),
        };
        out.push_str(&format!("{base}{suffix} f{i}\n"));
    }
    out
}

fn schema_text(fields: &[(GenElem, Arity)]) -> String {
    let mut sections = Vec::new();
    let mut text = render(fields, &mut sections);
    for s in sections {
        text.push_str(RULE);
        text.push('\n');
        text.push_str(&s);
    }
    text
}

/// A random schema text of a type `p/msg/Root` (up to 6 fields) and its plan.
pub(crate) fn random_schema() -> impl Strategy<Value = (String, Plan)> {
    prop::collection::vec(gen_field(), 0..6).prop_map(|fields| {
        let text = schema_text(&fields);
        let plan = Plan::from_schema("p/msg/Root", &text).unwrap();
        (text, plan)
    })
}

fn elem_value(plan: &Plan, elem: ElemType) -> BoxedStrategy<Value> {
    match elem {
        ElemType::Primitive(p) => match p {
            Primitive::Bool => any::<bool>().prop_map(Value::Bool).boxed(),
            Primitive::Byte | Primitive::Char | Primitive::U8 => {
                any::<u8>().prop_map(Value::U8).boxed()
            }
            Primitive::I8 => any::<i8>().prop_map(Value::I8).boxed(),
            Primitive::I16 => any::<i16>().prop_map(Value::I16).boxed(),
            Primitive::U16 => any::<u16>().prop_map(Value::U16).boxed(),
            Primitive::I32 => any::<i32>().prop_map(Value::I32).boxed(),
            Primitive::U32 => any::<u32>().prop_map(Value::U32).boxed(),
            Primitive::I64 => any::<i64>().prop_map(Value::I64).boxed(),
            Primitive::U64 => any::<u64>().prop_map(Value::U64).boxed(),
            Primitive::F32 => proptest::num::f32::ANY.prop_map(Value::F32).boxed(),
            Primitive::F64 => proptest::num::f64::ANY.prop_map(Value::F64).boxed(),
        },
        ElemType::String { bound: Some(n) } => {
            proptest::string::string_regex(&format!("[a-z]{{0,{n}}}"))
                .unwrap()
                .prop_map(Value::String)
                .boxed()
        }
        ElemType::String { bound: None } | ElemType::WString { bound: None } => {
            "\\PC{0,12}".prop_map(Value::String).boxed()
        }
        ElemType::WString { bound: Some(_) } => unreachable!("not generated"),
        ElemType::Struct(i) => struct_value(plan, i),
    }
}

fn field_value(plan: &Plan, f: &PlanField) -> BoxedStrategy<Value> {
    let octets = matches!(f.elem, ElemType::Primitive(p) if p.is_octet());
    let range = match f.arity {
        Arity::Single => return elem_value(plan, f.elem),
        Arity::Fixed(n) => n..n + 1,
        Arity::Sequence { bound } => 0..bound.unwrap_or(6) + 1,
    };
    if octets {
        prop::collection::vec(any::<u8>(), range)
            .prop_map(Value::Bytes)
            .boxed()
    } else {
        prop::collection::vec(elem_value(plan, f.elem), range)
            .prop_map(Value::Array)
            .boxed()
    }
}

/// Random values of the plan's type at `index` (its root: `plan.root`), within every bound.
pub(crate) fn struct_value(plan: &Plan, index: usize) -> BoxedStrategy<Value> {
    let s = plan.struct_at(index);
    let name = s.name.to_string();
    let names: Vec<String> = s.fields.iter().map(|f| f.name.to_string()).collect();
    let fields: Vec<BoxedStrategy<Value>> = s.fields.iter().map(|f| field_value(plan, f)).collect();
    fields
        .prop_map(move |values| {
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            Value::Struct(StructValue::new(&name, &names, values))
        })
        .boxed()
}
