"""The camera check's space beneath a block lying on the target (planning.beneath), grasp by
grasp on seeded clutter: how many grasps near the target whose pads would close on the target
and another block (the truth's verdict) the check lets through with and without it, and how
many grasps that close on a block other than the target alone it keeps.

    python benchmarks/bench_target_beneath.py --camera d415 --scenes 30 --hull-grow-mm 0 2 4 10 16 \
        --out benchmarks/results/target-beneath-d415.json

Scenes: seeded random clutter of 10, 15 and 20 objects in turn (seeds 530000 + k, as
bench_camera_check), settled; the target the drawn one, or another colored block in view.
Grasps: up to 60 pixels of other blocks within 6 cm of the target (the label image's cells,
for choosing where to ask), eight jaw angles each, at the full stroke and the rule's height.
Verdicts: the truth's (no clearance): the descent free, and the closing region meeting the
target and another block ("with the target") or blocks other than the target ("clean"); the
planner's own check of the camera's frame (`camera_checker`, its clearance), with the space
beneath (today's) and without (`target_beneath_m` emptied): passed when its descent is free and
its pads close on something other than the target beside another. `--hull-grow-mm` adds a
variant per value of `beneath.HULL_GROW_M` (how far beyond the hull of the target's seen parts
it may lie beneath another).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt
from tqdm import tqdm

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.perception.instances import OCCUPIED_MIN_M
from ge_drake.perception.perceive import camera_view
from ge_drake.planning import beneath, scene_model
from ge_drake.planning.candidates import CandidateSettings, camera_checker
from ge_drake.planning.generators import Candidates
from ge_drake.planning.model_check import ExactChecker
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import object_heightmap, observe, visible_target
from ge_drake.sim.station import StationCache
from ge_drake.sim.truth import scene_from_station

NEAR_M = 0.06
PIXELS = 60


def grasps_near_target(labels: np.ndarray, obs, target: int, resolution_m: float, rng) -> Candidates:
    """Grasps on other blocks' cells within NEAR_M of the target's (`labels`: the label image's
    cells by object index)."""
    target = labels == target
    near = distance_transform_edt(~target) * resolution_m <= NEAR_M
    other = near & ~target & (labels >= 0) & (obs.depth_heightmap_m > OCCUPIED_MIN_M)
    pixels = np.column_stack(np.nonzero(other))
    pixels = pixels[rng.permutation(len(pixels))[:PIXELS]]
    angles = np.arange(8) * np.pi / 8
    pixels, angles = np.repeat(pixels, 8, axis=0), np.tile(angles, len(pixels))
    return Candidates("grasp", pixels.astype(int), angles, np.ones(len(angles), bool))


def camera_passes(
    view, config: Config, candidates: Candidates, groups: list[list[int]], grow_m: float | None
) -> list[int]:
    """How many of each group of grasps the planner's check passes (one check of the frame for
    all): with the space beneath at the hull grown by `grow_m` (today's: `beneath.HULL_GROW_M`),
    or none (None)."""
    original, original_grow = scene_model.target_beneath_m, beneath.HULL_GROW_M
    if grow_m is None:
        scene_model.target_beneath_m = lambda heights, *args: np.zeros(heights.shape, np.float32)
    else:
        beneath.HULL_GROW_M = grow_m
    try:
        clearance = CandidateSettings(scene_source="camera").check_clearance_m(view.camera.depth_unit_m)
        checker, _ = camera_checker(view, config.workspace, clearance, True)
        grasps = [(tuple(candidates.pixels[k]), float(candidates.angles_rad[k])) for k in range(len(candidates))]
        return [sum(all(checker.grasp(*grasps[k])) for k in which) for which in groups]
    finally:
        scene_model.target_beneath_m, beneath.HULL_GROW_M = original, original_grow


def scene_row(cache: StationCache, config: Config, k: int, variants: dict[str, float | None]) -> dict:
    n_objects = (10, 15, 20)[k % 3]
    spec = random_scene(n_objects, 530_000 + k, workspace=config.workspace, scene=config.scene)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    spec = visible_target(station, spec, np.random.default_rng([k, 1]))
    obs = observe(station, spec)
    ws = config.workspace
    truth = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws, clearance_m=0.0)
    target = spec.target_index
    labels = object_heightmap(station, obs.label_heightmap, len(spec.objects))
    candidates = grasps_near_target(labels, obs, target, ws.resolution_m, np.random.default_rng(k))
    free = [not met for met in truth.descent_blockers_of(candidates)]
    owners = truth.closing_owners_of(candidates)
    with_target = [i for i, met in enumerate(owners) if free[i] and target in met and len(met) > 1]
    clean = [i for i, met in enumerate(owners) if free[i] and met and target not in met]
    view = camera_view(obs)
    row = {"scene": k, "objects": n_objects, "grasps": len(candidates)}
    row["truth"] = {"with_target": len(with_target), "clean": len(clean)}
    for label, grow_m in variants.items():
        passed, kept = camera_passes(view, config, candidates, [with_target, clean], grow_m)
        row[label] = {"with_target_passed": passed, "clean_kept": kept}
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--camera", choices=("ideal", "d415"), default="d415")
    parser.add_argument("--scenes", type=int, default=30)
    parser.add_argument("--hull-grow-mm", type=float, nargs="*", default=[])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    variants = {"beneath": beneath.HULL_GROW_M, "no_beneath": None}
    variants.update({f"grow_{mm:g}mm": mm / 1000 for mm in args.hull_grow_mm})
    config = Config()
    config = replace(config, camera=replace(config.camera, model=args.camera))
    cache = StationCache(config)
    rows = []
    for k in tqdm(range(args.scenes), desc="scenes"):
        rows.append(scene_row(cache, config, k, variants))
        print(json.dumps(rows[-1]), flush=True)
    totals = {"truth": {key: sum(r["truth"][key] for r in rows) for key in ("with_target", "clean")}}
    for label in variants:
        totals[label] = {key: sum(r[label][key] for r in rows) for key in ("with_target_passed", "clean_kept")}
    out = {"camera": args.camera, "scenes": len(rows), "hull_grow_mm": beneath.HULL_GROW_M * 1000}
    atomic_write_json(args.out, {**out, "totals": totals, "rows": rows})
    print(json.dumps(totals))


if __name__ == "__main__":
    main()
