//! The command line of DESIGN.md §7, as clap types.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Learn grasping policies for multifingered hands from recorded tactile sessions, and validate
/// them against recordings before they reach the hardware.
#[derive(Debug, Parser)]
#[command(name = "graspbag", version, about, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Topic names of the recording protocol (DESIGN.md §2); the defaults are ours.
#[derive(Debug, Clone, Args)]
pub struct TopicArgs {
    /// Topic of graspbag_msgs/TactileProbe messages.
    #[arg(long, default_value = schemas::topics::PROBE)]
    pub topic_probe: String,
    /// Topic of graspbag_msgs/ControllerEvent messages.
    #[arg(long, default_value = schemas::topics::CONTROLLER)]
    pub topic_controller: String,
    /// Topic of graspbag_msgs/TrialEvent messages.
    #[arg(long, default_value = schemas::topics::TRIAL)]
    pub topic_trial: String,
}

impl From<TopicArgs> for schemas::topics::Topics {
    fn from(t: TopicArgs) -> Self {
        schemas::topics::Topics {
            probe: t.topic_probe,
            controller: t.topic_controller,
            trial: t.topic_trial,
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The paper's study in the simulator: models, online learning, and evaluation of native,
    /// learned, best single and oracle policies on the same objects.
    Experiment {
        /// Online learning trials.
        #[arg(long, default_value_t = 1600)]
        trials: u32,
        /// Native trials per family per controller used to build the models.
        #[arg(long, default_value_t = 35)]
        model_trials: u32,
        /// Fresh evaluation objects shared by every policy.
        #[arg(long, default_value_t = 600)]
        eval_trials: u32,
        /// Seed S: learning from S, evaluation from S + 1, models from S + 2.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory for summary.json, the figures and policy.json.
        #[arg(long, default_value = "experiment")]
        out: PathBuf,
        /// Print summary.json to stdout instead of the headline table.
        #[arg(long)]
        json: bool,
    },
    /// Record grasp sessions from the kinematic simulator as rosbag2 directories.
    Simulate {
        /// Number of trials.
        #[arg(long)]
        trials: u32,
        /// `native`, `explore`, or a policy.json file.
        #[arg(long, default_value = "native")]
        policy: String,
        /// Seed of the trial stream.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Trials per rosbag2 directory.
        #[arg(long, default_value_t = 100)]
        trials_per_session: u32,
        /// Output directory (absent or empty).
        #[arg(long)]
        out: PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Describe a recording: duration, topics, trials, problems.
    Inspect {
        /// A bare .mcap file or a rosbag2 directory.
        recording: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        topics: TopicArgs,
    },
    /// Turn recordings into the Parquet observation tables of a dataset directory.
    Ingest {
        /// Bare .mcap files or rosbag2 directories.
        #[arg(required = true)]
        recordings: Vec<PathBuf>,
        /// Dataset directory.
        #[arg(long)]
        out: PathBuf,
        /// Make any damage or dropped trial an error.
        #[arg(long)]
        strict: bool,
        #[command(flatten)]
        topics: TopicArgs,
    },
    /// Fit the generative models of each controller's (ε, ε̇) dynamics.
    Fit {
        /// Dataset directory written by `ingest`.
        dataset: PathBuf,
        /// Output models.json.
        #[arg(long)]
        out: PathBuf,
        /// Merge down to this many models instead of by the likelihood-ratio test.
        #[arg(long)]
        target_models: Option<usize>,
        /// Print a JSON summary.
        #[arg(long)]
        json: bool,
    },
    /// Learn a switching policy offline from a dataset (with re-probing where possible).
    Learn {
        /// Dataset directory written by `ingest`.
        dataset: PathBuf,
        /// models.json written by `fit`.
        #[arg(long)]
        models: PathBuf,
        /// Output policy.json.
        #[arg(long)]
        out: PathBuf,
        /// Use the logged transitions only.
        #[arg(long)]
        no_reprobe: bool,
        /// At most this many re-probes per logged trial, the earliest decision points first.
        #[arg(long, default_value_t = learn::offline::DEFAULT_MAX_REPROBES_PER_TRIAL, conflicts_with = "no_reprobe")]
        max_reprobes: usize,
        /// Seed of exploration and re-probing.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print a JSON summary.
        #[arg(long)]
        json: bool,
    },
    /// Predict how a policy does on recorded trials, and gate on it.
    Replay {
        /// policy.json.
        #[arg(long)]
        policy: PathBuf,
        /// Recordings or dataset directories.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Per-trial rows as Parquet.
        #[arg(long)]
        out: Option<PathBuf>,
        /// `PATH OP NUMBER`, e.g. `frac_above_0.8>=0.85`; repeatable.
        #[arg(long)]
        require: Vec<String>,
        /// Seed of the bootstrap resampling (re-probing is seeded by the recording).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        topics: TopicArgs,
    },
    /// μ0, score and ε of a contact set given as JSON (a file, or `-` for stdin).
    Quality {
        /// `{"contacts":[{"position":[x,y,z],"normal":[x,y,z]},…]}`
        file: PathBuf,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn replay_takes_repeated_requirements() {
        let cli = Cli::try_parse_from([
            "graspbag",
            "replay",
            "--policy",
            "p.json",
            "a",
            "b",
            "--require",
            "frac_above_0.8>=0.85",
            "--require",
            "decisions.not_evaluable<=0.05",
        ])
        .unwrap();
        match cli.command {
            Command::Replay {
                inputs, require, ..
            } => {
                assert_eq!(inputs.len(), 2);
                assert_eq!(require.len(), 2);
            }
            other => panic!("parsed as {other:?}"),
        }
    }

    #[test]
    fn learn_caps_reprobes_at_twelve_unless_told() {
        let parse = |extra: &[&str]| {
            let mut args = vec!["graspbag", "learn", "d", "--models", "m", "--out", "p"];
            args.extend(extra);
            match Cli::try_parse_from(args).unwrap().command {
                Command::Learn { max_reprobes, .. } => max_reprobes,
                other => panic!("parsed as {other:?}"),
            }
        };
        assert_eq!(parse(&[]), 12);
        assert_eq!(parse(&["--max-reprobes", "3"]), 3);
        let refused = |extra: &[&str]| {
            let mut args = vec!["graspbag", "learn", "d", "--models", "m", "--out", "p"];
            args.extend(extra);
            Cli::try_parse_from(args).unwrap_err().kind()
        };
        assert_eq!(
            refused(&["--max-reprobes", "-1"]),
            clap::error::ErrorKind::UnknownArgument
        );
        assert_eq!(
            refused(&["--max-reprobes", "x"]),
            clap::error::ErrorKind::ValueValidation
        );
        assert_eq!(
            refused(&["--no-reprobe", "--max-reprobes", "3"]),
            clap::error::ErrorKind::ArgumentConflict
        );
    }

    #[test]
    fn simulate_requires_trials_and_out() {
        assert!(Cli::try_parse_from(["graspbag", "simulate", "--out", "x"]).is_err());
        assert!(Cli::try_parse_from(["graspbag", "simulate", "--trials", "3"]).is_err());
    }
}
