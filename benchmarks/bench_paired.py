"""Paired speed comparison: the default configuration (A) against a variant (B), on the same
settled scenes, in one process, alternating which runs first.

    python benchmarks/bench_paired.py --variant variant.yaml --objects 20 --scenes 8 --out paired.json

Separate runs of `bench_execution.py` on this machine differ by up to about 20% with nothing
changed, so a speed change smaller than that needs this: per scene, the execution benchmark's
actions (two grasps, two pushes) run from the same settled start with A and with B, and the
figure is the ratio of their wall times, scene by scene. `--variant` is a YAML file of
configuration sections, as `run_episode --config` takes (say `sleep: {robot_margin_m: 0.015}`).
Resumable from --out.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy import stats
from tqdm import tqdm

from ge_drake.core.config import Config, load_config
from ge_drake.core.scene import random_scene
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.station import StationCache, load_scene
from ge_drake.study.results import load_rows, save_and_print_summary, save_rows
from ge_drake.study.scenes import execution_benchmark_actions, spec_at_poses


def run_scene(seed: int, objects: int, caches: dict[str, StationCache]) -> dict:
    spec = random_scene(objects, seed)
    station = caches["A"].for_scene(spec)
    prepare_scene(station, spec)
    start = spec_at_poses(spec, station.object_poses())
    row = {"seed": seed}
    for label in ("A", "B") if seed % 2 == 0 else ("B", "A"):
        station = caches[label].for_scene(start)
        load_scene(station, start)
        outcomes = execution_benchmark_actions(station, start, np.random.default_rng(1000 + seed))
        row[label] = {
            "actions": len(outcomes),
            "wall_s": sum(o.wall_time_s for o in outcomes),
            "sim_s": sum(o.sim_time_s for o in outcomes),
        }
    return row


def report(rows: list[dict]) -> dict:
    rows = [r for r in rows if r["A"]["actions"] and r["B"]["actions"]]
    ratios = np.array([r["B"]["wall_s"] / r["A"]["wall_s"] for r in rows])
    half = (
        stats.t.ppf(0.975, len(ratios) - 1) * ratios.std(ddof=1) / np.sqrt(len(ratios))
        if len(ratios) > 1
        else float("nan")
    )
    per_action = {
        label: sum(r[label]["wall_s"] for r in rows) / sum(r[label]["actions"] for r in rows) for label in ("A", "B")
    }
    return {
        "scenes": len(rows),
        "wall_s_per_action": per_action,
        "ratio_B_over_A": {
            "mean": float(ratios.mean()),
            "std": float(ratios.std(ddof=1)) if len(ratios) > 1 else 0.0,
            "ci95": [float(ratios.mean() - half), float(ratios.mean() + half)],
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variant", type=Path, required=True, help="YAML configuration sections for B")
    parser.add_argument("--objects", type=int, default=20)
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    try:
        variant = load_config(args.variant)
    except ValueError as error:
        parser.error(f"--variant: {error}")
    caches = {"A": StationCache(Config()), "B": StationCache(variant)}
    rows = load_rows(args.out)
    done = {r["seed"] for r in rows}
    for seed in tqdm(range(args.scenes), desc="scenes"):
        if seed not in done:
            rows.append(run_scene(seed, args.objects, caches))
            save_rows(args.out, rows, variant=variant.to_dict())
    save_and_print_summary(args.out, rows, report(rows), variant=variant.to_dict())


if __name__ == "__main__":
    main()
