//! The command line of docs/design.md §7, as clap types: one `Args` struct per verb (`SimulateArgs`
//! for `graspbag simulate`, …), which that verb's handler in `commands` takes. A verb's help text
//! is the doc comment on its [`Command`] variant; its flags' are the doc comments on the fields.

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

/// The most trials a count on the command line may ask for (`simulate --trials`, `experiment
/// --trials`, `--eval-trials`): larger counts are refused at parsing (exit 2), before anything is
/// sized by them (issue 17.11).
pub const MAX_TRIALS: u32 = 10_000_000;
/// The most trials of one session (`simulate --trials-per-session`): a session's trials are
/// simulated and recorded as one batch held in memory.
pub const MAX_TRIALS_PER_SESSION: u32 = 100_000;
/// The most `experiment --model-trials` (per family per controller: twelve times as many trials).
pub const MAX_MODEL_TRIALS: u32 = 100_000;

/// Topic names of the recording protocol (docs/design.md §2); the defaults are ours.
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

impl From<&TopicArgs> for schemas::topics::Topics {
    fn from(t: &TopicArgs) -> Self {
        schemas::topics::Topics {
            probe: t.topic_probe.clone(),
            controller: t.topic_controller.clone(),
            trial: t.topic_trial.clone(),
        }
    }
}

/// The verbs.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The paper's study in the simulator: models, online learning, and evaluation of native,
    /// learned, best single and oracle policies on the same objects.
    Experiment(ExperimentArgs),
    /// Record grasp sessions from the kinematic simulator as rosbag2 directories.
    Simulate(SimulateArgs),
    /// Describe a recording: duration, topics, trials, problems.
    Inspect(InspectArgs),
    /// Turn recordings into the Parquet observation tables of a dataset directory.
    Ingest(IngestArgs),
    /// Write any one topic of a recording (joint states, wrenches, notes…) as a Parquet table.
    Export(ExportArgs),
    /// Fit the generative models of each controller's (ε, ε̇) dynamics.
    Fit(FitArgs),
    /// Learn a switching policy offline from a dataset (with re-probing where possible).
    Learn(LearnArgs),
    /// Predict how a policy does on recorded trials, and gate on it.
    Replay(ReplayArgs),
    /// μ0, score and ε of a contact set given as JSON (a file, or `-` for stdin).
    Quality(QualityArgs),
    /// Check that recordings follow the messages and the recording protocol, naming each violation.
    ///
    /// The checks of docs/design.md §2 and §2a: event order, probe indices, every finger, unit
    /// outward normals, monotonic stamps, the metadata record, CONVERGED only where |ε̇| < δ,
    /// ENDED's fields. Lists each violation with its trial and probe, what was expected and what
    /// was found; exit 1 when there is any, 2 when a recording cannot be read.
    Conform(ConformArgs),
    /// Run a policy on a hand over JSON lines: begin and probe lines on stdin, one answer line
    /// each on stdout (the decision, the commands and the events to record).
    Drive(DriveArgs),
    /// Describe a world (docs/world.md): what graspbag understood of its hand, reach, objects
    /// and noise.
    #[command(subcommand)]
    World(WorldCommand),
    /// Name each trial's object from the models its grasp visits (haptic categories): accuracy
    /// from one grasp and from 2, 3 and 5 pooled grasps of one label, against chance.
    ///
    /// The models' object labels are the categories; the dataset's trials should be held out
    /// from the ones the models were fitted from.
    Categorize(CategorizeArgs),
}

/// `graspbag world …`.
#[derive(Debug, Subcommand)]
pub enum WorldCommand {
    /// Print what a world describes: its fingers (joints, limits, reach), objects and noise.
    Show(WorldShowArgs),
}

/// The arguments of `graspbag world show`.
#[derive(Debug, Args)]
pub struct WorldShowArgs {
    /// A world's name (planar, planar-3d, stanford-jpl-3d) or a world document.
    pub world: String,
    /// Print the world document as understood (its hand's URDF inlined) as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The help of every `--world`.
const WORLD_HELP: &str = "A world's name (planar, planar-3d, stanford-jpl-3d) or a world \
    document (docs/world.md)";

/// The arguments of `graspbag categorize`.
#[derive(Debug, Args)]
pub struct CategorizeArgs {
    /// Dataset directory written by `ingest`.
    pub dataset: PathBuf,
    /// models.json written by `fit` (on other trials).
    #[arg(long)]
    pub models: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The arguments of `graspbag drive`.
#[derive(Debug, Args)]
pub struct DriveArgs {
    /// `native`, `explore`, `always:T1` … `always:T12` (or `builtin:NAME`), or a policy.json.
    #[arg(long)]
    pub policy: String,
    /// The session's seed, as `simulate --seed`: each trial's random choices derive from it and
    /// the trial id (a begin line may give its own).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A world with a hand of kinematic chains (a name or a world document): each probe's
    /// answer then also carries `joint_targets`, the joint positions for its commands.
    #[arg(long)]
    pub world: Option<String>,
}

/// The arguments of `graspbag experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Online learning trials (at most 10,000,000).
    #[arg(long, default_value_t = 1600, value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_TRIALS)))]
    pub trials: u32,
    /// Native trials per family per controller used to build the models (at most 100,000).
    #[arg(long, default_value_t = 35, value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_MODEL_TRIALS)))]
    pub model_trials: u32,
    /// Fresh evaluation objects shared by every policy (1 to 10,000,000).
    #[arg(long, default_value_t = 600, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_TRIALS)))]
    pub eval_trials: u32,
    /// Seed S: learning from S, evaluation from S + 1, models from S + 2.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory for summary.json, the figures and policy.json.
    #[arg(long, default_value = "experiment")]
    pub out: PathBuf,
    /// Print summary.json to stdout instead of the headline table.
    #[arg(long)]
    pub json: bool,
    /// μ0 of the score and the reward: `exact` (docs/design.md §3) or the paper's `heuristic`
    /// (an upper bound), for a like-for-like comparison with the paper's figures.
    #[arg(long, value_enum, default_value_t = Mu0Arg::Exact)]
    pub mu0: Mu0Arg,
    /// What the models regress ε̇ on: ε at the probe (`current`, the paper's eq. 3), at the
    /// probe before (`previous`), or their mean (`midpoint`).
    #[arg(long, value_enum, default_value_t = RegressorArg::Current)]
    pub regressor: RegressorArg,
    #[arg(long, default_value = sim::world::DEFAULT_WORLD, help = WORLD_HELP)]
    pub world: String,
}

/// `--regressor` of `graspbag experiment` and `graspbag fit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RegressorArg {
    /// εₖ.
    Current,
    /// εₖ₋₁.
    Previous,
    /// (εₖ + εₖ₋₁)/2.
    Midpoint,
}

impl RegressorArg {
    /// The regressor.
    pub fn regressor(self) -> learn::model::Regressor {
        match self {
            RegressorArg::Current => learn::model::Regressor::Current,
            RegressorArg::Previous => learn::model::Regressor::Previous,
            RegressorArg::Midpoint => learn::model::Regressor::Midpoint,
        }
    }
}

/// `--mu0` of `graspbag experiment`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mu0Arg {
    /// The least friction coefficient, solved exactly (clarabel).
    Exact,
    /// The paper's heuristic: one force distribution, then its worst tangential-to-normal ratio.
    Heuristic,
}

impl Mu0Arg {
    /// The method.
    pub fn method(self) -> grasp::mu0::Mu0Method {
        match self {
            Mu0Arg::Exact => grasp::mu0::Mu0Method::Bisection,
            Mu0Arg::Heuristic => grasp::mu0::Mu0Method::PaperHeuristic,
        }
    }
}

/// The arguments of `graspbag simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Number of trials (at most 10,000,000).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_TRIALS)))]
    pub trials: u32,
    /// `native`, `explore` (or `builtin:native`, `builtin:explore`), or a policy.json file.
    #[arg(long, default_value = "native")]
    pub policy: String,
    /// Seed of the trial stream.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Trials per rosbag2 directory (1 to 100,000).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_TRIALS_PER_SESSION)))]
    pub trials_per_session: u32,
    /// Output directory (absent or empty).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value = sim::world::DEFAULT_WORLD, help = WORLD_HELP)]
    pub world: String,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The arguments of `graspbag inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// A bare .mcap file or a rosbag2 directory.
    pub recording: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub topics: TopicArgs,
}

/// The arguments of `graspbag export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A bare .mcap file or a rosbag2 directory.
    pub recording: PathBuf,
    /// The topic to export (every message of it: log and publish times, then its fields).
    #[arg(long)]
    pub topic: String,
    /// The Parquet file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// The arguments of `graspbag ingest`.
#[derive(Debug, Args)]
pub struct IngestArgs {
    /// Bare .mcap files or rosbag2 directories.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// Dataset directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Make any damage or dropped trial an error.
    #[arg(long)]
    pub strict: bool,
    #[command(flatten)]
    pub topics: TopicArgs,
}

/// The arguments of `graspbag conform`.
#[derive(Debug, Args)]
pub struct ConformArgs {
    /// Bare .mcap files or rosbag2 directories.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// δ of the convergence check (default: the metadata record's controller.delta, else 1e-2).
    #[arg(long, value_parser = positive_real)]
    pub delta: Option<f64>,
    /// Violations listed per kind and recording (the counts are always complete).
    #[arg(long, default_value_t = 20)]
    pub max_per_kind: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub topics: TopicArgs,
}

/// A finite positive number.
fn positive_real(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("{s:?} is not a finite positive number")),
    }
}

/// The arguments of `graspbag fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Dataset directory written by `ingest` (not with --merge).
    #[arg(required_unless_present = "merge", conflicts_with = "merge")]
    pub dataset: Option<PathBuf>,
    /// Output models.json.
    #[arg(long, required_unless_present = "part")]
    pub out: Option<PathBuf>,
    /// Instead of models, write what fitting read of the dataset (each segment's sufficient
    /// statistics) to this file, for a later `fit --merge` (a shard).
    #[arg(long, conflicts_with_all = ["out", "merge", "target_models"])]
    pub part: Option<PathBuf>,
    /// Fit from the files of `fit --part` of disjoint datasets: the models of one dataset of
    /// all their sources, byte for byte.
    #[arg(long, num_args = 1..)]
    pub merge: Vec<PathBuf>,
    /// Merge down to this many models instead of by the likelihood-ratio test.
    #[arg(long)]
    pub target_models: Option<usize>,
    /// What the models regress ε̇ on (see `experiment --help`).
    #[arg(long, value_enum, default_value_t = RegressorArg::Current)]
    pub regressor: RegressorArg,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

/// The arguments of `graspbag learn`.
#[derive(Debug, Args)]
pub struct LearnArgs {
    /// Dataset directory written by `ingest` (not with --merge).
    #[arg(required_unless_present = "merge", conflicts_with = "merge")]
    pub dataset: Option<PathBuf>,
    /// models.json written by `fit`.
    #[arg(long)]
    pub models: PathBuf,
    /// Output policy.json.
    #[arg(long, required_unless_present = "part")]
    pub out: Option<PathBuf>,
    /// Instead of a policy, write what learning read of the dataset (its transitions, logged and
    /// re-probed) to this file, for a later `learn --merge` (a shard).
    #[arg(long, conflicts_with_all = ["out", "merge"])]
    pub part: Option<PathBuf>,
    /// Learn from the files of `learn --part` of disjoint datasets (read with these models): the
    /// policy of one dataset of all their sources, byte for byte.
    #[arg(long, num_args = 1.., conflicts_with_all = ["no_reprobe", "max_reprobes"])]
    pub merge: Vec<PathBuf>,
    /// Use the logged transitions only.
    #[arg(long)]
    pub no_reprobe: bool,
    /// At most this many re-probes per logged trial, the earliest decision points first.
    #[arg(long, default_value_t = learn::offline::DEFAULT_MAX_REPROBES_PER_TRIAL, conflicts_with = "no_reprobe")]
    pub max_reprobes: usize,
    /// Re-probe in this world (a name or a world document) instead of each recording's own:
    /// a robot's recording without a graspbag metadata record becomes re-probable.
    #[arg(long, conflicts_with = "no_reprobe")]
    pub world: Option<String>,
    /// Seed of exploration and re-probing.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

impl LearnArgs {
    /// The cap on re-probes per logged trial; `None` with `--no-reprobe` (logged transitions
    /// only).
    pub fn max_reprobes_per_trial(&self) -> Option<usize> {
        (!self.no_reprobe).then_some(self.max_reprobes)
    }
}

/// The arguments of `graspbag replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// policy.json.
    #[arg(long)]
    pub policy: PathBuf,
    /// Recordings or dataset directories.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Per-trial rows as Parquet.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `PATH OP NUMBER`, e.g. `frac_above_0.8>=0.85`; repeatable.
    #[arg(long)]
    pub require: Vec<String>,
    /// A requirement fails, whatever its figure, when the figure rests on fewer evaluable
    /// trials than this.
    #[arg(long, default_value_t = replay::MIN_EVALUABLE)]
    pub min_evaluable: u64,
    /// The policy file that made recordings whose metadata record names one (matched by
    /// sha256): for calibration and the off-policy estimates.
    #[arg(long)]
    pub behaviour: Option<PathBuf>,
    /// Re-probes averaged into each model value of the doubly-robust estimate (1 to 64): more
    /// narrow its interval, at a re-probe each.
    #[arg(long, default_value_t = replay::DR_REPLICATES,
          value_parser = clap::value_parser!(u32).range(1..=64))]
    pub replicates: u32,
    /// Re-probe in this world (a name or a world document) instead of each recording's own:
    /// a robot's recording without a graspbag metadata record becomes re-probable.
    #[arg(long)]
    pub world: Option<String>,
    /// Seed of the policy's choices in recordings without a world (re-probing is seeded by the
    /// recording).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub topics: TopicArgs,
}

/// The arguments of `graspbag quality`.
#[derive(Debug, Args)]
pub struct QualityArgs {
    /// `{"contacts":[{"position":[x,y,z],"normal":[x,y,z]},…]}`
    pub file: PathBuf,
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
            Command::Replay(args) => {
                assert_eq!(args.inputs.len(), 2);
                assert_eq!(args.require.len(), 2);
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
                Command::Learn(args) => args.max_reprobes,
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
    fn no_reprobe_means_no_cap() {
        let cap = |extra: &[&str]| {
            let mut args = vec!["graspbag", "learn", "d", "--models", "m", "--out", "p"];
            args.extend(extra);
            match Cli::try_parse_from(args).unwrap().command {
                Command::Learn(args) => args.max_reprobes_per_trial(),
                other => panic!("parsed as {other:?}"),
            }
        };
        assert_eq!(cap(&[]), Some(12));
        assert_eq!(cap(&["--max-reprobes", "3"]), Some(3));
        assert_eq!(cap(&["--no-reprobe"]), None);
    }

    #[test]
    fn finding_11_counts_past_their_limits_are_refused_at_parsing() {
        let refused = |args: &[&str]| {
            let e = Cli::try_parse_from(args).unwrap_err();
            assert_eq!(e.kind(), clap::error::ErrorKind::ValueValidation, "{e}");
            assert_eq!(e.exit_code(), 2);
            e.to_string()
        };
        let sim = |extra: &[&'static str]| {
            let mut args: Vec<&'static str> = vec!["graspbag", "simulate", "--out", "x"];
            args.extend(extra);
            args
        };
        let e = refused(&sim(&["--trials", "4294967295"]));
        assert!(e.contains("10000000"), "the limit is stated: {e}");
        refused(&sim(&["--trials", "3", "--trials-per-session", "100001"]));
        refused(&sim(&["--trials", "3", "--trials-per-session", "0"]));
        for flag in ["--trials", "--eval-trials"] {
            let e = refused(&["graspbag", "experiment", flag, "10000001"]);
            assert!(e.contains("10000000"), "{e}");
        }
        refused(&["graspbag", "experiment", "--model-trials", "100001"]);
        refused(&["graspbag", "experiment", "--eval-trials", "0"]);
        assert!(Cli::try_parse_from(sim(&["--trials", "10000000"])).is_ok());
        assert!(
            Cli::try_parse_from(["graspbag", "experiment", "--model-trials", "100000"]).is_ok()
        );
    }

    #[test]
    fn simulate_requires_trials_and_out() {
        assert!(Cli::try_parse_from(["graspbag", "simulate", "--out", "x"]).is_err());
        assert!(Cli::try_parse_from(["graspbag", "simulate", "--trials", "3"]).is_err());
    }
}
