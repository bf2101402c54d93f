"""Where the target may run on, hidden, beneath an object lying on it.

A top-down camera sees the top of a pile: where a block lies across the target, the camera sees
the block and the target's ends beside it, and the columns of the perceived scene give the
block's cells to the block all the way down to the table. A grasp on that block closes its pads
4 cm below the block's top, on the target beneath as well, and lifts both (Table I v12's one
"target lifted with another", seed 520020: a slab across the target's middle). What lies
beneath a seen top is unknown; the target, seen beside a higher object, may run on under it.
The check so gives the target the space beneath such an object near it, up to the height the
target shows: a grasp whose closing region reaches down into that space takes the target with
another, as the oracle's true scene says.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_dilation, distance_transform_edt, label

# The target may run on this far beneath another object (the longest block is 10 cm; one seen
# beside the object shows some of itself): `CONTINUATION_REACH_M`, as into unseen space.
BENEATH_REACH_M = 0.05
# The target's top: a high percentile of its seen cells' heights, not their highest (its cells
# beside a higher object mix in that object's points: seed 520020's read 2.6 cm above its top).
TARGET_TOP_PERCENTILE = 90
# An object stands on the target only if its top is at least this much above the target's
# (the thinnest block lying flat is 2.5 cm; a neighbour level with the target is beside it).
STACKED_MIN_M = 0.01


def target_beneath_m(
    heights_m: np.ndarray, owners: np.ndarray, target: int, occupied: np.ndarray, resolution_m: float
) -> np.ndarray:
    """(H, W): the height up to which the target may lie hidden in each cell (0: nowhere): the
    cells of other objects standing at least `STACKED_MIN_M` higher than the target's top
    (`TARGET_TOP_PERCENTILE`), in a region of such cells that borders the target, within
    `BENEATH_REACH_M` of it. The target's height there is its top's: a block on it rests there."""
    is_target = occupied & (owners == target)
    if not is_target.any():
        return np.zeros(heights_m.shape, np.float32)
    top = float(np.percentile(heights_m[is_target], TARGET_TOP_PERCENTILE))
    over = occupied & (owners >= 0) & (owners != target) & (heights_m >= top + STACKED_MIN_M)
    regions, _ = label(over, np.ones((3, 3), bool))
    touching = np.unique(regions[binary_dilation(is_target, np.ones((3, 3), bool)) & over])
    near = distance_transform_edt(~is_target) * resolution_m <= BENEATH_REACH_M
    beneath = np.isin(regions, touching[touching > 0]) & near
    return np.where(beneath, top, 0.0).astype(np.float32)
