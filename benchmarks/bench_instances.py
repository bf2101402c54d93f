"""The camera-only instance segmentation (perception.instances) against the label image.

    python benchmarks/bench_instances.py --scenes 34 --out benchmarks/results/instances.json

Seeded random scenes of 10, 15 and 20 objects (seed 700000 + 1000 n + k, away from the training
and benchmark seeds), settled in the station and seen by the ideal and the d415 camera. Per
scene: the true objects with at least MIN_CELLS visible cells, the instances found, the mean
IoU of each true object with its best instance, the over-segmented fraction (an object's best
instance holds under half of it) and the under-segmented fraction (objects whose best instance
is another's too). Also the unseen cells and their ceiling (perception.visibility). Written
after every scene (resumable); prints the means with their spread.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.perception.instances import matched_quality, segment_instances
from ge_drake.perception.visibility import unseen_ceiling_m
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import object_heightmap, observe
from ge_drake.sim.station import StationCache
from ge_drake.study.stats import summary

SEED_BASE = 700_000


def scene_rows(cache: StationCache, n: int, k: int) -> list[dict]:
    spec = random_scene(n, SEED_BASE + 1000 * n + k)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    rows = []
    for camera in ("ideal", "d415"):
        station.config = replace(station.config, camera=replace(station.config.camera, model=camera))
        obs = observe(station, spec)
        truth = object_heightmap(station, obs.label_heightmap, len(spec.objects))
        instances = segment_instances(obs.color_heightmap, obs.depth_heightmap_m, obs.seen)
        ceiling = unseen_ceiling_m(obs.surface_m, obs.seen, obs.camera, station.config.workspace, 0.1)
        unseen = ~obs.seen
        rows.append(
            {
                "objects": n,
                "k": k,
                "camera": camera,
                **matched_quality(instances, truth),
                "unseen_cells": int(unseen.sum()),
                "unseen_ceiling_mm_median": float(np.median(ceiling[unseen]) * 1000) if unseen.any() else 0.0,
            }
        )
    station.config = replace(station.config, camera=replace(station.config.camera, model="ideal"))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=34, help="scenes per object count")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    done = json.loads(args.out.read_text())["rows"] if args.out.is_file() else []
    have = {(r["objects"], r["k"]) for r in done}
    cache = StationCache(Config())
    jobs = [(n, k) for n in (10, 15, 20) for k in range(args.scenes) if (n, k) not in have]
    for n, k in tqdm(jobs, desc="scenes"):
        done += scene_rows(cache, n, k)
        atomic_write_json(args.out, {"rows": done})
    figures = {}
    for camera in ("ideal", "d415"):
        rows = [r for r in done if r["camera"] == camera]
        figures[camera] = {
            key: summary([r[key] for r in rows])
            for key in ("mean_iou", "over_segmented", "under_segmented", "instances", "objects", "unseen_cells")
        }
    atomic_write_json(args.out, {"rows": done, "summary": figures})
    print(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
