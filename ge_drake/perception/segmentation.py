"""A target's mask from the color heightmap: OpenCV HSV thresholds per target color (the
path a real camera takes).
"""

from __future__ import annotations

import cv2
import numpy as np

from ge_drake.core.blocks import TARGET_COLORS
from ge_drake.core.config import PerceptionConfig
from ge_drake.perception.masks import keep_if_large

# HSV windows (OpenCV scale: H 0-179, S and V 0-255) for the seven target colors, set from
# rendered heightmaps of every shape under the station's lighting (tests/test_perception.py).
# Indigo and violet share a hue and differ in value.
HSV_WINDOWS: dict[str, list[tuple[tuple[int, int, int], tuple[int, int, int]]]] = {
    "red": [((0, 150, 60), (5, 255, 255)), ((172, 150, 60), (179, 255, 255))],
    "orange": [((9, 150, 60), (20, 255, 255))],
    "yellow": [((25, 150, 60), (35, 255, 255))],
    "green": [((50, 150, 60), (70, 255, 255))],
    "blue": [((110, 150, 60), (130, 255, 255))],
    "indigo": [((133, 100, 8), (152, 255, 58))],
    "violet": [((133, 100, 59), (152, 255, 255))],
}


def segment_color(color_heightmap: np.ndarray, color: str, perception: PerceptionConfig | None = None) -> np.ndarray:
    """Mask (H, W) bool of one target color, by HSV thresholds and a small opening."""
    if color not in HSV_WINDOWS:
        raise ValueError(f"unknown target color {color!r}; expected one of {sorted(TARGET_COLORS)}")
    hsv = cv2.cvtColor(np.ascontiguousarray(color_heightmap), cv2.COLOR_RGB2HSV)
    mask = np.zeros(hsv.shape[:2], np.uint8)
    for lo, hi in HSV_WINDOWS[color]:
        mask |= cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return keep_if_large(mask > 0, perception)
