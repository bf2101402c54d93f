"""Labels of executed actions, as the paper labels its training data (method_notes.md, Labels):

- 2: a grasp that lifted the target (alone between the pads);
- 1: an effective action: occlusion decreased (the target mask grew by more than
  `occlusion_growth`) or crowdedness decreased (the occupied fraction of the ring around the
  target fell by more than `crowdedness_drop`); a non-target grasp (its center outside the
  target mask's convex hull) must also have lifted its object, and a grasp that lifted the
  target together with another block is a 0;
- 0: anything else.

The ring is the target mask dilated by `ring_px` pixels with a diamond (4-connected steps),
less the mask; a ring cell is occupied when its height lies between `ring_min_height_m` and
`ring_max_height_m`. Each observation's ring is its own target's. The reference rule
(`LabelConfig(rule="reference", occlusion_growth=0.25)`) also gives 1 to any grasp aimed at the
target (its center inside the convex hull of the target mask), effective or not.

Every label keeps its evidence (`Label.evidence`): the target's pixels and ring occupancy before
and after, what was lifted, and which test decided.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ge_drake.core.config import LabelConfig
from ge_drake.perception.observation import Observation
from ge_drake.sim.outcomes import ActionOutcome, Failure

DIAMOND = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


@dataclass(frozen=True)
class Evidence:
    target_pixels_before: int
    target_pixels_after: int
    ring_occupied_before: float  # occupied fraction of the ring, 0-1
    ring_occupied_after: float
    lifted_object: int | None  # scene index of what the pads held, or None
    lifted_target: bool
    occlusion_decreased: bool
    crowdedness_decreased: bool
    aimed_at_target: bool  # the grasp center inside the target mask's convex hull
    decided_by: str  # "lifted_target", "occlusion", "crowdedness", "aimed_at_target", "none", ...


@dataclass(frozen=True)
class Label:
    value: int  # 0, 1 or 2
    evidence: Evidence

    def to_json(self) -> dict:
        return {"value": self.value, "evidence": asdict(self.evidence)}


def ring_occupancy(obs: Observation, cfg: LabelConfig) -> float:
    """Occupied fraction of the ring around the target (0 when there is no target in view)."""
    mask = obs.target_mask.astype(np.uint8)
    if not mask.any():
        return 0.0
    ring = cv2.dilate(mask, DIAMOND, iterations=cfg.ring_px).astype(bool) & ~obs.target_mask
    height = obs.depth_heightmap_m[ring]
    occupied = (height >= cfg.ring_min_height_m) & (height <= cfg.ring_max_height_m)
    return float(occupied.mean()) if len(height) else 0.0


def aimed_at_target(pixel: tuple[int, int], target_mask: np.ndarray) -> bool:
    """Whether a pixel lies inside the convex hull of the target mask."""
    rows, cols = np.nonzero(target_mask)
    if len(rows) < 3:
        return bool(target_mask[pixel])
    hull = cv2.convexHull(np.column_stack([cols, rows]).astype(np.int32))
    return cv2.pointPolygonTest(hull, (float(pixel[1]), float(pixel[0])), False) >= 0


def label_action(
    before: Observation, after: Observation, outcome: ActionOutcome, cfg: LabelConfig = LabelConfig()
) -> Label:
    """The label of an action from the observations before and after it and its outcome.
    `after` is the observation once the scene has settled (its target mask is empty when the
    target left the scene or the camera's view)."""
    pixels_before, pixels_after = int(before.target_mask.sum()), int(after.target_mask.sum())
    ring_before, ring_after = ring_occupancy(before, cfg), ring_occupancy(after, cfg)
    occlusion = pixels_before > 0 and pixels_after > pixels_before * (1.0 + cfg.occlusion_growth)
    # Crowdedness is about the target still in the scene: a target lifted out or knocked out of
    # view leaves no ring to compare.
    crowdedness = pixels_after > 0 and ring_before - ring_after > cfg.crowdedness_drop
    is_grasp = outcome.primitive == "grasp"
    aimed = is_grasp and aimed_at_target(outcome.pixel, before.target_mask)
    if is_grasp and outcome.lifted_target:
        value, decided = 2, "lifted_target"
    elif is_grasp and outcome.failure is Failure.TARGET_LIFTED_WITH_ANOTHER:
        value, decided = 0, "target_lifted_with_another"
    elif is_grasp and not aimed and not outcome.held_objects:
        value, decided = 0, "non_target_grasp_lifted_nothing"
    elif occlusion:
        value, decided = 1, "occlusion"
    elif crowdedness:
        value, decided = 1, "crowdedness"
    else:
        value, decided = 0, "none"
    if cfg.rule == "reference" and value == 0 and aimed:
        value, decided = 1, "aimed_at_target"
    return Label(
        value,
        Evidence(
            pixels_before,
            pixels_after,
            ring_before,
            ring_after,
            outcome.lifted_object,
            bool(outcome.lifted_target),
            bool(occlusion),
            bool(crowdedness),
            bool(aimed),
            decided,
        ),
    )
