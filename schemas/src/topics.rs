//! The default topic names of the recording protocol (DESIGN.md §2). Every command that reads
//! recordings can be told other names.

/// graspbag_msgs/msg/TactileProbe.
pub const PROBE: &str = "/tactile/probe";
/// graspbag_msgs/msg/ControllerEvent.
pub const CONTROLLER: &str = "/grasp/controller";
/// graspbag_msgs/msg/TrialEvent.
pub const TRIAL: &str = "/grasp/trial";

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
