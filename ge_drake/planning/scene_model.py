"""The model check's scene from the camera alone: what a real UR5e's planner can know.

From one observation (heightmaps, the cells the camera's rays reached, the camera's pose):
- geometry: a column per seen occupied cell, up to its height;
- unseen space: a column per unseen cell up to the lowest ray that passes over it
  (`perception.visibility`): the gripper may descend only where the camera has seen it free;
- identities: instances segmented from color and depth (`perception.instances`), the target
  the color segmenter's mask (the target the user named); an unseen cell belongs to the object
  whose shadow it is, or to `UNSEEN` when no object casts it.
Blocks, instances and the target are the planner's own: nothing here reads the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ge_drake.core.config import Workspace
from ge_drake.perception.instances import NO_INSTANCE, OCCUPIED_MIN_M, segment_instances
from ge_drake.perception.observation import Observation
from ge_drake.perception.visibility import shadow_casters, unseen_ceiling_m
from ge_drake.planning.model_check import FclScene, scene_from_columns

UNSEEN = -2  # the owner of unseen space no seen object casts
# What an unseen cell with no ray over it may hold: the tallest block standing on end.
UNSEEN_CAP_M = 0.1
# A target instance: one whose cells are at least this much the target mask's.
TARGET_SHARE = 0.5


@dataclass
class PerceivedScene:
    scene: FclScene
    instances: np.ndarray  # (H, W) int: the object each cell's column belongs to
    heights_m: np.ndarray  # (H, W): the columns' heights (seen surface or unseen ceiling)
    target: int  # the target's instance


def target_instances(instances: np.ndarray, target_mask: np.ndarray) -> tuple[np.ndarray, int]:
    """The instances with the target's as one id (the mask's cells and every instance mostly
    inside the mask), and that id."""
    target = int(instances.max(initial=-1)) + 1
    out = instances.copy()
    for k in np.unique(instances[target_mask & (instances >= 0)]):
        cells = instances == k
        if (cells & target_mask).sum() >= TARGET_SHARE * cells.sum():
            out[cells] = target
    out[target_mask] = target
    return out, target


def perceived_scene(obs: Observation, target_mask: np.ndarray, workspace: Workspace) -> PerceivedScene:
    """The FCL scene of what the camera saw and could not see, with the planner's instances."""
    depth, seen = obs.depth_heightmap_m, obs.seen
    instances = segment_instances(obs.color_heightmap, depth, seen, workspace.resolution_m)
    instances, target = target_instances(instances, target_mask)
    occupied = (depth > OCCUPIED_MIN_M) & seen
    heights = unseen_ceiling_m(depth, seen, obs.camera, workspace, UNSEEN_CAP_M)
    owners = shadow_casters(instances, seen, occupied, obs.camera, workspace)
    owners = np.where(owners == NO_INSTANCE, UNSEEN, owners)
    return PerceivedScene(scene_from_columns(heights, owners, workspace), owners, heights, target)
