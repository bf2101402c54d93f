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

from ge_drake.core.config import Config
from ge_drake.core.decisions import NoAction
from ge_drake.core.scene import random_scene
from ge_drake.planning.baselines import sct_grasp_policy
from ge_drake.planning.model_check import ExactChecker
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache, load_scene
from ge_drake.sim.truth import scene_from_station
from ge_drake.study.results import merge_rows, parse_shard, run_resumable, save_and_print_summary
from ge_drake.study.scenes import spec_at_poses
from ge_drake.study.stats import wilson_interval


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
        entry = {**log[0]}
        if isinstance(decision, NoAction):
            entry.update(source="no_action", primitive=None, reason=decision.reason)
        else:
            # The executed decision against the exact check on the true geometry at zero
            # clearance (the policy asks for 3 mm): what must never go on in model-checked mode.
            exact = ExactChecker(scene_from_station(station), obs.depth_heightmap_m)
            exact_ok = (
                all(exact.grasp(decision.pixel, decision.angle_rad))
                if decision.primitive == "grasp"
                else exact.push(decision.pixel, decision.angle_rad)
            )
            outcome = execute(station, spec, decision, obs.depth_heightmap_m)
            entry.update(
                source=decision.source,
                primitive=decision.primitive,
                exact_ok=bool(exact_ok),
                struck=bool(outcome.struck_on_descent),
                lifted_target=outcome.lifted_target,
            )
        row["on" if mode else "off"] = entry
    return row


def report(rows: list[dict]) -> dict:
    out = {}
    for mode in ("off", "on"):
        entries = [r[mode] for r in rows]
        sct = [e for e in entries if e["source"].startswith("sct")]
        grasps = [e for e in entries if e["primitive"] == "grasp"]
        fallback = [e for e in grasps if not e["source"].startswith("sct")]
        struck = sum(e["struck"] for e in sct)
        out[mode] = {
            "sct_grasps": len(sct),
            "struck": struck,
            "strike_rate": struck / len(sct) if sct else None,
            "strike_rate_wilson95": list(wilson_interval(struck, len(sct))),
            "target_lifted": sum(e["lifted_target"] for e in sct),
            "removed_by_exact": sum(e["removed_by_exact"] for e in entries),
            "fallback_grasps": len(fallback),
            "fallback_struck": sum(e["struck"] for e in fallback),
            "fallback_pushes": sum(e["primitive"] == "push" for e in entries),
            "no_action": sum(e["source"] == "no_action" for e in entries),
            "executed_grasps": len(grasps),
            "executed_grasps_struck": sum(e["struck"] for e in grasps),
            "executed_grasps_exact_rejects": sum(not e["exact_ok"] for e in grasps),
            "executed_pushes_exact_rejects": sum(not e["exact_ok"] for e in entries if e["primitive"] == "push"),
        }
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
    i, n = parse_shard(args.shard)
    cache = StationCache(Config())
    rows, skipped = run_resumable(
        args.out,
        (k for k in range(args.scenes) if k % n == i),
        "scene",
        lambda k: run_scene(k, cache),
        desc=f"shard {i}/{n}",
    )
    save_and_print_summary(args.out, rows, report(rows), skipped=skipped)


if __name__ == "__main__":
    main()
