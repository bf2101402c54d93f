"""`export replay`: the station's arm driven along an exported action set, its deviation
reported: on an empty table (`replay_dir`), or in a scene, the gripper following the files'
events (`replay_in_scene`: what a real arm running the files would do to the blocks).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.core.config import Config
from ge_drake.core.gripper import RG2
from ge_drake.core.scene import ObjectSpec, SceneSpec
from ge_drake.export.checks import check_dir, read_csv, read_index
from ge_drake.export.writers import flange_pose_in_base
from ge_drake.sim.controllers import GripperSchedule
from ge_drake.sim.grasp_judge import held_objects
from ge_drake.sim.station import StationCache, hold_arm, load_scene, make_control_plant, settle


def replay_dir(directory: Path) -> list[dict]:
    """Drives the station's arm (empty table) along each action's joint samples and reports the
    flange deviation from the recorded key poses."""
    check_dir(directory)  # nothing the check refuses is driven
    index = read_index(Path(directory))
    spec = SceneSpec(
        "case",
        "replay",
        (ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.70, 0.20, 0.025), (0.0, 0.0, 0.0)),),
        0,
    )
    station = StationCache(Config()).for_scene(spec)
    load_scene(station, spec)
    plant, _ = make_control_plant()
    context = plant.CreateDefaultContext()
    results = []
    for action in index["actions"]:
        deviations = _drive(station, directory, action, (plant, context), gripper=False)
        hold_arm(station, station.arm_q(), teleport=False)
        results.append(
            {"action": action["name"], "max_flange_deviation_m": max(deviations), "deviations_m": deviations}
        )
    return results


def replay_in_scene(station, directory: Path) -> list[dict]:
    """Drives the arm along each action of an export folder from the station's scene as it is,
    the RG2 opening and closing at the files' gripper events, as the real arm would run them.
    Per action: the flange's deviation at each key pose, the objects the pads hold at the top of
    a grasp's lift (`held_objects`), and every object's pose when the action is over (the arm
    still, the blocks settled). The arm starts where the files start (their first sample)."""
    check_dir(directory)
    index = read_index(Path(directory))
    plant, _ = make_control_plant()
    context = plant.CreateDefaultContext()
    results = []
    for action in index["actions"]:
        held: list[int] = []
        closest: list[float] = []
        deviations = _drive(station, directory, action, (plant, context), gripper=True, held=held, closest=closest)
        hold_arm(station, station.arm_q(), teleport=False)
        settle(station)
        results.append(
            {
                "action": action["name"],
                "max_flange_deviation_m": max(deviations),
                "deviations_m": deviations,
                "closest_approach_m": closest,
                "held_objects": held,
                "object_xyz_m": [X.translation().tolist() for X in station.object_poses()],
            }
        )
    return results


def _drive(station, directory: Path, action: dict, fk, gripper: bool, held=None, closest=None) -> list[float]:
    """The arm along the action's samples (cubic Hermite through them); with `gripper`, the RG2
    told the events' openings at their times; `held` gets what the pads hold at the lift's top,
    `closest` the flange's closest approach to each key pose (`_closest_approach`). Returns the
    flange's deviation (m) at each key pose's time."""
    t, q, qd = read_csv(directory / action["files"]["csv"])
    hold_arm(station, q[0], None if gripper else RG2.max_opening_m)  # with `gripper`, the events set it
    start = station.context.get_time()
    trajectory = PiecewisePolynomial.CubicHermite(start + t, q.T, qd.T)
    station.selector.use_joint_trajectory(station.selector.GetMyMutableContextFromRoot(station.context), trajectory)
    if gripper:
        events = action["gripper_events"]
        openings = tuple(e["opening_m"] if e["command"] == "open" else 0.0 for e in events)
        controller = station.gripper_controller
        controller.set_schedule(
            controller.GetMyMutableContextFromRoot(station.context),
            GripperSchedule(tuple(start + e["t"] for e in events), openings),
            float(2 * np.mean(station.finger_q())),
        )
    deviations = []
    poses = action["key_poses"]
    for k, pose in enumerate(poses):
        station.simulator.AdvanceTo(max(station.context.get_time(), start + pose["t"]))
        X = flange_pose_in_base(station.arm_q(), *fk)
        deviations.append(float(np.linalg.norm(X[:3, 3] - np.array(pose["X_BF"])[:3, 3])))
        if held is not None and pose["name"] == "lift":
            held.extend(held_objects(station))
        if closest is not None:
            until = min(pose["t"] + CLOSEST_WINDOW_S, poses[k + 1]["t"] if k + 1 < len(poses) else np.inf)
            closest.append(_closest_approach(station, start, until, pose, fk))
    # The last key pose can fall a fraction of a sample past the last sample (the export's grid).
    station.simulator.AdvanceTo(max(station.context.get_time(), start + float(t[-1])))
    return deviations


CLOSEST_WINDOW_S = 0.1  # how long after a key pose's time the arm may still be arriving
CLOSEST_STEP_S = 0.004


def _closest_approach(station, start: float, until: float, pose: dict, fk) -> float:
    """The flange's closest approach (m) to a key pose from its time to `until` (on the files'
    clock; the arm tracks its samples a few milliseconds late: at the key pose's own time it is
    still arriving), simulated on from there."""
    target = np.array(pose["X_BF"])[:3, 3]
    best = np.inf
    for t in np.arange(start + pose["t"], start + until + 1e-9, CLOSEST_STEP_S):
        station.simulator.AdvanceTo(max(station.context.get_time(), t))
        best = min(best, float(np.linalg.norm(flange_pose_in_base(station.arm_q(), *fk)[:3, 3] - target)))
    return best
