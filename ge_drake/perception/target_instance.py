"""The target's instance: the cells the camera-only planner takes for the target the user named.

The color segmenter's mask is the target's lit top (its opening leaves out thin edges and side
faces); the instance segmentation fills in the rest. An instance mostly inside the mask is the
target's, but only its cells of the target's color and those beside them (edges blended with
what lies next to the target): the segmentation runs a target into a neighbour it touches, and
a grey block's shaded side is no part of a green one (Table I's 520010: the target instance held
a standing block's side and edge cells of two more; every probe of the target's grasps "landed
on the target" and the blocker rule had nothing to lift). Each piece of another color joins the
instance it borders most, else keeps its own: it is a neighbour's part the segmentation cut off.
"""

from __future__ import annotations

import cv2
import numpy as np

from ge_drake.perception.instances import MIN_CELLS, OCCUPIED_MIN_M
from ge_drake.perception.segmentation import segment_target, shows_rgb

# A target instance: one whose cells are at least this much the target mask's.
TARGET_SHARE = 0.5
# The target's top: a high percentile of its seen cells' heights, not their highest (its cells
# beside a higher object mix in that object's points: seed 520020's read 2.6 cm above its top).
TARGET_TOP_PERCENTILE = 90
# An object at least this much above the target's top is another (the thinnest block lying flat
# is 2.5 cm; a neighbour level with the target may be either): one lying on it, one beside it.
STACKED_MIN_M = 0.01
_RING = np.ones((3, 3), np.uint8)


def target_instances(
    instances: np.ndarray,
    target_mask: np.ndarray,
    color_heightmap: np.ndarray | None = None,
    heights_m: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """The instances with the target's as one id, and that id. With `heights_m`, a blended rim
    cell standing `STACKED_MIN_M` above the target's top is the neighbour's edge, not the
    target's. Without the color image (the label image's instances), the instances mostly inside
    the mask whole."""
    target = int(instances.max(initial=-1)) + 1
    out = instances.copy()
    colored = high = None
    if color_heightmap is not None and target_mask.any():
        colored = shows_rgb(color_heightmap, target_rgb(color_heightmap, target_mask))
        if heights_m is not None:  # another color's cells this high are no rim of the target's
            high = ~colored & ~target_mask & (heights_m >= target_top_m(heights_m, target_mask) + STACKED_MIN_M)
    for k in np.unique(instances[target_mask & (instances >= 0)]):
        cells = instances == k
        if (cells & target_mask).sum() < TARGET_SHARE * cells.sum():
            continue
        other = np.zeros_like(cells) if colored is None else _not_the_targets(cells, colored, target_mask, high)
        out[cells & ~other] = target
        _rejoin(out, other, target)
    out[target_mask] = target
    return out, target


def _not_the_targets(
    cells: np.ndarray, colored: np.ndarray, target_mask: np.ndarray, high: np.ndarray | None
) -> np.ndarray:
    """The cells of an instance mostly inside the mask that are not the target's: of another
    color and not beside its color, or (`high`) a rim cell higher than the target."""
    other = cells & ~_grown((cells & colored) | target_mask)
    return other if high is None else other | (cells & high)


def target_rgb(color_heightmap: np.ndarray, target_mask: np.ndarray) -> np.ndarray:
    """The target's color as its lit top shows it: the median of the mask's brighter half."""
    rgb = color_heightmap[target_mask][:, :3].astype(float)
    brightness = rgb.sum(axis=1)
    return np.median(rgb[brightness >= np.median(brightness)], axis=0)


def target_top_m(heights_m: np.ndarray, cells: np.ndarray) -> float:
    """The target's top, from the heights of its cells `cells`."""
    return float(np.percentile(heights_m[cells], TARGET_TOP_PERCENTILE))


def _grown(mask: np.ndarray) -> np.ndarray:
    """`mask` and the cells beside it (8-connected)."""
    return cv2.dilate(mask.astype(np.uint8), _RING).astype(bool)


def _rejoin(out: np.ndarray, pieces: np.ndarray, target: int) -> None:
    """Each connected piece of `pieces` takes the instance (not the target's) it borders most."""
    count, parts = cv2.connectedComponents(pieces.astype(np.uint8), connectivity=8)
    for part in range(1, count):
        piece = parts == part
        border = out[_grown(piece) & ~piece]
        border = border[(border >= 0) & (border != target)]
        if len(border):
            out[piece] = np.bincount(border).argmax()


def judged_target_cells(obs, instances: np.ndarray, truth: np.ndarray, targets, perception=None) -> list[dict]:
    """The target instance against the truth (`truth`: the object each cell's top is, -1 none;
    for judging, as `instances.matched_quality`), each of `targets` ((object index,
    `TargetColor`): the objects a user could name) the target in turn, where the camera sees it
    in at least `MIN_CELLS` cells and its color segmenter finds it. Per target and rule ("whole":
    instances mostly inside the mask whole; "color": the planner's): over the seen occupied
    cells, the target instance's `cells`, the target's among them (`true`), the target's own
    (`seen`), other objects' (`foreign`)."""
    occupied = (obs.surface_m > OCCUPIED_MIN_M) & obs.seen
    rows = []
    for index, color in targets:
        own = (truth == index) & occupied
        if own.sum() < MIN_CELLS:
            continue
        mask = segment_target(obs.color_heightmap, obs.depth_heightmap_m, color, perception)
        if not mask.any():
            continue
        for rule, rgb in (("whole", None), ("color", obs.color_heightmap)):
            ids, target = target_instances(instances, mask, rgb, obs.surface_m)
            cells = (ids == target) & occupied
            counts = cells.sum(), (cells & own).sum(), own.sum(), (cells & (truth >= 0) & (truth != index)).sum()
            rows.append(
                {"target": index, "rule": rule, **dict(zip(("cells", "true", "seen", "foreign"), map(int, counts)))}
            )
    return rows
