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
from ge_drake.perception.segmentation import TargetColor, parse_target, segment_target


def observation_from_frame(
    frame: CameraFrame, target: TargetColor | str, workspace: Workspace, perception: PerceptionConfig | None = None
) -> Observation:
    """The frame's heightmaps and the mask of the `target` object (a named target color or any
    RGB, `segmentation.parse_target`); the mask is empty when no such color is in view."""
    target = parse_target(target) if isinstance(target, str) else target
    hm = make_heightmaps(frame.rgb, frame.depth_m, None, frame.camera, workspace)
    mask = segment_target(hm.color_heightmap, hm.depth_heightmap_m, target, perception)
    return Observation(
        hm.color_heightmap,
        hm.depth_heightmap_m,
        mask,
        mask,
        None,
        hm.seen,
        frame.camera,
        hm.footprint_m,
        hm.surface_heightmap_m,
        hm.beyond_heightmap_m,
    )


def camera_view(obs: Observation, keep_labels: bool = False) -> Observation:
    """The observation as the camera-only planner reads it: the target's mask from the color
    segmenter (empty when no target color was named), no label image (kept only for the oracle
    ablation that takes its instances from it)."""
    segmented = obs.target_mask_segmented
    mask = segmented if segmented is not None else np.zeros_like(obs.target_mask)
    labels = obs.label_heightmap if keep_labels else None
    return replace(obs, target_mask=mask, target_mask_segmented=mask, label_heightmap=labels)
