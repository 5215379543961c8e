//! rosbag2's `metadata.yaml`: written by hand, field for field as rosbag2 writes it, and parsed
//! with `yaml-rust2`.
//!
//! We write **version 8** (the format of rosbag2 in Iron, and what Python `rosbags` writes):
//! `offered_qos_profiles` is a YAML *string* holding the serialized profile list, the same string
//! as the MCAP channel metadata; `type_description_hash` is the type's RIHS01 hash
//! ([`crate::rihs01`]) or empty; `ros_distro` and
//! `custom_data` are present. Reading accepts versions 4 to 9 (in version 9, Jazzy, the QoS
//! profiles are a YAML list instead of a string; the reader does not need them).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use yaml_rust2::{Yaml, YamlLoader};

use crate::error::Error;

/// The metadata.yaml version this crate writes.
pub const METADATA_VERSION: i64 = 8;

/// The `ros_distro` written into metadata.yaml: the distro whose rosbag2 writes version 8 with
/// numeric QoS enums, as we do.
pub const ROS_DISTRO: &str = "iron";

/// The largest metadata.yaml the reader parses.
const MAX_METADATA_BYTES: u64 = 16 << 20;

/// One topic's line in `topics_with_message_count`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicMetadata {
    /// Topic name, e.g. `/tactile/probe`.
    pub name: String,
    /// ROS type, e.g. `graspbag_msgs/msg/TactileProbe`.
    pub type_name: String,
    /// Always `cdr` for what we write.
    pub serialization_format: String,
    /// The serialized QoS profile list (empty when unknown; in a version-9 file, re-emitted
    /// from its YAML list form is not attempted and this is empty).
    pub offered_qos_profiles: String,
    /// RIHS01 type hash, or empty.
    pub type_description_hash: String,
    /// Messages on the topic, over all files.
    pub message_count: u64,
}

/// One entry of `files`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileMetadata {
    /// File name relative to the bag directory.
    pub path: String,
    /// Log time of the file's first message, ns since the epoch.
    pub starting_time_ns: u64,
    /// Last minus first log time in the file, ns.
    pub duration_ns: u64,
    /// Messages in the file.
    pub message_count: u64,
}

/// The content of `rosbag2_bagfile_information`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMetadata {
    /// Format version.
    pub version: i64,
    /// Storage plugin: `mcap` for what we read and write.
    pub storage_identifier: String,
    /// Last minus first log time, ns.
    pub duration_ns: u64,
    /// First log time, ns since the epoch.
    pub starting_time_ns: u64,
    /// All messages.
    pub message_count: u64,
    /// Per-topic metadata and counts.
    pub topics: Vec<TopicMetadata>,
    /// `""`, or `zstd` with a compression mode.
    pub compression_format: String,
    /// `""`, `FILE` or `MESSAGE` (the reader refuses the latter two).
    pub compression_mode: String,
    /// The storage files in order (split bags have several).
    pub relative_file_paths: Vec<String>,
    /// Per-file information (version ≥ 5).
    pub files: Vec<FileMetadata>,
    /// Free string pairs.
    pub custom_data: BTreeMap<String, String>,
    /// The ROS distribution that wrote the bag.
    pub ros_distro: String,
}

impl BagMetadata {
    /// Serializes as rosbag2 lays metadata.yaml out (two-space indents, block style); strings
    /// are double-quoted YAML scalars so that any topic name or QoS text survives.
    pub fn to_yaml(&self) -> String {
        let mut y = String::new();
        let q = quote;
        // `write!` into a String cannot fail.
        let _ = writeln!(y, "rosbag2_bagfile_information:");
        let _ = writeln!(y, "  version: {}", self.version);
        let _ = writeln!(y, "  storage_identifier: {}", q(&self.storage_identifier));
        let _ = writeln!(y, "  duration:");
        let _ = writeln!(y, "    nanoseconds: {}", self.duration_ns);
        let _ = writeln!(y, "  starting_time:");
        let _ = writeln!(y, "    nanoseconds_since_epoch: {}", self.starting_time_ns);
        let _ = writeln!(y, "  message_count: {}", self.message_count);
        if self.topics.is_empty() {
            let _ = writeln!(y, "  topics_with_message_count: []");
        } else {
            let _ = writeln!(y, "  topics_with_message_count:");
        }
        for t in &self.topics {
            let _ = writeln!(y, "    - topic_metadata:");
            let _ = writeln!(y, "        name: {}", q(&t.name));
            let _ = writeln!(y, "        type: {}", q(&t.type_name));
            let _ = writeln!(
                y,
                "        serialization_format: {}",
                q(&t.serialization_format)
            );
            let _ = writeln!(
                y,
                "        offered_qos_profiles: {}",
                q(&t.offered_qos_profiles)
            );
            let _ = writeln!(
                y,
                "        type_description_hash: {}",
                q(&t.type_description_hash)
            );
            let _ = writeln!(y, "      message_count: {}", t.message_count);
        }
        let _ = writeln!(y, "  compression_format: {}", q(&self.compression_format));
        let _ = writeln!(y, "  compression_mode: {}", q(&self.compression_mode));
        if self.relative_file_paths.is_empty() {
            let _ = writeln!(y, "  relative_file_paths: []");
        } else {
            let _ = writeln!(y, "  relative_file_paths:");
        }
        for p in &self.relative_file_paths {
            let _ = writeln!(y, "    - {}", q(p));
        }
        if self.files.is_empty() {
            let _ = writeln!(y, "  files: []");
        } else {
            let _ = writeln!(y, "  files:");
        }
        for f in &self.files {
            let _ = writeln!(y, "    - path: {}", q(&f.path));
            let _ = writeln!(y, "      starting_time:");
            let _ = writeln!(y, "        nanoseconds_since_epoch: {}", f.starting_time_ns);
            let _ = writeln!(y, "      duration:");
            let _ = writeln!(y, "        nanoseconds: {}", f.duration_ns);
            let _ = writeln!(y, "      message_count: {}", f.message_count);
        }
        if self.custom_data.is_empty() {
            let _ = writeln!(y, "  custom_data: {{}}");
        } else {
            let _ = writeln!(y, "  custom_data:");
        }
        for (k, v) in &self.custom_data {
            let _ = writeln!(y, "    {}: {}", q(k), q(v));
        }
        let _ = writeln!(y, "  ros_distro: {}", q(&self.ros_distro));
        y
    }

    /// Reads and parses `path` (a metadata.yaml).
    pub fn read(path: &Path) -> Result<Self, Error> {
        // A special file is refused by kind, and bytes are counted as read (issue 17.10).
        let text = crate::input::read_to_string_capped(path, MAX_METADATA_BYTES).map_err(|e| {
            match e.kind() {
                std::io::ErrorKind::InvalidData | std::io::ErrorKind::FileTooLarge => {
                    Error::Metadata {
                        path: path.to_path_buf(),
                        what: e.to_string(),
                    }
                }
                _ => Error::io(path, e),
            }
        })?;
        Self::parse(&text).map_err(|what| Error::Metadata {
            path: path.to_path_buf(),
            what,
        })
    }

    /// Parses metadata.yaml text; the error says what is wrong, and where.
    pub fn parse(text: &str) -> Result<Self, String> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| format!("YAML syntax: {e}"))?;
        let doc = docs.first().ok_or("empty document")?;
        let info = &doc["rosbag2_bagfile_information"];
        if info.as_hash().is_none() {
            return Err("no rosbag2_bagfile_information mapping".to_string());
        }
        let version = req_int(info, "version", "version")?;
        if !(1..=9).contains(&version) {
            return Err(format!("version: expected 1 to 9, got {version}"));
        }
        let storage_identifier = req_str(info, "storage_identifier", "storage_identifier")?;
        let relative_file_paths = match &info["relative_file_paths"] {
            Yaml::Array(items) => items
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    v.as_str()
                        .map(str::to_string)
                        .ok_or_else(|| format!("relative_file_paths[{i}]: expected a string"))
                })
                .collect::<Result<Vec<_>, _>>()?,
            Yaml::BadValue | Yaml::Null => {
                return Err("relative_file_paths: missing".to_string());
            }
            _ => return Err("relative_file_paths: expected a list".to_string()),
        };
        let mut topics = Vec::new();
        if let Yaml::Array(items) = &info["topics_with_message_count"] {
            for (i, t) in items.iter().enumerate() {
                let key = |k: &str| format!("topics_with_message_count[{i}].{k}");
                let md = &t["topic_metadata"];
                topics.push(TopicMetadata {
                    name: req_str(md, "name", &key("topic_metadata.name"))?,
                    type_name: req_str(md, "type", &key("topic_metadata.type"))?,
                    serialization_format: opt_str(md, "serialization_format").unwrap_or_default(),
                    offered_qos_profiles: opt_str(md, "offered_qos_profiles").unwrap_or_default(),
                    type_description_hash: opt_str(md, "type_description_hash").unwrap_or_default(),
                    message_count: opt_uint(t, "message_count", &key("message_count"))?
                        .unwrap_or(0),
                });
            }
        }
        let mut files = Vec::new();
        if let Yaml::Array(items) = &info["files"] {
            for (i, f) in items.iter().enumerate() {
                let key = |k: &str| format!("files[{i}].{k}");
                files.push(FileMetadata {
                    path: req_str(f, "path", &key("path"))?,
                    starting_time_ns: opt_uint(
                        &f["starting_time"],
                        "nanoseconds_since_epoch",
                        &key("starting_time.nanoseconds_since_epoch"),
                    )?
                    .unwrap_or(0),
                    duration_ns: opt_uint(
                        &f["duration"],
                        "nanoseconds",
                        &key("duration.nanoseconds"),
                    )?
                    .unwrap_or(0),
                    message_count: opt_uint(f, "message_count", &key("message_count"))?
                        .unwrap_or(0),
                });
            }
        }
        let mut custom_data = BTreeMap::new();
        if let Yaml::Hash(h) = &info["custom_data"] {
            for (k, v) in h {
                if let (Some(k), Some(v)) = (scalar(k), scalar(v)) {
                    custom_data.insert(k, v);
                }
            }
        }
        Ok(BagMetadata {
            version,
            storage_identifier,
            duration_ns: opt_uint(&info["duration"], "nanoseconds", "duration.nanoseconds")?
                .unwrap_or(0),
            starting_time_ns: opt_uint(
                &info["starting_time"],
                "nanoseconds_since_epoch",
                "starting_time.nanoseconds_since_epoch",
            )?
            .unwrap_or(0),
            message_count: opt_uint(info, "message_count", "message_count")?.unwrap_or(0),
            topics,
            compression_format: opt_str(info, "compression_format").unwrap_or_default(),
            compression_mode: opt_str(info, "compression_mode").unwrap_or_default(),
            relative_file_paths,
            files,
            custom_data,
            ros_distro: opt_str(info, "ros_distro").unwrap_or_default(),
        })
    }
}

fn scalar(y: &Yaml) -> Option<String> {
    match y {
        Yaml::String(s) | Yaml::Real(s) => Some(s.clone()),
        Yaml::Integer(i) => Some(i.to_string()),
        Yaml::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

fn opt_str(map: &Yaml, key: &str) -> Option<String> {
    scalar(&map[key])
}

fn req_str(map: &Yaml, key: &str, name: &str) -> Result<String, String> {
    match &map[key] {
        Yaml::BadValue => Err(format!("{name}: missing")),
        y => scalar(y).ok_or_else(|| format!("{name}: expected a string")),
    }
}

fn req_int(map: &Yaml, key: &str, name: &str) -> Result<i64, String> {
    match &map[key] {
        Yaml::BadValue => Err(format!("{name}: missing")),
        Yaml::Integer(i) => Ok(*i),
        _ => Err(format!("{name}: expected an integer")),
    }
}

fn opt_uint(map: &Yaml, key: &str, name: &str) -> Result<Option<u64>, String> {
    match &map[key] {
        Yaml::BadValue | Yaml::Null => Ok(None),
        Yaml::Integer(i) => u64::try_from(*i)
            .map(Some)
            .map_err(|_| format!("{name}: expected a non-negative integer, got {i}")),
        // Counts beyond i64 arrive as reals or strings; accept them when they are integers.
        Yaml::Real(s) | Yaml::String(s) => s
            .parse::<u64>()
            .map(Some)
            .map_err(|_| format!("{name}: expected a non-negative integer, got {s:?}")),
        _ => Err(format!("{name}: expected an integer")),
    }
}

/// A double-quoted YAML scalar.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if (c as u32) < 0x20 || c == '\u{7f}' => {
                let _ = write!(out, "\\x{:02x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> BagMetadata {
        BagMetadata {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            duration_ns: 1_500,
            starting_time_ns: 1_700_000_000_000_000_000,
            message_count: 3,
            topics: vec![TopicMetadata {
                name: "/tactile/probe".into(),
                type_name: "graspbag_msgs/msg/TactileProbe".into(),
                serialization_format: "cdr".into(),
                offered_qos_profiles: crate::bag::DEFAULT_QOS_PROFILES.into(),
                type_description_hash: String::new(),
                message_count: 3,
            }],
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec!["bag_0.mcap".into()],
            files: vec![FileMetadata {
                path: "bag_0.mcap".into(),
                starting_time_ns: 1_700_000_000_000_000_000,
                duration_ns: 1_500,
                message_count: 3,
            }],
            custom_data: BTreeMap::from([("key \"q\"".into(), "v\u{1}é".into())]),
            ros_distro: ROS_DISTRO.into(),
        }
    }

    #[test]
    fn written_metadata_parses_back_identically() {
        let md = sample();
        let text = md.to_yaml();
        assert!(text.contains("  version: 8\n"), "{text}");
        assert!(
            text.contains(r#"offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n"#),
            "{text}"
        );
        assert_eq!(BagMetadata::parse(&text).unwrap(), md);
    }

    #[test]
    fn empty_lists_parse_back() {
        let mut md = sample();
        md.topics.clear();
        md.files.clear();
        md.custom_data.clear();
        md.relative_file_paths.clear();
        assert_eq!(BagMetadata::parse(&md.to_yaml()).unwrap(), md);
    }

    #[test]
    fn reads_a_humble_version_5_file() {
        let text = r#"rosbag2_bagfile_information:
  version: 5
  storage_identifier: mcap
  duration:
    nanoseconds: 15619166916
  starting_time:
    nanoseconds_since_epoch: 1702109372283709030
  message_count: 144
  topics_with_message_count:
    - topic_metadata:
        name: /turtle1/cmd_vel
        type: geometry_msgs/msg/Twist
        serialization_format: cdr
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
      message_count: 144
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - rosbag2_2023_12_09-09_09_20_0.mcap
  files:
    - path: rosbag2_2023_12_09-09_09_20_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1702109372283709030
      duration:
        nanoseconds: 15619166916
      message_count: 144
"#;
        let md = BagMetadata::parse(text).unwrap();
        assert_eq!(md.version, 5);
        assert_eq!(md.topics[0].name, "/turtle1/cmd_vel");
        assert_eq!(md.topics[0].message_count, 144);
        assert_eq!(
            md.relative_file_paths,
            vec!["rosbag2_2023_12_09-09_09_20_0.mcap"]
        );
        assert_eq!(md.files[0].duration_ns, 15619166916);
    }

    #[test]
    fn errors_name_what_is_wrong() {
        let err = BagMetadata::parse("rosbag2_bagfile_information: [").unwrap_err();
        assert!(err.starts_with("YAML syntax"), "{err}");
        let err = BagMetadata::parse("rosbag2_bagfile_information:\n  version: 8\n").unwrap_err();
        assert_eq!(err, "storage_identifier: missing");
        let err = BagMetadata::parse(
            "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n",
        )
        .unwrap_err();
        assert_eq!(err, "relative_file_paths: missing");
        let err = BagMetadata::parse("other: 1\n").unwrap_err();
        assert!(err.contains("rosbag2_bagfile_information"), "{err}");
    }
}
