"""A target's mask from the color heightmap (the path a real camera takes): OpenCV HSV
thresholds for the seven named target colors, and for any other color (a peer scene's objects
each have their own) a match to that color as the station's lighting shows it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np

from ge_drake.core.blocks import LABEL_COLORS, TARGET_COLORS
from ge_drake.core.config import PerceptionConfig
from ge_drake.core.validation import InputError
from ge_drake.perception.instances import OCCUPIED_MIN_M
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


# Under the station's lighting a surface facing the camera shows its diffuse color exactly and
# one turned away is the same color dimmer (measured on 15 colors: tops at the diffuse RGB,
# sides down to about 0.45 of it on a lying cylinder, hue and saturation kept). A pixel is the target's color when
# some dimming of that color within SHADING_RANGE is within RGB_TOLERANCE of it (a quarter of
# the color's own magnitude for a dark color: dark greys and shadows are near any dark color);
# the D415 model's color noise (2 per channel) is well inside that.
SHADING_RANGE = (0.4, 1.05)
RGB_TOLERANCE = 18.0
RGB_TOLERANCE_SHARE = 0.25


def cleaned_mask(raw: np.ndarray, perception: PerceptionConfig | None = None) -> np.ndarray:
    """A color's raw mask, cleaned: its 3 x 3 opening, which removes the color noise's speckle
    and the target's thin edges and side faces, leaving the top that grasps are planned on. If
    that leaves too little to keep, the parts that hold a 3 x 3 core, whole (opening by
    reconstruction): a target seen only as a sliver between its neighbours (16 cells on Table I's
    scene 520013) is in view, as the label image says, not lost. Keeping every part whole always
    matched the label masks better but cost Table II's case 04 nine of its thirty trials
    (BENCHMARKS.md, "Two more changes")."""
    opened = opening(raw)
    kept = keep_if_large(opened, perception)
    if kept.any() or not opened.any():
        return kept
    return keep_if_large(whole_parts(raw, opened), perception)


def opening(raw: np.ndarray) -> np.ndarray:
    """The mask's 3 x 3 opening, (H, W) bool."""
    return cv2.morphologyEx(raw.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0


def whole_parts(raw: np.ndarray, opened: np.ndarray) -> np.ndarray:
    """The connected parts of `raw` that hold a cell of its opening, whole (opening by reconstruction)."""
    count, parts = cv2.connectedComponents(raw.astype(np.uint8), connectivity=8)
    whole = np.zeros(count, bool)
    whole[np.unique(parts[opened])] = True
    whole[0] = False  # the background
    return whole[parts]


def segment_rgb(
    color_heightmap: np.ndarray,
    rgb,
    perception: PerceptionConfig | None = None,
    depth_heightmap_m: np.ndarray | None = None,
) -> np.ndarray:
    """Mask (H, W) bool of the cells showing the color `rgb` (0-255) as the station's lighting
    shows it, after an opening (`cleaned_mask`); with the depth heightmap, only cells standing above the
    table (a dimmed light color can be the table's own: the station's grey-violet table is
    0.43 of a light violet)."""
    mask = shows_rgb(color_heightmap, rgb)
    if depth_heightmap_m is not None:
        mask &= depth_heightmap_m > OCCUPIED_MIN_M
    return cleaned_mask(mask, perception)


def shows_rgb(color_heightmap: np.ndarray, rgb) -> np.ndarray:
    """(H, W) bool: the cells whose color is `rgb` (0-255) at some shading in SHADING_RANGE,
    within the tolerance (no opening: a block's thin edges and side faces too)."""
    c = np.asarray(rgb, float)
    p = color_heightmap[..., :3].astype(float)
    dimming = np.clip((p @ c) / max(float(c @ c), 1.0), *SHADING_RANGE)
    residual = np.linalg.norm(p - dimming[..., None] * c, axis=-1)
    tolerance = min(RGB_TOLERANCE, RGB_TOLERANCE_SHARE * float(np.linalg.norm(c)))
    return residual <= tolerance


@dataclass(frozen=True)
class TargetColor:
    """The target as the user names it: one of the named colors, or any RGB (`name` "custom")."""

    name: str
    rgb: tuple[int, int, int]

    def __str__(self) -> str:
        return self.name if self.name != "custom" else "#{:02x}{:02x}{:02x}".format(*self.rgb)


def parse_target(text: str, where: str = "--target") -> TargetColor:
    """'red' (a named target color), '#c83232' or '200,50,50' (any RGB, 0-255)."""
    if text in TARGET_COLORS:
        return TargetColor(text, tuple(LABEL_COLORS[text]))
    hex_match = re.fullmatch(r"#([0-9a-fA-F]{6})", text.strip())
    parts = list(bytes.fromhex(hex_match.group(1))) if hex_match else text.split(",")
    try:
        rgb = tuple(int(v) for v in parts)
    except ValueError:
        rgb = ()
    if len(rgb) != 3 or not all(0 <= v <= 255 for v in rgb):
        named = ", ".join(sorted(TARGET_COLORS))
        raise InputError(where, f"{text!r}", f"a target color ({named}) or an RGB: '#c83232' or '200,50,50'")
    return TargetColor("custom", rgb)


def segment_target(
    color_heightmap: np.ndarray,
    depth_heightmap_m: np.ndarray,
    target: TargetColor,
    perception: PerceptionConfig | None = None,
) -> np.ndarray:
    """The target's mask as the user names it: a named target color, else its RGB."""
    if target.name in HSV_WINDOWS:
        return segment_color(color_heightmap, target.name, perception)
    return segment_rgb(color_heightmap, target.rgb, perception, depth_heightmap_m)


def segment_color(color_heightmap: np.ndarray, color: str, perception: PerceptionConfig | None = None) -> np.ndarray:
    """Mask (H, W) bool of one named target color, by HSV thresholds and an opening (`cleaned_mask`)."""
    if color not in HSV_WINDOWS:
        raise ValueError(f"unknown target color {color!r}; expected one of {sorted(TARGET_COLORS)}")
    hsv = cv2.cvtColor(np.ascontiguousarray(color_heightmap), cv2.COLOR_RGB2HSV)
    mask = np.zeros(hsv.shape[:2], np.uint8)
    for lo, hi in HSV_WINDOWS[color]:
        mask |= cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
    return cleaned_mask(mask > 0, perception)
