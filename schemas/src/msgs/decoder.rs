//! Decoding a recording's payloads into our types: the [`RosMessage`] trait (each type's
//! hand-written codec) and the [`TypedDecoder`], planned once per channel from the schema text
//! found in the file.

use std::marker::PhantomData;

use super::definitions::{our_plan, schema_text};
use super::fields::mismatch;
use crate::cdr::{CdrReader, CdrWriter, DecodeError, Endianness};
use crate::dynamic::{StructValue, Value};
use crate::ros2msg::{Arity, ElemType, Plan, SchemaError, msg_type_name};

/// A ROS 2 message type with a hand-written CDR codec.
///
/// Implemented by this module's types. A type defined elsewhere can implement it too, but must
/// then override [`schema_text`](Self::schema_text) and [`plan`](Self::plan), whose defaults
/// know only the definitions of this module.
pub trait RosMessage: Sized + Clone + Send + Sync + 'static {
    /// Full type name, `pkg/msg/Type` (what MCAP channels and rosbag2 metadata carry).
    const TYPE_NAME: &'static str;
    /// The type's own `.msg` text.
    const MSG_TEXT: &'static str;

    /// Writes the fields at the writer's position.
    fn write_fields(&self, w: &mut CdrWriter);

    /// Reads the fields at the reader's position (the fast path: our layout assumed).
    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError>;

    /// Takes the fields from a dynamic value by name, ignoring others.
    fn from_struct(v: &StructValue) -> Result<Self, DecodeError>;

    /// A little-endian CDR payload, encapsulation header included.
    fn to_cdr(&self) -> Vec<u8> {
        self.to_cdr_with(Endianness::Little)
    }

    /// A CDR payload in the given byte order, encapsulation header included.
    fn to_cdr_with(&self, endianness: Endianness) -> Vec<u8> {
        let mut w = CdrWriter::new(endianness);
        self.write_fields(&mut w);
        w.finish()
    }

    /// Decodes a payload laid out by our own schema (either byte order). For a recording, whose
    /// schema may differ, use a [`TypedDecoder`].
    fn from_cdr(payload: &[u8]) -> Result<Self, DecodeError> {
        let mut r = CdrReader::new(payload)?;
        let m = Self::read_fields(&mut r)?;
        r.finish()?;
        Ok(m)
    }

    /// The schema text rosbag2 would write for this type (see [`schema_text`]).
    fn schema_text() -> String {
        schema_text(Self::TYPE_NAME).expect("our definitions are complete")
    }

    /// The decoding plan of our own schema.
    fn plan() -> &'static Plan {
        our_plan(Self::TYPE_NAME)
    }

    /// Whether a recording's type name `name` (an MCAP Schema record's name) names this type:
    /// `pkg/msg/Type` or `pkg/Type`, by the one rule of [`msg_type_name`].
    ///
    /// ```
    /// use schemas::msgs::{RosMessage, TrialEvent};
    /// assert!(TrialEvent::is_type_name("graspbag_msgs/TrialEvent"));
    /// assert!(TrialEvent::is_type_name("graspbag_msgs/msg/TrialEvent"));
    /// assert!(!TrialEvent::is_type_name("graspbag_msgs/srv/TrialEvent"));
    /// ```
    fn is_type_name(name: &str) -> bool {
        msg_type_name(name).is_some_and(|full| full == Self::TYPE_NAME)
    }
}

/// Decodes the payloads of one channel into `M`, planned once from the channel's schema.
#[derive(Debug, Clone)]
pub struct TypedDecoder<M> {
    /// `None`: the schema is laid out as ours, the fast path applies.
    plan: Option<Plan>,
    extra_fields: Vec<String>,
    _message: PhantomData<fn() -> M>,
}

impl<M: RosMessage> TypedDecoder<M> {
    /// A decoder for payloads written with our own schema.
    pub fn native() -> Self {
        TypedDecoder {
            plan: None,
            extra_fields: Vec::new(),
            _message: PhantomData,
        }
    }

    /// Plans decoding from a recording's `ros2msg` schema text whose top-level type is
    /// `M::TYPE_NAME`. Errors when the text does not parse, or when a field `M` needs is missing
    /// or has another type.
    pub fn for_schema(schema_text: &str) -> Result<Self, SchemaError> {
        Self::for_named_schema(M::TYPE_NAME, schema_text)
    }

    /// As [`for_schema`](Self::for_schema), for a schema whose top-level type has another name
    /// (`type_name` is the MCAP Schema record's name; bare type names in the text resolve in
    /// its package).
    pub fn for_named_schema(type_name: &str, schema_text: &str) -> Result<Self, SchemaError> {
        Self::from_plan(Plan::from_schema(type_name, schema_text)?)
    }

    /// Plans decoding from an already parsed schema.
    pub fn from_plan(plan: Plan) -> Result<Self, SchemaError> {
        let ours = M::plan();
        if plan.same_layout(ours) {
            return Ok(Self::native());
        }
        let mut extra_fields = Vec::new();
        check_compatible(ours, ours.root, &plan, plan.root, &mut extra_fields)?;
        Ok(TypedDecoder {
            plan: Some(plan),
            extra_fields,
            _message: PhantomData,
        })
    }

    /// Whether the recording's schema has fields that `M` lacks (they are decoded and dropped).
    pub fn has_extra_fields(&self) -> bool {
        !self.extra_fields.is_empty()
    }

    /// The fields that `M` lacks, as `pkg/msg/Type.field`.
    pub fn extra_fields(&self) -> &[String] {
        &self.extra_fields
    }

    /// Whether payloads take the hand-written path (the schema is laid out as ours).
    pub fn is_fast_path(&self) -> bool {
        self.plan.is_none()
    }

    /// Decodes one payload (encapsulation header included).
    pub fn decode(&self, payload: &[u8]) -> Result<M, DecodeError> {
        match &self.plan {
            None => M::from_cdr(payload),
            Some(plan) => match plan.decode(payload)? {
                Value::Struct(s) => M::from_struct(&s),
                other => Err(mismatch(M::TYPE_NAME, "", "a message", &other)),
            },
        }
    }
}

fn compatible_elem(ours: ElemType, theirs: ElemType) -> bool {
    match (ours, theirs) {
        (ElemType::Primitive(a), ElemType::Primitive(b)) => {
            a == b || (a.is_octet() && b.is_octet())
        }
        (ElemType::String { .. }, ElemType::String { .. }) => true,
        (ElemType::WString { .. }, ElemType::WString { .. }) => true,
        (ElemType::Struct(_), ElemType::Struct(_)) => true,
        _ => false,
    }
}

/// Checks that every field of our type `oi` is in their type `ti` with a type our conversion
/// accepts, recursively; collects their fields that we lack.
fn check_compatible(
    ours: &Plan,
    oi: usize,
    theirs: &Plan,
    ti: usize,
    extra: &mut Vec<String>,
) -> Result<(), SchemaError> {
    let (os, ts) = (ours.struct_at(oi), theirs.struct_at(ti));
    for of in &os.fields {
        let Some(tf) = ts.fields.iter().find(|f| f.name == of.name) else {
            return Err(SchemaError::MissingField {
                type_name: ts.name.to_string(),
                field: of.name.to_string(),
                expected: ours.describe(of),
            });
        };
        let arity_ok = match (of.arity, tf.arity) {
            (Arity::Single, Arity::Single) => true,
            (Arity::Sequence { .. }, Arity::Sequence { .. } | Arity::Fixed(_)) => true,
            (Arity::Fixed(n), Arity::Fixed(m)) => n == m,
            _ => false,
        };
        if !arity_ok || !compatible_elem(of.elem, tf.elem) {
            return Err(SchemaError::FieldType {
                type_name: ts.name.to_string(),
                field: of.name.to_string(),
                expected: ours.describe(of),
                got: theirs.describe(tf),
            });
        }
        if let (ElemType::Struct(a), ElemType::Struct(b)) = (of.elem, tf.elem) {
            check_compatible(ours, a, theirs, b, extra)?;
        }
    }
    for tf in &ts.fields {
        if !os.fields.iter().any(|f| f.name == tf.name) {
            let name = format!("{}.{}", ts.name, tf.name);
            if !extra.contains(&name) {
                extra.push(name);
            }
        }
    }
    Ok(())
}
