"""Data-collection throughput: labelled samples per core-hour with one worker and with two, on
the same seeded episodes (the collection is deterministic: both runs make the same samples).

    python benchmarks/bench_collect.py --samples 60 --out benchmarks/results/collect-throughput.json

Wall time is the whole command (the pool sizing over 20000 scene draws, the worker processes'
start and their station builds included); compute time is the sum of the episodes' own times.
Per core-hour = samples / (wall seconds x workers / 3600).

With `--ray`, a third run puts the same episodes on Ray (`collect --ray local`, two workers) and
the script exits 1 unless its samples are the process pool's, timings aside. That check was a
test (tests/test_collect.py) until the suite reached its 6-minute bound (38 s of two cores);
tests/test_runner.py still runs the job runner itself on Ray.

    python benchmarks/bench_collect.py --samples 8 --seed 5 --ray --out benchmarks/results/collect-ray.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ge_drake.core.files import atomic_write_json
from ge_drake.learning.dataset import read_dataset


def samples_of(folder: Path) -> list[str]:
    """The dataset's episodes without their timings: what must not depend on how it was run."""
    return [json.dumps(e, sort_keys=True) for e in read_dataset(folder)[1]]


def run(workers: int, samples: int, seed: int, ray: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "ge_drake.collect",
                "--out",
                tmp,
                "--samples",
                str(samples),
                "--workers",
                str(workers),
                "--seed",
                str(seed),
                "--quiet",
                *(["--ray", "local"] if ray else []),
            ],
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - start
        if result.returncode != 0:
            raise SystemExit(result.stderr)
        manifest = json.loads((Path(tmp) / "manifest.json").read_text())
        lines = [json.loads(line) for line in (Path(tmp) / "episodes.jsonl").read_text().splitlines()]
        used = [r for r in lines if r["job"] < manifest["episodes"]]
        n = manifest["counts"]["samples"]
        compute = sum(r["wall_s"] for r in used)
        return {
            "runner": "ray" if ray else "process pool",
            "samples_digest": samples_of(Path(tmp)),
            "workers": workers,
            "samples": n,
            "episodes": manifest["episodes"],
            "wall_s": wall,
            "compute_s": compute,
            "samples_per_core_hour": n / (wall * workers / 3600),
            "samples_per_compute_hour": n / (compute / 3600),
            "counts": manifest["counts"],
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=60)
    parser.add_argument("--seed", type=int, default=100, help="not the training set's seed")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--ray", action="store_true", help="also run on Ray (local) and require the same samples")
    args = parser.parse_args()
    runs = {"one_worker": run(1, args.samples, args.seed), "two_workers": run(2, args.samples, args.seed)}
    if args.ray:
        runs["ray_two_workers"] = run(2, args.samples, args.seed, ray=True)
    reference = runs["one_worker"]["samples_digest"]
    same = {name: r.pop("samples_digest") == reference for name, r in runs.items()}
    result = {
        **runs,
        "same_samples_as_one_worker": same,
        "speedup_two_over_one": runs["one_worker"]["wall_s"] / runs["two_workers"]["wall_s"],
        "date": time.strftime("%Y-%m-%d"),
        "command": " ".join(sys.argv),
    }
    atomic_write_json(args.out, result)
    print(json.dumps({k: v for k, v in result.items() if k != "command"}, indent=1, default=str)[:2000])
    if not all(same.values()):
        raise SystemExit(f"different samples: {same}")


if __name__ == "__main__":
    main()
