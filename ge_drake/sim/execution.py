"""Carrying out a primitive with the UR5e in the station, and judging what it did.

The arm moves kinematically through free space (home -> the first key pose, solved by IK on
the control plant, and on down the descent while its fingertips stay clear of the clutter the
heightmap shows: `PrimitivePlan.free_descent_s`) and is simulated, tracking the key poses
through differential IK, for the whole contact phase (descent, close, lift or push). Blocks at
rest with nothing moving near them sleep (sleeping_blocks.Sleeper) and wake when the gripper or a
moving block comes near.

Faults are outcomes: an IK failure, a simulator fault, an object knocked out of the workspace
each end the action as failed with a reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.trajectories import PiecewisePose

from ge_drake.core.decisions import Decision
from ge_drake.core.files import pose_record
from ge_drake.core.gripper import RG2
from ge_drake.core.timing import Stopwatch
from ge_drake.planning.primitives import (
    PrimitiveConfig,
    PrimitivePlan,
    plan_decision,
    retime_after_grip,
)
from ge_drake.sim.controllers import GripperSchedule
from ge_drake.sim.grasp_judge import (
    _judge,
    _key_pose_collisions,
    _outside_workspace,
    _pad_bodies,
    _scene_snapshot,
    _touching_pairs,
    held_objects,
)
from ge_drake.sim.observe import observe
from ge_drake.sim.outcomes import ActionOutcome, Failure
from ge_drake.sim.sleeping_blocks import Sleeper
from ge_drake.sim.station import (
    FINGER_KP,
    Q_HOME,
    Station,
    hold_arm,
    move_arm_simulated,
    settle,
)

# Seeds for the pregrasp IK: elbow up, wrist down, over the workspace (UR's joint convention).
IK_SEEDS = (
    np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0]),
    np.array([0.0, -1.3, 1.6, -1.9, -1.57, 0.0]),
    np.array([0.5, -1.6, 1.8, -1.8, -1.57, 0.0]),
    np.array([-0.5, -1.6, 1.8, -1.8, -1.57, 0.0]),
)


@dataclass(frozen=True)
class ExecutionConfig:
    """How faithfully an action is simulated. The default is the fast setting; `FULL_FIDELITY`
    simulates every object free and the arm's free-space moves too (use it with a 1 ms step)."""

    primitives: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    sleep_resting_blocks: bool = True  # activity.Sleeper, with the station's SleepConfig
    simulate_free_space: bool = False  # False: the arm jumps home <-> first key pose
    # Once the final lift has risen this far, only the blocks near the gripper (the held one and
    # what touches it) are simulated until the action ends; blocks still moving elsewhere are
    # frozen meanwhile and resume in the settle after (None: no freezing).
    freeze_far_during_lift_m: float | None = 0.03
    settle_after_action_cap_s: float = 0.5
    # What rose with the held object and fell back when it was removed drops up to the lift's
    # height (15 cm, about 0.2 s of fall) and then bounces: it gets this long to come to rest.
    settle_after_fall_back_cap_s: float = 1.5


FULL_FIDELITY = ExecutionConfig(sleep_resting_blocks=False, simulate_free_space=True, freeze_far_during_lift_m=None)


class ToolIk:
    """Inverse kinematics for the grasp point T at one orientation R_WT (a top-down primitive keeps
    its orientation throughout), built once and re-solved for each position: the position
    bounds and the cost's nominal posture are updated in place."""

    def __init__(self, station: Station, R_WT) -> None:
        plant = station.control_plant
        ik = InverseKinematics(plant)
        self._position = ik.AddPositionConstraint(
            station.control_tool, np.zeros(3), plant.world_frame(), np.zeros(3), np.zeros(3)
        )
        ik.AddOrientationConstraint(station.control_tool, RigidTransform().rotation(), plant.world_frame(), R_WT, 1e-4)
        self._prog = ik.get_mutable_prog()
        self._q = ik.q()
        self._cost = self._prog.AddQuadraticErrorCost(np.eye(6), IK_SEEDS[0], self._q)

    def solve(self, p_WT: np.ndarray, q_near: np.ndarray | None = None) -> np.ndarray | None:
        """Joint angles placing T at p_WT (within 10 um), nearest q_near (default: the first IK
        seed): from q_near itself when given (a local minimum of the distance to it, which keeps
        a sampled path continuous), else, or if that fails, from every seed, the nearest
        solution. None if unreachable."""
        self._position.evaluator().set_bounds(p_WT - 1e-5, p_WT + 1e-5)
        q_nominal = IK_SEEDS[0] if q_near is None else np.asarray(q_near, float)
        # |q - q0|^2 as 0.5 q'Qq + b'q + c.
        self._cost.evaluator().UpdateCoefficients(2 * np.eye(6), -2 * q_nominal, float(q_nominal @ q_nominal))
        if q_near is not None:
            solution = self._solve_from(q_nominal)
            if solution is not None:
                return solution
        solutions = [q for q in (self._solve_from(seed) for seed in IK_SEEDS) if q is not None]
        if not solutions:
            return None
        return min(solutions, key=lambda q: float(np.sum((q - q_nominal) ** 2)))

    def _solve_from(self, seed: np.ndarray) -> np.ndarray | None:
        result = Solve(self._prog, seed)
        return result.GetSolution(self._q) if result.is_success() else None


def solve_ik(station: Station, X_WT: RigidTransform, q_near: np.ndarray | None = None) -> np.ndarray | None:
    """Joint angles placing T at X_WT exactly, nearest q_near (see `ToolIk.solve`); None if
    unreachable."""
    return ToolIk(station, X_WT.rotation()).solve(X_WT.translation(), q_near)


def _pose_trajectory(plan: PrimitivePlan, t0: float) -> PiecewisePose:
    times = [t0 + k.t for k in plan.key_poses]
    return PiecewisePose.MakeLinear(times, [k.X_WT for k in plan.key_poses])


def _gripper_schedule(plan: PrimitivePlan, t0: float) -> GripperSchedule:
    return GripperSchedule(
        tuple(t0 + e.t for e in plan.gripper_events),
        tuple(e.opening_m if e.command == "open" else 0.0 for e in plan.gripper_events),
    )


def make_plan(
    decision: Decision, depth_heightmap_m: np.ndarray, station: Station, cfg: ExecutionConfig
) -> PrimitivePlan:
    return plan_decision(decision, depth_heightmap_m, station.config.workspace, cfg.primitives)


def execute_plan(
    station: Station, plan: PrimitivePlan, target_index: int, cfg: ExecutionConfig = ExecutionConfig()
) -> ActionOutcome:
    """Carries out `plan`: the free-space move, the simulated contact phase, the judge, the
    return home and the settle after it; a fault ends the action as a failed outcome."""
    clock = Stopwatch()
    outcome = ActionOutcome(plan.primitive, plan.pixel, plan.angle_rad, "failed")
    outcome.key_poses = _key_pose_records(plan)
    outcome.gripper_events = [{"t": e.t, "command": e.command, "opening_m": e.opening_m} for e in plan.gripper_events]
    q_start = solve_ik(station, plan.key_pose_in_role("approach").X_WT)
    if q_start is None:
        outcome.fail(Failure.IK_FAILED, "first key pose unreachable")
        outcome.wall_time_s = clock.elapsed_s
        return outcome
    heights_before = [X.translation()[2] for X in station.object_poses()]
    outside_before = _outside_workspace(station)
    t0, t_free, q_free = _start_at_first_key_pose(station, plan, cfg, q_start)
    sleeper = Sleeper(station, station.config.sleep, enabled=cfg.sleep_resting_blocks)
    log = station.arm_logger.FindMutableLog(station.context)
    log.Clear()
    snapshot = _scene_snapshot(station)  # the scene as the action found it, for the key-pose checks
    try:
        plan, held = _contact_phase(station, plan, cfg, sleeper, t0, outcome)
    except RuntimeError as error:
        outcome.fail(Failure.SIMULATOR_FAULT, str(error).splitlines()[0][:200])
        sleeper.release()
        _reset_after_fault(station)
        outcome.wall_time_s = clock.elapsed_s
        outcome.stop_episode = True
        return outcome
    outcome.sim_time_s = station.context.get_time() - t0 - t_free
    outcome.mean_awake_objects = sleeper.stats.mean_awake
    outcome.late_wakes = sleeper.stats.late_wakes
    outcome.joint_trajectory = np.vstack(
        [
            _kinematic_descent(station, plan, t_free, q_start, q_free),
            np.column_stack([log.sample_times() - t0, log.data()[:6].T]),
        ]
    )
    outcome.key_pose_collisions = _key_pose_collisions(station, snapshot, outcome, held)
    outcome.finger_pad_m = float(np.mean(station.finger_q()))
    _judge(station, plan, outcome, heights_before, target_index, held)
    _move_home(station, cfg)
    outcome.contact_phase_wall_s = clock.elapsed_s
    _settle_after(station, cfg, sleeper, outcome)
    outcome.left_workspace = sorted(_outside_workspace(station) - outside_before)
    if outcome.left_workspace and outcome.failure is None:
        # A grasp's outcome stays as the judge said (a success stays one); the failure says why.
        outcome.failure, outcome.detail = Failure.OBJECT_LEFT_WORKSPACE, str(outcome.left_workspace)
    outcome.wall_time_s = clock.elapsed_s
    return outcome


def _start_at_first_key_pose(
    station: Station, plan: PrimitivePlan, cfg: ExecutionConfig, q_start: np.ndarray
) -> tuple[float, float, np.ndarray]:
    """The arm at the first key pose (simulated, or placed there with the free part of the
    descent skipped) and the plan loaded into the command sources; returns the plan's clock
    origin t0 in simulation time, the free seconds skipped, and the arm's joints."""
    t_free, q_free = 0.0, q_start
    if cfg.simulate_free_space:
        move_arm_simulated(station, q_start, plan.initial_opening_m)
    else:
        t_free, q_free = _skip_free_descent(station, plan, q_start)
        hold_arm(station, q_free, opening_m=plan.initial_opening_m)
    context = station.context
    t0 = context.get_time() - t_free  # the plan's clock: its first t_free seconds are not simulated
    station.pose_source.set_trajectory(
        station.pose_source.GetMyMutableContextFromRoot(context), _pose_trajectory(plan, t0)
    )
    station.gripper_controller.set_schedule(
        station.gripper_controller.GetMyMutableContextFromRoot(context),
        _gripper_schedule(plan, t0),
        plan.initial_opening_m,
    )
    return t0, t_free, q_free


def _contact_phase(
    station: Station, plan: PrimitivePlan, cfg: ExecutionConfig, sleeper: Sleeper, t0: float, outcome: ActionOutcome
) -> tuple[PrimitivePlan, list[int]]:
    """The simulated contact phase; a grasp's plan is retimed once its grip is felt. Returns the
    plan as run and the blocks between the pads at the top of the lift. Raises RuntimeError on
    a simulator fault (a non-finite state included)."""
    if plan.primitive == "grasp":
        outcome.struck_on_descent = _descend_watching_fingers(station, sleeper, plan, t0)
        outcome.grip_time_s = _close_until_grip(station, sleeper, plan, t0)
        plan = retime_after_grip(plan, outcome.grip_time_s, cfg.primitives)
        station.pose_source.set_trajectory(
            station.pose_source.GetMyMutableContextFromRoot(station.context), _pose_trajectory(plan, t0)
        )
        outcome.key_poses = _key_pose_records(plan)
    t_freeze = _freeze_time_s(plan, cfg)
    if t_freeze is not None:
        sleeper.advance_to(t0 + t_freeze)
        sleeper.only_near_robot = True
    sleeper.advance_to(t0 + plan.duration_s)
    sleeper.only_near_robot = False
    if not np.all(np.isfinite(station.plant.GetPositions(station.plant_context))):
        raise RuntimeError("non-finite state")
    return plan, held_objects(station) if plan.primitive == "grasp" else []


def _move_home(station: Station, cfg: ExecutionConfig) -> None:
    if cfg.simulate_free_space:
        move_arm_simulated(station, Q_HOME, RG2.max_opening_m)
    else:
        hold_arm(station, Q_HOME, opening_m=RG2.max_opening_m)


def _settle_after(station: Station, cfg: ExecutionConfig, sleeper: Sleeper, outcome: ActionOutcome) -> None:
    """The scene let come to rest after the action (longer when blocks fell back), the arm
    locked at home."""
    clock = Stopwatch()
    settle_cap_s = (
        max(cfg.settle_after_action_cap_s, cfg.settle_after_fall_back_cap_s)
        if outcome.fell_back
        else cfg.settle_after_action_cap_s
    )
    if cfg.sleep_resting_blocks:
        station.set_arm_lock(True)
        sleeper.settle(settle_cap_s)
        station.set_arm_lock(False)
        sleeper.release()
    else:
        settle(station, settle_cap_s)
    outcome.settle_wall_s = clock.elapsed_s


FREE_DESCENT_SAMPLE_M = 0.03  # IK samples of a kinematic descent, for the exported trajectory


def _skip_free_descent(station: Station, plan: PrimitivePlan, q_start: np.ndarray) -> tuple[float, np.ndarray]:
    """Where the fast setting starts simulating: `plan.free_descent_s` into the plan, with the
    arm at its IK solution there (nearest the start's), or at the start if IK fails there."""
    if plan.free_descent_s <= 0.0:
        return 0.0, q_start
    X_WT = _pose_trajectory(plan, 0.0).GetPose(plan.free_descent_s)
    q = solve_ik(station, RigidTransform(X_WT), q_near=q_start)
    return (0.0, q_start) if q is None else (plan.free_descent_s, q)


def _kinematic_descent(
    station: Station, plan: PrimitivePlan, t_free: float, q_start: np.ndarray, q_free: np.ndarray
) -> np.ndarray:
    """Rows (t, q) of the descent's unsimulated first t_free seconds, IK along the straight
    line every `FREE_DESCENT_SAMPLE_M` (the exported trajectory must hold it too); joint-space
    interpolation where IK fails."""
    if t_free <= 0.0:
        return np.empty((0, 7))
    trajectory = _pose_trajectory(plan, 0.0)
    drop = np.linalg.norm(trajectory.GetPose(0.0).translation() - trajectory.GetPose(t_free).translation())
    ik = ToolIk(station, plan.key_pose_in_role("approach").X_WT.rotation())  # the descent keeps its orientation
    rows, q = [], q_start
    for t in np.linspace(0.0, t_free, max(2, int(np.ceil(drop / FREE_DESCENT_SAMPLE_M)) + 1))[:-1]:
        solved = ik.solve(RigidTransform(trajectory.GetPose(t)).translation(), q_near=q) if t > 0 else q_start
        q = q_start + (q_free - q_start) * (t / t_free) if solved is None else solved
        rows.append(np.concatenate([[t], q]))
    return np.array(rows)


def _freeze_time_s(plan: PrimitivePlan, cfg: ExecutionConfig) -> float | None:
    """When the lift (from its `lift_start` key pose to its `lift_end`) has risen
    `freeze_far_during_lift_m`, in seconds from the action's start."""
    if cfg.freeze_far_during_lift_m is None or not cfg.sleep_resting_blocks:
        return None
    start, end = plan.key_pose_in_role("lift_start"), plan.key_pose_in_role("lift_end")
    rise = end.X_WT.translation()[2] - start.X_WT.translation()[2]
    return start.t + min(1.0, cfg.freeze_far_during_lift_m / rise) * (end.t - start.t)


def _key_pose_records(plan: PrimitivePlan) -> list[dict[str, Any]]:
    return [{"name": k.name, "t": k.t, "X_WT": pose_record(k.X_WT)} for k in plan.key_poses]


# The finger PD saturates at the RG2's grip force once a pad lags its command by force / kp:
# the RG2 reports a grip then.
GRIP_LAG_M = 0.95 * RG2.max_grip_force_n / FINGER_KP


def _close_until_grip(station: Station, sleeper: Sleeper, plan: PrimitivePlan, t0: float) -> float:
    """Simulates the closing until the grip is detected (both pads lag their command by the lag
    at which the PD's force saturates) or the command has closed all the way; returns that time,
    from the action's start."""
    controller = station.gripper_controller
    controller_context = controller.GetMyMutableContextFromRoot(station.context)
    t_close = next(e.t for e in plan.gripper_events if e.command == "close")
    t_closed = t0 + t_close + plan.initial_opening_m / RG2.finger_speed_m_s

    def gripped() -> bool:
        t = station.context.get_time()
        commanded = controller.opening_at(controller_context, t)[0] / 2
        return bool(np.all(station.finger_q() - commanded >= GRIP_LAG_M)) or t >= t_closed - 1e-9

    sleeper.advance_to(t_closed, chunk_s=DESCENT_WATCH_PERIOD_S, stop=gripped)
    return station.context.get_time() - t0


DESCENT_WATCH_PERIOD_S = 0.01


def _descend_watching_fingers(station: Station, sleeper: Sleeper, plan: PrimitivePlan, t0: float) -> bool:
    """Simulates the descent (up to the close command), checking every 10 ms whether a finger
    pad touches a block: a strike, which the exact check is meant to prevent."""
    t_close = t0 + next(e.t for e in plan.gripper_events if e.command == "close")
    finger_bodies = set(_pad_bodies(station))
    block_bodies = {int(o.body.index()) for o in station.blocks.active if o.in_scene}
    struck = False

    def watch() -> None:
        nonlocal struck
        struck |= any(a in finger_bodies and b in block_bodies for a, b in _touching_pairs(station))

    sleeper.advance_to(t_close, on_chunk=watch, chunk_s=DESCENT_WATCH_PERIOD_S)
    return struck


def _reset_after_fault(station: Station) -> None:
    hold_arm(station, Q_HOME, opening_m=RG2.max_opening_m)


def execute(
    station: Station,
    spec,
    decision: Decision,
    depth_heightmap_m: np.ndarray | None = None,
    cfg: ExecutionConfig = ExecutionConfig(),
) -> ActionOutcome:
    """Plans the decision's primitive on the current depth heightmap and carries it out."""
    if depth_heightmap_m is None:
        depth_heightmap_m = observe(station, spec).depth_heightmap_m
    plan = make_plan(decision, depth_heightmap_m, station, cfg)
    return execute_plan(station, plan, spec.target_index, cfg)
