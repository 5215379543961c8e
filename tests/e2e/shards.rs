//! Issue 14: stages in shards that merge exactly (docs/design.md §5 Shards). Recordings ingested
//! as disjoint datasets, fitted and learned from in parts (`--part`), then merged (`--merge`):
//! models.json and policy.json byte for byte those of one dataset of all the recordings, whatever
//! the partition and the order of the parts; parts that do not fit together are refused by name.

use std::path::Path;

use crate::support::{fit, ingest, learn, ok, path, run, sessions_in, simulate, stderr};

/// `graspbag ARGS…`, which must succeed.
fn runs(args: &[&str]) {
    ok(&run(args));
}

#[test]
fn parts_of_disjoint_datasets_merge_into_the_single_dataset_models_and_policy_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    simulate(
        &d("logs"),
        &[
            "--trials",
            "240",
            "--trials-per-session",
            "40",
            "--policy",
            "explore",
            "--seed",
            "21",
        ],
    );
    let sessions = sessions_in(&d("logs"));
    assert_eq!(sessions.len(), 6);
    ok(&ingest(&sessions, &d("all")));
    ok(&fit(&d("all"), &d("models.json"), &[]));
    ok(&learn(
        &d("all"),
        &d("models.json"),
        &d("policy.json"),
        &["--seed", "4", "--max-reprobes", "6"],
    ));
    let models = std::fs::read(d("models.json")).unwrap();
    let policy = std::fs::read(d("policy.json")).unwrap();

    // Two partitions: interleaved sessions in three shards, and one shard of one session
    // against the other five; parts merged in an order that is not the sessions'.
    let partitions: [&[&[usize]]; 2] = [&[&[0, 3], &[4, 1], &[2, 5]], &[&[5], &[0, 1, 2, 3, 4]]];
    for (p, shards) in partitions.iter().enumerate() {
        let mut fit_parts = Vec::new();
        let mut datasets = Vec::new();
        for (k, members) in shards.iter().enumerate() {
            let dataset = d(&format!("p{p}-shard{k}"));
            let recordings: Vec<&str> = members.iter().map(|&i| sessions[i].as_str()).collect();
            ok(&ingest(&recordings, &dataset));
            let part = d(&format!("p{p}-shard{k}.fit"));
            runs(&["fit", path(&dataset), "--part", path(&part)]);
            fit_parts.push(part);
            datasets.push(dataset);
        }
        fit_parts.reverse();
        let merged_models = d(&format!("p{p}-models.json"));
        let mut args = vec!["fit", "--merge"];
        args.extend(fit_parts.iter().map(|p| path(p)));
        args.extend(["--out", path(&merged_models)]);
        runs(&args);
        assert!(
            std::fs::read(&merged_models).unwrap() == models,
            "partition {p}: merged models.json differs from the single dataset's"
        );

        let mut learn_parts = Vec::new();
        for (k, dataset) in datasets.iter().enumerate() {
            let part = d(&format!("p{p}-shard{k}.learn"));
            runs(&[
                "learn",
                path(dataset),
                "--models",
                path(&merged_models),
                "--part",
                path(&part),
                "--max-reprobes",
                "6",
            ]);
            learn_parts.push(part);
        }
        learn_parts.rotate_left(1);
        let merged_policy = d(&format!("p{p}-policy.json"));
        let mut args = vec!["learn", "--merge"];
        args.extend(learn_parts.iter().map(|p| path(p)));
        args.extend([
            "--models",
            path(&merged_models),
            "--out",
            path(&merged_policy),
            "--seed",
            "4",
        ]);
        runs(&args);
        assert!(
            std::fs::read(&merged_policy).unwrap() == policy,
            "partition {p}: merged policy.json differs from the single dataset's"
        );
    }
}

/// `graspbag ARGS…`, which must fail with exit 2 and a message holding every one of `says`.
#[track_caller]
fn refused(args: &[&str], says: &[&str]) {
    let out = run(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for s in says {
        assert!(err.contains(s), "{args:?}: {err:?} does not say {s:?}");
    }
}

#[test]
fn parts_that_do_not_fit_together_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    simulate(
        &d("logs"),
        &[
            "--trials",
            "60",
            "--trials-per-session",
            "30",
            "--policy",
            "explore",
            "--seed",
            "22",
        ],
    );
    let sessions = sessions_in(&d("logs"));
    ok(&ingest(&sessions[..1], &d("a")));
    ok(&ingest(&sessions, &d("ab")));
    let (a, ab) = (d("a"), d("ab"));
    runs(&["fit", path(&a), "--part", path(&d("a.fit"))]);
    runs(&["fit", path(&ab), "--part", path(&d("ab.fit"))]);
    let out = d("m.json");
    // The same session in two parts.
    refused(
        &[
            "fit",
            "--merge",
            path(&d("a.fit")),
            path(&d("ab.fit")),
            "--out",
            path(&out),
        ],
        &["ab.fit", "is also in", "a.fit", "disjoint"],
    );
    // Fitted with another regressor than asked.
    refused(
        &[
            "fit",
            "--merge",
            path(&d("a.fit")),
            "--regressor",
            "previous",
            "--out",
            path(&out),
        ],
        &["a.fit", "--regressor"],
    );
    // Not a part; a damaged one.
    std::fs::write(d("junk.fit"), b"not zstd").unwrap();
    refused(
        &["fit", "--merge", path(&d("junk.fit")), "--out", path(&out)],
        &["junk.fit", "not a part"],
    );
    let bytes = std::fs::read(d("a.fit")).unwrap();
    std::fs::write(d("cut.fit"), &bytes[..bytes.len() / 2]).unwrap();
    refused(
        &["fit", "--merge", path(&d("cut.fit")), "--out", path(&out)],
        &["cut.fit", "not a part"],
    );
    // A zstd bomb: 64 MB of spaces in a few kilobytes.
    let bomb = zstd::encode_all(&vec![b' '; 64 << 20][..], 19).unwrap();
    std::fs::write(d("bomb.fit"), &bomb).unwrap();
    refused(
        &["fit", "--merge", path(&d("bomb.fit")), "--out", path(&out)],
        &["bomb.fit", "more than 256 times its size"],
    );
    assert!(!out.exists(), "a refused merge wrote its output");

    // Learn parts read with other models, or another re-probing cap.
    ok(&fit(&ab, &out, &[]));
    ok(&fit(&a, &d("other.json"), &[]));
    runs(&[
        "learn",
        path(&a),
        "--models",
        path(&d("other.json")),
        "--part",
        path(&d("a.learn")),
    ]);
    refused(
        &[
            "learn",
            "--merge",
            path(&d("a.learn")),
            "--models",
            path(&out),
            "--out",
            path(&d("p.json")),
        ],
        &["a.learn", "other models"],
    );
    runs(&[
        "learn",
        path(&a),
        "--models",
        path(&out),
        "--part",
        path(&d("a.learn")),
        "--max-reprobes",
        "2",
    ]);
    let b = d("b");
    ok(&ingest(&sessions[1..], &b));
    runs(&[
        "learn",
        path(&b),
        "--models",
        path(&out),
        "--part",
        path(&d("b.learn")),
        "--no-reprobe",
    ]);
    refused(
        &[
            "learn",
            "--merge",
            path(&d("a.learn")),
            path(&d("b.learn")),
            "--models",
            path(&out),
            "--out",
            path(&d("p.json")),
        ],
        &["b.learn", "re-probing cap"],
    );
    assert!(
        !Path::new(&d("p.json")).exists(),
        "a refused merge wrote its output"
    );
}
