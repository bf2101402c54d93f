"""From one camera frame to the `Observation` the camera-only planner reads: heightmaps, the
cells the camera saw, and the target's mask from the color segmenter (the target as the user
names it). No label image, no poses: what a real RGB-D camera gives."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ge_drake.core.config import PerceptionConfig, Workspace
from ge_drake.perception.frame import CameraFrame
from ge_drake.perception.heightmaps import make_heightmaps
from ge_drake.perception.observation import Observation
from ge_drake.perception.segmentation import segment_color


def observation_from_frame(
    frame: CameraFrame, target_color: str, workspace: Workspace, perception: PerceptionConfig | None = None
) -> Observation:
    """The frame's heightmaps and the mask of the `target_color` object (one of the named target
    colors); the mask is empty when no such color is in view."""
    hm = make_heightmaps(frame.rgb, frame.depth_m, None, frame.camera, workspace)
    mask = segment_color(hm.color_heightmap, target_color, perception)
    return Observation(
        hm.color_heightmap, hm.depth_heightmap_m, mask, mask, None, hm.seen, frame.camera, hm.footprint_m
    )


def camera_view(obs: Observation) -> Observation:
    """The observation as the camera-only planner reads it: the target's mask from the color
    segmenter (empty when the target is not a color it knows), no label image."""
    segmented = obs.target_mask_segmented
    mask = segmented if segmented is not None else np.zeros_like(obs.target_mask)
    return replace(obs, target_mask=mask, target_mask_segmented=mask, label_heightmap=None)
