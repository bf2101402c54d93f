"""Command sources of the station: the gripper's key-pose trajectory and the RG2 controller.

Both keep what they play back in a Context parameter (no hidden state): a new action replaces
the parameter, and time is the Context's time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, LeafSystem
from pydrake.trajectories import PiecewisePolynomial, PiecewisePose

from ge_drake.core.gripper import RG2Geometry


class PoseTrajectorySource(LeafSystem):
    """Outputs X_WT_desired(t): a PiecewisePose, held at its ends outside its time span."""

    def __init__(self) -> None:
        super().__init__()
        self._trajectory = self.DeclareAbstractParameter(
            AbstractValue.Make(PiecewisePose.MakeLinear([0.0, 1.0], [RigidTransform(), RigidTransform()]))
        )
        self.DeclareAbstractOutputPort("X_WT_desired", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose)

    def set_trajectory(self, context: Context, trajectory: PiecewisePose) -> None:
        context.get_mutable_abstract_parameter(self._trajectory).set_value(trajectory)

    def trajectory(self, context: Context) -> PiecewisePose:
        return context.get_abstract_parameter(self._trajectory).get_value()

    def _calc_pose(self, context: Context, output) -> None:
        trajectory = self.trajectory(context)
        t = np.clip(context.get_time(), trajectory.start_time(), trajectory.end_time())
        output.set_value(trajectory.GetPose(t))


@dataclass(frozen=True)
class GripperSchedule:
    """Pad openings (m) the RG2 is told to reach, from given times on (s), in order."""

    times_s: tuple[float, ...]
    openings_m: tuple[float, ...]


class RG2Controller(LeafSystem):
    """The RG2's own controller: moves both pads toward the commanded opening at the RG2's finger
    speed; the plant's actuator PD, capped at the RG2's 40 N, does the squeezing.

    Output `desired_state`: [q_right, q_left, v_right, v_left] for the finger joints, where q is
    each pad's distance from the center line."""

    def __init__(self, rg2: RG2Geometry) -> None:
        super().__init__()
        self._rg2 = rg2
        self._schedule = self.DeclareAbstractParameter(
            AbstractValue.Make(GripperSchedule((0.0,), (rg2.max_opening_m,)))
        )
        self._start = self.DeclareNumericParameter(BasicVector([rg2.max_opening_m]))
        self.DeclareVectorOutputPort("desired_state", 4, self._calc_desired)

    def set_schedule(self, context: Context, schedule: GripperSchedule, opening_now_m: float) -> None:
        context.get_mutable_abstract_parameter(self._schedule).set_value(schedule)
        context.get_mutable_numeric_parameter(0).SetAtIndex(0, opening_now_m)

    def opening_at(self, context: Context, t: float) -> tuple[float, float]:
        """Commanded opening (m) and its rate (m/s) at time t, from the ramp between commands."""
        schedule: GripperSchedule = context.get_abstract_parameter(self._schedule).get_value()
        opening = context.get_numeric_parameter(0).GetAtIndex(0)
        speed = self._rg2.finger_speed_m_s
        rate = 0.0
        for k, (t_k, goal) in enumerate(zip(schedule.times_s, schedule.openings_m)):
            if t < t_k:
                break
            t_next = schedule.times_s[k + 1] if k + 1 < len(schedule.times_s) else np.inf
            t_end = min(t, t_next)
            reach = abs(goal - opening) / speed
            elapsed = t_end - t_k
            if elapsed >= reach:
                opening, rate = goal, 0.0
            else:
                direction = np.sign(goal - opening)
                opening += direction * speed * elapsed
                rate = direction * speed
        return float(opening), float(rate)

    def _calc_desired(self, context: Context, output) -> None:
        opening, rate = self.opening_at(context, context.get_time())
        q = opening / 2
        output.SetFromVector([q, q, rate / 2, rate / 2])


class ArmCommandSelector(LeafSystem):
    """Chooses the arm's joint-position command: differential IK's (tracking the key poses),
    or a joint-space trajectory (free-space moves, when those are simulated too).

    Input `diff_ik_q` (6); output `q_desired` (6); the mode and the joint trajectory live in
    Context parameters."""

    DIFF_IK, JOINT_TRAJECTORY = 0, 1

    def __init__(self, num_joints: int) -> None:
        super().__init__()
        self._input = self.DeclareVectorInputPort("diff_ik_q", num_joints)
        self._mode = self.DeclareAbstractParameter(AbstractValue.Make(self.DIFF_IK))
        self._trajectory = self.DeclareAbstractParameter(
            AbstractValue.Make(PiecewisePolynomial(np.zeros((num_joints, 1))))
        )
        self.DeclareVectorOutputPort("q_desired", num_joints, self._calc)

    def use_diff_ik(self, context: Context) -> None:
        context.get_mutable_abstract_parameter(self._mode).set_value(self.DIFF_IK)

    def use_joint_trajectory(self, context: Context, trajectory) -> None:
        context.get_mutable_abstract_parameter(self._trajectory).set_value(trajectory)
        context.get_mutable_abstract_parameter(self._mode).set_value(self.JOINT_TRAJECTORY)

    def _calc(self, context: Context, output) -> None:
        if context.get_abstract_parameter(self._mode).get_value() == self.DIFF_IK:
            output.SetFromVector(self._input.Eval(context))
            return
        trajectory = context.get_abstract_parameter(self._trajectory).get_value()
        t = np.clip(context.get_time(), trajectory.start_time(), trajectory.end_time())
        output.SetFromVector(trajectory.value(t)[:, 0])
