"""The `Observation` a policy reads: heightmaps and the target's masks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ge_drake.perception.frame import CameraModel
from ge_drake.perception.masks import iou


# ------------------------------------------------------------------ observing the station
@dataclass(frozen=True)
class Observation:
    """What the policy sees. color_heightmap (224, 224, 3) uint8 RGB; depth_heightmap_m
    (224, 224) float32 metres above the table; target_mask (224, 224) bool, from the label image;
    target_mask_segmented (224, 224) bool from the color segmenter (None for a non-target
    color); label_heightmap (224, 224) int32 render labels (ground truth, for labelling)."""

    color_heightmap: np.ndarray
    depth_heightmap_m: np.ndarray
    target_mask: np.ndarray
    target_mask_segmented: np.ndarray | None
    label_heightmap: np.ndarray | None
    # What the camera-only planner needs besides the heightmaps: the cells a ray reached and
    # the camera that took the frame (its pose bounds what the unseen cells can hold).
    seen: np.ndarray | None = None
    camera: CameraModel | None = None
    footprint_m: np.ndarray | None = None  # (224, 224, 4): what each cell's points cover (heightmaps)
    surface_heightmap_m: np.ndarray | None = None  # the measured surface's heights (None: depth's)
    beyond_heightmap_m: np.ndarray | None = None  # the ring around the workspace (heightmaps)

    @property
    def surface_m(self) -> np.ndarray:
        """The heights the model check's geometry reads: the measured surface (a sensor's flying
        pixels dropped), which is the depth heightmap for continuous depth."""
        return self.depth_heightmap_m if self.surface_heightmap_m is None else self.surface_heightmap_m

    @property
    def segmentation_iou(self) -> float | None:
        if self.target_mask_segmented is None:
            return None
        return iou(self.target_mask, self.target_mask_segmented)
