//! RIHS01 type hashes (ROS REP 2011): the `type_description_hash` rosbag2 records per topic.
//!
//! The hash is the SHA-256 of a JSON text of the type's description: the type's name and its
//! fields (name; type id, capacity, string capacity, nested type name), then every type it
//! refers to, once each, sorted by name. Constants and default values are left out. The JSON is
//! written as Python's `json.dumps` writes it (`", "` and `": "` separators, non-ASCII escaped),
//! which is how ROS 2's `rosidl_generator_type_description` and Python `rosbags` compute it; the
//! test checks our hashes against the ones rosbags wrote into `fixtures/rosbags`.
//!
//! A type with a `char` field gets no hash ([`Plan::rihs01`] returns `None`): ROS 2 maps `.msg`
//! `char` to `uint8` before hashing, while rosbags hashes it as `char`, so no one hash is true
//! for both readers, and a wrong hash makes rosbags refuse the bag (an empty one it accepts).
//! Nor does a type outside the `msg` namespace (`pkg/srv/…`, `pkg/action/…`): a plan names
//! every type `pkg/msg/Type`, and the hash covers the names.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use crate::ros2msg::{Arity, ElemType, Plan, PlanStruct, Primitive};

/// REP 2011's `FieldType` ids of the element types.
fn base_type_id(elem: ElemType) -> Option<u8> {
    Some(match elem {
        ElemType::Struct(_) => 1,
        ElemType::Primitive(p) => match p {
            Primitive::I8 => 2,
            Primitive::U8 => 3,
            Primitive::I16 => 4,
            Primitive::U16 => 5,
            Primitive::I32 => 6,
            Primitive::U32 => 7,
            Primitive::I64 => 8,
            Primitive::U64 => 9,
            Primitive::F32 => 10,
            Primitive::F64 => 11,
            Primitive::Bool => 15,
            Primitive::Byte => 16,
            Primitive::Char => return None,
        },
        ElemType::String { bound: None } => 17,
        ElemType::WString { bound: None } => 18,
        ElemType::String { bound: Some(_) } => 21,
        ElemType::WString { bound: Some(_) } => 22,
    })
}

/// `s` as a JSON string, the way Python's `json.dumps` (with `ensure_ascii`) writes it.
fn push_json_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            ' '..='~' => out.push(c),
            _ => {
                let mut units = [0u16; 2];
                for u in c.encode_utf16(&mut units) {
                    let _ = write!(out, "\\u{u:04x}");
                }
            }
        }
    }
    out.push('"');
}

/// The JSON object of one type's description; `None` when a field's type has no id here.
fn push_struct(out: &mut String, plan: &Plan, s: &PlanStruct) -> Option<()> {
    out.push_str("{\"type_name\": ");
    push_json_str(out, &s.name);
    out.push_str(", \"fields\": [");
    if s.fields.is_empty() {
        // What CDR carries for a type without fields, and what ROS 2 hashes for it.
        out.push_str(
            "{\"name\": \"structure_needs_at_least_one_member\", \"type\": {\"type_id\": 3, \
             \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}",
        );
    }
    for (i, f) in s.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let (offset, capacity) = match f.arity {
            Arity::Single => (0, 0),
            Arity::Fixed(n) => (48, n),
            Arity::Sequence { bound: Some(n) } => (96, n),
            Arity::Sequence { bound: None } => (144, 0),
        };
        let string_capacity = match f.elem {
            ElemType::String { bound: Some(n) } | ElemType::WString { bound: Some(n) } => n,
            _ => 0,
        };
        let nested = match f.elem {
            ElemType::Struct(k) => &*plan.struct_at(k).name,
            _ => "",
        };
        out.push_str("{\"name\": ");
        push_json_str(out, &f.name);
        let _ = write!(
            out,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \"string_capacity\": \
             {string_capacity}, \"nested_type_name\": ",
            offset + base_type_id(f.elem)?
        );
        push_json_str(out, nested);
        out.push_str("}}");
    }
    out.push_str("]}");
    Some(())
}

impl Plan {
    /// The RIHS01 hash of the top-level type, `RIHS01_<64 hex digits>` (module docs); `None`
    /// for a type that has, or refers to one that has, a `char` field, and for a type outside
    /// the `msg` namespace.
    pub fn rihs01(&self) -> Option<String> {
        if !self.in_msg_namespace {
            return None;
        }
        // The types the root refers to, directly or not, by name (each once, sorted).
        let mut referenced: BTreeMap<&str, &PlanStruct> = BTreeMap::new();
        let mut stack = vec![self.root()];
        while let Some(s) = stack.pop() {
            for f in &s.fields {
                if let ElemType::Struct(k) = f.elem {
                    let nested = self.struct_at(k);
                    if referenced.insert(&nested.name, nested).is_none() {
                        stack.push(nested);
                    }
                }
            }
        }
        referenced.remove(&*self.root().name);

        let mut json = String::from("{\"type_description\": ");
        push_struct(&mut json, self, self.root())?;
        json.push_str(", \"referenced_type_descriptions\": [");
        for (i, s) in referenced.values().enumerate() {
            if i > 0 {
                json.push_str(", ");
            }
            push_struct(&mut json, self, s)?;
        }
        json.push_str("]}");

        let digest = Sha256::digest(json.as_bytes());
        let mut hash = String::with_capacity(7 + 64);
        hash.push_str("RIHS01_");
        for b in digest {
            let _ = write!(hash, "{b:02x}");
        }
        Some(hash)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{ControllerEvent, RosMessage, TactileProbe, TrialEvent};

    /// A type with every kind of field the hash distinguishes (expected hashes computed by
    /// rosbags 0.11.9's `Typestore.hash_rihs01` from the same definitions).
    const EVERY: &str = "bool b\nbyte o\nint8 i8\nuint8 u8\nint16 i16\nuint16 u16\nint32 i32\n\
        uint32 u32\nint64 i64\nuint64 u64\nfloat32 f32\nfloat64 f64\nstring s\nstring<=5 bs\n\
        float64[3] arr\nint32[] seq\nuint16[<=4] bseq\nstring<=7[2] bsarr\ntest_msgs/Empty e\n\
        test_msgs/Empty[] es\n";

    fn hash(type_name: &str, text: &str) -> Option<String> {
        Plan::from_schema(type_name, text).unwrap().rihs01()
    }

    #[test]
    fn every_field_kind_hashes_as_rosbags_does() {
        let separator = "=".repeat(80);
        let text = format!("{EVERY}\n{separator}\nMSG: test_msgs/Empty\n");
        assert_eq!(
            hash("test_msgs/msg/Every", &text).unwrap(),
            "RIHS01_5c03b2d19f5f18280c7cf88c0ad754cdc47d8706980e0621982d53fd24381cc5"
        );
        assert_eq!(
            hash("test_msgs/msg/Empty", "").unwrap(),
            "RIHS01_6587ceacfdb97a895b60774d021011c64f8c7299f53322404af4036dec6142dc"
        );
    }

    /// The hashes rosbags wrote into fixtures/rosbags' metadata.yaml for our types, from our
    /// own schema texts (with comments and constants, which the hash leaves out).
    #[test]
    fn our_types_hash_as_in_the_rosbags_fixture() {
        for (type_name, text, expected) in [
            (
                TactileProbe::TYPE_NAME,
                TactileProbe::schema_text(),
                "RIHS01_3a37dc99518775440590602f44f50bd8a5c28eacd275475195bfc8b2525fa149",
            ),
            (
                ControllerEvent::TYPE_NAME,
                ControllerEvent::schema_text(),
                "RIHS01_27a6c94a801e616911c60ed74cb6479dd56e70a33d12b0a029914458b5a0fd38",
            ),
            (
                TrialEvent::TYPE_NAME,
                TrialEvent::schema_text(),
                "RIHS01_33c8fd10565a67c3c2f777d3ad210e6cc680a6e98705e96420179a1f2d80d23f",
            ),
        ] {
            assert_eq!(hash(type_name, &text).unwrap(), expected, "{type_name}");
        }
    }

    /// ROS 2 and rosbags disagree on `char`: no hash rather than a wrong one.
    #[test]
    fn a_char_field_anywhere_gives_no_hash() {
        assert_eq!(hash("a/msg/C", "char c\n"), None);
        let separator = "=".repeat(80);
        let nested = format!("a/Inner[2] inner\n\n{separator}\nMSG: a/Inner\nchar c\n");
        assert_eq!(hash("a/msg/Outer", &nested), None);
    }

    #[test]
    fn a_type_outside_the_msg_namespace_gives_no_hash() {
        assert_eq!(hash("a/srv/Get_Request", "uint8 x\n"), None);
        assert_eq!(hash("a/action/Go_Goal", "uint8 x\n"), None);
        assert!(hash("a/msg/Get", "uint8 x\n").is_some());
        assert_eq!(hash("a/Get", "uint8 x\n"), hash("a/msg/Get", "uint8 x\n"));
    }

    #[test]
    fn names_are_written_as_python_json_writes_them() {
        let mut out = String::new();
        push_json_str(&mut out, "a\"b\\c\nü😀");
        assert_eq!(out, r#""a\"b\\c\n\u00fc\ud83d\ude00""#);
    }
}
