//! The generated part of the seed corpus (`corpus/<target>/gen-*`), rewritten by
//! `cargo test --release -- --ignored write_corpus`. The other files are copies of fixtures, named
//! in README.md.

use std::path::Path;

use schemas::bag::RecordOptions;
use schemas::cdr::Endianness;
use schemas::msgs::{
    Contact, ControllerEvent, Header, ObjectDescription, Point, Pose, Quaternion, RosMessage,
    TactileProbe, Time, TrialEvent, Vector3,
};

use crate::seed;

/// Every type whose schema text seeds `ros2msg_schema`.
const TYPES: &[&str] = &[
    "graspbag_msgs/msg/TactileProbe",
    "graspbag_msgs/msg/ControllerEvent",
    "graspbag_msgs/msg/TrialEvent",
    "graspbag_msgs/msg/Contact",
    "graspbag_msgs/msg/ObjectDescription",
    "std_msgs/msg/Header",
    "geometry_msgs/msg/Pose",
];

/// Schema texts with what our own types lack: bounds, fixed arrays, constants, wstring,
/// defaults, an empty type, a bare `Header` (ROS 1 habit), Time without a section.
const EDGE_SCHEMA: &str = "test_msgs/msg/Edge\0\
# every kind of field
string<=8 bounded
wstring wide
wstring<=4 wide_bounded
uint8[3] octets
byte[] bytes
char c
int16[<=2] shorts
float32[2] pair
bool flag true
int32 N=-7
string GREETING=\"hi # not a comment\"
float64 x 1.5
Header header
builtin_interfaces/Time stamp
test_msgs/Empty[2] empties
test_msgs/Empty[<=3] more_empties
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: test_msgs/Empty
";

fn probe() -> TactileProbe {
    TactileProbe {
        header: Header {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 5,
            },
            frame_id: "hand".into(),
        },
        trial_id: 3,
        probe_index: 1,
        contacts: vec![
            Contact {
                finger: Contact::FINGER_T,
                in_contact: true,
                position: Point {
                    x: 0.02,
                    y: 0.0,
                    z: 0.1,
                },
                normal: Vector3 {
                    x: 1.0,
                    y: 0.0,
                    z: 0.0,
                },
                normal_force: 0.08,
            },
            Contact {
                finger: Contact::FINGER_1,
                in_contact: false,
                ..Contact::default()
            },
        ],
    }
}

fn controller() -> ControllerEvent {
    ControllerEvent {
        header: Header::default(),
        trial_id: 3,
        probe_index: 2,
        event: ControllerEvent::CONVERGED,
        contact_set: "T12".into(),
    }
}

fn object() -> ObjectDescription {
    ObjectDescription {
        label: "prism".into(),
        dimensions: vec![0.03, 0.04, 0.05, 0.1],
        pose: Pose {
            position: Point {
                x: 0.0,
                y: 0.01,
                z: 0.1,
            },
            orientation: Quaternion::default(),
        },
        mesh_uri: String::new(),
    }
}

fn trial(event: u8) -> TrialEvent {
    TrialEvent {
        header: Header::default(),
        trial_id: 3,
        event,
        object: if event == TrialEvent::STARTED {
            object()
        } else {
            ObjectDescription::default()
        },
        mu0: if event == TrialEvent::ENDED {
            0.25
        } else {
            f64::NAN
        },
        score: if event == TrialEvent::ENDED {
            0.75
        } else {
            f64::NAN
        },
        end_reason: if event == TrialEvent::ENDED {
            "terminated".into()
        } else {
            String::new()
        },
    }
}

/// A schema text as older writers stored it: comments and blank lines stripped.
fn stripped(text: &str) -> String {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim_end())
        .filter(|l| !l.is_empty())
        .map(|l| format!("{l}\n"))
        .collect()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).expect("creating a corpus directory");
    crate::write_file(dir.join(name), bytes).expect("writing a corpus file");
}

fn short(type_name: &str) -> &str {
    type_name.rsplit('/').next().unwrap_or(type_name)
}

/// Writes the generated corpus files under `corpus` (one directory per target).
pub fn write_generated(corpus: &Path) {
    // ros2msg_schema: `type \0 schema text [\0 payload]`.
    let dir = corpus.join("ros2msg_schema");
    for ty in TYPES {
        let text = schemas::msgs::schema_text(ty).expect("our type");
        write(
            &dir,
            &format!("gen-{}.rosbag2", short(ty)),
            format!("{ty}\0{text}").as_bytes(),
        );
    }
    for ty in [
        "graspbag_msgs/msg/TactileProbe",
        "graspbag_msgs/msg/TrialEvent",
    ] {
        let text = stripped(&schemas::msgs::schema_text(ty).expect("our type"));
        write(
            &dir,
            &format!("gen-{}.stripped", short(ty)),
            format!("{ty}\0{text}").as_bytes(),
        );
    }
    let mut with_payload = format!(
        "{}\0{}\0",
        TactileProbe::TYPE_NAME,
        TactileProbe::schema_text()
    )
    .into_bytes();
    with_payload.extend_from_slice(&probe().to_cdr());
    write(&dir, "gen-TactileProbe.with-payload", &with_payload);
    write(&dir, "gen-edge.msg", EDGE_SCHEMA.as_bytes());
    write(
        &dir,
        "gen-default-name.msg",
        TactileProbe::schema_text().as_bytes(),
    );

    // cdr: real payloads of every type, both byte orders for two of them.
    let dir = corpus.join("cdr");
    write(&dir, "gen-TactileProbe.le", &probe().to_cdr());
    write(
        &dir,
        "gen-TactileProbe.be",
        &probe().to_cdr_with(Endianness::Big),
    );
    write(&dir, "gen-ControllerEvent.le", &controller().to_cdr());
    write(
        &dir,
        "gen-TrialEvent-started.be",
        &trial(TrialEvent::STARTED).to_cdr_with(Endianness::Big),
    );
    write(
        &dir,
        "gen-TrialEvent-ended.le",
        &trial(TrialEvent::ENDED).to_cdr(),
    );
    write(&dir, "gen-Contact.le", &probe().contacts[0].to_cdr());
    let hand = schemas::msgs::HandJoints {
        header: probe().header,
        trial_id: 2,
        probe_index: 5,
        name: vec!["t_abduction".into(), "f1_distal".into()],
        position: vec![0.25, -1.5],
        clamped: vec![true, false, true],
    };
    write(&dir, "gen-HandJoints.le", &hand.to_cdr());
    write(
        &dir,
        "gen-HandJoints.be",
        &hand.to_cdr_with(Endianness::Big),
    );
    write(&dir, "gen-ObjectDescription.le", &object().to_cdr());

    // mcap_to_tables: the seed session, uncompressed (readable with a hex editor) and zstd.
    let dir = corpus.join("mcap_to_tables");
    std::fs::create_dir_all(&dir).expect("creating a corpus directory");
    seed::write_seed_mcap(
        &dir.join("gen-seed-plain.mcap"),
        RecordOptions::default()
            .with_chunk_size(1024)
            .with_compression(None),
    );
    seed::write_seed_mcap(&dir.join("gen-seed-zstd.mcap"), RecordOptions::default());

    // mcap_mutated: each seed unedited, and a few edits that are known to reach the damage paths.
    let dir = corpus.join("mcap_mutated");
    for (i, s) in seed::seeds().iter().enumerate() {
        let _ = s.name;
        write(&dir, &format!("gen-seed{i}"), &[i as u8]);
    }
    // Seed 3 (uncompressed, CRCs 0): record 5's length 0xFFFFFFFF; truncated at 3/4.
    write(&dir, "gen-seed3-len-ffffffff", &[3, 3, 5, 0, 12]);
    write(&dir, "gen-seed3-truncated", &[3, 2, 0x00, 0xC0, 0]);
    // Seed 0: the second chunk dropped; a record duplicated; two records swapped.
    write(
        &dir,
        "gen-seed0-edits",
        &[0, 7, 2, 0, 0, 8, 4, 0, 0, 9, 1, 6, 0],
    );
    // Seed 5 (no summary): a u32 0x80000000 in a message body.
    write(&dir, "gen-seed5-len-80000000", &[5, 4, 9, 26, 11]);

    // bag_metadata: the seed bag's metadata.yaml.
    let dir = corpus.join("bag_metadata");
    write(
        &dir,
        "gen-seed-metadata.yaml",
        seed::seed_metadata_yaml().as_bytes(),
    );
}
