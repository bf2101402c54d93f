"""The arm-command protocol: hold the arm (and the RG2) at a posture, move it through free space
kinematically or simulated; the grasp point's forward kinematics."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.trajectories import PiecewisePolynomial, PiecewisePose

from ge_drake.sim.controllers import GripperSchedule
from ge_drake.sim.station.state import Station


def tool_pose(station: Station, q_arm: np.ndarray) -> RigidTransform:
    """X_WT of the grasp point for arm joint angles q (forward kinematics, control plant)."""
    context = station.control_plant.CreateDefaultContext()
    station.control_plant.SetPositions(context, q_arm)
    return station.control_tool.CalcPoseInWorld(context)


def hold_arm(station: Station, q_arm: np.ndarray, opening_m: float | None = None, *, teleport: bool = True) -> None:
    """Makes every controller hold the arm at q; with `teleport`, first puts it there (zero
    velocity): a kinematic move through free space."""
    context = station.context
    plant_context = station.plant_context
    if teleport:
        station.plant.SetPositions(plant_context, station.arm, q_arm)
        station.plant.SetVelocities(plant_context, station.arm, np.zeros(len(q_arm)))
    X_WT = tool_pose(station, q_arm)
    t = context.get_time()
    station.pose_source.set_trajectory(
        station.pose_source.GetMyMutableContextFromRoot(context), PiecewisePose.MakeLinear([t, t + 1.0], [X_WT, X_WT])
    )
    station.diff_ik.SetPositions(station.diff_ik.GetMyMutableContextFromRoot(context), q_arm)
    station.selector.use_diff_ik(station.selector.GetMyMutableContextFromRoot(context))
    station.interpolator.set_initial_position(station.interpolator.GetMyMutableContextFromRoot(context), q_arm)
    if opening_m is not None:
        if teleport:
            station.plant.SetPositions(plant_context, station.gripper, np.full(2, opening_m / 2))
            station.plant.SetVelocities(plant_context, station.gripper, np.zeros(2))
        opening_now = opening_m if teleport else float(2 * np.mean(station.finger_q()))
        station.gripper_controller.set_schedule(
            station.gripper_controller.GetMyMutableContextFromRoot(context),
            GripperSchedule((t,), (opening_m,)),
            opening_now,
        )


FREE_SPACE_JOINT_SPEED_RAD_S = 0.5 * np.pi


def move_arm_simulated(station: Station, q_goal: np.ndarray, opening_m: float) -> None:
    """Simulates a joint-space move (cubic, at rest at both ends, at most half the UR5e's joint
    speed) to q_goal while the gripper goes to opening_m; then holds q_goal."""
    q_now = station.arm_q()
    duration = max(1.0, float(np.abs(q_goal - q_now).max()) / FREE_SPACE_JOINT_SPEED_RAD_S * 1.5)
    t = station.context.get_time()
    trajectory = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [t, t + duration], np.column_stack([q_now, q_goal]), np.zeros(6), np.zeros(6)
    )
    hold_arm(station, q_now, opening_m, teleport=False)
    station.selector.use_joint_trajectory(station.selector.GetMyMutableContextFromRoot(station.context), trajectory)
    station.simulator.AdvanceTo(t + duration + 0.1)
    hold_arm(station, q_goal, teleport=False)
