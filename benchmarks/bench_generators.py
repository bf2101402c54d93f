"""SCT and exact-check speed on settled clutter.

    python benchmarks/bench_generators.py --scenes 3 --repeats 30

Per seeded random scene (20 blocks): the grasp SCT over the whole region of interest (up to
100 x 100 pixels x 16 orientations = 160 000 candidates), the push SCT (30 000), and the exact
FCL checks (true geometry) of the 100 sampled grasps and pushes `generate` returns. Medians with
the interquartile range over the repeats, and the per-candidate cost ratio exact / SCT.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ge_drake.core.config import Config
from ge_drake.core.scene import random_scene
from ge_drake.planning.generators import SCTConfig, generate, grasp_sct, push_sct
from ge_drake.planning.model_check import ExactChecker
from ge_drake.sim.station import StationCache
from ge_drake.sim.truth import scene_from_station
from ge_drake.study.scenes import settled_scene


def timed(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def quartiles(values) -> dict:
    q1, q2, q3 = np.percentile(values, [25, 50, 75])
    return {"median_ms": 1000 * q2, "iqr_ms": [1000 * q1, 1000 * q3], "n": len(values)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    cache = StationCache(Config())
    results = []
    for seed in range(args.scenes):
        scene = settled_scene(cache, random_scene(20, 900 + seed))
        if scene is None:
            continue
        station, center, pixels = scene.station, scene.center, scene.roi
        depth, ws = scene.obs.depth_heightmap_m, station.config.workspace
        n_grasp = len(pixels) * SCTConfig().n_orientations
        sct_grasp = timed(lambda: grasp_sct(depth, pixels, workspace=ws), args.repeats)
        sct_push = timed(lambda: push_sct(depth, pixels, center, workspace=ws), args.repeats)
        generated = generate(depth, center, np.random.default_rng(seed), workspace=ws)
        checker = ExactChecker(scene_from_station(station), depth, workspace=ws)
        exact_grasp = timed(lambda: checker.check(generated.grasps), args.repeats)
        exact_push = timed(lambda: checker.check(generated.pushes), args.repeats)
        per_sct = np.median(sct_grasp) / n_grasp
        per_exact = np.median(exact_grasp) / max(1, len(generated.grasps))
        results.append(
            {
                "seed": 900 + seed,
                "grasp_candidates": n_grasp,
                "sct_grasp_roi": quartiles(sct_grasp),
                "sct_push_roi": quartiles(sct_push),
                "exact_grasps": {**quartiles(exact_grasp), "candidates": len(generated.grasps)},
                "exact_pushes": {**quartiles(exact_push), "candidates": len(generated.pushes)},
                "exact_over_sct_per_candidate": per_exact / per_sct,
            }
        )
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
