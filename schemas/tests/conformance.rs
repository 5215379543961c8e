//! foxglove/mcap's conformance suite (`shared/conformance/mcap/`, beside the repository, with
//! its own README there) read with the reader `graspbag inspect` uses
//! ([`BagReader`] with default options, through [`schemas::inspect::inspect`] too).
//!
//! Every file is valid, whichever optional parts of the summary it lacks, so each must read
//! without a problem and yield the messages its `.json` lists: count, channel, topic, schema
//! name, log time and data. The reader yields messages in log-time order (equal times in file
//! order); the `.json` lists them in file order, so they are compared after a stable sort by
//! log time. The suite must be there: CI has it, and a test that passes on a missing directory
//! tests nothing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use schemas::bag::{BagReader, Event, ReadOptions};
use schemas::topics::Topics;
use serde_json::Value;

/// The suite: `shared/` is the repository's sibling (a CI clone has a copy of it at the same
/// place).
fn suite() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/conformance/mcap")
}

/// One message as the `.json` lists it, or as the reader yields it.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Message {
    channel_id: u16,
    topic: String,
    schema_name: String,
    log_time: u64,
    data: Vec<u8>,
}

/// What a file holds according to its `.json`.
struct Expected {
    messages: Vec<Message>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The variant's features (`ch`, `chx`, `st`, `rch`, …).
    features: Vec<String>,
}

impl Expected {
    /// Whether the summary holds all the reader needs to plan without reading a chunk: chunk
    /// indexes, statistics, the channels and schemas repeated, and a metadata index when there
    /// is metadata.
    fn plans_from_the_summary(&self) -> bool {
        let has = |f: &str| self.features.iter().any(|x| x == f);
        has("ch")
            && has("chx")
            && has("st")
            && has("rch")
            && has("rsh")
            && (self.metadata.is_empty() || has("mdx"))
    }
}

fn field<'a>(record: &'a Value, name: &str) -> Result<&'a Value, String> {
    record["fields"]
        .as_array()
        .and_then(|fields| fields.iter().find(|f| f[0] == name).and_then(|f| f.get(1)))
        .ok_or_else(|| format!("a {} record without {name}", record["type"]))
}

fn number(record: &Value, name: &str) -> Result<u64, String> {
    field(record, name)?
        .as_str()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| format!("{name} is not a number"))
}

fn text(record: &Value, name: &str) -> Result<String, String> {
    field(record, name)?
        .as_str()
        .map(str::to_owned)
        .ok_or_else(|| format!("{name} is not a string"))
}

fn bytes(record: &Value, name: &str) -> Result<Vec<u8>, String> {
    field(record, name)?
        .as_array()
        .ok_or_else(|| format!("{name} is not an array"))?
        .iter()
        .map(|b| b.as_str().and_then(|s| s.parse().ok()))
        .collect::<Option<Vec<u8>>>()
        .ok_or_else(|| format!("{name} is not an array of bytes"))
}

fn string_map(record: &Value, name: &str) -> Result<BTreeMap<String, String>, String> {
    field(record, name)?
        .as_object()
        .ok_or_else(|| format!("{name} is not a map"))?
        .iter()
        .map(|(k, v)| v.as_str().map(|v| (k.clone(), v.to_owned())))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("{name} is not a map of strings"))
}

fn expected(json: &Path) -> Result<Expected, String> {
    let text_of = std::fs::read_to_string(json).map_err(|e| format!("{}: {e}", json.display()))?;
    let doc: Value = serde_json::from_str(&text_of).map_err(|e| format!("{e}"))?;
    let records = doc["records"].as_array().ok_or("no records")?;
    let mut schemas: BTreeMap<u64, String> = BTreeMap::new();
    let mut channels: BTreeMap<u64, (String, u64)> = BTreeMap::new();
    let mut messages = Vec::new();
    let mut metadata = BTreeMap::new();
    for r in records {
        match r["type"].as_str() {
            Some("Schema") => {
                schemas.insert(number(r, "id")?, text(r, "name")?);
            }
            Some("Channel") => {
                channels.insert(
                    number(r, "id")?,
                    (text(r, "topic")?, number(r, "schema_id")?),
                );
            }
            Some("Message") => {
                let id = number(r, "channel_id")?;
                let (topic, schema_id) = channels
                    .get(&id)
                    .cloned()
                    .ok_or(format!("message on undefined channel {id}"))?;
                messages.push(Message {
                    channel_id: u16::try_from(id).map_err(|e| e.to_string())?,
                    topic,
                    schema_name: schemas.get(&schema_id).cloned().unwrap_or_default(),
                    log_time: number(r, "log_time")?,
                    data: bytes(r, "data")?,
                });
            }
            Some("Metadata") => {
                metadata.insert(text(r, "name")?, string_map(r, "metadata")?);
            }
            _ => {}
        }
    }
    messages.sort_by_key(|m| m.log_time);
    let features = doc["meta"]["variant"]["features"]
        .as_array()
        .ok_or("no meta.variant.features")?
        .iter()
        .map(|f| {
            f.as_str()
                .map(str::to_owned)
                .ok_or("a feature is not a string")
        })
        .collect::<Result<_, _>>()?;
    Ok(Expected {
        messages,
        metadata,
        features,
    })
}

/// Reads one file and compares it with its `.json`.
fn check(file: &Path) -> Result<(), String> {
    let want = expected(&file.with_extension("json"))?;
    let reader = BagReader::open(file, ReadOptions::default()).map_err(|e| format!("{e:#}"))?;
    let info = reader.info().clone();
    // The fast path is taken where it can be, and read right (not only the scan).
    let scanned = reader.stats().chunks_scanned;
    if want.plans_from_the_summary() && scanned > 0 {
        return Err(format!(
            "the summary has all the reader needs, yet it scanned {scanned} chunks"
        ));
    }
    let mut got = Vec::new();
    for event in reader {
        match event.map_err(|e| format!("{e:#}"))? {
            Event::Message(m) => got.push(Message {
                channel_id: m.channel.channel_id,
                topic: m.channel.topic.clone(),
                schema_name: m.channel.type_name.clone(),
                log_time: m.log_time,
                data: m.data,
            }),
            Event::Problem(p) => return Err(format!("a problem in a valid file: {p}")),
        }
    }
    if got.len() != want.messages.len() {
        return Err(format!(
            "{} messages, expected {}",
            got.len(),
            want.messages.len()
        ));
    }
    for (i, (g, w)) in got.iter().zip(&want.messages).enumerate() {
        if g != w {
            return Err(format!("message {i}: got {g:?}, expected {w:?}"));
        }
    }
    if info.message_count != want.messages.len() as u64 {
        return Err(format!(
            "info counts {} messages, expected {}",
            info.message_count,
            want.messages.len()
        ));
    }
    if info.metadata != want.metadata {
        return Err(format!(
            "metadata {:?}, expected {:?}",
            info.metadata, want.metadata
        ));
    }

    // What `graspbag inspect` prints: no problem, each topic's count, the duration.
    let report =
        schemas::inspect::inspect(file, &Topics::default()).map_err(|e| format!("{e:#}"))?;
    if !report.problems.is_empty() {
        return Err(format!("inspect lists problems: {:?}", report.problems));
    }
    let mut per_topic: BTreeMap<&str, u64> = BTreeMap::new();
    for m in &want.messages {
        *per_topic.entry(&m.topic).or_default() += 1;
    }
    for t in &report.topics {
        let want_count = per_topic.get(t.name.as_str()).copied().unwrap_or(0);
        if t.count != want_count {
            return Err(format!(
                "inspect counts {} messages on {}, expected {want_count}",
                t.count, t.name
            ));
        }
    }
    let times = want.messages.iter().map(|m| m.log_time);
    let duration = times.clone().max().unwrap_or(0) - times.min().unwrap_or(0);
    if report.duration_ns != duration {
        return Err(format!(
            "inspect's duration {} ns, expected {duration}",
            report.duration_ns
        ));
    }
    Ok(())
}

fn mcap_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.unwrap().path();
        if path.is_dir() {
            mcap_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "mcap") {
            out.push(path);
        }
    }
}

#[test]
fn every_file_of_the_mcap_conformance_suite_reads_as_its_json_says() {
    let dir = suite();
    assert!(
        dir.is_dir(),
        "the MCAP conformance suite is missing: expected it at {} (shared/conformance/mcap \
         beside the repository, as CI lays it out)",
        dir.display()
    );
    let mut files = Vec::new();
    mcap_files(&dir, &mut files);
    files.sort();
    assert_eq!(files.len(), 416, "the suite has 416 files");
    let failures: Vec<String> = files
        .iter()
        .filter_map(|f| {
            check(f)
                .err()
                .map(|e| format!("{}: {e}", f.strip_prefix(&dir).unwrap_or(f).display()))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} conformance files read wrong:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}
