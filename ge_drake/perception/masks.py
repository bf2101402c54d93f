"""Object masks on the heightmap grid: from the label heightmap (exact), their centers and
overlaps.
"""

from __future__ import annotations

import numpy as np

from ge_drake.core.config import PerceptionConfig
from ge_drake.perception.heightmaps import Heightmaps


def keep_if_large(mask: np.ndarray, perception: PerceptionConfig | None = None) -> np.ndarray:
    """A class is kept only with more than `min_class_pixels` heightmap pixels."""
    perception = perception or PerceptionConfig()
    return mask if int(mask.sum()) > perception.min_class_pixels else np.zeros_like(mask)


def label_mask(heightmaps: Heightmaps, label: int, perception: PerceptionConfig | None = None) -> np.ndarray:
    """Exact mask of one object: cells whose top point belongs to it, (H, W) bool."""
    return keep_if_large(heightmaps.label_heightmap == label, perception)


def mask_center(mask: np.ndarray) -> tuple[int, int] | None:
    """Integer mean (row, col) of a mask's pixels, or None for an empty mask."""
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return None
    return int(rows.mean()), int(cols.mean())


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0
