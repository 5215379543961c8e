//! # graspbag-fuzz — fuzz targets for every decoder of untrusted bytes
//!
//! Each target is a plain function of the input bytes, called by the `fuzz_target!` of the same
//! name in `fuzz_targets/` (cargo-fuzz, nightly) and by the stable smoke test in
//! `tests/smoke.rs` (every corpus file plus deterministic mutations of it). A target returns
//! normally on any input: decoders answer errors, and a panic — an index out of range, an
//! arithmetic overflow (the fuzz profiles keep overflow checks on), an `unwrap` — or an
//! allocation out of proportion to the input is a bug in the library under test. The targets
//! also assert a few properties that hold for every input, so that the fuzzer finds wrong answers
//! as well as crashes; each assertion says which property broke.
//!
//! - [`ros2msg_schema`]: `type name \0 schema text [\0 CDR payload]` → [`Plan::from_schema`];
//!   every plan that parses is walked, compared with ours, handed to every [`TypedDecoder`] and
//!   to the Arrow mapping, and its zero value must encode, decode back to itself, and fill one
//!   Arrow row; the optional payload is decoded with the plan and round-tripped.
//! - [`cdr`]: the bytes as a CDR payload of each `graspbag_msgs` type, through the hand-written
//!   fast path, through the plan built from the type's schema text (the two must agree), through
//!   a [`TypedDecoder`] planned from a schema with an extra field (the slow path ingest takes
//!   for a newer schema), and into Arrow rows with [`MessageBatchBuilder`].
//! - [`mcap_to_tables`]: the bytes as a bare `.mcap` file → [`BagReader`] (every topic, every
//!   message decoded by its own schema), `schemas::inspect::inspect`, and [`ingest::ingest`] into a
//!   temporary dataset, lenient and `--strict`, then re-ingested.
//! - [`mcap_mutated`]: the bytes as edits (bit flips, truncations, record lengths set to
//!   0xFFFFFFFF or 0x80000000, records dropped, duplicated or swapped …) of a small valid
//!   recording built in memory at first use ([`seed`]), then as [`mcap_to_tables`].
//! - [`bag_metadata`]: the bytes as a rosbag2 `metadata.yaml` →
//!   [`BagMetadata::parse`](schemas::bag::metadata_yaml::BagMetadata::parse), then as the
//!   metadata.yaml of a bag directory holding one valid recording, read and ingested.
//! - [`mesh`]: the bytes as an STL and as an OBJ file → [`sim::mesh::parse`]; a mesh that parses
//!   is built into a solid ([`sim::Solid::mesh`]), which is asked where rays towards its origin
//!   meet it and whether it contains points.

pub mod corpus;
pub mod seed;

use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::sync::OnceLock;

use schemas::arrow::{MessageBatchBuilder, arrow_schema};
use schemas::bag::metadata_yaml::BagMetadata;
use schemas::bag::{BagReader, Event, ReadOptions};
use schemas::cdr::Endianness;
use schemas::dynamic::{StructValue, Value};
use schemas::msgs::{
    Contact, ControllerEvent, HandJoints, ObjectDescription, RosMessage, TactileProbe, TrialEvent,
    TypedDecoder,
};
use schemas::ros2msg::{Arity, ElemType, Plan, PlanStruct, Primitive};
use schemas::topics::Topics;

/// A target: the body of one `fuzz_target!`.
pub type Target = fn(&[u8]);

/// Every target, by the name of its `fuzz_targets/` file and its corpus directory.
pub const TARGETS: &[(&str, Target)] = &[
    ("ros2msg_schema", ros2msg_schema),
    ("cdr", cdr),
    ("mcap_to_tables", mcap_to_tables),
    ("mcap_mutated", mcap_mutated),
    ("bag_metadata", bag_metadata),
    ("mesh", mesh),
];

/// The type name used when an input of [`ros2msg_schema`] has no NUL.
pub const DEFAULT_TYPE_NAME: &str = "graspbag_msgs/msg/TactileProbe";

/// The zero value of a plan is built only when its smallest payload is at most this large
/// (a schema may legitimately declare `uint8[4000000000] data`).
const MAX_ZERO_VALUE_BYTES: usize = 1 << 16;

/// Largest input the MCAP targets write to disk (libFuzzer's default `-max_len` is 4096; a
/// larger corpus file is cut here rather than refused).
const MAX_FILE_BYTES: usize = 4 << 20;

/// The chunk cap the fuzz targets give [`BagReader`] themselves (ingest uses its default).
const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// Writes a whole file: a fuzz input in a scratch directory, a corpus file, a saved artifact.
#[allow(
    clippy::disallowed_methods,
    reason = "nothing reads these files half-written: no atomic rename needed"
)]
pub fn write_file(path: impl AsRef<Path>, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    std::fs::write(path, bytes)
}

// ---------------------------------------------------------------------------------------------
// ros2msg_schema

/// Splits `type name \0 schema text [\0 payload]`; without a NUL the whole input is the schema
/// text of [`DEFAULT_TYPE_NAME`].
pub fn split_schema_input(data: &[u8]) -> (String, String, Option<&[u8]>) {
    let Some(first) = data.iter().position(|&b| b == 0) else {
        return (
            DEFAULT_TYPE_NAME.to_string(),
            String::from_utf8_lossy(data).into_owned(),
            None,
        );
    };
    let name = String::from_utf8_lossy(&data[..first]).into_owned();
    let rest = &data[first + 1..];
    match rest.iter().position(|&b| b == 0) {
        Some(second) => (
            name,
            String::from_utf8_lossy(&rest[..second]).into_owned(),
            Some(&rest[second + 1..]),
        ),
        None => (name, String::from_utf8_lossy(rest).into_owned(), None),
    }
}

/// Fuzz target: a `ros2msg` schema text (and optionally a payload) → a decoding plan.
pub fn ros2msg_schema(data: &[u8]) {
    let (name, text, payload) = split_schema_input(data);
    let Ok(plan) = Plan::from_schema(&name, &text) else {
        return;
    };
    exercise_plan(&plan);
    if let Some(payload) = payload {
        decode_with_plan(&plan, payload);
    }
}

/// Everything one can ask of a plan that parsed.
fn exercise_plan(plan: &Plan) {
    // Walk every reachable type; every struct index must resolve.
    let mut seen = HashSet::new();
    let mut stack = vec![plan.root()];
    while let Some(s) = stack.pop() {
        if !seen.insert(s.name.to_string()) {
            continue;
        }
        let mut names = HashSet::new();
        for field in &s.fields {
            // rosidl refuses a type with two fields of one name; a plan that has one decodes to
            // a value whose fields `get` and `Plan::encode` (both by name) cannot tell apart.
            assert!(
                names.insert(&*field.name),
                "the schema parser accepted a type with two fields of one name"
            );
            let _ = plan.describe(field);
            if let ElemType::Struct(i) = field.elem {
                stack.push(plan.struct_at(i));
            }
        }
    }
    let _ = plan.same_layout(plan);

    // Against our types: same layout or not, compatible or not, never a panic.
    let _ = TypedDecoder::<TactileProbe>::from_plan(plan.clone());
    let _ = TypedDecoder::<ControllerEvent>::from_plan(plan.clone());
    let _ = TypedDecoder::<TrialEvent>::from_plan(plan.clone());
    let _ = TypedDecoder::<Contact>::from_plan(plan.clone());
    let _ = TypedDecoder::<ObjectDescription>::from_plan(plan.clone());
    let _ = TypedDecoder::<HandJoints>::from_plan(plan.clone());

    let schema = arrow_schema(plan);
    let builder = MessageBatchBuilder::new(plan);
    assert_eq!(
        schema.is_ok(),
        builder.is_ok(),
        "arrow_schema and MessageBatchBuilder::new disagree on whether a plan maps to Arrow"
    );

    // The zero value: every number 0, every string empty, every sequence empty, fixed arrays
    // full of zeros. It must encode, decode back to itself in both byte orders, and be one row.
    if plan.root().min_size > MAX_ZERO_VALUE_BYTES {
        return;
    }
    let mut budget = MAX_ZERO_VALUE_BYTES;
    let Some(zero) = zero_value(plan, plan.root(), &mut budget) else {
        return;
    };
    for endianness in [Endianness::Little, Endianness::Big] {
        let payload = plan
            .encode(&zero, endianness)
            .expect("the zero value of a plan encodes with it");
        let back = plan
            .decode(&payload)
            .expect("the encoding of a plan's zero value decodes with it");
        assert_eq!(back, zero, "zero value round trip ({endianness:?})");
        if let Ok(mut builder) = MessageBatchBuilder::new(plan) {
            builder
                .append(&payload)
                .expect("a payload that decodes with a plan goes into its Arrow batch");
            let batch = builder.finish();
            assert_eq!(batch.num_rows(), 1, "one payload, one row");
        }
    }
}

/// The zero value of the plan's type `s`, or `None` when it would take more than `budget`
/// values (fixed arrays of fixed arrays).
fn zero_value(plan: &Plan, s: &PlanStruct, budget: &mut usize) -> Option<Value> {
    let mut names = Vec::with_capacity(s.fields.len());
    let mut values = Vec::with_capacity(s.fields.len());
    for field in &s.fields {
        *budget = budget.checked_sub(1)?;
        let value = match field.arity {
            Arity::Single => zero_elem(plan, field.elem, budget)?,
            Arity::Sequence { .. } => match field.elem {
                ElemType::Primitive(p) if p.is_octet() => Value::Bytes(Vec::new()),
                _ => Value::Array(Vec::new()),
            },
            Arity::Fixed(n) => {
                *budget = budget.checked_sub(n)?;
                match field.elem {
                    ElemType::Primitive(p) if p.is_octet() => Value::Bytes(vec![0; n]),
                    elem => Value::Array(
                        (0..n)
                            .map(|_| zero_elem(plan, elem, budget))
                            .collect::<Option<_>>()?,
                    ),
                }
            }
        };
        names.push(field.name.to_string());
        values.push(value);
    }
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    Some(Value::Struct(StructValue::new(&s.name, &names, values)))
}

fn zero_elem(plan: &Plan, elem: ElemType, budget: &mut usize) -> Option<Value> {
    Some(match elem {
        ElemType::Primitive(p) => match p {
            Primitive::Bool => Value::Bool(false),
            Primitive::Byte | Primitive::Char | Primitive::U8 => Value::U8(0),
            Primitive::I8 => Value::I8(0),
            Primitive::I16 => Value::I16(0),
            Primitive::U16 => Value::U16(0),
            Primitive::I32 => Value::I32(0),
            Primitive::U32 => Value::U32(0),
            Primitive::I64 => Value::I64(0),
            Primitive::U64 => Value::U64(0),
            Primitive::F32 => Value::F32(0.0),
            Primitive::F64 => Value::F64(0.0),
        },
        ElemType::String { .. } | ElemType::WString { .. } => Value::String(String::new()),
        ElemType::Struct(i) => zero_value(plan, plan.struct_at(i), budget)?,
    })
}

/// Decodes a payload with a plan; what decodes must re-encode to bytes that decode to the same
/// value (compared through a second encoding, so that NaNs compare by their bits), and the
/// Arrow builder must accept exactly the payloads the plan decodes.
fn decode_with_plan(plan: &Plan, payload: &[u8]) {
    let decoded = plan.decode(payload);
    if let Ok(mut builder) = MessageBatchBuilder::new(plan) {
        let appended = builder.append(payload);
        assert_eq!(
            appended.is_ok(),
            decoded.is_ok(),
            "Plan::decode and MessageBatchBuilder::append disagree: {:?} vs {:?}",
            decoded.as_ref().err(),
            appended.as_ref().err()
        );
        let batch = builder.finish();
        assert_eq!(batch.num_rows(), usize::from(appended.is_ok()));
    }
    let Ok(value) = decoded else {
        return;
    };
    let endianness = if payload[1] & 1 == 1 {
        Endianness::Little
    } else {
        Endianness::Big
    };
    let first = plan
        .encode(&value, endianness)
        .expect("a value decoded with a plan encodes with it");
    let again = plan
        .decode(&first)
        .expect("the re-encoding of a decoded value decodes");
    let second = plan
        .encode(&again, endianness)
        .expect("a value decoded with a plan encodes with it");
    assert_eq!(first, second, "decode ∘ encode is not stable");
}

// ---------------------------------------------------------------------------------------------
// cdr

/// Typed decoders planned from our schemas with one extra trailing field in the top-level type:
/// what a newer recorder's schema looks like, decoded through the plan (the slow path).
struct ExtraFieldDecoders {
    probe: TypedDecoder<TactileProbe>,
    controller: TypedDecoder<ControllerEvent>,
    trial: TypedDecoder<TrialEvent>,
    contact: TypedDecoder<Contact>,
    object: TypedDecoder<ObjectDescription>,
    hand: TypedDecoder<HandJoints>,
}

/// `M`'s schema text with `uint32 fuzz_extra` appended to its own section.
pub fn schema_with_extra_field<M: RosMessage>() -> String {
    let full = M::schema_text();
    let own = M::MSG_TEXT;
    assert!(
        full.starts_with(own),
        "a schema text starts with its type's .msg text"
    );
    let sep = if own.ends_with('\n') { "" } else { "\n" };
    format!("{own}{sep}uint32 fuzz_extra\n{}", &full[own.len()..])
}

fn extra_field_decoder<M: RosMessage>() -> TypedDecoder<M> {
    let d = TypedDecoder::<M>::for_schema(&schema_with_extra_field::<M>())
        .expect("our schema with one extra field plans");
    assert!(!d.is_fast_path() && d.has_extra_fields());
    d
}

fn extra_field_decoders() -> &'static ExtraFieldDecoders {
    static DECODERS: OnceLock<ExtraFieldDecoders> = OnceLock::new();
    DECODERS.get_or_init(|| ExtraFieldDecoders {
        probe: extra_field_decoder(),
        controller: extra_field_decoder(),
        trial: extra_field_decoder(),
        contact: extra_field_decoder(),
        object: extra_field_decoder(),
        hand: extra_field_decoder(),
    })
}

/// Fuzz target: the bytes as a CDR payload of every `graspbag_msgs` type.
pub fn cdr(data: &[u8]) {
    let extra = extra_field_decoders();
    check_message::<TactileProbe>(data, &extra.probe);
    check_message::<ControllerEvent>(data, &extra.controller);
    check_message::<TrialEvent>(data, &extra.trial);
    check_message::<Contact>(data, &extra.contact);
    check_message::<ObjectDescription>(data, &extra.object);
    check_message::<HandJoints>(data, &extra.hand);
}

fn check_message<M: RosMessage>(payload: &[u8], extra: &TypedDecoder<M>) {
    let ty = M::TYPE_NAME;
    // The hand-written fast path (what a TypedDecoder of our own schema uses).
    let fast = TypedDecoder::<M>::native().decode(payload);
    // The plan parsed from the schema text, then the fields taken by name.
    let plan = M::plan();
    let dynamic = plan.decode(payload);
    let slow = match &dynamic {
        Ok(Value::Struct(s)) => M::from_struct(s),
        Ok(other) => panic!("{ty}: Plan::decode gave a {}, not a message", other.kind()),
        Err(e) => Err(e.clone()),
    };
    assert_eq!(
        fast.is_ok(),
        slow.is_ok(),
        "{ty}: the fast path and the plan disagree: {:?} vs {:?}",
        fast.as_ref().err(),
        slow.as_ref().err()
    );
    if let (Ok(a), Ok(b)) = (&fast, &slow) {
        assert_eq!(
            a.to_cdr(),
            b.to_cdr(),
            "{ty}: the fast path and the plan decode different messages"
        );
        // The typed round trip: what decodes re-encodes to bytes that decode to the same.
        let endianness = if payload[1] & 1 == 1 {
            Endianness::Little
        } else {
            Endianness::Big
        };
        let bytes = a.to_cdr_with(endianness);
        let again = M::from_cdr(&bytes).unwrap_or_else(|e| {
            panic!("{ty}: a decoded message re-encodes to a payload that does not decode: {e}")
        });
        assert_eq!(
            again.to_cdr_with(endianness),
            bytes,
            "{ty}: typed round trip"
        );
    }
    decode_with_plan(plan, payload);
    let _ = extra.decode(payload);
}

// ---------------------------------------------------------------------------------------------
// mcap_to_tables

/// Fuzz target: the bytes as a bare `.mcap` recording → reader, inspect, ingest.
pub fn mcap_to_tables(data: &[u8]) {
    let data = &data[..data.len().min(MAX_FILE_BYTES)];
    let dir = tempfile::tempdir().expect("a temporary directory");
    let path = dir.path().join("fuzz.mcap");
    write_file(&path, data).expect("writing the input");
    recording_to_tables(&path, dir.path());
}

/// Reads `recording` (a bare .mcap or a bag directory) every way graspbag does, and ingests it
/// into datasets under `scratch`.
fn recording_to_tables(recording: &Path, scratch: &Path) {
    read_every_message(recording);
    let _ = schemas::inspect::inspect(recording, &Topics::default());

    let lenient_out = scratch.join("dataset");
    let sources = [recording.to_path_buf()];
    let options = ingest::IngestOptions::default();
    let lenient = ingest::ingest(&sources, &lenient_out, &options);
    if let Ok(first) = &lenient {
        let again = ingest::ingest(&sources, &lenient_out, &options)
            .expect("re-ingesting a source the dataset holds succeeds");
        assert!(
            again.added.is_empty() && again.skipped.len() == 1,
            "re-ingesting a source the dataset holds adds nothing"
        );
        assert_eq!(again.row_counts, first.row_counts, "re-ingest changed rows");
    }

    let strict_out = scratch.join("strict");
    let strict = ingest::ingest(&sources, &strict_out, &options.clone().with_strict(true));
    if let Ok(strict) = &strict {
        let lenient = lenient
            .as_ref()
            .expect("a recording that ingests with --strict ingests without");
        assert_eq!(
            strict.row_counts, lenient.row_counts,
            "--strict found nothing to refuse, yet the rows differ"
        );
        assert!(
            strict.added.iter().all(|s| !s.entry.partial),
            "--strict accepted a partial source"
        );
    }
}

/// Every event of every topic; every message decoded with the plan of its own schema, and those
/// of our types through their typed decoders.
fn read_every_message(recording: &Path) {
    let options = ReadOptions::default().with_max_chunk_bytes(MAX_CHUNK_BYTES);
    let Ok(reader) = BagReader::open(recording, options) else {
        return;
    };
    let _ = reader.info().graspbag_metadata();
    let _ = reader.info().duration_ns();
    let mut plans: HashMap<(String, String), Option<Plan>> = HashMap::new();
    for event in reader {
        let Ok(Event::Message(msg)) = event else {
            continue;
        };
        let key = (msg.type_name().to_string(), msg.schema_text().to_string());
        let plan = plans
            .entry(key)
            .or_insert_with(|| Plan::from_schema(msg.type_name(), msg.schema_text()).ok());
        let Some(plan) = plan else {
            continue;
        };
        if let Err(e) = plan.decode(&msg.data) {
            let _ = msg.decode_error(e).to_string();
        }
        let name = msg.type_name();
        if TactileProbe::is_type_name(name) {
            typed::<TactileProbe>(plan, &msg.data);
        } else if ControllerEvent::is_type_name(name) {
            typed::<ControllerEvent>(plan, &msg.data);
        } else if TrialEvent::is_type_name(name) {
            typed::<TrialEvent>(plan, &msg.data);
        } else if HandJoints::is_type_name(name) {
            typed::<HandJoints>(plan, &msg.data);
        }
    }
}

fn typed<M: RosMessage>(plan: &Plan, payload: &[u8]) {
    if let Ok(d) = TypedDecoder::<M>::from_plan(plan.clone()) {
        let _ = d.decode(payload);
    }
}

// ---------------------------------------------------------------------------------------------
// mcap_mutated

/// Fuzz target: the bytes as edits of a small valid recording, then as [`mcap_to_tables`].
/// The first byte picks the seed recording ([`seed::seeds`]); the rest are [`seed::mutate`]'s
/// edit operations.
pub fn mcap_mutated(data: &[u8]) {
    let seeds = seed::seeds();
    let Some((&pick, ops)) = data.split_first() else {
        return;
    };
    let seed = &seeds[usize::from(pick) % seeds.len()];
    let bytes = seed::mutate(&seed.bytes, ops);
    mcap_to_tables(&bytes);
}

// ---------------------------------------------------------------------------------------------
// bag_metadata

/// Fuzz target: the bytes as a rosbag2 `metadata.yaml`, parsed, then as the metadata.yaml of a
/// bag directory `fuzz/` that holds one valid recording, `fuzz_0.mcap`.
pub fn bag_metadata(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let Ok(parsed) = BagMetadata::parse(&text) else {
        return;
    };
    // What we write, we read.
    let written = parsed.to_yaml();
    let reparsed = BagMetadata::parse(&written)
        .unwrap_or_else(|e| panic!("BagMetadata::to_yaml wrote what parse refuses: {e}"));
    assert_eq!(
        reparsed.to_yaml(),
        written,
        "BagMetadata to_yaml ∘ parse is not stable"
    );

    let dir = tempfile::tempdir().expect("a temporary directory");
    let bag = dir.path().join("fuzz");
    std::fs::create_dir(&bag).expect("creating the bag directory");
    write_file(bag.join("metadata.yaml"), data).expect("writing metadata.yaml");
    write_file(bag.join("fuzz_0.mcap"), &seed::seeds()[0].bytes).expect("writing the mcap");
    recording_to_tables(&bag, dir.path());
}

// ---------------------------------------------------------------------------------------------
// mesh

/// Fuzz target: the bytes as a mesh file of each format; what parses is built and queried.
pub fn mesh(data: &[u8]) {
    use grasp::math::{Point, Pose, Vector};
    for extension in ["stl", "obj"] {
        let Ok(mesh) = sim::mesh::parse(data, extension) else {
            continue;
        };
        let n = mesh.vertices.len();
        assert!(
            mesh.triangles.iter().flatten().all(|&i| (i as usize) < n),
            "{extension}: a parsed mesh indexes a vertex it does not have"
        );
        let Some(solid) = sim::Solid::mesh(&mesh, [0.001; 3], Pose::identity()) else {
            continue;
        };
        for d in [Vector::x(), -Vector::y(), Vector::new(0.3, 0.4, -0.5)] {
            if let Some((p, normal)) = solid.surface_towards(&Point::origin(), &d) {
                assert!(
                    p.iter().all(|c| c.is_finite()) && (normal.norm() - 1.0).abs() < 1e-6,
                    "{extension}: a contact that is not a point with a unit normal"
                );
            }
        }
        let _ = solid.contains(&Point::origin());
    }
}
