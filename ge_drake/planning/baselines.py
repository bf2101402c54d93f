"""The comparison policies: `baseline_policy` grasps the target at its mask center across
its narrow axis; `sct_grasp_policy` takes the nearest SCT-valid grasp on the target,
model-checked by default (nothing unchecked goes on). `random_object_grasp` and
`push_towards_target` are the execution benchmark's seeded choices.
"""

from __future__ import annotations

import numpy as np

from ge_drake.core.decisions import Decision, NoAction
from ge_drake.perception.masks import mask_center
from ge_drake.planning.candidates import MODEL_CHECK_CLEARANCE_M, model_checker
from ge_drake.planning.generators import SCTConfig, fallback_push, grasp_sct, push_sct, roi_pixels
from ge_drake.planning.model_check import ExactChecker

MODEL_CHECKED_DEFAULT = True


def narrow_axis_angle_rad(mask: np.ndarray) -> float:
    """World angle of the mask's narrow axis (the jaw axis that closes across the object).
    Pixel (row, col) maps to world (y, x), so a pixel direction (d_col, d_row) is a world (dx, dy)."""
    rows, cols = np.nonzero(mask)
    pts = np.column_stack([cols, rows]).astype(float)
    pts -= pts.mean(axis=0)
    if len(pts) < 3:
        return 0.0
    eigenvalues, eigenvectors = np.linalg.eigh(pts.T @ pts)
    minor = eigenvectors[:, 0]
    return float(np.arctan2(minor[1], minor[0]) % np.pi)


def baseline_policy(obs, station=None, spec=None, record=None) -> Decision | None:
    center = mask_center(obs.target_mask)
    if center is None:
        return None
    return Decision("grasp", center, narrow_axis_angle_rad(obs.target_mask), source="baseline")


def sct_grasp_policy(
    obs, station, spec=None, record=None, *, model_checked: bool = MODEL_CHECKED_DEFAULT, log: list | None = None
) -> Decision | NoAction | None:
    """The baseline on the generators: of the SCT-valid grasps (whole region of interest, every
    orientation) whose center lies on the target, the one nearest the target's center; in
    model-checked mode the nearest that the exact checker (true geometry) also confirms, the
    rejected ones counted.

    When none is left: without the model check, the centroid baseline. In model-checked mode
    nothing unchecked goes on: the baseline grasp if the exact check confirms it, else the
    SCT-valid push start nearest the target whose descent the check confirms (the fixed
    fallback push when no start is SCT-valid), else `NoAction` with the reason.
    `log` receives {"sct": accepted on target, "removed_by_exact": n, "kept": 0 or 1,
    "fallback": None or the source of the fallback decision}."""
    center = mask_center(obs.target_mask)
    if center is None:
        return None
    ws = station.config.workspace
    cfg = SCTConfig()
    roi = roi_pixels(center, cfg.roi_size_px, ws.cells)
    grasps = grasp_sct(obs.depth_heightmap_m, roi, cfg, workspace=ws)
    on_target = grasps.valid & obs.target_mask[grasps.pixels[:, 0], grasps.pixels[:, 1]]
    grasps = grasps.subset(np.flatnonzero(on_target))
    order = np.argsort(np.linalg.norm(grasps.pixels - np.asarray(center), axis=1), kind="stable")
    chosen, removed = None, 0
    checker = model_checker(station, obs.depth_heightmap_m, MODEL_CHECK_CLEARANCE_M) if model_checked else None
    for index in order:
        pixel, angle = tuple(int(v) for v in grasps.pixels[index]), float(grasps.angles_rad[index])
        if checker is not None and not all(checker.grasp(pixel, angle)):
            removed += 1
            continue
        chosen = Decision("grasp", pixel, angle, source="sct_model_checked" if model_checked else "sct")
        break
    kept = chosen is not None
    if chosen is None:
        chosen = _fallback(obs, center, roi, checker, cfg, ws)
    if log is not None:
        log.append(
            {
                "sct": int(len(grasps)),
                "removed_by_exact": removed,
                "kept": int(kept),
                "fallback": None if kept else getattr(chosen, "source", "no_action"),
            }
        )
    return chosen


def _fallback(obs, center, roi, checker: ExactChecker | None, cfg: SCTConfig, ws) -> Decision | NoAction:
    """What `sct_grasp_policy` does when no SCT grasp is left (see there)."""
    grasp = baseline_policy(obs)
    if checker is None:
        return Decision(grasp.primitive, grasp.pixel, grasp.angle_rad, source="baseline_fallback")
    if all(checker.grasp(grasp.pixel, grasp.angle_rad)):
        return Decision(grasp.primitive, grasp.pixel, grasp.angle_rad, source="baseline_fallback_model_checked")
    pushes = push_sct(obs.depth_heightmap_m, roi, center, cfg, workspace=ws)
    pushes = pushes.subset(np.flatnonzero(pushes.valid))
    if len(pushes) == 0:
        pushes = fallback_push(center, ws.cells, cfg)
    order = np.argsort(np.linalg.norm(pushes.pixels - np.asarray(center), axis=1), kind="stable")
    for index in order:
        pixel, angle = tuple(int(v) for v in pushes.pixels[index]), float(pushes.angles_rad[index])
        if checker.push(pixel, angle):
            return Decision("push", pixel, angle, source="push_fallback_model_checked")
    return NoAction(
        "model check: the exact check rejected every SCT grasp on the target, the baseline grasp and every push start"
    )


# ------------------------------------------------------------------ the benchmarks' seeded choices
def random_object_grasp(obs, rng: np.random.Generator, min_pixels: int = 150) -> Decision | None:
    """A grasp at the mask center of a randomly chosen visible object, across its narrow axis."""
    labels, counts = np.unique(obs.label_heightmap[obs.depth_heightmap_m > 0.005], return_counts=True)
    visible = [int(label) for label, c in zip(labels, counts) if c >= min_pixels and label >= 0]
    if not visible:
        return None
    label = visible[int(rng.integers(len(visible)))]
    mask = obs.label_heightmap == label
    return Decision("grasp", mask_center(mask), narrow_axis_angle_rad(mask), source="random_object")


def push_towards_target(
    obs, rng: np.random.Generator, workspace, before_m: float = 0.09, tries: int = 12
) -> Decision | None:
    """A push aimed at the target center from `before_m` away, in a random direction whose
    start cell is free enough for the closed gripper (the push SCT's height difference)."""
    center = mask_center(obs.target_mask)
    if center is None:
        return None
    target_h = float(obs.depth_heightmap_m[center])
    p_target = workspace.xy_of_pixel(*center)
    for _ in range(tries):
        angle = float(rng.uniform(-np.pi, np.pi))
        start = p_target - before_m * np.array([np.cos(angle), np.sin(angle)])
        if not workspace.contains_xy(*start):
            continue
        row, col = workspace.pixel_of_xy(*start)
        if target_h - float(obs.depth_heightmap_m[row, col]) >= SCTConfig().push_height_diff_m:
            return Decision("push", (row, col), angle, source="towards_target")
    return None
