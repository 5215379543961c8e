//! What `ingest` reads and how strict it is.

/// The default topic of `graspbag_msgs/msg/TactileProbe`.
pub const DEFAULT_TOPIC_PROBE: &str = schemas::topics::PROBE;
/// The default topic of `graspbag_msgs/msg/ControllerEvent`.
pub const DEFAULT_TOPIC_CONTROLLER: &str = schemas::topics::CONTROLLER;
/// The default topic of `graspbag_msgs/msg/TrialEvent`.
pub const DEFAULT_TOPIC_TRIAL: &str = schemas::topics::TRIAL;

/// Options of [`crate::ingest`]: the three topics (`--topic-probe`, `--topic-controller`,
/// `--topic-trial`) and `--strict`.
///
/// ```
/// let opts = ingest::IngestOptions::default().with_topic_probe("/hand/probe").with_strict(true);
/// assert_eq!(opts.topic_probe, "/hand/probe");
/// assert_eq!(opts.topic_trial, "/grasp/trial");
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IngestOptions {
    /// The TactileProbe topic.
    pub topic_probe: String,
    /// The ControllerEvent topic.
    pub topic_controller: String,
    /// The TrialEvent topic.
    pub topic_trial: String,
    /// Damage (a truncated tail, a damaged chunk, a message that does not decode) is an error
    /// instead of a warning with the touched trials dropped.
    pub strict: bool,
    /// Stop after the first temporary file, as a crash would (a test hook; the environment
    /// variable `GRASPBAG_INGEST_ABORT_AFTER_TEMP=1` sets it too).
    #[doc(hidden)]
    pub abort_after_temp: bool,
}

impl Default for IngestOptions {
    fn default() -> Self {
        IngestOptions {
            topic_probe: DEFAULT_TOPIC_PROBE.to_string(),
            topic_controller: DEFAULT_TOPIC_CONTROLLER.to_string(),
            topic_trial: DEFAULT_TOPIC_TRIAL.to_string(),
            strict: false,
            abort_after_temp: false,
        }
    }
}

impl IngestOptions {
    /// Sets the TactileProbe topic.
    pub fn with_topic_probe(mut self, topic: impl Into<String>) -> Self {
        self.topic_probe = topic.into();
        self
    }

    /// Sets the ControllerEvent topic.
    pub fn with_topic_controller(mut self, topic: impl Into<String>) -> Self {
        self.topic_controller = topic.into();
        self
    }

    /// Sets the TrialEvent topic.
    pub fn with_topic_trial(mut self, topic: impl Into<String>) -> Self {
        self.topic_trial = topic.into();
        self
    }

    /// Makes damage an error.
    pub fn with_strict(mut self, strict: bool) -> Self {
        self.strict = strict;
        self
    }

    #[doc(hidden)]
    pub fn with_abort_after_temp(mut self, abort: bool) -> Self {
        self.abort_after_temp = abort;
        self
    }
}
