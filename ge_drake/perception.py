"""Heightmaps and target masks from the top-down RGB-D camera.

The depth image is back-projected to world points through the camera's pinhole model, and each
2 mm cell of the workspace keeps its highest point (its colour and label come from that point).
Using raw depth as height instead would be off by about 2 cm at the image edge. Cells no ray
reaches (the table in a tall block's perspective shadow) are empty: height 0, colour black,
label -1, as in the reference implementation.

Two target masks: from the label image (exact, the simulator's ground truth) and from an OpenCV
HSV colour segmenter (the path a real camera would take). `observe` renders the station's
camera and makes the typed `Observation` a policy reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .blocks import TARGET_COLORS
from .config import PerceptionConfig, Workspace
from .scene import SceneSpec
from .station import Station, render, render_label_of

NO_LABEL = -1


@dataclass(frozen=True)
class Heightmaps:
    """color_heightmap: (H, W, 3) uint8 RGB; depth_heightmap_m: (H, W) float32, metres above the
    table, 0 where empty; label_heightmap: (H, W) int32 render label of the top point, -1 none.
    Row index grows with world y, column index with world x."""

    color_heightmap: np.ndarray
    depth_heightmap_m: np.ndarray
    label_heightmap: np.ndarray


def back_project(depth_m: np.ndarray, camera) -> tuple[np.ndarray, np.ndarray]:
    """World points p_W (N x 3) of the valid depth pixels and their flat pixel indices (N,)."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    z = depth_m.reshape(-1)
    valid = np.isfinite(z) & (z > 0)
    flat = np.flatnonzero(valid)
    z = z[flat]
    p_C = np.stack([(u.reshape(-1)[flat] - camera.cx) * z / camera.fx,
                    (v.reshape(-1)[flat] - camera.cy) * z / camera.fy, z], axis=1)
    X = camera.X_WC
    p_W = p_C @ X.rotation().matrix().T + X.translation()
    return p_W, flat


def make_heightmaps(rgb: np.ndarray, depth_m: np.ndarray, label: np.ndarray, camera,
                    workspace: Workspace) -> Heightmaps:
    """rgb (h, w, 3|4) uint8, depth_m (h, w) float32 z-depth, label (h, w) int render labels."""
    n = workspace.cells
    p_W, flat = back_project(depth_m, camera)
    row, col = workspace.cells_of_xy(p_W[:, 0], p_W[:, 1])
    inside = (col >= 0) & (col < n) & (row >= 0) & (row < n)
    cell = row[inside] * n + col[inside]
    height = np.maximum(p_W[inside, 2] - workspace.table_top_z_m, 0.0)
    pixel = flat[inside]
    # Highest point per cell: sort by (cell, height); the last of each cell's run wins.
    order = np.lexsort((height, cell))
    cell, height, pixel = cell[order], height[order], pixel[order]
    last = np.r_[cell[1:] != cell[:-1], True]
    cell, height, pixel = cell[last], height[last], pixel[last]

    depth_hm = np.zeros(n * n, np.float32)
    depth_hm[cell] = height
    color_hm = np.zeros((n * n, 3), np.uint8)
    color_hm[cell] = rgb.reshape(-1, rgb.shape[-1])[pixel, :3]
    label_hm = np.full(n * n, NO_LABEL, np.int32)
    label_hm[cell] = label.reshape(-1)[pixel]
    return Heightmaps(color_hm.reshape(n, n, 3), depth_hm.reshape(n, n), label_hm.reshape(n, n))


def keep_if_large(mask: np.ndarray, perception: PerceptionConfig | None = None) -> np.ndarray:
    """A class is kept only with more than `min_class_pixels` heightmap pixels."""
    perception = perception or PerceptionConfig()
    return mask if int(mask.sum()) > perception.min_class_pixels else np.zeros_like(mask)


def label_mask(heightmaps: Heightmaps, label: int, perception: PerceptionConfig | None = None) -> np.ndarray:
    """Exact mask of one object: cells whose top point belongs to it, (H, W) bool."""
    return keep_if_large(heightmaps.label_heightmap == label, perception)


# HSV windows (OpenCV scale: H 0-179, S and V 0-255) for the seven target colours, set from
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


def segment_colour(color_heightmap: np.ndarray, colour: str,
                   perception: PerceptionConfig | None = None) -> np.ndarray:
    """Mask (H, W) bool of one target colour, by HSV thresholds and a small opening."""
    if colour not in HSV_WINDOWS:
        raise ValueError(f"unknown target colour {colour!r}; expected one of {sorted(TARGET_COLORS)}")
    hsv = cv2.cvtColor(np.ascontiguousarray(color_heightmap), cv2.COLOR_RGB2HSV)
    mask = np.zeros(hsv.shape[:2], np.uint8)
    for lo, hi in HSV_WINDOWS[colour]:
        mask |= cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return keep_if_large(mask > 0, perception)


def mask_centre(mask: np.ndarray) -> tuple[int, int] | None:
    """Integer mean (row, col) of a mask's pixels, or None for an empty mask."""
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return None
    return int(rows.mean()), int(cols.mean())


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


# ------------------------------------------------------------------ observing the station
@dataclass(frozen=True)
class Observation:
    """What the policy sees. color_heightmap (224, 224, 3) uint8 RGB; depth_heightmap_m
    (224, 224) float32 metres above the table; target_mask (224, 224) bool, from the label image;
    target_mask_segmented (224, 224) bool from the colour segmenter (None for a non-target
    colour); label_heightmap (224, 224) int32 render labels (ground truth, for labelling)."""

    color_heightmap: np.ndarray
    depth_heightmap_m: np.ndarray
    target_mask: np.ndarray
    target_mask_segmented: np.ndarray | None
    label_heightmap: np.ndarray

    @property
    def segmentation_iou(self) -> float | None:
        if self.target_mask_segmented is None:
            return None
        return iou(self.target_mask, self.target_mask_segmented)


def observe(station: Station, spec: SceneSpec, target_index: int | None = None) -> Observation:
    target_index = spec.target_index if target_index is None else target_index
    images = render(station)
    hm: Heightmaps = make_heightmaps(images.rgb, images.depth_m, images.label, station.camera_model,
                                     station.config.workspace)
    target = spec.objects[target_index]
    mask = label_mask(hm, render_label_of(station, target_index), station.config.perception)
    segmented = (segment_colour(hm.color_heightmap, target.label, station.config.perception)
                 if target.label in TARGET_COLORS else None)
    return Observation(hm.color_heightmap, hm.depth_heightmap_m, mask, segmented, hm.label_heightmap)
