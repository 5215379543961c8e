//! The C API reproduces recorded trials: recordings made by the simulator under native, explore
//! and a learned policy (fixtures/replay/policy.json) are read back through ingest, their probes
//! written in the text format of tests/drive_recorded.c, which is built twice against the
//! committed header — as C11 by `cc` against the cdylib, as C++17 by `c++` against the
//! staticlib (what an rclcpp node links) — and run. Every logged decision
//! (`Timeline::choice_after`), every logged ACTIVATED and CONVERGED (probe and contact set), ε
//! and ε̇ of every probe, and the ENDED event's end reason and last probe must come out exactly;
//! μ0 and score are those of the recorded final probe's enlisted contacts (the recording's own
//! are the true contacts').
//!
//! Needs a C and a C++ compiler (`cc` and `c++`, or `$CC` and `$CXX`): without them the test
//! fails, it does not skip.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use grasp::contact::{ContactSet, Finger, enlisted};
use grasp::controller::ControllerSettings;
use grasp::log::{LoggedTrial, NoChoice};
use grasp::policies::{Explore, Native};
use grasp::trial::{Action, Policy, TrialSpec};
use runtime::policy::{LearnedPolicy, PolicyFile};
use sim::{SimSettings, Simulator};

/// The session seed of every recording.
const SEED: u64 = 20;
/// Trials per policy.
const TRIALS: u32 = 100;

fn crate_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The policy file of the replay fixture.
fn learned_policy_path() -> PathBuf {
    crate_dir().join("../../fixtures/replay/policy.json")
}

/// Simulates `TRIALS` trials under `make_policy` with `controller`, records them as one session
/// in `dir` and reads them back through ingest: the logs.
fn record<P: Policy>(
    dir: &Path,
    controller: ControllerSettings,
    make_policy: impl Fn() -> P + Sync,
) -> Vec<LoggedTrial> {
    let mut settings = SimSettings::default().with_seed(SEED);
    settings.controller = controller;
    let simulator = Simulator::new(settings).expect("default simulator settings are valid");
    let specs: Vec<TrialSpec> = (0..TRIALS)
        .map(|index| TrialSpec {
            index,
            family: None,
        })
        .collect();
    let records = sim::run_trials(&simulator, &specs, |_| make_policy());
    sim::record::record_session(dir, &records, simulator.settings().to_metadata_record())
        .expect("the session is recorded");
    let recording = ingest::read_recording(dir, &ingest::IngestOptions::default())
        .expect("the recording reads back");
    assert!(
        recording.warnings.is_empty() && !recording.partial,
        "{:?}",
        recording.warnings
    );
    assert_eq!(recording.trials.len(), TRIALS as usize);
    recording.trials.into_iter().map(|t| t.log).collect()
}

fn finger_token(finger: Finger) -> &'static str {
    match finger {
        Finger::T => "T",
        Finger::F1 => "1",
        Finger::F2 => "2",
    }
}

/// The input of drive_recorded.c for `logs` under `policy` (the format in its header comment).
fn input(policy: &str, logs: &[LoggedTrial]) -> String {
    let mut text = format!(
        "# {} trials, session seed {SEED}\npolicy {policy}\n",
        logs.len()
    );
    for log in logs {
        writeln!(text, "begin {} {SEED} -", log.trial_id).unwrap();
        for (k, contacts) in &log.contacts {
            write!(text, "probe {k}").unwrap();
            for c in contacts {
                // `{:?}` of an f64 is its shortest round-trip decimal: strtod reads the same bits.
                write!(
                    text,
                    "  {} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
                    finger_token(c.finger),
                    u8::from(c.in_contact),
                    c.position.x,
                    c.position.y,
                    c.position.z,
                    c.normal.x,
                    c.normal.y,
                    c.normal.z,
                    c.normal_force
                )
                .unwrap();
            }
            text.push('\n');
        }
    }
    text
}

/// One trial as the C program printed it, or as the log says it must be: every field compared
/// whole.
#[derive(Debug, Default, PartialEq)]
struct Trial {
    started: u32,
    activated: Vec<(u32, String)>,
    converged: Vec<(u32, String)>,
    /// (probe, active set, ε, ε̇, converged, action, set after it)
    steps: Vec<(u32, String, Exact, Exact, bool, String, String)>,
    /// (last probe, end reason, μ0, score)
    ended: Option<(u32, String, Exact, Exact)>,
}

/// A real compared by its bits (every NaN the same).
#[derive(Debug, Clone, Copy)]
struct Exact(f64);

impl PartialEq for Exact {
    fn eq(&self, other: &Exact) -> bool {
        self.0.to_bits() == other.0.to_bits() || (self.0.is_nan() && other.0.is_nan())
    }
}

/// What the log says the run time must print for `log`, with controller settings `settings`.
fn expected(log: &LoggedTrial, settings: &ControllerSettings) -> Trial {
    let timeline = &log.timeline;
    let segments = timeline.segments();
    let observations = log.observations(settings.ell);
    let steps = timeline
        .probes()
        .iter()
        .map(|&k| {
            let o = observations
                .get(&k)
                .unwrap_or_else(|| panic!("trial {}: probe {k} in no segment", log.trial_id));
            let active = o.contact_set.as_str().to_owned();
            let (action, after) = match timeline.choice_after(k) {
                Ok(Action::Keep) => ("keep", o.contact_set),
                Ok(Action::Switch(next)) => ("switch", next),
                Ok(Action::Terminate) => ("terminate", o.contact_set),
                Err(NoChoice::LastProbe) => ("none", o.contact_set),
                Err(e) => panic!(
                    "trial {}: no logged choice after probe {k}: {e:?}",
                    log.trial_id
                ),
            };
            (
                k,
                active,
                Exact(o.epsilon),
                Exact(o.epsilon_dot),
                o.converged,
                action.to_owned(),
                after.as_str().to_owned(),
            )
        })
        .collect();
    let last = timeline.last_probe().expect("a trial has probes");
    let final_set: ContactSet = timeline
        .active_set(last)
        .expect("the last probe is under a controller");
    // The measured final grasp: the recorded contacts of the active set at the last probe
    // (μ0 and score NaN when they are undefined or the solver fails, as the run time says).
    let (mu0, score) = match enlisted(&log.contacts[&last], final_set).map(|p| grasp::mu0::mu0(&p))
    {
        Some(Ok(mu0)) => (mu0.unwrap_or(f64::INFINITY), grasp::mu0::score(mu0)),
        _ => (f64::NAN, f64::NAN),
    };
    Trial {
        started: log.trial_id,
        activated: segments
            .iter()
            .map(|s| (s.first_probe, s.contact_set.as_str().to_owned()))
            .collect(),
        converged: segments
            .iter()
            .filter(|s| s.converged)
            .map(|s| (s.last_probe, s.contact_set.as_str().to_owned()))
            .collect(),
        steps,
        ended: Some((
            last,
            timeline
                .end()
                .expect("ENDED was logged")
                .as_str()
                .to_owned(),
            Exact(mu0),
            Exact(score),
        )),
    }
}

/// `key=value` of a printed line.
fn field<'a>(line: &'a str, key: &str) -> &'a str {
    line.split(' ')
        .find_map(|t| t.strip_prefix(key).and_then(|t| t.strip_prefix('=')))
        .unwrap_or_else(|| panic!("no {key}= in {line:?}"))
}

fn number<T: std::str::FromStr>(line: &str, key: &str) -> T
where
    T::Err: std::fmt::Debug,
{
    field(line, key)
        .parse()
        .unwrap_or_else(|e| panic!("{key} in {line:?}: {e:?}"))
}

/// The trials the C program printed, by trial id.
fn printed(stdout: &str) -> BTreeMap<u32, Trial> {
    let mut trials: BTreeMap<u32, Trial> = BTreeMap::new();
    for line in stdout.lines() {
        let kind = line.split(' ').next().unwrap_or_default();
        assert_ne!(kind, "error", "the C program refused a record: {line}");
        let trial = trials.entry(number(line, "trial")).or_default();
        let probe: u32 = number(line, "probe");
        let set = || field(line, "set").to_owned();
        match kind {
            "STARTED" => trial.started = number(line, "trial"),
            "ACTIVATED" => trial.activated.push((probe, set())),
            "CONVERGED" => trial.converged.push((probe, set())),
            "step" => trial.steps.push((
                probe,
                field(line, "active").to_owned(),
                Exact(number(line, "epsilon")),
                Exact(number(line, "epsilon_dot")),
                field(line, "converged") == "1",
                field(line, "action").to_owned(),
                set(),
            )),
            "ENDED" => {
                assert!(trial.ended.is_none(), "a second ENDED: {line}");
                trial.ended = Some((
                    probe,
                    field(line, "end_reason").to_owned(),
                    Exact(number(line, "mu0")),
                    Exact(number(line, "score")),
                ));
            }
            _ => panic!("an unknown line: {line:?}"),
        }
    }
    trials
}

/// The directory of the library cargo built for this test: the `deps` directory this test
/// runs from (`cargo test` builds the library's cdylib there, but copies it up into the profile
/// directory only on `cargo build`).
fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's path");
    let dir = exe
        .parent()
        .expect("the test runs from <target>/<profile>/deps")
        .to_owned();
    let so = dir.join(format!(
        "{}graspbag_runtime{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    assert!(
        so.is_file(),
        "{} is missing: cargo builds it with this test (crate-type cdylib)",
        so.display()
    );
    dir
}

/// How drive_recorded.c is built: by `cc` as C11 against the cdylib, or by `c++` as C++17
/// (what an rclcpp node is) against the staticlib.
#[derive(Debug, Clone, Copy)]
enum Build {
    CSharedLibrary,
    CxxStaticLibrary,
}

/// Builds tests/drive_recorded.c into `dir` against the committed header and the library
/// cargo built.
fn compile(dir: &Path, build: Build) -> PathBuf {
    let (variable, default, name) = match build {
        Build::CSharedLibrary => ("CC", "cc", "drive_recorded"),
        Build::CxxStaticLibrary => ("CXX", "c++", "drive_recorded_cxx"),
    };
    let compiler = std::env::var(variable).unwrap_or_else(|_| default.to_owned());
    let lib = library_dir();
    let exe = dir.join(name);
    let mut command = Command::new(&compiler);
    command.args(["-Wall", "-Wextra", "-Werror", "-pedantic", "-O1"]);
    match build {
        Build::CSharedLibrary => command.args(["-std=c11"]),
        Build::CxxStaticLibrary => command.args(["-std=c++17", "-x", "c++"]),
    };
    command
        .arg("-I")
        .arg(crate_dir().join("include"))
        .arg(crate_dir().join("tests/drive_recorded.c"));
    match build {
        Build::CSharedLibrary => command
            .arg("-L")
            .arg(&lib)
            .arg(format!("-Wl,-rpath,{}", lib.display()))
            .arg("-lgraspbag_runtime"),
        // The archive by its path, and the system libraries Rust's std needs on Linux.
        Build::CxxStaticLibrary => command
            .args(["-x", "none"])
            .arg(lib.join("libgraspbag_runtime.a"))
            .args(["-lpthread", "-ldl", "-lm"]),
    };
    let out = command.arg("-o").arg(&exe).output().unwrap_or_else(|e| {
        panic!(
            "{compiler}: {e}: the C test needs a C and a C++ compiler (install gcc and g++, or \
             set {variable})"
        )
    });
    assert!(
        out.status.success(),
        "{compiler} failed to build tests/drive_recorded.c ({build:?}):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

#[test]
fn the_c_program_reproduces_recorded_trials_of_each_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let programs = [
        compile(tmp.path(), Build::CSharedLibrary),
        compile(tmp.path(), Build::CxxStaticLibrary),
    ];
    let file = PolicyFile::read(&learned_policy_path()).expect("the fixture policy reads");
    let learned_settings = file.controller.unwrap_or_default();
    let learned = LearnedPolicy::new(&file);
    let defaults = ControllerSettings::default();
    let path = learned_policy_path().display().to_string();
    let runs: [(&str, ControllerSettings, Vec<LoggedTrial>); 3] = [
        (
            "native",
            defaults,
            record(&tmp.path().join("native"), defaults, Native::new),
        ),
        (
            "explore",
            defaults,
            record(&tmp.path().join("explore"), defaults, Explore::new),
        ),
        (
            &path,
            learned_settings,
            record(&tmp.path().join("learned"), learned_settings, || {
                learned.clone()
            }),
        ),
    ];
    let mut decisions: BTreeMap<String, usize> = BTreeMap::new();
    for (policy, settings, logs) in &runs {
        let input_path = tmp.path().join("probes.txt");
        #[allow(clippy::disallowed_methods)] // test set-up
        std::fs::write(&input_path, input(policy, logs)).unwrap();
        let wanted: Vec<Trial> = logs.iter().map(|log| expected(log, settings)).collect();
        for want in &wanted {
            for step in &want.steps {
                *decisions.entry(step.5.clone()).or_default() += 1;
            }
        }
        for program in &programs {
            // Not cargo's LD_LIBRARY_PATH: it names the profile directory first, where a stale
            // copy of the library from an earlier `cargo build` may lie; the rpath names deps.
            let out = Command::new(program)
                .arg(&input_path)
                .env_remove("LD_LIBRARY_PATH")
                .output()
                .unwrap();
            let stdout = String::from_utf8_lossy(&out.stdout);
            let name = program.file_name().unwrap().to_string_lossy();
            assert!(
                out.status.success(),
                "{name} --policy {policy}: exited {:?}: {}\n{stdout}",
                out.status.code(),
                String::from_utf8_lossy(&out.stderr)
            );
            let printed = printed(&stdout);
            assert_eq!(
                printed.len(),
                logs.len(),
                "{name} --policy {policy}: trials printed"
            );
            for (log, want) in logs.iter().zip(&wanted) {
                assert_eq!(
                    printed.get(&log.trial_id),
                    Some(want),
                    "{name} --policy {policy}: trial {} differs from its log",
                    log.trial_id
                );
            }
        }
    }
    println!("decisions reproduced, by kind: {decisions:?}");
    // The recordings exercise every kind of decision.
    for action in ["keep", "switch", "terminate", "none"] {
        assert!(
            decisions.get(action).is_some_and(|&n| n > 0),
            "no {action:?} decision in the recordings: {decisions:?}"
        );
    }
}
