"""`export replay`: the station's arm driven along an exported action set, its deviation
reported.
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
from ge_drake.sim.station import StationCache, hold_arm, load_scene, make_control_plant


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
        t, q, qd = read_csv(directory / action["files"]["csv"])
        hold_arm(station, q[0], RG2.max_opening_m)
        start = station.context.get_time()
        trajectory = PiecewisePolynomial.CubicHermite(start + t, q.T, qd.T)
        station.selector.use_joint_trajectory(station.selector.GetMyMutableContextFromRoot(station.context), trajectory)
        deviations = []
        for pose in action["key_poses"]:
            station.simulator.AdvanceTo(start + pose["t"])
            X = flange_pose_in_base(station.arm_q(), plant, context)
            deviations.append(float(np.linalg.norm(X[:3, 3] - np.array(pose["X_BF"])[:3, 3])))
        hold_arm(station, station.arm_q(), teleport=False)
        results.append(
            {"action": action["name"], "max_flange_deviation_m": max(deviations), "deviations_m": deviations}
        )
    return results
