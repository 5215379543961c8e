//! The dataset directory of docs/design.md §4 as the verbs see it (issue 17, findings 4–7): a
//! dataset whose manifest and tables disagree is refused by name and left as it was, a locked
//! dataset is not written, paths in the manifest do not depend on the working directory, and a
//! recording is one recording whatever it is called.

use std::collections::BTreeMap;
use std::path::Path;

use crate::support::*;

/// Every file under `dir` with its bytes (the lock aside).
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else if !p.ends_with(".lock") {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Two simulated sessions (`explore`, 6 trials each) and the dataset of the first.
fn two_sessions(dir: &Path) -> [std::path::PathBuf; 3] {
    let sim = dir.join("sim");
    simulate(
        &sim,
        &[
            "--trials",
            "12",
            "--trials-per-session",
            "6",
            "--policy",
            "explore",
        ],
    );
    let ds = dir.join("ds");
    let first = sim.join("explore-s0-0000");
    ok(&ingest(&[&first], &ds));
    [first, sim.join("explore-s0-0001"), ds]
}

/// The one part of `table` in the dataset `ds` (which has one source).
fn the_part(ds: &Path, table: &str) -> std::path::PathBuf {
    let mut parts: Vec<_> = std::fs::read_dir(ds.join(table))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    assert_eq!(parts.len(), 1, "{parts:?}");
    parts.pop().unwrap()
}

/// Issue 17.5: with the manifest missing, a part missing, `sources: []` or a row count that
/// disagrees, ingest and fit refuse the dataset by name (exit 2) and leave it as it was; before,
/// ingest replaced or duplicated the rows and fit read what it found.
#[test]
fn finding_05_a_dataset_whose_tables_and_manifest_disagree_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let [_, second, ds] = two_sessions(dir.path());
    let pristine = tree(&ds);
    let manifest_text = std::fs::read_to_string(ds.join("manifest.json")).unwrap();
    let probes = the_part(&ds, "probes");

    type Damage = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, Damage, &str)> = vec![
        (
            "no manifest",
            Box::new(|ds: &Path| std::fs::remove_file(ds.join("manifest.json")).unwrap()),
            "has no manifest.json",
        ),
        (
            "a part missing",
            Box::new(move |_: &Path| std::fs::remove_file(&probes).unwrap()),
            "missing",
        ),
        (
            "sources: []",
            Box::new(|ds: &Path| {
                let mut m = read_json(&ds.join("manifest.json"));
                m["sources"] = serde_json::json!([]);
                m["row_counts"] = serde_json::json!({"probes": 0, "segments": 0, "trials": 0});
                std::fs::write(ds.join("manifest.json"), m.to_string()).unwrap();
            }),
            "does not name it",
        ),
        (
            "a row count",
            Box::new(|ds: &Path| {
                let mut m = read_json(&ds.join("manifest.json"));
                m["sources"][0]["rows"]["trials"] = serde_json::json!(7);
                m["row_counts"]["trials"] = serde_json::json!(7);
                std::fs::write(ds.join("manifest.json"), m.to_string()).unwrap();
            }),
            "rows, but manifest.json gives",
        ),
    ];
    for (what, damage, message) in cases {
        // Back to the pristine dataset.
        let _ = std::fs::remove_dir_all(&ds);
        for (rel, bytes) in &pristine {
            let p = ds.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, bytes).unwrap();
        }
        assert_eq!(
            std::fs::read_to_string(ds.join("manifest.json")).unwrap(),
            manifest_text
        );
        damage(&ds);
        let damaged = tree(&ds);
        let out = ingest(&[&second], &ds);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{what}: ingest: {}",
            stderr(&out)
        );
        assert!(stderr(&out).contains(message), "{what}: {}", stderr(&out));
        assert_eq!(tree(&ds), damaged, "{what}: ingest changed the dataset");
        let models = dir.path().join("m.json");
        let out = fit(&ds, &models, &[]);
        assert_eq!(out.status.code(), Some(2), "{what}: fit: {}", stderr(&out));
        assert!(!models.exists(), "{what}");
    }
}

/// Issue 17.4: an ingest of a dataset that another ingest is writing fails at once with the
/// lock message and writes nothing.
#[test]
fn finding_04_an_ingest_of_a_dataset_being_written_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let [_, second, ds] = two_sessions(dir.path());
    let before = tree(&ds);
    let lock = std::fs::File::options()
        .write(true)
        .open(ds.join(".lock"))
        .unwrap();
    lock.lock().unwrap();
    let out = ingest(&[&second], &ds);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("another ingest is writing"),
        "{}",
        stderr(&out)
    );
    assert_eq!(tree(&ds), before);
    lock.unlock().unwrap();
    ok(&ingest(&[&second], &ds));
}

/// Issue 17.6: the manifest's paths are relative to the dataset, so a dataset ingested from one
/// working directory is replayed (and re-probed) from another; before, the paths were as given
/// and resolved against the working directory.
#[test]
fn finding_06_a_dataset_is_read_the_same_from_any_working_directory() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    simulate(&sim, &["--trials", "6", "--policy", "explore"]);
    let out = graspbag()
        .current_dir(dir.path())
        .args(["ingest", "sim/explore-s0-0000", "--out", "ds"])
        .output()
        .unwrap();
    ok(&out);
    let manifest = read_json(&dir.path().join("ds/manifest.json"));
    assert_eq!(manifest["sources"][0]["path"], "../sim/explore-s0-0000");
    let elsewhere = dir.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    let policy = fixture("replay/policy.json");
    let out = graspbag()
        .current_dir(&elsewhere)
        .args(["replay", "--policy", path(&policy), "../ds", "--json"])
        .output()
        .unwrap();
    let v = json_of(ok(&out));
    assert_eq!(v["trials"]["total"], 6);
    assert_eq!(v["trials"]["evaluable"], 6, "{}", stderr(&out));
}

/// Issue 17.7: a bag directory and its own .mcap (or a copy under another name) are one
/// recording, for replay and for ingest; before, replay counted its trials twice and ingest
/// added both.
#[test]
fn finding_07_a_recording_is_counted_once_whatever_it_is_called() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    simulate(&sim, &["--trials", "6", "--policy", "explore"]);
    let bag = sim.join("explore-s0-0000");
    let file = bag.join("explore-s0-0000_0.mcap");
    let copy = dir.path().join("copy.mcap");
    std::fs::copy(&file, &copy).unwrap();
    let policy = fixture("replay/policy.json");
    let out = run([
        "replay",
        "--policy",
        path(&policy),
        path(&bag),
        path(&file),
        path(&copy),
        "--json",
    ]);
    let v = json_of(ok(&out));
    assert_eq!(v["trials"]["total"], 6);
    assert_eq!(v["recordings"], 1);

    let ds = dir.path().join("ds");
    let out = ingest(&[&bag, &file, &copy], &ds);
    let text = stdout(ok(&out));
    assert_eq!(text.matches("added").count(), 1, "{text}");
    assert_eq!(text.matches("skipped").count(), 2, "{text}");
    assert_eq!(
        read_json(&ds.join("manifest.json"))["row_counts"]["trials"],
        6
    );
}

/// Issue 17.2, for what learn and replay read through a dataset: the recordings its manifest
/// names (replay reads them; learn looks beside them for mesh files) are inputs too, and an
/// `--out` over one is refused.
#[test]
fn finding_02_an_out_over_a_recording_of_the_dataset_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let [first, _, ds] = two_sessions(dir.path());
    let file = first.join("explore-s0-0000_0.mcap");
    let before = std::fs::read(&file).unwrap();
    let policy = fixture("replay/policy.json");
    let out = run([
        "replay",
        "--policy",
        path(&policy),
        path(&ds),
        "--out",
        path(&file),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("is inside the input")
            && stderr(&out).contains("sim/explore-s0-0000"),
        "{}",
        stderr(&out)
    );
    let models = dir.path().join("m.json");
    ok(&fit(&ds, &models, &[]));
    let out = learn(&ds, &models, &first.join("metadata.yaml"), &[]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("is inside the input"),
        "{}",
        stderr(&out)
    );
    assert_eq!(std::fs::read(&file).unwrap(), before);
}
