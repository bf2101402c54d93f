"""The camera check's band of a round flank's hidden bulge (planning.flanks), on lone round
blocks: how many striking descents the check lets through with and without it, and how many
of the grasps the truth passes it keeps.

    python benchmarks/bench_hidden_flanks.py --camera d415 --out benchmarks/results/hidden-flanks-d415.json

Scenes: a cylinder lying on its side and a half cylinder, each at five places of the
workspace (near and far from the camera's nadir) and two yaws (axis along y, along x), alone
on the table, settled. Grasps: every third of the pixels within 16 cells (3.2 cm) of the
block's center, eight jaw angles each, at the full stroke and the rule's height. Verdicts:
the truth's descent with no clearance (striking: it touches the block; free: it touches
nothing), and the planner's own check of the camera's frame (`camera_checker`, its clearance
for this camera), with the band (today's) and without (`hidden_flanks` emptied).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from tqdm import tqdm

from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import ObjectSpec, SceneSpec, resting_z_m
from ge_drake.perception.perceive import camera_view
from ge_drake.planning import scene_model
from ge_drake.planning.candidates import CandidateSettings, camera_checker
from ge_drake.planning.generators import Candidates
from ge_drake.planning.model_check import ExactChecker
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache
from ge_drake.sim.truth import scene_from_station

BLOCKS = (  # (shape, roll-pitch-yaw) lying with its round flank up, the axis along y, then x
    ("cylinder", (np.pi / 2, 0.0, 0.0)),
    ("cylinder", (np.pi / 2, 0.0, np.pi / 2)),
    ("half_cylinder", (0.0, 0.0, 0.0)),
    ("half_cylinder", (0.0, 0.0, np.pi / 2)),
)
PLACES = ((-0.33, 0.0), (-0.34, 0.12), (-0.62, -0.12), (-0.5, 0.17), (-0.42, -0.08))
RADIUS_CELLS = 16


def grasps_about(center: tuple[int, int], cells: int) -> Candidates:
    rows, cols = np.mgrid[-RADIUS_CELLS : RADIUS_CELLS + 1, -RADIUS_CELLS : RADIUS_CELLS + 1]
    keep = np.hypot(rows, cols) <= RADIUS_CELLS
    pixels = np.column_stack([rows[keep] + center[0], cols[keep] + center[1]])
    pixels = pixels[((pixels >= 0) & (pixels < cells)).all(axis=1)]
    angles = np.arange(8) * np.pi / 8
    pixels, angles = np.repeat(pixels, 8, axis=0)[::3], np.tile(angles, len(pixels))[::3]
    return Candidates("grasp", pixels, angles, np.ones(len(angles), bool))


def camera_check(view, config: Config, banded: bool):
    """The planner's check of the camera's frame (its clearance for this camera, the target
    exclusive), with the band (today's) or without (`hidden_flanks` emptied)."""
    original = scene_model.hidden_flanks
    if not banded:
        n = config.workspace.cells
        scene_model.hidden_flanks = lambda *args: (np.zeros((n, n), bool), np.full((n, n, 4), np.nan, np.float32))
    try:
        clearance = CandidateSettings(scene_source="camera").check_clearance_m(view.camera.depth_unit_m)
        return camera_checker(view, config.workspace, clearance, True)[0]
    finally:
        scene_model.hidden_flanks = original


def passed(checker, which: list[int], candidates: Candidates, everything: bool) -> int:
    """How many of the grasps `which` `checker` passes: the descent only, or (with `everything`)
    the descent and the closing."""
    verdicts = [checker.grasp(tuple(candidates.pixels[k]), float(candidates.angles_rad[k])) for k in which]
    return int(sum(all(v) if everything else v[0] for v in verdicts))


def scene_row(cache: StationCache, config: Config, shape: str, rpy, place) -> dict:
    R_WO = RotationMatrix(RollPitchYaw(*rpy))
    block = ObjectSpec(shape, "red", LABEL_COLORS["red"], (*place, resting_z_m(shape, R_WO)), rpy)
    name = f"flank-{shape}-{place[0]}-{place[1]}-{rpy[2]:.2f}"
    spec = SceneSpec("case", name, (block,), 0)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = config.workspace
    touching = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws, clearance_m=0.0)
    candidates = grasps_about(ws.pixel_of_xy(*place), ws.cells)
    blockers = touching.descent_blockers_of(candidates)
    striking = [k for k, met in enumerate(blockers) if met == {0}]
    free = [k for k, met in enumerate(blockers) if not met]
    view = camera_view(obs)
    row = {"scene": name, "grasps": len(candidates), "striking": len(striking), "free": len(free)}
    for label, banded in (("band", True), ("no_band", False)):
        checker = camera_check(view, config, banded)
        row[label] = {
            "striking_passed": passed(checker, striking, candidates, everything=False),
            "free_kept": passed(checker, free, candidates, everything=True),
        }
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--camera", choices=("ideal", "d415"), default="d415")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    config = Config()
    config = replace(config, camera=replace(config.camera, model=args.camera))
    cache = StationCache(config)
    rows = []
    for shape, rpy in tqdm(BLOCKS, desc="blocks"):
        for place in PLACES:
            rows.append(scene_row(cache, config, shape, rpy, place))
            print(json.dumps(rows[-1]), flush=True)
    totals = {"striking": sum(r["striking"] for r in rows), "free": sum(r["free"] for r in rows)}
    for label in ("band", "no_band"):
        totals[label] = {key: sum(r[label][key] for r in rows) for key in ("striking_passed", "free_kept")}
    atomic_write_json(args.out, {"camera": args.camera, "scenes": len(rows), "totals": totals, "rows": rows})
    print(json.dumps(totals))


if __name__ == "__main__":
    main()
