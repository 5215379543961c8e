//! The default topic names of the recording protocol (docs/design.md §2). Every command that reads
//! recordings can be told other names. Each is its message type's `DEFAULT_TOPIC`.

use crate::bag::{ChannelId, Recorder};
use crate::error::Error;
use crate::msgs::{ControllerEvent, TactileProbe, TrialEvent};

/// graspbag_msgs/msg/TactileProbe.
pub const PROBE: &str = TactileProbe::DEFAULT_TOPIC;
/// graspbag_msgs/msg/ControllerEvent.
pub const CONTROLLER: &str = ControllerEvent::DEFAULT_TOPIC;
/// graspbag_msgs/msg/TrialEvent.
pub const TRIAL: &str = TrialEvent::DEFAULT_TOPIC;

/// The topics a reader of grasp recordings asks for.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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

impl Topics {
    /// The first topic set to something other than its default that the recording (its
    /// `topics`) does not have, with the topics it has as "name (type)" (issue 17.14: a typo'd
    /// topic is an error, not an empty table). A default topic that is absent is not this error:
    /// foreign and truncated recordings often lack one.
    pub fn first_missing(&self, topics: &[crate::bag::TopicInfo]) -> Option<(String, Vec<String>)> {
        let defaults = Topics::default();
        [
            (&self.probe, &defaults.probe),
            (&self.controller, &defaults.controller),
            (&self.trial, &defaults.trial),
        ]
        .into_iter()
        .find(|(topic, default)| topic != default && !topics.iter().any(|t| t.name == **topic))
        .map(|(topic, _)| {
            let found = topics
                .iter()
                .map(|t| format!("{} ({})", t.name, t.type_name))
                .collect();
            (topic.clone(), found)
        })
    }

    /// Adds the three topics to `rec`, each with its message type and our schema text, in the
    /// order trial, controller, probe (the order of the simulator's recordings).
    ///
    /// ```
    /// use schemas::bag::{RecordOptions, Recorder};
    /// use schemas::msgs::{RosMessage, TrialEvent};
    /// use schemas::topics::Topics;
    ///
    /// let dir = tempfile::tempdir().unwrap();
    /// let mut rec = Recorder::create(dir.path().join("s.mcap"), RecordOptions::default()).unwrap();
    /// let channels = Topics::default().add_channels(&mut rec).unwrap();
    /// rec.write(channels.trial, 1, 1, &TrialEvent::default().to_cdr()).unwrap();
    /// rec.finish().unwrap();
    /// ```
    pub fn add_channels(&self, rec: &mut Recorder) -> Result<Channels, Error> {
        Ok(Channels {
            trial: rec.add_message_channel::<TrialEvent>(&self.trial)?,
            controller: rec.add_message_channel::<ControllerEvent>(&self.controller)?,
            probe: rec.add_message_channel::<TactileProbe>(&self.probe)?,
        })
    }
}

/// The channels of the three topics in one recording, from [`Topics::add_channels`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channels {
    /// TrialEvent messages.
    pub trial: ChannelId,
    /// ControllerEvent messages.
    pub controller: ChannelId,
    /// TactileProbe messages.
    pub probe: ChannelId,
}
