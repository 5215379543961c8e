//! Recordings of protocol trials (docs/design.md §2a) written with the schemas [`Recorder`], for the
//! ingest tests and the ingest benchmark (`benches/ingest.rs` includes this file).

use std::collections::BTreeMap;
use std::path::Path;

use schemas::bag::{ChannelId, RecordOptions, Recorder};
use schemas::msgs::{
    Contact, ControllerEvent, Header, ObjectDescription, Point, Pose, Quaternion, RosMessage,
    TactileProbe, Time, TrialEvent, Vector3,
};
use schemas::topics::{Channels, Topics};

/// A recording being written, with a clock for log times: each message 1 µs after the one
/// before, its header stamped 1 µs after that.
pub struct Rec {
    pub rec: Recorder,
    /// The three topics' channels.
    pub ch: Channels,
    /// Log time of the last message written (ns).
    pub t: u64,
    /// Log times of (first, last) message per trial, as written.
    pub spans: BTreeMap<u32, (u64, u64)>,
}

impl Rec {
    /// A recording at `path` of the three topics, with a `graspbag` metadata record.
    pub fn create(path: &Path, options: RecordOptions) -> Rec {
        let mut rec = Recorder::create(path, options).unwrap();
        let ch = Topics::default().add_channels(&mut rec).unwrap();
        let mut metadata = BTreeMap::new();
        metadata.insert("hand".to_string(), r#"{"fingers":3}"#.to_string());
        metadata.insert("controller".to_string(), r#"{"delta":0.01}"#.to_string());
        rec.set_metadata("graspbag", metadata).unwrap();
        Rec {
            rec,
            ch,
            t: 1_000_000_000,
            spans: BTreeMap::new(),
        }
    }

    pub fn new(path: &Path) -> Rec {
        Rec::create(path, RecordOptions::default())
    }

    /// Writes `payload` on `channel` at the next log time, as a message of trial `trial_id`.
    pub fn put(&mut self, channel: ChannelId, trial_id: u32, payload: &[u8]) {
        self.t += 1_000;
        let t = self.t;
        self.rec.write(channel, t, t, payload).unwrap();
        let span = self.spans.entry(trial_id).or_insert((t, t));
        span.1 = t;
    }

    /// The header of the next message.
    pub fn header(&self) -> Header {
        header(self.t + 1_000)
    }

    pub fn started(&mut self, trial_id: u32) {
        let m = TrialEvent {
            header: self.header(),
            trial_id,
            event: TrialEvent::STARTED,
            object: object(),
            mu0: f64::NAN,
            score: f64::NAN,
            end_reason: String::new(),
        };
        self.put(self.ch.trial, trial_id, &m.to_cdr());
    }

    pub fn ended(&mut self, trial_id: u32, mu0: f64, reason: &str) {
        let m = TrialEvent {
            header: self.header(),
            trial_id,
            event: TrialEvent::ENDED,
            object: ObjectDescription::default(),
            mu0,
            score: if mu0.is_nan() {
                f64::NAN
            } else {
                (1.0 - mu0).max(0.0)
            },
            end_reason: reason.into(),
        };
        self.put(self.ch.trial, trial_id, &m.to_cdr());
    }

    pub fn controller(&mut self, trial_id: u32, k: u32, event: u8, set: &str) {
        let m = ControllerEvent {
            header: self.header(),
            trial_id,
            probe_index: k,
            event,
            contact_set: set.into(),
        };
        self.put(self.ch.controller, trial_id, &m.to_cdr());
    }

    /// Probe `k` of trial `trial_id`, stamped as the next message.
    pub fn probe_msg(&self, trial_id: u32, k: u32) -> TactileProbe {
        TactileProbe {
            header: self.header(),
            ..probe_msg(trial_id, k)
        }
    }

    pub fn probe(&mut self, trial_id: u32, k: u32) {
        let m = self.probe_msg(trial_id, k);
        self.put(self.ch.probe, trial_id, &m.to_cdr());
    }

    /// A protocol trial (§2a): STARTED, ACTIVATED T1 at 0, probes 0..n, CONVERGED at
    /// `converge`, ENDED.
    pub fn trial(&mut self, trial_id: u32, n: u32, converge: Option<u32>, mu0: f64) {
        self.started(trial_id);
        self.controller(trial_id, 0, ControllerEvent::ACTIVATED, "T1");
        for k in 0..n {
            self.probe(trial_id, k);
            if converge == Some(k) {
                self.controller(trial_id, k, ControllerEvent::CONVERGED, "T1");
            }
        }
        let reason = if converge.is_some() {
            "terminated"
        } else {
            "probe_limit"
        };
        self.ended(trial_id, mu0, reason);
    }

    /// Finishes the recording; the log-time span of each trial.
    pub fn finish(self) -> BTreeMap<u32, (u64, u64)> {
        self.rec.finish().unwrap();
        self.spans
    }
}

/// A header in the hand frame.
pub fn header(stamp_ns: u64) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns as i64),
        frame_id: "hand".into(),
    }
}

/// Probe `k` of trial `trial_id` (stamped 1 s after the epoch): [`contacts`]`(k)`.
pub fn probe_msg(trial_id: u32, k: u32) -> TactileProbe {
    TactileProbe {
        header: header(1_000_000_000),
        trial_id,
        probe_index: k,
        contacts: contacts(k),
    }
}

/// A cylinder of radius 0.03 and height 0.1, 0.12 above the hand.
pub fn object() -> ObjectDescription {
    ObjectDescription {
        label: "cylinder".into(),
        dimensions: vec![0.03, 0.1],
        pose: Pose {
            position: Point {
                x: 0.0,
                y: 0.0,
                z: 0.12,
            },
            orientation: Quaternion::default(),
        },
        mesh_uri: String::new(),
    }
}

/// Three fingers on a cylinder of radius 0.03, the thumb drifting with `k`.
pub fn contacts(k: u32) -> Vec<Contact> {
    let at = |finger: u8, angle: f64| {
        let (s, c) = angle.sin_cos();
        Contact {
            finger,
            in_contact: true,
            position: Point {
                x: 0.03 * c,
                y: 0.03 * s,
                z: 0.0,
            },
            normal: Vector3 { x: c, y: s, z: 0.0 },
            normal_force: 0.07,
        }
    };
    vec![
        at(0, std::f64::consts::PI + 0.3 / (1.0 + k as f64)),
        at(1, 0.2),
        at(2, -0.4),
    ]
}
