"""What an action did: the `ActionOutcome` record that execution fills and the grasp judge completes."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, ClassVar, Literal

import numpy as np

from ge_drake.planning.primitives import (
    Primitive,
)


@dataclass
class ActionOutcome:
    primitive: Primitive
    pixel: tuple[int, int]
    angle_rad: float
    outcome: Literal["success", "failed", "done"]  # grasps: success / failed; pushes: done / failed
    reason: str
    lifted_object: int | None = None  # the one object held between the pads, removed
    lifted_target: bool = False
    held_objects: list[int] = field(default_factory=list)  # between the pads at the lift's top
    fell_back: list[int] = field(default_factory=list)  # rose with it, fell back, stay in play
    stop_episode: bool = False
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    key_poses: list[dict[str, Any]] = field(default_factory=list)
    gripper_events: list[dict[str, Any]] = field(default_factory=list)
    joint_trajectory: np.ndarray | None = None  # (N, 7): t (s from action start), six joint angles
    finger_pad_m: float | None = None
    mean_awake_objects: float = 0.0  # blocks simulated free, averaged over the sleeper's checks
    late_wakes: int = 0  # checks that found a moving block touching a sleeping one
    key_pose_collisions: list[str] = field(default_factory=list)  # arm overlaps at key poses
    struck_on_descent: bool | None = None  # grasps: a finger touched a block before closing
    grip_time_s: float | None = None  # grasps: grip detected (or fingers closed), from the start
    contact_phase_wall_s: float = 0.0  # IK, free-space moves and the simulated contact phase
    settle_wall_s: float = 0.0  # letting the scene come to rest after the action

    # Left out of episode.json: the joint trajectory (thousands of samples; the export writes it),
    # recorded there as its sample count.
    JSON_EXCLUDED: ClassVar[tuple[str, ...]] = ("joint_trajectory",)

    def to_json(self) -> dict[str, Any]:
        record = asdict(replace(self, joint_trajectory=None))
        for name in self.JSON_EXCLUDED:
            del record[name]
        record["pixel"] = list(self.pixel)
        record["joint_samples"] = 0 if self.joint_trajectory is None else len(self.joint_trajectory)
        return record
