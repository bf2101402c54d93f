"""Where the target may run on, hidden, beneath an object lying across it.

A top-down camera sees the top of a pile: where a block lies across the target, the camera sees
the block and the target's ends beside it, and the columns of the perceived scene give the
block's cells to the block all the way down to the table. A grasp on that block closes its pads
4 cm below the block's top, on the target beneath as well, and lifts both (Table I v12's one
"target lifted with another", seed 520020: a slab across the target's middle). What lies
beneath a seen top is unknown; a block is convex, so the target runs on beneath what covers the
convex hull of its seen parts. The check gives the target that space, beneath the objects
standing higher than it there, up to the height the target shows: a grasp whose closing region
reaches down into it takes the target with another, as the oracle's true scene says. Beyond the
hull, a taller object beside the target is taken to stand beside it (a first version that gave
the target 5 cm beneath every higher neighbour refused blocker grasps the truth passes: Table I
seed 515028, a leaning arch beside the target, failed on both cameras).
"""

from __future__ import annotations

import cv2
import numpy as np

from ge_drake.perception.target_instance import STACKED_MIN_M, target_top_m

# The hull grown by this much: the target's seen parts may stop short of its edges (a sliver
# under the covering block's rim). Chosen on bench_target_beneath (d415, 30 scenes, BENCHMARKS.md
# "The target beneath a block lying on it"): 0, 2, 4, 6, 10 and 16 mm let through 15, 9, 6, 5, 5
# and 5 of the 206 grasps the truth says take the target with another, and keep 956, 955, 951,
# 942, 920 and 882 of the 957 clean blocker grasps the check keeps without it.
HULL_GROW_M = 0.006


def convex_hull_cells(cells: np.ndarray) -> np.ndarray:
    """(H, W) bool: the cells of the convex hull of `cells`' centers."""
    points = np.column_stack(np.nonzero(cells)[::-1]).astype(np.int32)  # (x = col, y = row)
    hull = np.zeros(cells.shape, np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(points), 1)
    return hull.astype(bool)


def target_beneath_m(
    heights_m: np.ndarray, owners: np.ndarray, target: int, occupied: np.ndarray, resolution_m: float
) -> np.ndarray:
    """(H, W): the height up to which the target may lie hidden in each cell (0: nowhere): the
    cells of other objects within the convex hull of the target's seen cells, grown by
    `HULL_GROW_M` (`resolution_m`: the map's), standing at least `STACKED_MIN_M` higher than
    the target's top (`target_top_m`). The target's height there is its top's: a block
    lying on it rests there."""
    is_target = occupied & (owners == target)
    if not is_target.any():
        return np.zeros(heights_m.shape, np.float32)
    top = target_top_m(heights_m, is_target)
    over = occupied & (owners >= 0) & (owners != target) & (heights_m >= top + STACKED_MIN_M)
    grow = int(round(HULL_GROW_M / resolution_m))
    hull = cv2.dilate(convex_hull_cells(is_target).astype(np.uint8), np.ones((2 * grow + 1,) * 2, np.uint8))
    return np.where(over & hull.astype(bool), top, 0.0).astype(np.float32)
