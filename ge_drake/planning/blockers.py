"""What keeps the target's grasps from passing the model check: the target's grasps probed,
the blocks in their way weighted, and the grasp that lifts the heaviest blocker.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the policy's settings; the policy imports this module
    from ge_drake.planning.policy import GEConfig

import numpy as np

from ge_drake.planning.candidates import safe_grasps
from ge_drake.planning.fcl_scene import TABLE
from ge_drake.planning.generators import Candidates
from ge_drake.planning.model_check import ExactChecker

BLOCKER_RULE = "grasp_lifts_blocker"  # the decision rule of a grasp chosen by `blocker_grasp`


def probe_pixels(target_mask: np.ndarray, center: tuple[int, int], n: int) -> np.ndarray:
    """(n, 2) target pixels for probing its grasps: the center, then pixels spread over the
    mask (a stride through them ordered by distance to the center)."""
    rows, cols = np.nonzero(target_mask)
    pixels = np.column_stack([rows, cols])
    order = np.argsort(np.linalg.norm(pixels - np.asarray(center), axis=1), kind="stable")
    picks = order[np.linspace(0, len(order) - 1, min(n, len(order))).round().astype(int)] if len(order) else order
    return np.vstack([np.asarray(center)[None], pixels[picks]])[:n]


def probe_grasps(target_mask: np.ndarray, center: tuple[int, int], cfg: GEConfig) -> Candidates:
    """The target's grasp probes: `blocker_probes` target pixels x `blocker_angles` jaw angles."""
    pixels = probe_pixels(target_mask, center, cfg.blocker_probes)
    angles = np.arange(cfg.blocker_angles) * np.pi / cfg.blocker_angles
    pixels, angles = np.repeat(pixels, len(angles), axis=0), np.tile(angles, len(pixels))
    return Candidates("grasp", pixels.astype(int), angles, np.ones(len(angles), bool))


def target_probe_grasps(
    checker: ExactChecker, target_mask: np.ndarray, center: tuple[int, int], target: int, cfg: GEConfig
) -> Candidates:
    """The probes that pass the model check and close on `target` (alone, when the checker
    knows the target), each at its widest free opening and lowest free height."""
    probes = probe_grasps(target_mask, center, cfg)
    probes = safe_grasps(checker, probes, cfg.openings_m, cfg.raises_m)
    keep = [k for k, met in enumerate(checker.closing_owners_of(probes)) if target in met]
    return probes.subset(np.asarray(keep, int))


def blocker_weights(
    checker: ExactChecker, target_mask: np.ndarray, center: tuple[int, int], target: int, cfg: GEConfig
) -> dict[int, float]:
    """What keeps the target's grasps from passing the model check: for each probe (a target
    pixel x an angle, at the narrowest opening and the highest raise) whose pads would close on
    the target, the blocks its descent strikes and the other blocks between its pads (they would
    be lifted with the target) each get 1/(their number). Probes that land on the target itself
    or strike the table say nothing about blockers."""
    probes = probe_grasps(target_mask, center, cfg)
    if cfg.openings_m:
        probes = probes.with_openings(np.full(len(probes), cfg.openings_m[-1]))
    if cfg.raises_m:
        probes = probes.with_raises(np.full(len(probes), cfg.raises_m[-1]))
    weights: dict[int, float] = {}
    for struck, between in zip(checker.descent_blockers_of(probes), checker.closing_owners_of(probes)):
        if target in struck or TABLE in struck or target not in between:
            continue
        blockers = struck | (between - {target})
        for block in blockers:
            weights[block] = weights.get(block, 0.0) + 1.0 / len(blockers)
    return weights


def blocker_grasp(
    checker: ExactChecker,
    target_mask: np.ndarray,
    center: tuple[int, int],
    target: int,
    grasps: Candidates,
    values: np.ndarray,
    cfg: GEConfig,
) -> int | None:
    """The index of the checked grasp that lifts the target's heaviest blocker (its value at
    least `cfg.blocker_min_value`; the best value among equals), or None: when some checked
    grasp would close on the target, when nothing blocks it, or when no grasp lifts a blocker.
    A merged instance (`checker.merged`: several blocks the camera cannot tell apart) is no
    blocker to lift: a grasp on it lifts whichever block its pads close on, not the one in the
    way, one motion each (Table II v9's grid of cubes, coordination-04, spent its budget so);
    the policy's own choice, a push that separates them, is left to act."""
    owners = checker.closing_owners_of(grasps)
    if any(target in met for met in owners):
        return None
    weights = blocker_weights(checker, target_mask, center, target, cfg)
    scored = [
        (max((weights.get(b, 0.0) for b in met - checker.merged), default=0.0), float(values[k]), k)
        for k, met in enumerate(owners)
        if values[k] >= cfg.blocker_min_value
    ]
    scored = [s for s in scored if s[0] > 0]
    return max(scored)[2] if scored else None
