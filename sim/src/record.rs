//! Trials to messages: the recording protocol of docs/design.md §2a, written with the rosbag2
//! [`Recorder`] of `schemas`.
//!
//! Stamps are simulated, not wall-clock, so a recording is a pure function of its trials: trial
//! `i` starts at [`STAMP_ORIGIN_NS`] + i · [`TRIAL_SPACING_NS`] and its probes follow every
//! [`PROBE_PERIOD_NS`]; each message's log time is its header stamp. Events that share a probe
//! are 1 µs apart in protocol order.

use std::collections::BTreeMap;
use std::path::Path;

use grasp::contact::Contact as GraspContact;
use grasp::log::{ControllerEventKind, protocol_events};
use grasp::trial::TrialRecord;
use schemas::bag::{RecordOptions, Recorder, RecordingSummary};
use schemas::error::Error as BagError;
use schemas::msgs::{
    Contact, ControllerEvent, HandJoints, Header, ObjectDescription, Point, Pose, Quaternion,
    RosMessage, TactileProbe, Time, TrialEvent, Vector3,
};
use schemas::topics::{self, Channels, Topics};

/// Stamp of trial 0's STARTED: 2026-01-01T00:00:00Z.
pub const STAMP_ORIGIN_NS: i64 = 1_767_225_600_000_000_000;
/// Time between the starts of consecutive trial ids (60 s, more than 50 probes take).
pub const TRIAL_SPACING_NS: i64 = 60_000_000_000;
/// Time between probes (100 ms).
pub const PROBE_PERIOD_NS: i64 = 100_000_000;
/// The frame every message is expressed in.
pub const HAND_FRAME: &str = "hand";

const MICRO: i64 = 1_000;

/// One message of a trial: topic, stamp (ns) and CDR payload.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialMessage {
    /// Topic name (the defaults of [`schemas::topics`]).
    pub topic: &'static str,
    /// Header stamp and log time (ns since the epoch).
    pub stamp_ns: i64,
    /// The message.
    pub message: Message,
}

/// A message of the recording protocol.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// On `/grasp/trial`.
    Trial(TrialEvent),
    /// On `/grasp/controller`.
    Controller(ControllerEvent),
    /// On `/tactile/probe`.
    Probe(TactileProbe),
    /// On `/hand/joints`: a hand of kinematic chains before each probe (not a protocol topic:
    /// readers of the protocol skip it).
    Hand(HandJoints),
}

impl Message {
    /// Little-endian CDR bytes.
    pub fn to_cdr(&self) -> Vec<u8> {
        match self {
            Message::Trial(m) => m.to_cdr(),
            Message::Controller(m) => m.to_cdr(),
            Message::Probe(m) => m.to_cdr(),
            Message::Hand(m) => m.to_cdr(),
        }
    }
}

fn header(stamp_ns: i64) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns),
        frame_id: HAND_FRAME.to_owned(),
    }
}

fn contact_msg(c: &GraspContact) -> Contact {
    Contact {
        finger: c.finger.id(),
        in_contact: c.in_contact,
        position: Point {
            x: c.position.x,
            y: c.position.y,
            z: c.position.z,
        },
        normal: Vector3 {
            x: c.normal.x,
            y: c.normal.y,
            z: c.normal.z,
        },
        normal_force: c.normal_force,
    }
}

fn object_msg(record: &TrialRecord) -> ObjectDescription {
    let o = &record.object;
    let t = o.pose.translation.vector;
    let q = o.pose.rotation.coords; // x, y, z, w
    ObjectDescription {
        label: o.label.clone(),
        dimensions: o.dimensions.clone(),
        pose: Pose {
            position: Point {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            orientation: Quaternion {
                x: q.x,
                y: q.y,
                z: q.z,
                w: q.w,
            },
        },
        mesh_uri: o.mesh_uri.clone(),
    }
}

fn controller_event(
    trial_id: u32,
    probe_index: u32,
    event: u8,
    set: &str,
    stamp_ns: i64,
) -> Message {
    Message::Controller(ControllerEvent {
        header: header(stamp_ns),
        trial_id,
        probe_index,
        event,
        contact_set: set.to_owned(),
    })
}

/// The messages of one trial in protocol order (docs/design.md §2a), with their stamps.
pub fn trial_messages(record: &TrialRecord) -> Vec<TrialMessage> {
    let id = record.trial_id;
    let t0 = STAMP_ORIGIN_NS + i64::from(id) * TRIAL_SPACING_NS;
    let probe_stamp = |k: usize| t0 + PROBE_PERIOD_NS * (k as i64 + 1);
    let mut out = Vec::with_capacity(record.steps.len() + 4);
    out.push(TrialMessage {
        topic: topics::TRIAL,
        stamp_ns: t0,
        message: Message::Trial(TrialEvent {
            header: header(t0),
            trial_id: id,
            event: TrialEvent::STARTED,
            object: object_msg(record),
            mu0: f64::NAN,
            score: f64::NAN,
            end_reason: String::new(),
        }),
    });
    // The controller events are grasp::log's (what the readback reads), each published just
    // after the probe it follows: ACTIVATED at 0 before probe 0, CONVERGED(k) 1 µs after probe
    // k, ACTIVATED(k + 1) 2 µs after it.
    let events = protocol_events(record);
    let controller = |e: &grasp::log::ControllerEvent, stamp_ns: i64| TrialMessage {
        topic: topics::CONTROLLER,
        stamp_ns,
        message: controller_event(
            id,
            e.probe_index,
            match e.kind {
                ControllerEventKind::Activated => ControllerEvent::ACTIVATED,
                ControllerEventKind::Converged => ControllerEvent::CONVERGED,
            },
            e.contact_set.as_str(),
            stamp_ns,
        ),
    };
    let first_probe = record.steps.first().map(|s| s.observation.probe_index);
    for e in events
        .iter()
        .filter(|e| e.kind == ControllerEventKind::Activated && Some(e.probe_index) == first_probe)
    {
        out.push(controller(e, t0 + MICRO));
    }
    for (k, step) in record.steps.iter().enumerate() {
        let t = probe_stamp(k);
        let probe_index = step.observation.probe_index;
        if let Some(hand) = &step.hand {
            out.push(TrialMessage {
                topic: HandJoints::DEFAULT_TOPIC,
                stamp_ns: t - MICRO,
                message: Message::Hand(HandJoints {
                    header: header(t - MICRO),
                    trial_id: id,
                    probe_index,
                    name: hand.names.to_vec(),
                    position: hand.positions.clone(),
                    clamped: hand.clamped.to_vec(),
                }),
            });
        }
        out.push(TrialMessage {
            topic: topics::PROBE,
            stamp_ns: t,
            message: Message::Probe(TactileProbe {
                header: header(t),
                trial_id: id,
                probe_index,
                contacts: step.contacts.iter().map(contact_msg).collect(),
            }),
        });
        for e in &events {
            match e.kind {
                ControllerEventKind::Converged if e.probe_index == probe_index => {
                    out.push(controller(e, t + MICRO));
                }
                ControllerEventKind::Activated if e.probe_index == probe_index + 1 => {
                    out.push(controller(e, t + 2 * MICRO));
                }
                _ => {}
            }
        }
    }
    let t_end = probe_stamp(record.steps.len().saturating_sub(1)) + 3 * MICRO;
    let outcome = &record.outcome;
    // μ0: None with a number score is infinite; a NaN score means it was not computed.
    let mu0 = match outcome.mu0 {
        Some(m) => m,
        None if outcome.score.is_nan() => f64::NAN,
        None => f64::INFINITY,
    };
    out.push(TrialMessage {
        topic: topics::TRIAL,
        stamp_ns: t_end,
        message: Message::Trial(TrialEvent {
            header: header(t_end),
            trial_id: id,
            event: TrialEvent::ENDED,
            object: ObjectDescription::default(),
            mu0,
            score: outcome.score,
            end_reason: outcome.end_reason.as_str().to_owned(),
        }),
    });
    out
}

/// Writes `trials` (in the order given) as one rosbag2 directory at `dir`, with the `graspbag`
/// metadata record. Atomic: nothing is left at `dir` if it fails.
pub fn record_session(
    dir: &Path,
    trials: &[TrialRecord],
    metadata: BTreeMap<String, String>,
) -> Result<RecordingSummary, BagError> {
    let mut recorder = Recorder::create_bag(dir, RecordOptions::default())?;
    let channels = Topics::default().add_channels(&mut recorder)?;
    recorder.set_metadata("graspbag", metadata)?;
    write_trials(&mut recorder, channels, trials)?;
    recorder.finish()
}

/// Writes `trials` on the three protocol topics' `channels` of `recorder`, in the order given,
/// log time = header stamp; a hand of kinematic chains on `/hand/joints`, a channel added when
/// the first such message comes (call it once per recorder).
pub fn write_trials(
    recorder: &mut Recorder,
    channels: Channels,
    trials: &[TrialRecord],
) -> Result<(), BagError> {
    let mut hand = None;
    for record in trials {
        for m in trial_messages(record) {
            let channel = match m.message {
                Message::Trial(_) => channels.trial,
                Message::Controller(_) => channels.controller,
                Message::Probe(_) => channels.probe,
                Message::Hand(_) => match hand {
                    Some(channel) => channel,
                    None => *hand.insert(
                        recorder.add_message_channel::<HandJoints>(HandJoints::DEFAULT_TOPIC)?,
                    ),
                },
            };
            let t = u64::try_from(m.stamp_ns).unwrap_or(0);
            recorder.write(channel, t, t, &m.message.to_cdr())?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp::policies::Explore;
    use grasp::trial::Action;
    use grasp::trial::{Environment, TrialSpec};
    use schemas::bag::{BagReader, Event, ReadOptions};
    use schemas::msgs::HandJoints;
    use schemas::msgs::TypedDecoder;

    use crate::{SimSettings, Simulator};

    fn trials(n: u32) -> (Simulator, Vec<TrialRecord>) {
        trials_in(SimSettings::default().with_seed(7), n)
    }

    /// `n` explore trials of the world of `settings`.
    fn trials_in(settings: SimSettings, n: u32) -> (Simulator, Vec<TrialRecord>) {
        let sim = Simulator::new(settings).unwrap();
        let records = (0..n)
            .map(|index| {
                sim.run_trial(
                    TrialSpec {
                        index,
                        family: None,
                    },
                    &mut Explore::new(),
                )
            })
            .collect();
        (sim, records)
    }

    #[test]
    fn messages_follow_the_protocol() {
        let (_, records) = trials(5);
        for record in &records {
            let msgs = trial_messages(record);
            let stamps: Vec<i64> = msgs.iter().map(|m| m.stamp_ns).collect();
            assert!(
                stamps.windows(2).all(|w| w[0] < w[1]),
                "stamps strictly increase"
            );
            assert!(
                matches!(&msgs[0].message, Message::Trial(e) if e.event == TrialEvent::STARTED)
            );
            assert!(
                matches!(&msgs[1].message, Message::Controller(e) if e.event == ControllerEvent::ACTIVATED && e.probe_index == 0)
            );
            let Message::Trial(end) = &msgs.last().unwrap().message else {
                panic!("last is not a TrialEvent")
            };
            assert_eq!(end.event, TrialEvent::ENDED);
            assert_eq!(end.end_reason, record.outcome.end_reason.as_str());
            let probes = msgs
                .iter()
                .filter(|m| matches!(m.message, Message::Probe(_)))
                .count();
            assert_eq!(probes, record.steps.len());
            let switches = record
                .steps
                .iter()
                .filter(|s| matches!(s.action, Some(Action::Switch(_))))
                .count();
            let activations = msgs
                .iter()
                .filter(|m| matches!(&m.message, Message::Controller(e) if e.event == ControllerEvent::ACTIVATED))
                .count();
            assert_eq!(activations, switches + 1);
        }
    }

    #[test]
    fn a_recorded_session_reads_back_message_for_message() {
        let (sim, records) = trials(6);
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("explore-s7-0000");
        let summary = record_session(&bag, &records, sim.settings().to_metadata_record()).unwrap();
        let expected: Vec<TrialMessage> = records.iter().flat_map(trial_messages).collect();
        assert_eq!(summary.message_count, expected.len() as u64);

        let reader = BagReader::open(&bag, ReadOptions::default()).unwrap();
        let metadata = reader.info().graspbag_metadata().cloned().unwrap();
        assert_eq!(metadata, sim.settings().to_metadata_record());
        let probe = TypedDecoder::<TactileProbe>::native();
        let mut got = Vec::new();
        for event in reader {
            match event.unwrap() {
                Event::Message(m) => got.push(m),
                Event::Problem(p) => panic!("problem reading a fresh recording: {p:?}"),
            }
        }
        assert_eq!(got.len(), expected.len());
        for (m, e) in got.iter().zip(&expected) {
            assert_eq!(m.topic(), e.topic);
            assert_eq!(m.log_time as i64, e.stamp_ns);
            assert_eq!(m.data, e.message.to_cdr());
            if let Message::Probe(p) = &e.message {
                assert_eq!(&probe.decode(&m.data).unwrap(), p);
            }
        }
    }

    /// A hand of kinematic chains records its joints before every probe, and its clamps: the
    /// scene's own, so a move its reach cut short is in the recording. The planar world writes
    /// no such topic.
    #[test]
    fn a_hand_of_chains_records_its_joints_and_clamps_before_every_probe() {
        let world = crate::WorldDoc::stanford_jpl_3d();
        let (sim, records) = trials_in(world.settings(7, Default::default()), 8);
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("explore-s7-0000");
        record_session(&bag, &records, sim.settings().to_metadata_record()).unwrap();
        let decoder = TypedDecoder::<HandJoints>::native();
        let mut got = Vec::new();
        for event in BagReader::open(&bag, ReadOptions::default()).unwrap() {
            if let Event::Message(m) = event.unwrap()
                && m.topic() == HandJoints::DEFAULT_TOPIC
            {
                got.push(decoder.decode(&m.data).unwrap());
            }
        }
        let steps: Vec<(&TrialRecord, &grasp::trial::Step)> = records
            .iter()
            .flat_map(|r| r.steps.iter().map(move |s| (r, s)))
            .collect();
        assert_eq!(got.len(), steps.len());
        let mut clamped = 0;
        for (m, (record, step)) in got.iter().zip(&steps) {
            let hand = step.hand.as_ref().expect("a hand of chains");
            assert_eq!(
                (m.trial_id, m.probe_index),
                (record.trial_id, step.observation.probe_index)
            );
            assert_eq!(m.name.len(), 9);
            assert_eq!(m.name[0], "t_abduction");
            assert_eq!(m.position, hand.positions);
            assert_eq!(m.clamped, hand.clamped);
            clamped += m.clamped.iter().filter(|&&c| c).count();
        }
        assert!(clamped > 0, "some move of 8 explore trials is clamped");

        let (sim, records) = trials(2);
        let planar = dir.path().join("planar");
        record_session(&planar, &records, sim.settings().to_metadata_record()).unwrap();
        let reader = BagReader::open(&planar, ReadOptions::default()).unwrap();
        assert!(
            !reader
                .info()
                .topics
                .iter()
                .any(|t| t.name == HandJoints::DEFAULT_TOPIC)
        );
    }
}
