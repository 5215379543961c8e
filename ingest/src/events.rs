//! The decoded events of one recording, as the assembly sees them.
//!
//! These are ingest's own plain types, filled from the typed decoders of `schemas`: assembly is
//! a pure function of them (and of the damage the reader reported), so every rule of docs/design.md §4
//! is unit-tested without a file.

use grasp::math::pose_from_xyz_quaternion;
use grasp::trial::ObjectInfo;

/// One `graspbag_msgs/Contact` as recorded, as the probes table holds it.
pub use schemas::dataset::ContactItem;

/// One `graspbag_msgs/TactileProbe`.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeMsg {
    /// The trial.
    pub trial_id: u32,
    /// 0-based index of the probe within the trial.
    pub probe_index: u32,
    /// header.stamp as sec·1e9 + nanosec.
    pub stamp_ns: i64,
    /// The contacts in message order.
    pub contacts: Vec<ContactItem>,
}

/// `ControllerEvent.event`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// ACTIVATED = 0: probe_index is the first probe under the controller.
    Activated,
    /// CONVERGED = 1: probe_index is the probe at which it converged.
    Converged,
}

/// One `graspbag_msgs/ControllerEvent`.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerMsg {
    /// The trial.
    pub trial_id: u32,
    /// See [`ControllerKind`].
    pub probe_index: u32,
    /// ACTIVATED or CONVERGED; `Err(code)` for an unknown event code.
    pub kind: Result<ControllerKind, u8>,
    /// "T1", "T2", "12" or "T12" as recorded.
    pub contact_set: String,
}

/// `TrialEvent.event`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrialKind {
    /// STARTED = 0.
    Started,
    /// ENDED = 1.
    Ended,
}

/// One `graspbag_msgs/ObjectDescription`.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectMsg {
    /// "cylinder" | "cube" | "prism" | "mesh" | "" (unknown).
    pub label: String,
    /// As recorded.
    pub dimensions: Vec<f64>,
    /// Object frame in the hand frame: x y z qx qy qz qw.
    pub pose: [f64; 7],
    /// For "mesh" only.
    pub mesh_uri: String,
}

impl ObjectMsg {
    /// The object as the mechanics see it; `None` when the label is "" (unknown).
    pub fn to_info(&self) -> Option<ObjectInfo> {
        (!self.label.is_empty()).then(|| ObjectInfo {
            label: self.label.clone(),
            dimensions: self.dimensions.clone(),
            pose: pose_from_xyz_quaternion(self.pose),
            mesh_uri: self.mesh_uri.clone(),
        })
    }
}

/// One `graspbag_msgs/TrialEvent`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialMsg {
    /// The trial.
    pub trial_id: u32,
    /// STARTED or ENDED; `Err(code)` for an unknown event code.
    pub kind: Result<TrialKind, u8>,
    /// The object (meaningful at STARTED).
    pub object: ObjectMsg,
    /// μ0 at ENDED (NaN when not computed, +inf when infinite).
    pub mu0: f64,
    /// Score at ENDED (NaN when not computed).
    pub score: f64,
    /// "terminated" | "probe_limit" | "aborted" at ENDED.
    pub end_reason: String,
}

/// What a message said.
#[derive(Debug, Clone, PartialEq)]
pub enum EventBody {
    /// From the probe topic.
    Probe(ProbeMsg),
    /// From the controller topic.
    Controller(ControllerMsg),
    /// From the trial topic.
    Trial(TrialMsg),
}

impl EventBody {
    /// The trial the message belongs to.
    pub fn trial_id(&self) -> u32 {
        match self {
            EventBody::Probe(p) => p.trial_id,
            EventBody::Controller(c) => c.trial_id,
            EventBody::Trial(t) => t.trial_id,
        }
    }
}

/// A decoded message with its MCAP log time (ns). Events are handed to assembly in file order
/// (after de-duplication); assembly sorts what needs sorting.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// MCAP log time (ns).
    pub log_time: u64,
    /// The message.
    pub body: EventBody,
}

/// A stretch of log time the reader could not deliver: a damaged chunk's message time range, or
/// (for a truncated tail) from the first time that may have been lost to the end of time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// First log time (ns) that may have been lost.
    pub start: u64,
    /// Last log time (ns) that may have been lost (`u64::MAX` for a truncated tail).
    pub end: u64,
    /// What happened and where (file and byte offset), for the warning.
    pub what: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_object_keeps_its_pose_bits() {
        let o = ObjectMsg {
            label: "cube".into(),
            dimensions: vec![0.05, 0.06, 0.07],
            pose: [
                0.001,
                -0.002,
                0.0,
                0.0,
                0.0,
                0.3826834323650898,
                0.9238795325112867,
            ],
            mesh_uri: String::new(),
        };
        let info = o.to_info().unwrap();
        let q = info.pose.rotation.coords;
        assert_eq!(
            [q.x, q.y, q.z, q.w],
            [o.pose[3], o.pose[4], o.pose[5], o.pose[6]]
        );
        assert_eq!(info.pose.translation.vector.x, 0.001);
        let unknown = ObjectMsg {
            label: String::new(),
            ..o
        };
        assert!(unknown.to_info().is_none());
    }
}
