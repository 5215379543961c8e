#!/usr/bin/env python3
"""The offline job (ingest → fit → learn) on a Ray cluster, in shards that merge exactly.

Each shard of the recordings is ingested into its own dataset by a Ray task, fitted into a part
(`graspbag fit DATASET --part FILE`) and, once the parts are merged into models.json
(`graspbag fit --merge`), learned from into a part (`graspbag learn DATASET --part FILE`, the
shard's trials re-probed there); the driver merges those (`graspbag learn --merge`). The merged
models.json and policy.json equal, byte for byte, what the single-process job makes from one
dataset of all the recordings (docs/design.md §5 Shards; CI compares them, .ci/interop).

Every task runs the graspbag binary on files: the recordings, the work directory and the binary
must be at the same paths on every node (shared storage). On one machine:

    python scripts/graspbag_ray.py --graspbag target/release/graspbag \\
        --work /tmp/ray-job --shards 4 recordings/*

On a cluster started with `ray start --head` (and `ray start --address=HEAD:6379` on the
others), with the recordings and the work directory on shared storage:

    python scripts/graspbag_ray.py --address auto --graspbag /shared/bin/graspbag \\
        --work /shared/jobs/week51 --shards 64 /shared/recordings/*

Exit status: 0 when every task succeeded, 1 when one failed (its command and its stderr are
printed), 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import ray


@ray.remote
def run(argv: list[str]) -> str:
    """Runs one graspbag command; its stdout, or an error with its stderr."""
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(
            f"{' '.join(argv)} exited {done.returncode}:\n{done.stderr.strip()}"
        )
    return done.stdout


def shards(recordings: list[Path], count: int) -> list[list[Path]]:
    """The recordings in `count` contiguous shards of their sorted order (none empty)."""
    ordered = sorted(recordings)
    count = max(1, min(count, len(ordered)))
    bounds = [len(ordered) * k // count for k in range(count + 1)]
    return [ordered[bounds[k] : bounds[k + 1]] for k in range(count)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recordings", nargs="+", type=Path, help="recordings (.mcap or bag directories)")
    parser.add_argument("--graspbag", required=True, type=Path, help="the graspbag binary")
    parser.add_argument("--work", required=True, type=Path, help="work directory (shared storage)")
    parser.add_argument("--shards", type=int, default=4, help="shards (Ray tasks per stage)")
    parser.add_argument("--address", default=None, help="Ray cluster address (default: a local one)")
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of a local Ray instance")
    parser.add_argument("--seed", type=int, default=0, help="learn's seed")
    parser.add_argument("--max-reprobes", type=int, default=None, help="learn's --max-reprobes")
    args = parser.parse_args()
    if args.shards < 1:
        parser.error("--shards must be at least 1")
    graspbag = str(args.graspbag.resolve())
    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    recordings = [p.resolve() for p in args.recordings]
    for p in recordings:
        if not p.exists():
            parser.error(f"{p}: no such recording")

    ray.init(address=args.address, num_cpus=args.num_cpus, include_dashboard=False,
             log_to_driver=False)
    parts = shards(recordings, args.shards)
    datasets = [work / f"shard-{k:04}" / "dataset" for k in range(len(parts))]
    learn_opts = ["--seed", str(args.seed)]
    if args.max_reprobes is not None:
        learn_opts += ["--max-reprobes", str(args.max_reprobes)]
    try:
        # Ingest and fit each shard; each shard's fit waits only on its own ingest.
        ray.get([run.remote([graspbag, "ingest", *map(str, shard), "--out", str(d)])
                 for shard, d in zip(parts, datasets)])
        fit_parts = [d.parent / "fit.part" for d in datasets]
        ray.get([run.remote([graspbag, "fit", str(d), "--part", str(p)])
                 for d, p in zip(datasets, fit_parts)])
        models = work / "models.json"
        subprocess.run([graspbag, "fit", "--merge", *map(str, fit_parts), "--out", str(models)],
                       check=True, stdout=subprocess.DEVNULL)
        learn_parts = [d.parent / "learn.part" for d in datasets]
        ray.get([run.remote([graspbag, "learn", str(d), "--models", str(models),
                             "--part", str(p), *learn_opts])
                 for d, p in zip(datasets, learn_parts)])
        policy = work / "policy.json"
        subprocess.run([graspbag, "learn", "--merge", *map(str, learn_parts), "--models",
                        str(models), "--out", str(policy), "--seed", str(args.seed)],
                       check=True, stdout=subprocess.DEVNULL)
    except (ray.exceptions.RayTaskError, subprocess.CalledProcessError) as e:
        print(f"graspbag_ray: {e}", file=sys.stderr)
        return 1
    finally:
        ray.shutdown()
    print(f"graspbag_ray: {len(recordings)} recordings in {len(parts)} shards: "
          f"wrote {models} and {policy}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
