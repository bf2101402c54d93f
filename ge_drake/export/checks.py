"""`export check`: an exported action set read back and checked against itself (CSV,
URScript, ROS 2 YAML, index.json) and against the arm's kinematics at its key poses.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from ge_drake.core.gripper import RG2
from ge_drake.export.limits import (
    ACCELERATION_CAP_RAD_S2,
    SERVO_RATES_HZ,
    ExportError,
    Limits,
    ur5e_limits,
    validate,
)
from ge_drake.export.limits import export_error as _fail
from ge_drake.export.ros2_file import TIME_TOLERANCE_S, check_ros2_yaml
from ge_drake.export.writers import CSV_COLUMNS, flange_pose_in_base
from ge_drake.sim.station import ARM_JOINTS, make_control_plant


# ------------------------------------------------------------------ reading back
def read_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        with open(path, encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise ExportError(f"{path.name}: is not UTF-8 text; expected the CSV export wrote") from None
    if not rows or rows[0] != CSV_COLUMNS:
        missing = [c for c in CSV_COLUMNS if c not in (rows[0] if rows else [])]
        raise ExportError(
            f"{path.name}: row 1: header {rows[0] if rows else []} lacks columns {missing}; "
            f"expected {','.join(CSV_COLUMNS)}"
        )
    try:  # every row whole and numeric (the export's own files): one conversion, no per-row loop
        data = np.array(rows[1:], dtype=float)
    except ValueError:
        data = None
    if data is not None and data.ndim == 2 and data.shape[1] == len(CSV_COLUMNS) and np.all(np.isfinite(data)):
        return data[:, 0], data[:, 1:7], data[:, 7:13]
    values = []  # else the first bad row, named
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != len(CSV_COLUMNS):
            raise ExportError(f"{path.name}: row {number}: {len(row)} columns, expected {len(CSV_COLUMNS)}")
        try:
            values.append([float(v) for v in row])
        except ValueError:
            raise ExportError(f"{path.name}: row {number}: not a number in {row}") from None
        if not all(np.isfinite(values[-1])):
            column = CSV_COLUMNS[int(np.flatnonzero(~np.isfinite(values[-1]))[0])]
            raise ExportError(
                f"{path.name}: row {number}: {column} is {values[-1][CSV_COLUMNS.index(column)]}; "
                "expected finite values"
            )
    if not values:
        raise ExportError(f"{path.name}: no samples after the header; expected at least 2")
    data = np.array(values)
    return data[:, 0], data[:, 1:7], data[:, 7:13]


# How closely the three files of an action must agree: the URScript prints joint values with 6
# decimals (rounding 5e-7 rad), the CSV with 9, the YAML in full; widths with 0.1 mm.
SCRIPT_TOLERANCE_RAD = 2e-6


WIDTH_TOLERANCE_MM = 0.06


def check_dir(directory: Path) -> list[str]:
    """Everything an export holds, before a controller may receive it: index.json's schema; per
    action, the CSV (finite, uniform at the index's rate, as long as the index says, inside the
    limits, no jumps), the URScript and the ROS 2 YAML parsed and compared with the CSV sample
    by sample, the gripper events in the script, and the key poses. Raises ExportError naming
    the file (and row) of the first fault."""
    index = read_index(Path(directory))
    limits = ur5e_limits()
    limits = Limits(limits.lower, limits.upper, acceleration=index["acceleration_cap_rad_s2"])
    plant, _ = make_control_plant()
    context = plant.CreateDefaultContext()
    report = []
    for action in index["actions"]:
        files = {kind: Path(directory) / name for kind, name in action["files"].items()}
        for path in files.values():
            if not path.is_file():
                raise ExportError(f"{path}: listed in index.json but missing")
        name = files["csv"].name
        t, q, qd = read_csv(files["csv"])
        check_extent(name, t, action, index["rate_hz"])
        validate(name, t, q, qd, limits)
        check_key_poses(name, t, q, action["key_poses"], plant, context)
        check_urscript(files["urscript"], t, q, action["gripper_events"], 1.0 / index["rate_hz"])
        check_ros2_yaml(files["ros2"], t, q, qd)
        report.append(f"{action['name']}: {len(t)} samples, {t[-1]:.3f} s; CSV, URScript and ROS 2 YAML agree; ok")
    return report


def _finite_number(value, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise _fail(where, f"{value!r} is not a finite number", what)
    return float(value)


def read_index(directory: Path) -> dict:
    """index.json, its schema checked (what check_dir relies on)."""
    path = directory / "index.json"
    if not directory.is_dir():
        raise _fail(str(directory), "is not a folder", "an export folder (index.json and action files)")
    if not path.is_file():
        raise _fail(str(path), "not found", f"an export folder: is {directory} one?")
    try:
        index = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise _fail(str(path), "is not UTF-8 text", "the JSON index export wrote") from None
    except json.JSONDecodeError as error:
        raise _fail(f"{path}:{error.lineno}", f"not valid JSON ({error.msg})", "the JSON index export wrote") from None
    if not isinstance(index, dict):
        raise _fail(str(path), f"holds a {type(index).__name__}", "a JSON object")
    if index.get("format") != "ge_drake.export/1":
        raise _fail(f"{path}: format", f"{index.get('format')!r}", "'ge_drake.export/1'")
    if index.get("rate_hz") not in SERVO_RATES_HZ:
        raise _fail(f"{path}: rate_hz", f"{index.get('rate_hz')!r}", f"one of {list(SERVO_RATES_HZ)}")
    if index.get("joint_names") != list(ARM_JOINTS):
        raise _fail(f"{path}: joint_names", f"{index.get('joint_names')!r}", f"{list(ARM_JOINTS)}")
    cap = _finite_number(
        index.get("acceleration_cap_rad_s2"), f"{path}: acceleration_cap_rad_s2", "the acceleration cap (rad/s^2)"
    )
    if not 0 < cap <= ACCELERATION_CAP_RAD_S2:
        raise _fail(f"{path}: acceleration_cap_rad_s2", f"{cap:g}", f"a cap in (0, {ACCELERATION_CAP_RAD_S2:g}]")
    actions = index.get("actions")
    if not isinstance(actions, list) or not actions:
        raise _fail(f"{path}: actions", f"{type(actions).__name__}", "a non-empty list of actions")
    for k, action in enumerate(actions):
        _check_action_entry(action, f"{path}: actions[{k}]")
    return index


def _check_action_entry(action, where: str) -> None:
    if not isinstance(action, dict):
        raise _fail(where, f"holds a {type(action).__name__}", "an action object")
    if not isinstance(action.get("name"), str):
        raise _fail(f"{where}.name", f"{action.get('name')!r}", "a string")
    files = action.get("files")
    if (
        not isinstance(files, dict)
        or set(files) != {"csv", "urscript", "ros2"}
        or not all(isinstance(v, str) and v and Path(v).name == v for v in files.values())
    ):
        raise _fail(f"{where}.files", f"{files!r}", "{csv, urscript, ros2}: file names in the export folder")
    _finite_number(action.get("duration_s"), f"{where}.duration_s", "the action's duration (s)")
    events = action.get("gripper_events")
    if not isinstance(events, list):
        raise _fail(f"{where}.gripper_events", f"{events!r}", "a list")
    for j, event in enumerate(events):
        at = f"{where}.gripper_events[{j}]"
        if not isinstance(event, dict) or event.get("command") not in ("open", "close"):
            raise _fail(at, f"{event!r}", "{t, command: open or close, opening_m}")
        _finite_number(event.get("t"), f"{at}.t", "a time (s)")
        opening = _finite_number(
            event.get("opening_m", RG2.max_opening_m if event["command"] == "open" else 0.0),
            f"{at}.opening_m",
            "an opening (m)",
        )
        if not 0.0 <= opening <= RG2.max_opening_m + 1e-9:
            raise _fail(f"{at}.opening_m", f"{opening:g}", f"an opening from 0 to {RG2.max_opening_m} m")
    poses = action.get("key_poses")
    if not isinstance(poses, list):
        raise _fail(f"{where}.key_poses", f"{poses!r}", "a list")
    for j, pose in enumerate(poses):
        at = f"{where}.key_poses[{j}]"
        if not isinstance(pose, dict) or not isinstance(pose.get("name"), str):
            raise _fail(at, f"{pose!r}", "{name, t, X_BF}")
        _finite_number(pose.get("t"), f"{at}.t", "a time (s)")
        X = np.asarray(pose.get("X_BF"), dtype=object)
        if X.shape != (4, 4) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in X.reshape(-1)
        ):
            raise _fail(f"{at}.X_BF", "is not a finite 4 x 4 matrix", "the flange pose in B (4 x 4, row-major)")


def check_extent(name: str, t: np.ndarray, action: dict, rate_hz: int) -> None:
    """The CSV runs from 0 at the index's rate for the index's duration: a file cut short, or
    one of another action, fails here."""
    period = 1.0 / rate_hz
    if len(t) < 2:
        raise _fail(name, f"{len(t)} samples", "at least 2")
    if abs(t[0]) > TIME_TOLERANCE_S:
        raise _fail(f"{name}: row 2", f"starts at t = {t[0]:.6f} s", "t = 0")
    if abs((t[1] - t[0]) - period) > TIME_TOLERANCE_S:
        raise _fail(
            f"{name}: row 3", f"sample period {t[1] - t[0]:.6f} s", f"{period:.6f} s ({rate_hz} Hz, index.json)"
        )
    duration = float(action["duration_s"])
    if abs(t[-1] - duration) > period / 2:
        raise _fail(
            name,
            f"ends at t = {t[-1]:.4f} s ({len(t)} samples)",
            f"{duration:.4f} s as index.json says ({int(round(duration * rate_hz)) + 1} samples): cut short?",
        )


def _joint_values(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def check_urscript(path: Path, t: np.ndarray, q: np.ndarray, events: list[dict], period: float) -> None:
    """The URScript parsed: one function; movej to the first sample; one servoj per CSV sample,
    at the CSV's joint values and the sample period; the RG2 widths of the gripper events, in
    order, each before the sample it falls on."""
    samples, widths, start = _parsed_urscript(path)
    if start is None or len(start[1]) != 6 or not np.allclose(start[1], q[0], atol=SCRIPT_TOLERANCE_RAD, rtol=0):
        raise _fail(
            path.name,
            "its movej is missing or does not go to the CSV's first sample",
            f"movej to the first sample within {SCRIPT_TOLERANCE_RAD:g} rad",
        )
    _check_servo_samples(path, samples, t, q, period)
    _check_widths(path, widths, t, events)


def _parsed_urscript(path: Path):
    """(servoj samples: (line, joints, t), RG2 widths: (line, mm, samples before it), movej: (line, joints))."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise _fail(str(path.name), "is not UTF-8 text", "the URScript export wrote") from None
    head = re.fullmatch(r"def (\w+)\(\):", lines[0]) if lines else None
    if head is None or lines[-1] != f"{head.group(1)}()" or "end" not in (s.strip() for s in lines[-3:-1]):
        raise _fail(path.name, "is not one URScript function definition and its call", "def NAME(): ... end NAME()")
    servo = re.compile(r"\s*servoj\(\[([^\]]*)\], t=([0-9.]+), lookahead_time=[0-9.]+, gain=[0-9.]+\)")
    width = re.compile(r"\s*ge_rg2_set_width\(([-0-9.eE+]+), ([-0-9.eE+]+)\)(\s*#.*)?")
    movej = re.compile(r"\s*movej\(\[([^\]]*)\], a=[0-9.]+, v=[0-9.]+\)")
    samples, widths, start = [], [], None
    try:
        for number, line in enumerate(lines, start=1):
            if m := servo.fullmatch(line):
                samples.append((number, _joint_values(m.group(1)), float(m.group(2))))
            elif m := width.fullmatch(line):
                widths.append((number, float(m.group(1)), len(samples)))
            elif m := movej.fullmatch(line):
                start = (number, _joint_values(m.group(1)))
    except ValueError:
        raise _fail(f"{path.name}:{number}", "a joint value is not a number", "servoj/movej with 6 numbers") from None
    return samples, widths, start


def _check_servo_samples(path: Path, samples, t: np.ndarray, q: np.ndarray, period: float) -> None:
    if len(samples) != len(t):
        raise _fail(path.name, f"{len(samples)} servoj samples", f"{len(t)}, one per CSV sample")
    for k, (number, values, dt) in enumerate(samples):
        if len(values) != 6 or not np.all(np.isfinite(values)):
            raise _fail(f"{path.name}:{number}", f"joint values {values}", "6 finite numbers")
        error = float(np.max(np.abs(np.asarray(values) - q[k])))
        if error > SCRIPT_TOLERANCE_RAD:
            raise _fail(
                f"{path.name}:{number}",
                f"servoj differs from the CSV's row {k + 2} by {error:.2e} rad",
                f"at most {SCRIPT_TOLERANCE_RAD:g} rad",
            )
        if abs(dt - period) > TIME_TOLERANCE_S * 100:
            raise _fail(f"{path.name}:{number}", f"servoj t = {dt}", f"the sample period {period:.4f} s")


def _check_widths(path: Path, widths, t: np.ndarray, events: list[dict]) -> None:
    ordered = sorted(events, key=lambda e: e["t"])
    if len(widths) != len(ordered):
        raise _fail(
            path.name, f"{len(widths)} RG2 width commands", f"{len(ordered)}, one per gripper event in index.json"
        )
    for (number, width_mm, before_sample), event in zip(widths, ordered):
        wanted = 1000 * (event.get("opening_m", RG2.max_opening_m) if event["command"] == "open" else 0.0)
        if abs(width_mm - wanted) > WIDTH_TOLERANCE_MM:
            raise _fail(f"{path.name}:{number}", f"RG2 width {width_mm} mm", f"{wanted:.1f} mm ({event['command']})")
        due = int(np.searchsorted(t, event["t"] - 1e-9))
        if before_sample != min(due, len(t)):
            raise _fail(
                f"{path.name}:{number}",
                f"the RG2 command comes before sample {before_sample}",
                f"before sample {due} (t = {event['t']:.3f} s)",
            )


KEY_POSE_TOLERANCE_M = 1e-3


KEY_POSE_TOLERANCE_RAD = np.deg2rad(0.5)


def check_key_poses(name: str, t: np.ndarray, q: np.ndarray, key_poses: list[dict], plant, context) -> None:
    """The flange poses index.json lists (where the primitive put its key poses) against the
    forward kinematics of the CSV's joint samples at those times: a shifted or swapped joint
    column moves the tool away from where the grasp or push was planned."""
    for pose in key_poses:
        qk = np.array([np.interp(pose["t"], t, q[:, j]) for j in range(6)])
        X = flange_pose_in_base(qk, plant, context)
        X_index = np.asarray(pose["X_BF"], float)
        moved = float(np.linalg.norm(X[:3, 3] - X_index[:3, 3]))
        cos = (np.trace(X[:3, :3].T @ X_index[:3, :3]) - 1) / 2
        turned = float(np.arccos(np.clip(cos, -1.0, 1.0)))
        if moved > KEY_POSE_TOLERANCE_M or turned > KEY_POSE_TOLERANCE_RAD:
            raise ExportError(
                f"{name}: key pose {pose['name']!r} at t={pose['t']:.3f} s: the joint samples put "
                f"the flange {1000 * moved:.1f} mm and {np.degrees(turned):.2f} deg from index.json's "
                f"X_BF; expected within {1000 * KEY_POSE_TOLERANCE_M:.0f} mm and "
                f"{np.degrees(KEY_POSE_TOLERANCE_RAD):.1f} deg"
            )
