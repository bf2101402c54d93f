"""The SCT against the exact check, scene by scene: the counts of each verdict pair and their
rates with Wilson intervals. The report's schema and the command: `ge_drake/crosscheck.py`
(`python -m ge_drake.crosscheck --help`).
"""

from __future__ import annotations

import numpy as np

from ge_drake.core.scene import random_scene
from ge_drake.core.timing import timed
from ge_drake.planning.columns import scene_from_heightmap
from ge_drake.planning.generators import SCTConfig, grasp_sct, push_sct
from ge_drake.planning.model_check import ExactChecker
from ge_drake.sim.truth import scene_from_station
from ge_drake.study.scenes import SettledScene, settled_scene
from ge_drake.study.stats import wilson_interval

KINDS = ("grasp", "push")


COUNT_KEYS = (
    "n_candidates",
    "sct_accept",
    "exact_accept",
    "both_accept",
    "sct_accept_exact_reject",
    "sct_reject_exact_accept",
)


SCENES_RANGE = (1, 100_000)


def counts(sct: np.ndarray, exact: np.ndarray) -> dict[str, int]:
    return {
        "n_candidates": int(len(sct)),
        "sct_accept": int(sct.sum()),
        "exact_accept": int(exact.sum()),
        "both_accept": int((sct & exact).sum()),
        "sct_accept_exact_reject": int((sct & ~exact).sum()),
        "sct_reject_exact_accept": int((~sct & exact).sum()),
    }


def rates(c: dict[str, int]) -> dict[str, object]:
    out: dict[str, object] = dict(c)
    for name, num, den in (
        ("unsafe_rate", "sct_accept_exact_reject", "sct_accept"),
        ("missed_rate", "sct_reject_exact_accept", "exact_accept"),
    ):
        out[name] = c[num] / c[den] if c[den] else None
        out[f"{name}_wilson95"] = list(wilson_interval(c[num], c[den]))
    return out


def scene_row(cache, k: int, n_objects: int, seed: int, config, max_candidates: int | None = None) -> dict | None:
    """One scene's counts. With max_candidates, a seeded uniform subsample of each kind."""
    scene = settled_scene(cache, random_scene(n_objects, seed + k), SCTConfig())
    if scene is None:
        return None
    return row_of_scene(scene, k, n_objects, seed, config, max_candidates)


def row_of_scene(
    scene: SettledScene, k: int, n_objects: int, seed: int, config, max_candidates: int | None = None
) -> dict:
    """The counts of scene k (seed + k), settled and observed."""
    sct_cfg = SCTConfig()
    station, obs, center, pixels = scene.station, scene.obs, scene.center, scene.roi
    ws, depth = config.workspace, obs.depth_heightmap_m
    wall_s: dict[str, float] = {}
    with timed(wall_s, "sct"):
        candidates = {
            "grasp": grasp_sct(depth, pixels, sct_cfg, workspace=ws),
            "push": push_sct(depth, pixels, center, sct_cfg, workspace=ws),
        }
    true_checker = ExactChecker(scene_from_station(station), depth, workspace=ws)
    hm_checker = ExactChecker(scene_from_heightmap(depth, ws), depth, workspace=ws)
    row = {"scene": k, "seed": seed + k, "objects": n_objects, "target": list(center), "sct_s": wall_s["sct"]}
    rng = np.random.default_rng(seed + k)
    for kind in KINDS:
        c = candidates[kind]
        if max_candidates is not None and len(c) > max_candidates:
            c = c.subset(np.sort(rng.choice(len(c), max_candidates, replace=False)))
        with timed(wall_s, kind):
            exact = true_checker.check(c)
        exact_hm = hm_checker.check(c)
        row[kind] = {"true": counts(c.valid, exact), "heightmap": counts(c.valid, exact_hm), "exact_s": wall_s[kind]}
    return row


def summarise(rows: list[dict]) -> dict:
    report: dict = {}
    groups = {str(n): [r for r in rows if r["objects"] == n] for n in sorted({r["objects"] for r in rows})}
    groups["all"] = rows
    for kind in KINDS:
        report[kind] = {}
        for name, group in groups.items():
            true = {key: sum(r[kind]["true"][key] for r in group) for key in COUNT_KEYS}
            hm = {key: sum(r[kind]["heightmap"][key] for r in group) for key in COUNT_KEYS}
            n = true["n_candidates"]
            entry = rates(true)
            entry["vs_heightmap"] = rates(hm)
            entry["scenes"] = len(group)
            entry["sct_candidates_per_s"] = n / max(1e-9, sum(r["sct_s"] for r in group) / len(KINDS))
            entry["exact_candidates_per_s"] = n / max(1e-9, sum(r[kind]["exact_s"] for r in group))
            report[kind][name] = entry
    return report
