//! The `ros2msg` schema encoding: parsing a complete message definition into a decoding plan.
//!
//! A schema text, as rosbag2 stores it in an MCAP Schema record, is the top-level type's `.msg`
//! text followed by one section per dependency, each introduced by a line of `=` and a line
//! `MSG: pkg/Type`. [`Plan::from_schema`] parses it once per schema into a [`Plan`], a resolved
//! field tree; [`Plan::decode`] (in [`crate::dynamic`]) then applies it to each payload.
//!
//! Every variant found in the wild is read: blank lines between sections or none, comments and
//! default values present or stripped, dependencies in any order, `pkg/msg/Type` or `pkg/Type`
//! in references and section headers, types named bare inside their own package, the builtin
//! types (`bool byte char int8 … uint64 float32 float64 string wstring`), bounded strings
//! `string<=N`, bounded sequences `T[<=N]`, fixed arrays `T[N]` and constants (`uint8 X=0`),
//! which occupy no bytes. `builtin_interfaces/Time` and `Duration` are supplied when a schema
//! uses them without a section of their own (a few writers leave them out). A bare name that is
//! not in the referencing type's package resolves to the one section of that name, if exactly
//! one exists (ROS 1 habit: `Header`). ROS 1's `time` and `duration` are not read.
//!
//! Why not a crate: the `mcap` crate handles the container only, and `ros2_message` (0.0.5)
//! decodes little-endian CDR only, without the bounds checks before allocation and the byte
//! offsets in errors that docs/design.md asks for; the parser below is a few hundred lines.

use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

use thiserror::Error;

use crate::dynamic::StructMeta;

/// Deepest nesting of message types that a plan accepts (ROS 2 types nest a handful deep).
pub const MAX_DEPTH: usize = 64;

/// Why a schema text could not be turned into a [`Plan`].
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum SchemaError {
    /// A line that is not a field, a constant, a comment or a section header.
    #[error("schema of {root}: line {line} (in {type_name}): {reason}: `{text}`")]
    Syntax {
        /// The schema's top-level type.
        root: String,
        /// The type whose section holds the line.
        type_name: String,
        /// 1-based line number within the whole schema text.
        line: usize,
        /// The line.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A field refers to a type that the schema does not define.
    #[error(
        "schema of {root}: line {line}: {type_name} uses type {referenced}, which the schema does not define"
    )]
    UnknownType {
        /// The schema's top-level type.
        root: String,
        /// 1-based line number of the field within the whole schema text.
        line: usize,
        /// The type with the field.
        type_name: String,
        /// The type it refers to, as written.
        referenced: String,
    },
    /// A type that contains itself.
    #[error("schema of {root}: type {type_name} contains itself")]
    Recursive {
        /// The schema's top-level type.
        root: String,
        /// The type.
        type_name: String,
    },
    /// Types nested deeper than [`MAX_DEPTH`].
    #[error("schema of {root}: types nest deeper than {limit} levels at {type_name}")]
    TooDeep {
        /// The schema's top-level type.
        root: String,
        /// The type at the limit.
        type_name: String,
        /// [`MAX_DEPTH`].
        limit: usize,
    },
    /// The schema is not in the `ros2msg` encoding (e.g. an `IDL:` section).
    #[error("schema of {root}: line {line}: {found} sections are not ros2msg")]
    NotRos2Msg {
        /// The schema's top-level type.
        root: String,
        /// 1-based line number.
        line: usize,
        /// The section kind found (`"IDL:"`).
        found: String,
    },
    /// The text is a service's or an action's definition (`---` between its parts), not a
    /// message's: rosbag2 records a service's event topic (`pkg/srv/Name_Event`) with the
    /// `.srv` text as its schema.
    #[error(
        "schema of {root}: line {line}: `---` divides a service's or an action's parts: a .srv \
         or .action definition, not a message's"
    )]
    ServiceOrAction {
        /// The schema's top-level type.
        root: String,
        /// 1-based line number of the first `---`.
        line: usize,
    },
    /// A type name that is not `pkg/Type` or `pkg/msg/Type`.
    #[error("`{name}` is not a message type name (pkg/msg/Type)")]
    BadTypeName {
        /// The name.
        name: String,
    },
    /// A recorded type lacks a field that a Rust message type needs.
    #[error("{type_name}: field `{field}` ({expected}) is missing")]
    MissingField {
        /// The recorded type.
        type_name: String,
        /// The field's name.
        field: String,
        /// The type the Rust message needs.
        expected: String,
    },
    /// A recorded type has a field that a Rust message type needs, with another type.
    #[error("{type_name}: field `{field}` should be {expected}, is {got}")]
    FieldType {
        /// The recorded type.
        type_name: String,
        /// The field's name.
        field: String,
        /// The type the Rust message needs.
        expected: String,
        /// The type the schema gives it.
        got: String,
    },
}

/// A ROS 2 primitive type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    /// `bool`: one byte, 0 or 1.
    Bool,
    /// `byte` (an octet).
    Byte,
    /// `char` (in ROS 2, an unsigned 8-bit integer).
    Char,
    /// `int8`.
    I8,
    /// `uint8`.
    U8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
}

impl Primitive {
    /// Parses a `.msg` primitive type name.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Primitive::Bool,
            "byte" => Primitive::Byte,
            "char" => Primitive::Char,
            "int8" => Primitive::I8,
            "uint8" => Primitive::U8,
            "int16" => Primitive::I16,
            "uint16" => Primitive::U16,
            "int32" => Primitive::I32,
            "uint32" => Primitive::U32,
            "int64" => Primitive::I64,
            "uint64" => Primitive::U64,
            "float32" => Primitive::F32,
            "float64" => Primitive::F64,
            _ => return None,
        })
    }

    /// The `.msg` name.
    pub fn name(self) -> &'static str {
        match self {
            Primitive::Bool => "bool",
            Primitive::Byte => "byte",
            Primitive::Char => "char",
            Primitive::I8 => "int8",
            Primitive::U8 => "uint8",
            Primitive::I16 => "int16",
            Primitive::U16 => "uint16",
            Primitive::I32 => "int32",
            Primitive::U32 => "uint32",
            Primitive::I64 => "int64",
            Primitive::U64 => "uint64",
            Primitive::F32 => "float32",
            Primitive::F64 => "float64",
        }
    }

    /// Size in bytes, which is also its CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Primitive::Bool | Primitive::Byte | Primitive::Char | Primitive::I8 | Primitive::U8 => {
                1
            }
            Primitive::I16 | Primitive::U16 => 2,
            Primitive::I32 | Primitive::U32 | Primitive::F32 => 4,
            Primitive::I64 | Primitive::U64 | Primitive::F64 => 8,
        }
    }

    /// Whether arrays of it decode to [`crate::dynamic::Value::Bytes`].
    pub fn is_octet(self) -> bool {
        matches!(self, Primitive::Byte | Primitive::Char | Primitive::U8)
    }
}

/// How many values a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arity {
    /// One value: `T name`.
    Single,
    /// Exactly N values, no length on the wire: `T[N] name`.
    Fixed(usize),
    /// A uint32 count, then the values: `T[] name`, or `T[<=N] name` with a bound.
    Sequence {
        /// The bound of `T[<=N]`.
        bound: Option<usize>,
    },
}

/// The type of one element of a field, resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ElemType {
    /// A primitive.
    Primitive(Primitive),
    /// `string` or `string<=N`.
    String {
        /// The bound of `string<=N`.
        bound: Option<usize>,
    },
    /// `wstring` or `wstring<=N`.
    WString {
        /// The bound of `wstring<=N`.
        bound: Option<usize>,
    },
    /// A message type: an index for [`Plan::struct_at`].
    Struct(usize),
}

/// One field of a resolved message type.
#[derive(Debug, Clone)]
pub struct PlanField {
    /// The field's name.
    pub name: Arc<str>,
    /// Its element type.
    pub elem: ElemType,
    /// One value, a fixed array or a sequence.
    pub arity: Arity,
}

/// A resolved message type: its fields in wire order (constants left out).
#[derive(Debug, Clone)]
pub struct PlanStruct {
    /// Its full name, `pkg/msg/Type`.
    pub name: Arc<str>,
    /// Its fields in wire order. Empty for a type without fields, which CDR encodes as one
    /// placeholder byte (ROS 2's `structure_needs_at_least_one_member`).
    pub fields: Vec<PlanField>,
    /// The name and field names, shared by every decoded value of this type.
    pub meta: Arc<StructMeta>,
    /// A lower bound on the bytes one value takes, used to bound sequence lengths.
    pub min_size: usize,
}

/// A decoding plan: a schema parsed and resolved once, applied to every payload by
/// [`Plan::decode`].
#[derive(Debug, Clone)]
pub struct Plan {
    pub(crate) structs: Vec<PlanStruct>,
    pub(crate) root: usize,
    /// Whether the top-level type is in the `msg` namespace (`pkg/Type` or `pkg/msg/Type`, not
    /// `pkg/srv/…` or `pkg/action/…`): [`PlanStruct::name`] spells every type `pkg/msg/Type`.
    pub(crate) in_msg_namespace: bool,
}

impl Plan {
    /// Parses `schema_text` (encoding `ros2msg`) whose top-level type is `type_name`
    /// (`pkg/msg/Type` or `pkg/Type`, as in the MCAP Schema record's name).
    pub fn from_schema(type_name: &str, schema_text: &str) -> Result<Plan, SchemaError> {
        let root = TypeKey::parse(type_name).ok_or_else(|| SchemaError::BadTypeName {
            name: type_name.to_string(),
        })?;
        let sections = parse_sections(&root, schema_text)?;
        let mut plan = Resolver::new(&root, sections).resolve_root()?;
        plan.in_msg_namespace = msg_type_name(type_name).is_some();
        Ok(plan)
    }

    /// The top-level type.
    pub fn root(&self) -> &PlanStruct {
        &self.structs[self.root]
    }

    /// The type at an index found in [`ElemType::Struct`].
    pub fn struct_at(&self, index: usize) -> &PlanStruct {
        &self.structs[index]
    }

    /// Whether two plans put the same fields, by name, type and arity, in the same order:
    /// payloads of one then decode exactly as payloads of the other.
    pub fn same_layout(&self, other: &Plan) -> bool {
        same_struct(self, self.root, other, other.root)
    }

    /// The `.msg`-style type of a field, e.g. `geometry_msgs/msg/Point[]` or `string<=8`.
    pub fn describe(&self, field: &PlanField) -> String {
        let elem = self.describe_elem(field.elem);
        match field.arity {
            Arity::Single => elem,
            Arity::Fixed(n) => format!("{elem}[{n}]"),
            Arity::Sequence { bound: None } => format!("{elem}[]"),
            Arity::Sequence { bound: Some(n) } => format!("{elem}[<={n}]"),
        }
    }

    fn describe_elem(&self, elem: ElemType) -> String {
        match elem {
            ElemType::Primitive(p) => p.name().to_string(),
            ElemType::String { bound: None } => "string".into(),
            ElemType::String { bound: Some(n) } => format!("string<={n}"),
            ElemType::WString { bound: None } => "wstring".into(),
            ElemType::WString { bound: Some(n) } => format!("wstring<={n}"),
            ElemType::Struct(i) => self.structs[i].name.to_string(),
        }
    }
}

fn same_struct(a: &Plan, ai: usize, b: &Plan, bi: usize) -> bool {
    let (sa, sb) = (&a.structs[ai], &b.structs[bi]);
    sa.fields.len() == sb.fields.len()
        && sa.fields.iter().zip(&sb.fields).all(|(fa, fb)| {
            fa.name == fb.name
                && fa.arity == fb.arity
                && match (fa.elem, fb.elem) {
                    (ElemType::Struct(x), ElemType::Struct(y)) => same_struct(a, x, b, y),
                    (x, y) => x == y,
                }
        })
}

/// The one spelling of a message type's name, `pkg/msg/Type`, for a name as recordings carry
/// it: `pkg/msg/Type`, or `pkg/Type` as ROS 1-style bags and some writers put it (the MCAP
/// Schema record's name). `None` for a name that is not a message type's: another namespace
/// (`pkg/srv/Name_Event`, `pkg/action/…`), or not `package/Name` at all. Two names are the same
/// type exactly when this gives the same `Some`; [`RosMessage::is_type_name`] uses it
/// (`graspbag inspect` and ingest alike).
///
/// [`RosMessage::is_type_name`]: crate::msgs::RosMessage::is_type_name
///
/// ```
/// use schemas::ros2msg::msg_type_name;
/// let full = Some("graspbag_msgs/msg/TrialEvent".to_string());
/// assert_eq!(msg_type_name("graspbag_msgs/TrialEvent"), full);
/// assert_eq!(msg_type_name("graspbag_msgs/msg/TrialEvent"), full);
/// assert_eq!(msg_type_name("example_interfaces/srv/AddTwoInts_Event"), None);
/// assert_eq!(msg_type_name("TrialEvent"), None);
/// ```
pub fn msg_type_name(name: &str) -> Option<String> {
    let parts: Vec<&str> = name.trim().split('/').collect();
    match parts.as_slice() {
        [package, name] | [package, "msg", name] if is_ident(package) && is_ident(name) => {
            Some(format!("{package}/msg/{name}"))
        }
        _ => None,
    }
}

/// `pkg/Type`, the key under which sections and references meet.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct TypeKey {
    package: String,
    name: String,
}

impl TypeKey {
    /// `pkg/Type`, `pkg/msg/Type` (or any middle namespace such as `srv`).
    fn parse(s: &str) -> Option<TypeKey> {
        let parts: Vec<&str> = s.trim().split('/').collect();
        let (package, name) = match parts.as_slice() {
            [p, n] | [p, _, n] => (*p, *n),
            _ => return None,
        };
        (is_ident(package) && is_ident(name)).then(|| TypeKey {
            package: package.to_string(),
            name: name.to_string(),
        })
    }

    fn full(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }
}

impl fmt::Display for TypeKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.package, self.name)
    }
}

fn is_ident(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A field's element type as written, before resolution.
#[derive(Debug, Clone)]
enum RawElem {
    Primitive(Primitive),
    String(Option<usize>),
    WString(Option<usize>),
    /// `pkg/Type` or `pkg/msg/Type`.
    Qualified(TypeKey),
    /// A bare `Type`.
    Bare(String),
}

#[derive(Debug, Clone)]
struct RawField {
    name: String,
    elem: RawElem,
    arity: Arity,
    line: usize,
}

#[derive(Debug, Clone)]
struct Section {
    key: TypeKey,
    fields: Vec<RawField>,
}

fn is_separator(line: &str) -> bool {
    let t = line.trim();
    t.len() >= 3 && t.bytes().all(|b| b == b'=')
}

fn parse_sections(root: &TypeKey, text: &str) -> Result<Vec<Section>, SchemaError> {
    let root_name = root.full();
    let mut sections = vec![Section {
        key: root.clone(),
        fields: Vec::new(),
    }];
    let mut expect_header = false;
    for (idx, raw_line) in text.lines().enumerate() {
        let line_no = idx + 1;
        let line = raw_line.trim();
        if is_separator(line) {
            expect_header = true;
            continue;
        }
        if expect_header {
            if line.is_empty() {
                continue;
            }
            if let Some(name) = line.strip_prefix("MSG:") {
                let key = TypeKey::parse(name).ok_or_else(|| SchemaError::Syntax {
                    root: root_name.clone(),
                    type_name: sections.last().map(|s| s.key.full()).unwrap_or_default(),
                    line: line_no,
                    text: raw_line.to_string(),
                    reason: "section header does not name a type (MSG: pkg/Type)".into(),
                })?;
                sections.push(Section {
                    key,
                    fields: Vec::new(),
                });
                expect_header = false;
                continue;
            }
            if line.starts_with("IDL:") {
                return Err(SchemaError::NotRos2Msg {
                    root: root_name,
                    line: line_no,
                    found: "IDL:".into(),
                });
            }
            return Err(SchemaError::Syntax {
                root: root_name,
                type_name: sections.last().map(|s| s.key.full()).unwrap_or_default(),
                line: line_no,
                text: raw_line.to_string(),
                reason: "expected `MSG: pkg/Type` after a line of `=`".into(),
            });
        }
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if line == "---" {
            return Err(SchemaError::ServiceOrAction {
                root: root_name,
                line: line_no,
            });
        }
        let section = sections
            .last_mut()
            .expect("the root section is always there");
        match parse_line(line) {
            // rosidl refuses two fields of one name; values are looked up by name.
            Ok(Some(field)) if section.fields.iter().any(|f| f.name == field.name) => {
                return Err(SchemaError::Syntax {
                    root: root_name,
                    type_name: section.key.full(),
                    line: line_no,
                    text: raw_line.to_string(),
                    reason: format!("a second field named `{}`", field.name),
                });
            }
            Ok(Some(field)) => section.fields.push(RawField {
                line: line_no,
                ..field
            }),
            Ok(None) => {}
            Err(reason) => {
                return Err(SchemaError::Syntax {
                    root: root_name,
                    type_name: section.key.full(),
                    line: line_no,
                    text: raw_line.to_string(),
                    reason,
                });
            }
        }
    }
    if expect_header {
        return Err(SchemaError::Syntax {
            root: root_name,
            type_name: sections.last().map(|s| s.key.full()).unwrap_or_default(),
            line: text.lines().count(),
            text: String::new(),
            reason: "the schema ends after a line of `=` without `MSG: pkg/Type`".into(),
        });
    }
    Ok(sections)
}

/// Parses one trimmed, non-comment line: `Ok(None)` for a constant.
fn parse_line(line: &str) -> Result<Option<RawField>, String> {
    let split = line
        .find(|c: char| c.is_whitespace())
        .ok_or_else(|| "expected a type and a field name".to_string())?;
    let (type_token, rest) = line.split_at(split);
    let rest = rest.trim_start();
    let name_len = rest
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(rest.len());
    let name = &rest[..name_len];
    if !is_ident(name) {
        return Err("expected a field or constant name".into());
    }
    let after = rest[name_len..].trim_start();
    let (elem, arity) = parse_type(type_token)?;
    if after.starts_with('=') {
        // A constant: occupies no bytes. Its type must be a primitive or a string.
        return match (elem, arity) {
            (RawElem::Primitive(_) | RawElem::String(_) | RawElem::WString(_), Arity::Single) => {
                Ok(None)
            }
            _ => Err("a constant must have a primitive or string type".into()),
        };
    }
    if !(after.is_empty()
        || after.starts_with('#')
        || rest[name_len..].starts_with(char::is_whitespace))
    {
        return Err("unexpected characters after the field name".into());
    }
    Ok(Some(RawField {
        name: name.to_string(),
        elem,
        arity,
        line: 0,
    }))
}

fn parse_bound(s: &str) -> Result<usize, String> {
    s.trim()
        .parse::<usize>()
        .map_err(|_| format!("`{s}` is not an array or string bound"))
}

fn parse_type(token: &str) -> Result<(RawElem, Arity), String> {
    let (base, arity) = match token.strip_suffix(']') {
        Some(head) => {
            let open = head
                .rfind('[')
                .ok_or_else(|| format!("unbalanced `]` in type `{token}`"))?;
            let inner = &head[open + 1..];
            let arity = if inner.is_empty() {
                Arity::Sequence { bound: None }
            } else if let Some(n) = inner.strip_prefix("<=") {
                Arity::Sequence {
                    bound: Some(parse_bound(n)?),
                }
            } else {
                Arity::Fixed(parse_bound(inner)?)
            };
            (&head[..open], arity)
        }
        None => (token, Arity::Single),
    };
    if base.contains('[') || base.contains(']') {
        return Err(format!("type `{token}` has more than one array suffix"));
    }
    let elem = if let Some(p) = Primitive::from_name(base) {
        RawElem::Primitive(p)
    } else if base == "string" {
        RawElem::String(None)
    } else if base == "wstring" {
        RawElem::WString(None)
    } else if let Some(n) = base.strip_prefix("string<=") {
        RawElem::String(Some(parse_bound(n)?))
    } else if let Some(n) = base.strip_prefix("wstring<=") {
        RawElem::WString(Some(parse_bound(n)?))
    } else if base.contains('/') {
        RawElem::Qualified(
            TypeKey::parse(base).ok_or_else(|| format!("`{base}` is not a type name"))?,
        )
    } else if is_ident(base) {
        RawElem::Bare(base.to_string())
    } else {
        return Err(format!("`{base}` is not a type"));
    };
    Ok((elem, arity))
}

const TIME_FIELDS: &[(&str, Primitive)] = &[("sec", Primitive::I32), ("nanosec", Primitive::U32)];

struct Resolver {
    root_name: String,
    root: TypeKey,
    sections: HashMap<TypeKey, Section>,
    by_name: HashMap<String, Vec<TypeKey>>,
    done: HashMap<TypeKey, usize>,
    in_progress: Vec<TypeKey>,
    structs: Vec<PlanStruct>,
}

impl Resolver {
    fn new(root: &TypeKey, list: Vec<Section>) -> Self {
        let mut sections = HashMap::new();
        let mut by_name: HashMap<String, Vec<TypeKey>> = HashMap::new();
        for s in list {
            // The first section of a name wins, except that a section with fields replaces an
            // empty one (a writer that also heads the top-level type with `MSG: pkg/Type`).
            let replaces_empty = sections
                .get(&s.key)
                .is_some_and(|old: &Section| old.fields.is_empty() && !s.fields.is_empty());
            if replaces_empty {
                sections.insert(s.key.clone(), s);
            } else if !sections.contains_key(&s.key) {
                by_name
                    .entry(s.key.name.clone())
                    .or_default()
                    .push(s.key.clone());
                sections.insert(s.key.clone(), s);
            }
        }
        // Time and Duration: fixed definitions, supplied when a writer leaves them out.
        for name in ["Time", "Duration"] {
            let key = TypeKey {
                package: "builtin_interfaces".into(),
                name: name.into(),
            };
            if !sections.contains_key(&key) {
                let fields = TIME_FIELDS
                    .iter()
                    .map(|(n, p)| RawField {
                        name: (*n).into(),
                        elem: RawElem::Primitive(*p),
                        arity: Arity::Single,
                        line: 0,
                    })
                    .collect();
                sections.insert(key.clone(), Section { key, fields });
            }
        }
        Resolver {
            root_name: root.full(),
            root: root.clone(),
            sections,
            by_name,
            done: HashMap::new(),
            in_progress: Vec::new(),
            structs: Vec::new(),
        }
    }

    fn resolve_root(mut self) -> Result<Plan, SchemaError> {
        let root_key = self.root.clone();
        let root = self.resolve(&root_key)?;
        Ok(Plan {
            structs: self.structs,
            root,
            in_msg_namespace: true,
        })
    }

    fn resolve(&mut self, key: &TypeKey) -> Result<usize, SchemaError> {
        if let Some(&i) = self.done.get(key) {
            return Ok(i);
        }
        if self.in_progress.contains(key) {
            return Err(SchemaError::Recursive {
                root: self.root_name.clone(),
                type_name: key.full(),
            });
        }
        if self.in_progress.len() >= MAX_DEPTH {
            return Err(SchemaError::TooDeep {
                root: self.root_name.clone(),
                type_name: key.full(),
                limit: MAX_DEPTH,
            });
        }
        self.in_progress.push(key.clone());
        let raw_fields = self.sections[key].fields.clone();
        let mut fields = Vec::with_capacity(raw_fields.len());
        let mut min_size: usize = 0;
        for f in raw_fields {
            let elem = match &f.elem {
                RawElem::Primitive(p) => ElemType::Primitive(*p),
                RawElem::String(b) => ElemType::String { bound: *b },
                RawElem::WString(b) => ElemType::WString { bound: *b },
                RawElem::Qualified(k) => {
                    if !self.sections.contains_key(k) {
                        return Err(self.unknown(key, &f, k.to_string()));
                    }
                    ElemType::Struct(self.resolve(k)?)
                }
                RawElem::Bare(name) => {
                    let local = TypeKey {
                        package: key.package.clone(),
                        name: name.clone(),
                    };
                    let target = if self.sections.contains_key(&local) {
                        local
                    } else {
                        match self.by_name.get(name).map(Vec::as_slice) {
                            Some([only]) => only.clone(),
                            _ => return Err(self.unknown(key, &f, name.clone())),
                        }
                    };
                    ElemType::Struct(self.resolve(&target)?)
                }
            };
            let elem_min = match elem {
                ElemType::Primitive(p) => p.size(),
                ElemType::String { .. } | ElemType::WString { .. } => 4,
                ElemType::Struct(i) => self.structs[i].min_size,
            };
            let field_min = match f.arity {
                Arity::Single => elem_min,
                Arity::Fixed(n) => elem_min.saturating_mul(n),
                Arity::Sequence { .. } => 4,
            };
            min_size = min_size.saturating_add(field_min);
            fields.push(PlanField {
                name: f.name.as_str().into(),
                elem,
                arity: f.arity,
            });
        }
        if fields.is_empty() {
            min_size = 1;
        }
        self.in_progress.pop();
        let name: Arc<str> = key.full().into();
        let meta = Arc::new(StructMeta {
            type_name: (*name).into(),
            field_names: fields.iter().map(|f| (*f.name).into()).collect(),
        });
        self.structs.push(PlanStruct {
            name,
            fields,
            meta,
            min_size,
        });
        let index = self.structs.len() - 1;
        self.done.insert(key.clone(), index);
        Ok(index)
    }

    fn unknown(&self, key: &TypeKey, f: &RawField, referenced: String) -> SchemaError {
        SchemaError::UnknownType {
            root: self.root_name.clone(),
            line: f.line,
            type_name: key.full(),
            referenced,
        }
    }
}

#[cfg(test)]
mod tests;
