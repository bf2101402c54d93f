"""The ROS 2 trajectory file of an export read back (`export check`): a JointTrajectory message
in JSON (which is YAML; a file a user rewrote as YAML is read too), one point per CSV sample.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from ge_drake.core.files import yaml_data
from ge_drake.export.limits import export_error
from ge_drake.sim.station import ARM_JOINTS

# The file holds the CSV's values in full: they agree to rounding.
YAML_TOLERANCE_RAD = 2e-9
# The CSV's velocities (9 decimals) differenced over a 2 ms step: about 5e-7 rad/s^2 of rounding.
ACCELERATION_TOLERANCE_RAD_S2 = 1e-5
TIME_TOLERANCE_S = 1e-6
_POINT_FIELDS = ("positions", "velocities", "accelerations")


def trajectory_message(path: Path) -> object:
    """The ROS 2 YAML file parsed: as JSON when it is JSON (what the export writes; a JSON
    parser reads it a hundred times faster than PyYAML), else as YAML (a file a user rewrote)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise export_error(path.name, "is not UTF-8 text", "the ROS 2 YAML export wrote") from None
    try:
        return json.loads("\n".join(line for line in text.splitlines() if not line.startswith("#")))
    except json.JSONDecodeError:
        pass
    try:
        return yaml_data(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        raise export_error(
            f"{path.name}:{mark.line + 1}" if mark else path.name, "not valid YAML", "a trajectory_msgs/JointTrajectory"
        ) from None


def check_ros2_yaml(path: Path, t: np.ndarray, q: np.ndarray, qd: np.ndarray) -> None:
    """The ROS 2 JointTrajectory parsed: the joint names, one point per CSV sample with its
    positions, velocities, accelerations (the CSV velocities' central differences) and time."""
    message = trajectory_message(path)
    if (
        not isinstance(message, dict)
        or message.get("joint_names") != list(ARM_JOINTS)
        or not isinstance(message.get("points"), list)
    ):
        raise export_error(
            path.name,
            "is not a JointTrajectory of the UR5e's joints",
            f"joint_names {list(ARM_JOINTS)} and a list of points",
        )
    points = message["points"]
    if len(points) != len(t):
        raise export_error(path.name, f"{len(points)} points", f"{len(t)}, one per CSV sample")
    p, v, a, stamps = point_arrays(path, points)
    qdd = np.gradient(qd, t, axis=0) if len(t) > 1 else np.zeros_like(qd)
    for name, read, expected, tolerance in (
        ("positions", p, q, YAML_TOLERANCE_RAD),
        ("velocities", v, qd, YAML_TOLERANCE_RAD),
        ("accelerations", a, qdd, ACCELERATION_TOLERANCE_RAD_S2),
    ):
        error = np.max(np.abs(read - expected), axis=1)
        if np.any(error > tolerance):
            k = int(np.argmax(error > tolerance))
            raise export_error(
                f"{path.name}: points[{k}]",
                f"{name} differ from the CSV's row {k + 2} by {error[k]:.2e}",
                f"at most {tolerance:g}"
                + (" (rad/s^2, the CSV velocities' central differences)" if name[0] == "a" else ""),
            )
    late = np.abs(stamps - t) > TIME_TOLERANCE_S
    if np.any(late):
        k = int(np.argmax(late))
        raise export_error(
            f"{path.name}: points[{k}]", f"time_from_start {stamps[k]:.6f} s", f"{t[k]:.6f} s (the CSV's row {k + 2})"
        )


def point_arrays(path: Path, points: list) -> tuple[np.ndarray, ...]:
    """(positions, velocities, accelerations (N, 6), times (N,)) of the points; the first
    malformed point named. Read in one conversion per field (a thousand points one by one took
    a tenth of a second of `plan`), point by point only to name a malformed one."""
    try:
        fields = [np.array([point[key] for point in points], float) for key in _POINT_FIELDS]
        stamps = np.array([pt["time_from_start"]["sec"] + pt["time_from_start"]["nanosec"] * 1e-9 for pt in points])
        if len(points) and all(f.shape == (len(points), 6) and np.isfinite(f).all() for f in fields):
            return (*fields, stamps.astype(float))
    except (TypeError, KeyError, ValueError):
        pass
    return _point_arrays_one_by_one(path, points)


def _point_arrays_one_by_one(path: Path, points: list) -> tuple[np.ndarray, ...]:
    rows = []
    for k, point in enumerate(points):
        try:
            row = [np.array(point[key], float) for key in _POINT_FIELDS]
            stamp = point["time_from_start"]["sec"] + point["time_from_start"]["nanosec"] * 1e-9
        except (TypeError, KeyError, ValueError):
            raise export_error(
                f"{path.name}: points[{k}]", "is malformed", "positions, velocities, accelerations, time_from_start"
            ) from None
        if any(r.shape != (6,) or not np.all(np.isfinite(r)) for r in row):
            raise export_error(
                f"{path.name}: points[{k}]", "positions, velocities or accelerations are not 6 finite numbers", "6 each"
            )
        rows.append((*row, float(stamp)))
    p, v, a, stamps = zip(*rows) if rows else ((), (), (), ())
    return np.array(p).reshape(-1, 6), np.array(v).reshape(-1, 6), np.array(a).reshape(-1, 6), np.array(stamps)
