"""The target's instance (perception.target_instance) against the label image, with and without
the target's color deciding which cells of an instance mostly inside the mask are the target's.

    python benchmarks/bench_target_instance.py --scenes 20 --out benchmarks/results/target-instance-d415.json

Seeded random scenes of 10, 15 and 20 objects (bench_instances' seeds), settled in the station
and seen by the camera (`--camera`, d415 by default). Every colored object the camera sees
(at least MIN_CELLS cells) is a target in turn, named by its color as the user would. Per
target and rule, over the seen occupied cells: the target instance's cells, those that are the
target's (precision), the target's seen cells it holds (recall), and its cells of other objects
(foreign). Written after every scene (resumable); prints totals and per-target means.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from ge_drake.core.config import Config, with_camera
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.perception.instances import segment_instances
from ge_drake.perception.segmentation import TargetColor
from ge_drake.perception.target_instance import judged_target_cells
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import object_heightmap, observe
from ge_drake.sim.station import StationCache
from ge_drake.study.stats import summary

SEED_BASE = 700_000  # bench_instances' scenes
RULES = ("whole", "color")  # instances mostly inside the mask whole; the planner's rule


def scene_rows(cache: StationCache, config: Config, n: int, k: int) -> list[dict]:
    spec = random_scene(n, SEED_BASE + 1000 * n + k)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    station.config = replace(station.config, camera=config.camera)
    obs = observe(station, spec)
    truth = object_heightmap(station, obs.label_heightmap, len(spec.objects))
    instances = segment_instances(obs.color_heightmap, obs.depth_heightmap_m, obs.seen)
    targets = [(index, TargetColor(o.label, o.rgb)) for index, o in enumerate(spec.objects) if o.label != "block"]
    rows = judged_target_cells(obs, instances, truth, targets, station.config.perception)
    return [{"objects": n, "k": k, **row} for row in rows]


def figures(rows: list[dict]) -> dict:
    out = {}
    for rule in RULES:
        mine = [r for r in rows if r["rule"] == rule]
        cells, true, seen = (sum(r[key] for r in mine) for key in ("cells", "true", "seen"))
        out[rule] = {
            "targets": len(mine),
            "precision": true / max(cells, 1),
            "recall": true / max(seen, 1),
            "foreign_cells": sum(r["foreign"] for r in mine),
            "targets_with_20_foreign": sum(r["foreign"] >= 20 for r in mine),
            "per_target_precision": summary([r["true"] / max(r["cells"], 1) for r in mine]),
            "per_target_recall": summary([r["true"] / max(r["seen"], 1) for r in mine]),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=20, help="scenes per object count")
    parser.add_argument("--camera", choices=("ideal", "d415"), default="d415")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    done = json.loads(args.out.read_text())["rows"] if args.out.is_file() else []
    have = {(r["objects"], r["k"]) for r in done}
    config = with_camera(Config(), args.camera)
    cache = StationCache(config)
    jobs = [(n, k) for n in (10, 15, 20) for k in range(args.scenes) if (n, k) not in have]
    for n, k in tqdm(jobs, desc="scenes"):
        done += scene_rows(cache, config, n, k)
        atomic_write_json(args.out, {"camera": args.camera, "rows": done})
    result = {"camera": args.camera, "rows": done, "summary": figures(done)}
    atomic_write_json(args.out, result)
    print(json.dumps(result["summary"], indent=1))


if __name__ == "__main__":
    main()
