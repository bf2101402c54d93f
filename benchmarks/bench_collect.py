"""Data-collection throughput: labelled samples per core-hour with one worker and with two, on
the same seeded episodes (the collection is deterministic: both runs make the same samples).

    python benchmarks/bench_collect.py --samples 60 --out benchmarks/results/collect-throughput.json

Wall time is the whole command (the pool sizing over 20000 scene draws, the worker processes'
start and their station builds included); compute time is the sum of the episodes' own times.
Per core-hour = samples / (wall seconds x workers / 3600).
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


def run(workers: int, samples: int, seed: int) -> dict:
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
    args = parser.parse_args()
    one = run(1, args.samples, args.seed)
    two = run(2, args.samples, args.seed)
    result = {
        "one_worker": one,
        "two_workers": two,
        "speedup_two_over_one": one["wall_s"] / two["wall_s"],
        "date": time.strftime("%Y-%m-%d"),
        "command": " ".join(sys.argv),
    }
    atomic_write_json(args.out, result)
    print(json.dumps({k: v for k, v in result.items() if k != "command"}, indent=1, default=str)[:2000])


if __name__ == "__main__":
    main()
