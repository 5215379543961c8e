//! What the end-to-end tests share: running the binary and reading what it prints, fixture and
//! temp paths, the sessions a `simulate` run wrote, the common pipeline steps, and the redaction
//! of paths in the snapshots of what a person reads.

use std::ffi::OsStr;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The binary under test, without colour (what a person reads is snapshotted as plain text).
pub fn graspbag() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_graspbag"));
    command.env("NO_COLOR", "1").env_remove("CLICOLOR_FORCE");
    command
}

/// Runs `graspbag ARGS…` to completion.
pub fn run<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    graspbag().args(args).output().expect("the binary runs")
}

/// Runs `graspbag ARGS…` with `input` on its standard input.
pub fn run_with_stdin(args: &[&str], input: &str) -> Output {
    let mut child = graspbag()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    // Written from another thread: a child that answers as it reads would otherwise fill its
    // stdout pipe while we still write, and both would wait for ever.
    let mut stdin = child.stdin.take().unwrap();
    let input = input.to_owned();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let output = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    output
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `out`, after checking that it exited 0 (else its exit code and stderr are the failure).
#[track_caller]
pub fn ok(out: &Output) -> &Output {
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {}",
        out.status.code(),
        stderr(out)
    );
    out
}

/// The JSON on stdout of a run that exited 0.
#[track_caller]
pub fn json_of(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&ok(out).stdout).expect("JSON on stdout")
}

/// A JSON file written by the binary (manifest.json, summary.json, …).
#[track_caller]
pub fn read_json(file: &Path) -> serde_json::Value {
    let bytes = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
}

/// The repository root (the root package's manifest directory).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `fixtures/REL` of the repository.
pub fn fixture(rel: &str) -> PathBuf {
    root().join("fixtures").join(rel)
}

/// A path as the `&str` argument the binary takes.
pub fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// The names of the entries of `dir`, sorted.
pub fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The session directories `simulate` wrote into `dir`, as paths, in trial order.
pub fn sessions_in(dir: &Path) -> Vec<String> {
    names_in(dir)
        .into_iter()
        .map(|name| path(&dir.join(name)).to_owned())
        .collect()
}

/// Writes DIR/NAME, the smallest policy file: a first controller and nothing learned ("always
/// π_T12" with `T12`).
pub fn first_controller_policy(dir: &Path, name: &str, first_controller: &str) -> PathBuf {
    let file = dir.join(name);
    let policy = serde_json::json!({
        "format": "graspbag-policy", "version": 1, "first_controller": first_controller
    });
    std::fs::write(&file, policy.to_string()).unwrap();
    file
}

/// `graspbag simulate ARGS… --out OUT --json`, which must succeed: its JSON summary.
#[track_caller]
pub fn simulate(out: &Path, args: &[&str]) -> serde_json::Value {
    let mut all = vec!["simulate"];
    all.extend(args);
    all.extend(["--out", path(out), "--json"]);
    json_of(&run(all))
}

/// `graspbag ingest RECORDINGS… --out DATASET`.
pub fn ingest<S: AsRef<OsStr>>(recordings: &[S], dataset: &Path) -> Output {
    let mut command = graspbag();
    command
        .arg("ingest")
        .args(recordings)
        .arg("--out")
        .arg(dataset);
    command.output().expect("the binary runs")
}

/// `graspbag fit DATASET --out MODELS ARGS…`.
pub fn fit(dataset: &Path, models: &Path, args: &[&str]) -> Output {
    let mut all = vec!["fit", path(dataset), "--out", path(models)];
    all.extend(args);
    run(all)
}

/// `graspbag learn DATASET --models MODELS --out POLICY ARGS…`.
pub fn learn(dataset: &Path, models: &Path, policy: &Path, args: &[&str]) -> Output {
    let mut all = learn_args(dataset, models, policy);
    all.extend(args);
    run(all)
}

/// The arguments `learn DATASET --models MODELS --out POLICY`.
pub fn learn_args<'a>(dataset: &'a Path, models: &'a Path, policy: &'a Path) -> Vec<&'a str> {
    vec![
        "learn",
        path(dataset),
        "--models",
        path(models),
        "--out",
        path(policy),
    ]
}

/// `text` with the temporary directory `tmp` written `[TMP]` and the repository root `[ROOT]`,
/// so that a snapshot holds what a person reads and nothing of where the test ran.
pub fn redact(text: &str, tmp: Option<&Path>) -> String {
    let mut text = text.to_owned();
    if let Some(tmp) = tmp {
        text = text.replace(path(tmp), "[TMP]");
    }
    text.replace(path(root()), "[ROOT]")
}

/// `n` trials of the simulator's default world at `seed` under `policy`, from trial 0.
pub fn simulated_trials<P: grasp::trial::Policy>(
    seed: u64,
    n: u32,
    policy: impl Fn() -> P + Sync,
) -> (sim::Simulator, Vec<grasp::trial::TrialRecord>) {
    let sim = sim::Simulator::new(sim::SimSettings::default().with_seed(seed)).unwrap();
    let specs: Vec<_> = (0..n)
        .map(|index| grasp::trial::TrialSpec {
            index,
            family: None,
        })
        .collect();
    let records = sim::run_trials(&sim, &specs, |_| policy());
    (sim, records)
}
