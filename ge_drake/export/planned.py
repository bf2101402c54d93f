"""A primitive planned kinematically for the real arm, from where the arm is (`python -m
ge_drake.plan`): the joint path the export writes, without a simulation.

From `q_start` the arm moves in joint space to the IK solution of the primitive's first key
pose (the elbow-up one nearest the IK seeds), along a cosine profile whose peak speed is half
the UR5e's joint limit; then the grasp point T follows the primitive's key poses in straight
lines, each segment on a cosine profile between the key poses' own times (as
`planning.primitives` sets them), so that the arm comes to rest at every key pose and its speed
never jumps, solved by IK every `SAMPLE_PERIOD_S`, each solution nearest the last, so that the
path is continuous. The gripper events and key poses keep their times, shifted by the free
move. The export then resamples, retimes by TOPP-RA where too fast, validates and writes it
(`writers.write_actions`), as it does an executed action.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.trajectories import PiecewisePose

from ge_drake.core.files import pose_record
from ge_drake.export.limits import ExportError, Limits
from ge_drake.planning.primitives import PrimitivePlan
from ge_drake.sim.execution import ToolIk
from ge_drake.sim.station import make_control_plant

SAMPLE_PERIOD_S = 0.01
TRACK_TOLERANCE = 1e-6  # m and rad together
FREE_MOVE_SPEED_SHARE = 0.5  # of the joint velocity limit, at the free move's fastest
MIN_FREE_MOVE_S = 0.5


@dataclass
class PlannedAction:
    """What the export reads of an action (as of an executed one): the joint path (t, q rows),
    the gripper events and the key poses (name, t) on its clock."""

    primitive: str
    joint_trajectory: np.ndarray
    gripper_events: list[dict[str, Any]]
    key_poses: list[dict[str, Any]]
    key_pose_collisions: list = field(default_factory=list)  # the arm is not checked against the scene yet


def check_q_start(q_start: np.ndarray, limits: Limits) -> None:
    if q_start.shape != (6,) or not np.isfinite(q_start).all():
        raise ExportError(f"--q-start: {q_start.tolist()}; expected 6 finite joint angles (rad)")
    outside = np.flatnonzero((q_start < limits.lower) | (q_start > limits.upper))
    if len(outside):
        j = outside[0]
        raise ExportError(
            f"--q-start: joint {j} = {q_start[j]:.4f} rad outside the UR5e's limits "
            f"[{limits.lower[j]:.4f}, {limits.upper[j]:.4f}]"
        )


def free_move(q_from: np.ndarray, q_to: np.ndarray, limits: Limits) -> np.ndarray:
    """(t, q) rows of a joint-space move on a cosine profile (zero speed at both ends)."""
    span = float(np.abs(q_to - q_from).max())
    # Peak speed of the cosine profile: span * pi / (2 T).
    duration = max(MIN_FREE_MOVE_S, span * np.pi / (2 * FREE_MOVE_SPEED_SHARE * limits.velocity))
    t = np.arange(0.0, duration + 1e-9, SAMPLE_PERIOD_S)
    t[-1] = duration
    s = (1 - np.cos(np.pi * t / duration)) / 2
    return np.column_stack([t, q_from + s[:, None] * (q_to - q_from)])


def eased(t: float, key_times: list[float]) -> float:
    """The time along the straight-line path at which a cosine profile between the key poses
    is at `t`: the same key-pose times, at rest at each."""
    k = int(np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, len(key_times) - 2))
    t0, t1 = key_times[k], key_times[k + 1]
    if t1 <= t0:
        return t0
    u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return t0 + (t1 - t0) * (1 - np.cos(np.pi * u)) / 2


class NewtonTracker:
    """The tool point T at p_WT with the primitive's orientation R_WT, by Newton steps on the
    arm's 6 x 6 spatial Jacobian from a posture near the answer: within a micrometre and a
    microradian (tighter than the IK solve's 10 um and 1e-4 rad), or None."""

    STEPS = 4

    def __init__(self, plant, tool, R_WT) -> None:
        self.plant, self.tool, self.R_WT = plant, tool, R_WT
        self.context = plant.CreateDefaultContext()

    def track(self, q_from: np.ndarray, p_WT: np.ndarray) -> np.ndarray | None:
        q = np.array(q_from, float)
        world = self.plant.world_frame()
        for step in range(self.STEPS + 1):
            self.plant.SetPositions(self.context, q)
            X_WT = self.tool.CalcPoseInWorld(self.context)
            turn = self.R_WT.multiply(X_WT.rotation().inverse()).ToAngleAxis()
            error = np.r_[turn.axis() * turn.angle(), p_WT - X_WT.translation()]  # as the Jacobian's rows
            if np.linalg.norm(error) < TRACK_TOLERANCE:
                return q
            if step == self.STEPS:
                return None
            J = self.plant.CalcJacobianSpatialVelocity(
                self.context, JacobianWrtVariable.kQDot, self.tool, np.zeros(3), world, world
            )
            try:
                q = q + np.linalg.solve(J, error)
            except np.linalg.LinAlgError:
                return None


def plan_action(plan: PrimitivePlan, q_start: np.ndarray, limits: Limits) -> PlannedAction:
    """The arm's joint path for `plan` from `q_start`; ExportError where IK finds no posture."""
    plant, tool = make_control_plant()
    ik = ToolIk(SimpleNamespace(control_plant=plant, control_tool=tool), plan.key_poses[0].X_WT.rotation())
    key_times = [k.t for k in plan.key_poses]
    path = PiecewisePose.MakeLinear(key_times, [k.X_WT for k in plan.key_poses])
    times = np.arange(0.0, plan.duration_s + 1e-9, SAMPLE_PERIOD_S)
    times[-1] = plan.duration_s
    rows, q = [], None
    newton = NewtonTracker(plant, tool, plan.key_poses[0].X_WT.rotation())
    for t in times:
        p_WT = RigidTransform(path.GetPose(eased(t, key_times))).translation()
        # The first posture from the IK seeds (elbow up), not from q_start: from the station's
        # folded home the local solution put the elbow 15 cm over the workspace's near side,
        # where `export.clearance` found it touching 10 cm blocks. The free move gets there.
        # Each next sample is a few millimetres on: Newton steps from the last posture reach it
        # in a tenth of an IK solve's time (the solve where they do not converge).
        tracked = newton.track(q, p_WT) if q is not None else None
        q = tracked if tracked is not None else ik.solve(p_WT, q_near=q)
        if q is None:
            raise ExportError(f"{plan.primitive}: no arm posture reaches the tool position {p_WT.round(4).tolist()} m")
        rows.append(np.concatenate([[t], q]))
    primitive_rows = np.array(rows)
    approach = free_move(q_start, primitive_rows[0, 1:], limits)
    shift = float(approach[-1, 0])
    joint_trajectory = np.vstack([approach[:-1], primitive_rows + np.r_[shift, np.zeros(6)]])
    return PlannedAction(
        plan.primitive,
        joint_trajectory,
        [{"t": e.t + shift, "command": e.command, "opening_m": e.opening_m} for e in plan.gripper_events],
        [{"name": k.name, "t": k.t + shift, "X_WT": pose_record(k.X_WT)} for k in plan.key_poses],
    )
