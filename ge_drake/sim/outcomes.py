"""What an action did: the `ActionOutcome` that execution fills and the grasp judge completes,
with its `Failure` (an enum, never message text) and the episode's `Stop`.

`reason` renders a failure as the text episode.json and the logs have always shown
("object_left_workspace: [3]"); code reads `failure`, `left_workspace` and `held_objects`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from enum import StrEnum
from typing import Any, ClassVar, Literal

import numpy as np

from ge_drake.planning.primitives import Primitive


class Failure(StrEnum):
    """Why an action failed."""

    IK_FAILED = "ik_failed"  # the first key pose is out of the arm's reach
    SIMULATOR_FAULT = "simulator_fault"  # the physics failed; the episode stops
    OBJECT_LEFT_WORKSPACE = "object_left_workspace"  # it knocked blocks off the table's square
    HELD_SEVERAL_OBJECTS = "held_several_objects"
    TARGET_LIFTED_WITH_ANOTHER = "target_lifted_with_another"  # the episode stops
    NOTHING_BETWEEN_THE_PADS = "nothing_between_the_pads_at_the_top_of_the_lift"
    NOTHING_ROSE = "gripper_closed_on_something_but_nothing_rose"
    FINGERS_CLOSED_FULLY = "fingers_closed_fully"


class Stop(StrEnum):
    """Why an episode ended before its success or its motion budget."""

    NO_TARGET_IN_VIEW = "no_target_in_view"  # the policy saw no target
    NO_ACTION = "no_action"  # the policy had no action left (NoAction, with its reason)
    ACTION_STOPPED = "action_stopped"  # an action's failure ended the episode (its `failure`)
    SIMULATOR_FAULT = "simulator_fault"  # the physics failed loading or settling the scene


class SimulatorFault(RuntimeError):
    """The simulator failed before any action (loading or settling a scene): the episode ends
    with `Stop.SIMULATOR_FAULT`, never a traceback from inside Drake."""


@dataclass
class ActionOutcome:
    primitive: Primitive
    pixel: tuple[int, int]
    angle_rad: float
    outcome: Literal["success", "failed", "done"]  # grasps: success / failed; pushes: done / failed
    failure: Failure | None = None
    detail: str = ""  # what the failure's message adds: the fault's text, the blocks involved
    left_workspace: list[int] = field(default_factory=list)  # blocks that this action put off the workspace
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

    def fail(self, failure: Failure, detail: str = "") -> None:
        self.outcome, self.failure, self.detail = "failed", failure, detail

    @property
    def reason(self) -> str:
        """The failure as text, for people: "" when none, else "failure" or "failure: detail"."""
        if self.failure is None:
            return ""
        return f"{self.failure.value}: {self.detail}" if self.detail else self.failure.value

    def to_json(self) -> dict[str, Any]:
        record = asdict(replace(self, joint_trajectory=None))
        for name in self.JSON_EXCLUDED:
            del record[name]
        record["failure"] = None if self.failure is None else self.failure.value
        record["reason"] = self.reason
        record["pixel"] = list(self.pixel)
        record["joint_samples"] = 0 if self.joint_trajectory is None else len(self.joint_trajectory)
        return record
