"""Execution speed: wall seconds per grasp and per push, and the real-time factor, in clutter.

    python benchmarks/bench_execution.py --objects 20 --scenes 10 --out benchmarks/results/execution-20.json

Per seeded random scene: two grasps (a random visible block at its mask center, across its
narrow axis) and two pushes (towards the target), alternating, with the default (fast)
settings. Resumes an interrupted run from its JSON file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ge_drake.core.config import Config, SimConfig
from ge_drake.core.scene import random_scene
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.station import StationCache
from ge_drake.study.results import load_rows, save_rows
from ge_drake.study.scenes import execution_benchmark_actions
from ge_drake.study.stats import summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", type=int, default=20)
    parser.add_argument("--scenes", type=int, default=10)
    parser.add_argument(
        "--time-step",
        type=float,
        default=SimConfig().time_step_s,
        help="the plant's step, s (default: the fast setting's %(default)s)",
    )
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = load_rows(args.out)
    done = {r["seed"] for r in rows}
    cache = StationCache(Config(sim=SimConfig(time_step_s=args.time_step)))
    for seed in tqdm(range(args.scenes), desc=f"{args.objects} objects"):
        if seed in done:
            continue
        rng = np.random.default_rng(1000 + seed)
        spec = random_scene(args.objects, seed)
        station = cache.for_scene(spec)
        prepare_scene(station, spec)
        scene_rows = []
        for k, outcome in enumerate(execution_benchmark_actions(station, spec, rng)):
            scene_rows.append(
                {
                    "seed": seed,
                    "k": k,
                    "primitive": outcome.primitive,
                    "outcome": outcome.outcome,
                    "reason": outcome.reason,
                    "wall_s": outcome.wall_time_s,
                    "sim_s": outcome.sim_time_s,
                    "awake": outcome.mean_awake_objects,
                    "late_wakes": outcome.late_wakes,
                    "contact_phase_wall_s": outcome.contact_phase_wall_s,
                    "settle_wall_s": outcome.settle_wall_s,
                }
            )
        rows += scene_rows or [{"seed": seed, "k": -1, "primitive": "none"}]
        save_rows(args.out, rows, objects=args.objects, time_step_s=args.time_step)
    actions = [r for r in rows if r["primitive"] in ("grasp", "push")]
    result = {
        "objects": args.objects,
        "time_step_s": args.time_step,
        "wall_s_per_action": summary(r["wall_s"] for r in actions),
        "wall_s_per_grasp": summary(r["wall_s"] for r in actions if r["primitive"] == "grasp"),
        "wall_s_per_push": summary(r["wall_s"] for r in actions if r["primitive"] == "push"),
        "real_time_factor": float(sum(r["sim_s"] for r in actions) / sum(r["wall_s"] for r in actions)),
        "contact_phase_wall_s": summary(r["contact_phase_wall_s"] for r in actions),
        "settle_wall_s": summary(r["settle_wall_s"] for r in actions),
        "awake_blocks": summary(r["awake"] for r in actions),
        "late_wakes_per_action": summary(r.get("late_wakes", 0) for r in actions),
        "grasp_success": sum(r["outcome"] == "success" for r in actions if r["primitive"] == "grasp"),
        "grasps": sum(r["primitive"] == "grasp" for r in actions),
    }
    save_rows(args.out, rows, objects=args.objects, time_step_s=args.time_step, summary=result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
