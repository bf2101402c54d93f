"""The camera-only model check against the truth, grasp by grasp: how many of the target's
grasps that the true geometry passes the camera's check keeps, and how many whose descent
strikes a block (the truth with no clearance) it lets through, per variant of the scene model.

    python benchmarks/bench_camera_check.py --camera ideal --scenes 30 \
        --out benchmarks/results/camera-check-ideal.json

Scenes: seeded random clutter of 10, 15 and 20 objects in turn (seeds 530000 + k, none in the
training data nor the Table I scenes), settled; the target is the drawn one, or another colored
block in view. Grasps: 40 pixels of the target's segmented mask, 8 jaw angles each. Variants:
`cells` (columns over whole cells; a seen block's hidden continuation within the reach of its
border), `+footprint` (columns drawn in to the points seen in their cells), `+convex` (a hidden
continuation must keep the block convex and no longer than the longest block), and
`+denoised` (the seen tops lowered to their neighbourhood's median within the camera's noise,
`scene_model.denoised_tops_m`; the others run without it), and `+step` (the columns a depth
step lower, the camera's `depth_unit_m`: 1 mm on the d415 camera, none on the ideal one; the
others read the depth as continuous), and `+raised` (today's scene model and the adaptive grasp
height: each grasp at the lowest raise of the ladder that the camera's check passes, judged by
the truth at that height; `--raise-step-mm` and `--max-raise-mm` set the ladder, by default
the planner's, `PrimitiveConfig.grasp_raises_m`), and `+raised-flanks` (the same without the band
of a round flank's hidden bulge, `planning.flanks`).
`--clearance-mm`: the camera check's sideways clearance (default: the planner's on stepped depth,
`CAMERA_CLEARANCE_M`); the truth's verdict keeps the oracle's 3 mm.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.gripper import RG2
from ge_drake.core.scene import random_scene
from ge_drake.perception.perceive import camera_view
from ge_drake.planning import scene_model
from ge_drake.planning.candidates import CAMERA_CLEARANCE_M, camera_checker, model_checker
from ge_drake.planning.generators import Candidates
from ge_drake.planning.primitives import PrimitiveConfig
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe, visible_target
from ge_drake.sim.station import StationCache

VARIANTS = (
    "cells",
    "footprint",
    "cells+convex",
    "footprint+convex",
    "footprint+convex+denoised",
    "+step",
    "+raised",
    "+raised-flanks",
)
CONVEX, DENOISED, FLANKS = scene_model.convex_continuation, scene_model.denoised_tops_m, scene_model.hidden_flanks


def any_continuation(q_rows, *args, **kwargs) -> np.ndarray:
    return np.ones(len(q_rows), bool)


def raw_tops(depth_m: np.ndarray, seen: np.ndarray) -> np.ndarray:
    return depth_m


def no_flanks(round_flank: np.ndarray, *args) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(round_flank.shape, bool), np.full((*round_flank.shape, 4), np.nan, np.float32)


def target_grasps(mask: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.nonzero(mask)
    pick = np.random.default_rng(seed).choice(len(rows), size=min(40, len(rows)), replace=False)
    pixels = np.repeat(np.column_stack([rows[pick], cols[pick]]), 8, axis=0)
    return pixels, np.tile(np.arange(8) * np.pi / 8, len(pick))


def raised_row(checker, truth, touching, pixels: np.ndarray, angles: np.ndarray, raises_m) -> dict:
    """`+raised`: each grasp at its lowest free raise in the camera's check, judged at it."""
    grasps = Candidates("grasp", pixels, angles, np.ones(len(angles), bool))
    _, raises = checker.safe_grasp_forms(grasps, (RG2.max_opening_m,), raises_m)
    passed = [(tuple(pixels[k]), float(angles[k]), None, float(raises[k])) for k in np.flatnonzero(np.isfinite(raises))]
    kept = sum(all(truth.grasp(*g)) for g in passed)
    return {"kept": int(kept), "strikes_passed": int(sum(not touching.grasp(*g)[0] for g in passed))}


def scene_row(cache: StationCache, config: Config, k: int, clearance_m: float, raises_m) -> dict | None:
    spec = random_scene((10, 15, 20)[k % 3], 530_000 + k, workspace=config.workspace, scene=config.scene)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    spec = visible_target(station, spec, np.random.default_rng([k, 1]))
    obs = observe(station, spec)
    view = camera_view(obs)
    if view.target_mask.sum() < 10:
        return None
    pixels, angles = target_grasps(view.target_mask, k)
    grasps = [(tuple(p), float(a)) for p, a in zip(pixels, angles)]
    truth = model_checker(station, obs.depth_heightmap_m, target=spec.target_index)
    touching = model_checker(station, obs.depth_heightmap_m, clearance_m=0.0)
    passes = np.array([all(truth.grasp(*g)) for g in grasps])
    strikes = np.array([not touching.grasp(*g)[0] for g in grasps])
    row = {"scene": k, "objects": len(spec.objects), "grasps": len(grasps)}
    row["truth"] = {"passes": int(passes.sum()), "strikes": int(strikes.sum())}
    for variant in VARIANTS:
        full = variant.startswith(("+step", "+raised"))  # today's scene model, all of it
        scene_model.convex_continuation = CONVEX if "convex" in variant or full else any_continuation
        scene_model.denoised_tops_m = DENOISED if "denoised" in variant or full else raw_tops
        scene_model.hidden_flanks = FLANKS if full and not variant.endswith("-flanks") else no_flanks
        seen = view if "footprint" in variant or full else replace(view, footprint_m=None)
        if not full:
            seen = replace(seen, camera=replace(seen.camera, depth_unit_m=0.0))
        checker, _ = camera_checker(seen, config.workspace, clearance_m, True)
        if variant.startswith("+raised"):
            row[variant] = raised_row(checker, truth, touching, pixels, angles, raises_m)
            continue
        ok = np.array([all(checker.grasp(*g)) for g in grasps])
        row[variant] = {"kept": int((ok & passes).sum()), "strikes_passed": int((ok & strikes).sum())}
    scene_model.convex_continuation, scene_model.denoised_tops_m, scene_model.hidden_flanks = CONVEX, DENOISED, FLANKS
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--camera", choices=("ideal", "d415"), default="ideal")
    parser.add_argument("--scenes", type=int, default=30)
    parser.add_argument("--clearance-mm", type=float, default=CAMERA_CLEARANCE_M * 1000)
    parser.add_argument("--raise-step-mm", type=float, default=PrimitiveConfig().grasp_raise_step_m * 1000)
    parser.add_argument("--max-raise-mm", type=float, default=PrimitiveConfig().max_grasp_raise_m * 1000)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    ladder = replace(
        PrimitiveConfig(), grasp_raise_step_m=args.raise_step_mm / 1000, max_grasp_raise_m=args.max_raise_mm / 1000
    )
    config = Config()
    config = replace(config, camera=replace(config.camera, model=args.camera))
    cache = StationCache(config)
    rows = []
    for k in range(args.scenes):
        row = scene_row(cache, config, k, args.clearance_mm / 1000, ladder.grasp_raises_m)
        if row is not None:
            rows.append(row)
            print(json.dumps(row), flush=True)
    totals = {name: {key: sum(r[name][key] for r in rows) for key in rows[0][name]} for name in ("truth", *VARIANTS)}
    atomic_write_json(
        args.out,
        {
            "camera": args.camera,
            "clearance_mm": args.clearance_mm,
            "raises_mm": [1000 * r for r in ladder.grasp_raises_m],
            "scenes": len(rows),
            "totals": totals,
            "rows": rows,
        },
    )
    print(json.dumps(totals))


if __name__ == "__main__":
    main()
