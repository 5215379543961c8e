//! The default topic names of the recording protocol (DESIGN.md §2). Every command that reads
//! recordings can be told other names. Each is its message type's `DEFAULT_TOPIC`.

use crate::msgs::{ControllerEvent, TactileProbe, TrialEvent};

/// graspbag_msgs/msg/TactileProbe.
pub const PROBE: &str = TactileProbe::DEFAULT_TOPIC;
/// graspbag_msgs/msg/ControllerEvent.
pub const CONTROLLER: &str = ControllerEvent::DEFAULT_TOPIC;
/// graspbag_msgs/msg/TrialEvent.
pub const TRIAL: &str = TrialEvent::DEFAULT_TOPIC;

/// The topics a reader of grasp recordings asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// Topic of TactileProbe messages.
    pub probe: String,
    /// Topic of ControllerEvent messages.
    pub controller: String,
    /// Topic of TrialEvent messages.
    pub trial: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            probe: PROBE.to_owned(),
            controller: CONTROLLER.to_owned(),
            trial: TRIAL.to_owned(),
        }
    }
}
