"""Model-checked mode: how often an executed grasp's fingers strike a block while descending,
with the exact check confirming each SCT-accepted grasp (mode on) and without it (mode off).

    python benchmarks/bench_model_checked.py --scenes 60 --shard 0/2 --out benchmarks/results/model-checked-0.json

Scene k: random clutter (10, 15 or 20 blocks, seed 7000 + k), settled; from that same state,
`policy.sct_grasp_policy` picks the target grasp with the mode off and with it on, and each is
executed (fast settings), watching finger-block contacts every 10 ms of the descent. Only grasps
that came from an SCT candidate count (a scene where none is left falls back to the centroid
baseline, which is reported apart). Resumable; --merge combines shards.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from ge_drake.benchmark import (load_rows, merge_rows, save_and_print_summary, save_rows, spec_at_poses,
                                wilson_interval)
from ge_drake.config import Config
from ge_drake.episode import StationCache, observe, prepare_scene
from ge_drake.execution import execute
from ge_drake.policy import sct_grasp_policy
from ge_drake.scene import random_scene
from ge_drake.station import load_scene


def run_scene(k: int, cache: StationCache) -> dict | None:
    spec = random_scene((10, 15, 20)[k % 3], 7000 + k)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    start = spec_at_poses(spec, station.object_poses())
    row = {"scene": k, "objects": len(spec.objects)}
    for mode in (False, True):
        load_scene(station, start)
        obs = observe(station, spec)
        log: list = []
        decision = sct_grasp_policy(obs, station, model_checked=mode, log=log)
        if decision is None:
            return None
        outcome = execute(station, spec, decision, obs.depth_heightmap_m)
        row["on" if mode else "off"] = {"source": decision.source, "struck": bool(outcome.struck_on_descent),
                                        "lifted_target": outcome.lifted_target, **log[0]}
    return row


def report(rows: list[dict]) -> dict:
    out = {}
    for mode in ("off", "on"):
        sct = [r[mode] for r in rows if r[mode]["source"].startswith("sct")]
        struck = sum(r["struck"] for r in sct)
        fallback = [r[mode] for r in rows if not r[mode]["source"].startswith("sct")]
        out[mode] = {"sct_grasps": len(sct), "struck": struck,
                     "strike_rate": struck / len(sct) if sct else None,
                     "strike_rate_wilson95": list(wilson_interval(struck, len(sct))),
                     "target_lifted": sum(r["lifted_target"] for r in sct),
                     "removed_by_exact": sum(r["removed_by_exact"] for r in sct),
                     "fallback_grasps": len(fallback),
                     "fallback_struck": sum(r["struck"] for r in fallback)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=60)
    parser.add_argument("--shard", default="0/1")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--merge", type=Path, nargs="*")
    args = parser.parse_args()
    if args.merge:
        rows = merge_rows(args.merge, "scene")
        save_and_print_summary(args.out, rows, report(rows))
        return
    i, n = (int(v) for v in args.shard.split("/"))
    rows = load_rows(args.out)
    done = {r["scene"] for r in rows}
    cache = StationCache(Config())
    for k in tqdm([k for k in range(args.scenes) if k % n == i and k not in done], desc=f"shard {i}/{n}"):
        row = run_scene(k, cache)
        if row is not None:
            rows.append(row)
        save_rows(args.out, rows)
    save_and_print_summary(args.out, rows, report(rows))


if __name__ == "__main__":
    main()
