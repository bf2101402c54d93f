"""Trajectory export for a real UR5e + RG2: what the simulated arm executed, validated before any
file is written.

    python -m ge_drake.export check DIR     validate an exported action set
    python -m ge_drake.export replay DIR    drive the station's arm along it, report deviation

Conventions
- Joint angles (rad) and directions are the UR controller's: the URDF's link frames are UR's DH
  frames (models/ur5e/ur5e.urdf), order shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2,
  wrist_3.
- B is UR's base frame (the DH base). The table's world frame W coincides with it here:
  X_WB = identity (station.X_WB), so the table top is the plane z_B = 0 and the workspace is
  x_B in [-0.724, -0.276], y_B in [-0.224, 0.224]. Mount the robot so that this holds, or
  transform your scene by X_WB.
- F is the flange (tool0). The grasp point T is `RG2.p_GT` = (0, 0, 0.197) m from F along z_F:
  set the controller's TCP to that offset if you command Cartesian poses.

Per action KK of an episode, in DIR:
- action_KK.csv: header `t,q0..q5,qd0..qd5`; t in s from the action's start, uniform at 500 Hz
  (or 125 Hz), joint angles (rad) and velocities (rad/s).
- action_KK.script: URScript: movej to the first sample, then every sample with servoj
  (t = the sample period); the RG2 opens and closes at its event times through the function
  `ge_rg2_set_width(width_mm, force_n)`, a hook to replace with your RG2 URCap's call.
- action_KK.yaml: a ROS 2 trajectory_msgs/JointTrajectory.
- index.json: the actions in order, each with its files, gripper events (t, open/close) and
  key poses (name, t, X_BF: the flange pose in B, 4 x 4 row-major, metres).

Validation (also `export check`): joint positions inside the UR5e's limits, |velocity| <= pi
rad/s, |acceleration| <= ACCELERATION_CAP_RAD_S2, no jumps (no step larger than the velocity
limit allows), uniform time stamps, the joint samples' flange pose at each key pose within
1 mm / 0.5 deg of index.json's (`export check` only), and the arm (links and gripper housing,
not the finger pads, which touch what they grasp) clear of the table and the blocks at every key
pose. A motion too fast for the limits is retimed by TOPP-RA (`retime_toppra`) before it is
written: only the parts too fast slow down, the rest keeps its executed speed; the gripper
events and key poses move with it (index.json: `retimed`, `duration_executed_s`, `duration_s`).
"""

from __future__ import annotations

import csv
import io
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
from pydrake.trajectories import PiecewisePolynomial

from .inputs import OneLineParser
from .gripper import RG2
from .io import atomic_write_json, atomic_write_text
from .blocks import LABEL_COLORS
from .config import Config
from .scene import ObjectSpec, SceneSpec
from .station import ARM_JOINTS, X_WB, StationCache, hold_arm, load_scene, make_control_plant

ACCELERATION_CAP_RAD_S2 = 40.0  # the UR5e's joints reach ~40 rad/s^2; servoj follows what it gets
VELOCITY_LIMIT_RAD_S = np.pi
SERVO_RATES_HZ = (500, 125)
CSV_COLUMNS = ["t"] + [f"q{i}" for i in range(6)] + [f"qd{i}" for i in range(6)]


class ExportError(ValueError):
    """An invalid trajectory: the message names the file, the row and the limit."""


@dataclass(frozen=True)
class Limits:
    lower: np.ndarray
    upper: np.ndarray
    velocity: float = VELOCITY_LIMIT_RAD_S
    acceleration: float = ACCELERATION_CAP_RAD_S2


def ur5e_limits() -> Limits:
    plant, _ = make_control_plant()
    return Limits(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())


# ------------------------------------------------------------------ resampling and retiming
SMOOTHING_KNOT_S = 0.02


def _smoothing_knots(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, q) with repeated times dropped, the 20 ms knots, and q at the knots."""
    t = np.asarray(t, float)
    keep = np.r_[True, np.diff(t) > 1e-9]
    t, q = t[keep], q[keep]
    knots = np.unique(np.r_[np.arange(t[0], t[-1], SMOOTHING_KNOT_S), t[-1]])
    q_knots = np.array([[np.interp(k, t, q[:, j]) for j in range(q.shape[1])] for k in knots])
    return t, q, np.column_stack([knots, q_knots])


def smooth_executed(t: np.ndarray, q: np.ndarray, rate_hz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The executed positions through a C2 cubic spline with knots every 20 ms (at rest at both
    ends), sampled at rate_hz. The simulated arm's velocity carries the 10 ms steps of its
    diff-IK command and contact jolts, which a real servo loop should not be fed; the spline
    keeps the path (its largest joint deviation from the executed samples is returned)."""
    t, q, knot_rows = _smoothing_knots(t, q)
    knots, q_knots = knot_rows[:, 0], knot_rows[:, 1:]
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        knots, q_knots.T, np.zeros(q.shape[1]), np.zeros(q.shape[1]))
    n = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-6)) + 1
    times = t[0] + np.arange(n) / rate_hz
    positions = np.array([spline.value(s)[:, 0] for s in times])
    velocities = np.array([spline.EvalDerivative(s, 1)[:, 0] for s in times])
    executed = np.array([[np.interp(s, t, q[:, j]) for j in range(q.shape[1])] for s in times])
    return times - t[0], positions, velocities, float(np.abs(positions - executed).max())


# Toppra gets limits this far inside the validated ones, trying the next when the samples break
# them: it enforces them at its grid points, and its path acceleration jumps between them, which
# the exported samples' finite differences see.
TOPPRA_LIMIT_MARGINS = (0.9, 0.8, 0.7, 0.6, 0.5)
_CLOCK_PLANT = None


def _clock_plant():
    """Toppra sizes its problem by a plant: seven free prismatic joints, one per path row (the
    six arm joints and the path's own clock). Its joint limits use only the path."""
    global _CLOCK_PLANT
    if _CLOCK_PLANT is None:
        plant = MultibodyPlant(0.0)
        parent = plant.world_frame()
        for i in range(7):
            body = plant.AddRigidBody(f"link{i}", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
            plant.AddJoint(PrismaticJoint(f"joint{i}", parent, body.body_frame(), [1.0, 0.0, 0.0]))
            parent = body.body_frame()
        plant.Finalize()
        _CLOCK_PLANT = plant
    return _CLOCK_PLANT


def retime_toppra(t: np.ndarray, q: np.ndarray, rate_hz: int, limits: Limits):
    """The executed path (the same 20 ms spline `smooth_executed` samples), re-timed by Drake's
    TOPP-RA within the joint velocity and acceleration limits and never faster than it was
    executed: a seventh path row is the path's own clock tau, whose speed is capped at 1, so
    free-space and contact segments keep their executed speed and only the parts too fast for
    the UR5e slow down. Returns the samples (t, q, qd) at rate_hz and tau -> t (a function),
    or None if TOPP-RA finds no parameterization whose samples keep the limits."""
    t, q, knot_rows = _smoothing_knots(t, q)
    knots = knot_rows[:, 0]
    rows = np.column_stack([knot_rows[:, 1:], knots]).T  # (7, K): the joints, then tau
    start = np.r_[np.zeros(q.shape[1]), 1.0]
    path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(knots, rows, start, start)
    grid = Toppra.CalcGridPoints(path, CalcGridPointsOptions())
    for margin in TOPPRA_LIMIT_MARGINS:
        toppra = Toppra(path, _clock_plant(), grid)
        v = np.r_[np.full(q.shape[1], margin * limits.velocity), 1.0]
        a = np.r_[np.full(q.shape[1], margin * limits.acceleration), 1e3]
        toppra.AddJointVelocityLimit(-v, v)
        toppra.AddJointAccelerationLimit(-a, a)
        s_of_t = toppra.SolvePathParameterization()
        if s_of_t is None:
            return None
        samples = _sample_retimed(path, s_of_t, rate_hz, q.shape[1], t[0])
        try:
            validate("retimed", *samples[:3], limits)
        except ExportError:
            continue
        return samples
    return None


def _sample_retimed(path, s_of_t, rate_hz: int, n_joints: int, tau0: float):
    n = int(np.floor((s_of_t.end_time() - s_of_t.start_time()) * rate_hz + 1e-6)) + 1
    times = s_of_t.start_time() + np.arange(n) / rate_hz
    tau = np.array([s_of_t.value(x)[0, 0] for x in times])
    tau_dot = np.array([s_of_t.EvalDerivative(x, 1)[0, 0] for x in times])
    positions = np.array([path.value(x)[:n_joints, 0] for x in tau])
    velocities = np.array([path.EvalDerivative(x, 1)[:n_joints, 0] for x in tau]) * tau_dot[:, None]
    times = times - times[0]

    def time_of(tau_value: float) -> float:
        """The retimed time of the executed time tau_value (s from the action's start)."""
        return float(np.interp(tau_value + tau0, tau, times))

    return times, positions, velocities, time_of


def resample(t: np.ndarray, q: np.ndarray, qd: np.ndarray, rate_hz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic Hermite through the executed samples (positions and velocities), at rate_hz."""
    t = np.asarray(t, float)
    keep = np.r_[True, np.diff(t) > 1e-9]
    t, q, qd = t[keep], q[keep], qd[keep]
    trajectory = PiecewisePolynomial.CubicHermite(t, q.T, qd.T)
    n = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-6)) + 1
    times = t[0] + np.arange(n) / rate_hz
    positions = np.array([trajectory.value(s)[:, 0] for s in times])
    velocities = np.array([trajectory.EvalDerivative(s, 1)[:, 0] for s in times])
    return times - t[0], positions, velocities


def retime_factor(q: np.ndarray, qd: np.ndarray, dt: float, limits: Limits) -> float:
    """The smallest uniform slow-down (>= 1) that keeps velocity and acceleration in limits."""
    v = float(np.abs(qd).max(initial=0.0))
    a = float(np.abs(np.diff(qd, axis=0)).max(initial=0.0) / dt)
    return max(1.0, v / limits.velocity * 1.001, np.sqrt(a / limits.acceleration) * 1.001)


# ------------------------------------------------------------------ validation
def validate(name: str, t: np.ndarray, q: np.ndarray, qd: np.ndarray, limits: Limits) -> None:
    """Raises ExportError naming `name`, the row (the CSV file's line: the header is row 1, the
    first sample row 2) and the limit."""
    if len(t) < 2:
        raise ExportError(f"{name}: fewer than 2 samples")
    dt = np.diff(t)
    period = float(np.median(dt))
    bad = np.flatnonzero(np.abs(dt - period) > 1e-6)
    if len(bad):
        raise ExportError(f"{name}: row {bad[0] + 3}: time stamps not uniform "
                          f"(step {dt[bad[0]]:.6f} s, expected {period:.6f} s)")
    for row, joint in zip(*np.nonzero((q < limits.lower) | (q > limits.upper))):
        raise ExportError(f"{name}: row {row + 2}: {ARM_JOINTS[joint]} = {q[row, joint]:.4f} rad outside "
                          f"the joint limits [{limits.lower[joint]:.4f}, {limits.upper[joint]:.4f}]")
    for row, joint in zip(*np.nonzero(np.abs(qd) > limits.velocity + 1e-9)):
        raise ExportError(f"{name}: row {row + 2}: {ARM_JOINTS[joint]} velocity {qd[row, joint]:.4f} rad/s "
                          f"exceeds the limit {limits.velocity:.4f} rad/s")
    step = np.abs(np.diff(q, axis=0))
    for row, joint in zip(*np.nonzero(step > limits.velocity * period * 1.5 + 1e-9)):
        raise ExportError(f"{name}: row {row + 3}: {ARM_JOINTS[joint]} jumps {step[row, joint]:.4f} rad in one "
                          f"sample (at most {limits.velocity * period:.4f} rad at {limits.velocity:.4f} rad/s)")
    accel = np.abs(np.diff(qd, axis=0)) / period
    for row, joint in zip(*np.nonzero(accel > limits.acceleration + 1e-9)):
        raise ExportError(f"{name}: row {row + 3}: {ARM_JOINTS[joint]} acceleration {accel[row, joint]:.2f} "
                          f"rad/s^2 exceeds the cap {limits.acceleration:.2f} rad/s^2")


# ------------------------------------------------------------------ writing
def flange_pose_in_base(q: np.ndarray, plant=None, context=None) -> np.ndarray:
    if plant is None:
        plant, _ = make_control_plant()
        context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    X_WF = plant.GetFrameByName("flange").CalcPoseInWorld(context)
    return (X_WB.inverse() @ X_WF).GetAsMatrix4()


def csv_text(t, q, qd) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for row in np.column_stack([t, q, qd]):
        writer.writerow([f"{v:.6f}" if i == 0 else f"{v:.9f}" for i, v in enumerate(row)])
    return buffer.getvalue()


def urscript_text(name: str, t, q, events: list[dict], period: float) -> str:
    lines = [f"def {name}():",
             "  # RG2 hook: replace the body with your RG2 URCap's call, e.g. rg_grip(width_mm, force_n).",
             "  def ge_rg2_set_width(width_mm, force_n):",
             '    textmsg("ge_drake RG2 width (mm): ", width_mm)',
             "  end",
             f"  movej([{', '.join(f'{v:.6f}' for v in q[0])}], a=1.0, v=0.5)"]
    pending = sorted(events, key=lambda e: e["t"])
    force = RG2.max_grip_force_n
    for k, (tk, qk) in enumerate(zip(t, q)):
        while pending and pending[0]["t"] <= tk + 1e-9:
            event = pending.pop(0)
            width = 1000 * (event.get("opening_m", RG2.max_opening_m) if event["command"] == "open" else 0.0)
            lines.append(f"  ge_rg2_set_width({width:.1f}, {force:.1f})  # t = {event['t']:.3f} s")
        lines.append(f"  servoj([{', '.join(f'{v:.6f}' for v in qk)}], t={period:.4f}, "
                     "lookahead_time=0.1, gain=300)")
    lines.append("  stopj(2.0)")
    lines.append("end")
    lines.append(f"{name}()")
    return "\n".join(lines) + "\n"


def ros2_yaml_text(t, q, qd) -> str:
    points = []
    for tk, qk, vk in zip(t, q, qd):
        sec = int(np.floor(tk + 1e-12))
        points.append({"positions": [float(v) for v in qk], "velocities": [float(v) for v in vk],
                       "time_from_start": {"sec": sec, "nanosec": int(round((tk - sec) * 1e9))}})
    message = {"header": {"frame_id": "base"}, "joint_names": list(ARM_JOINTS), "points": points}
    return "# trajectory_msgs/JointTrajectory\n" + yaml.safe_dump(message, sort_keys=False)


def export_episode(station, record, out_dir: Path, *, rate_hz: int = 500) -> Path:
    """Validates every executed action of an episode and writes its files; writes nothing at
    all if any action is invalid."""
    if rate_hz not in SERVO_RATES_HZ:
        raise ExportError(f"--export-rate: {rate_hz} Hz; expected one of {SERVO_RATES_HZ}")
    limits = ur5e_limits()
    plant, _ = make_control_plant()
    context = plant.CreateDefaultContext()
    files: dict[Path, str] = {}
    index = {"format": "ge_drake.export/1", "rate_hz": rate_hz, "joint_names": list(ARM_JOINTS),
             "X_WB": X_WB.GetAsMatrix4().tolist(), "p_FT_m": [float(v) for v in RG2.p_GT],
             "acceleration_cap_rad_s2": limits.acceleration, "actions": []}
    period = 1.0 / rate_hz
    for k, action in enumerate(record.executed):
        name = f"action_{k:02d}"
        t, q, qd, smoothing = smooth_executed(action.joint_trajectory[:, 0],
                                              action.joint_trajectory[:, 1:], rate_hz)
        events = [dict(e) for e in action.gripper_events]
        key_times = [kp["t"] for kp in action.key_poses]
        duration_executed = float(t[-1])
        retimed = "none"
        if retime_factor(q, qd, period, limits) > 1.0:
            toppra = retime_toppra(action.joint_trajectory[:, 0], action.joint_trajectory[:, 1:], rate_hz, limits)
            if toppra is None:
                raise ExportError(f"{name}: TOPP-RA found no timing within the UR5e's limits")
            t, q, qd, time_of = toppra
            events = [{**e, "t": time_of(e["t"])} for e in events]
            key_times = [time_of(kt) for kt in key_times]
            retimed = "toppra"
        validate(f"{name}.csv", t, q, qd, limits)
        collisions = action.key_pose_collisions
        if collisions:
            raise ExportError(f"{name}: the arm overlaps {sorted(set(collisions))} at a key pose")
        key_poses = []
        for pose, kt in zip(action.key_poses, key_times):
            qk = np.array([np.interp(kt, t, q[:, j]) for j in range(6)])
            key_poses.append({"name": pose["name"], "t": float(kt),
                              "X_BF": flange_pose_in_base(qk, plant, context).tolist()})
        files[out_dir / f"{name}.csv"] = csv_text(t, q, qd)
        files[out_dir / f"{name}.script"] = urscript_text(f"ge_drake_{name}", t, q, events, period)
        files[out_dir / f"{name}.yaml"] = ros2_yaml_text(t, q, qd)
        index["actions"].append({"name": name, "primitive": action.primitive, "retimed": retimed,
                                 "duration_executed_s": duration_executed, "duration_s": float(t[-1]),
                                 "max_smoothing_deviation_rad": smoothing,
                                 "files": {"csv": f"{name}.csv", "urscript": f"{name}.script",
                                           "ros2": f"{name}.yaml"},
                                 "gripper_events": [{"t": float(e["t"]), "command": e["command"],
                                                     "opening_m": float(e.get("opening_m", 0.0))} for e in events],
                                 "key_poses": key_poses})
    for path, text in files.items():
        atomic_write_text(path, text)
    atomic_write_json(out_dir / "index.json", index)
    return out_dir / "index.json"


# ------------------------------------------------------------------ reading back
def read_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        with open(path, encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise ExportError(f"{path.name}: is not UTF-8 text; expected the CSV export wrote") from None
    if not rows or rows[0] != CSV_COLUMNS:
        missing = [c for c in CSV_COLUMNS if c not in (rows[0] if rows else [])]
        raise ExportError(f"{path.name}: row 1: header {rows[0] if rows else []} lacks columns {missing}; "
                          f"expected {','.join(CSV_COLUMNS)}")
    values = []
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != len(CSV_COLUMNS):
            raise ExportError(f"{path.name}: row {number}: {len(row)} columns, expected {len(CSV_COLUMNS)}")
        try:
            values.append([float(v) for v in row])
        except ValueError:
            raise ExportError(f"{path.name}: row {number}: not a number in {row}") from None
        if not all(np.isfinite(values[-1])):
            column = CSV_COLUMNS[int(np.flatnonzero(~np.isfinite(values[-1]))[0])]
            raise ExportError(f"{path.name}: row {number}: {column} is {values[-1][CSV_COLUMNS.index(column)]}; "
                              "expected finite values")
    if not values:
        raise ExportError(f"{path.name}: no samples after the header; expected at least 2")
    data = np.array(values)
    return data[:, 0], data[:, 1:7], data[:, 7:13]


# How closely the three files of an action must agree: the URScript prints joint values with 6
# decimals (rounding 5e-7 rad), the CSV with 9, the YAML in full; widths with 0.1 mm.
SCRIPT_TOLERANCE_RAD = 2e-6
YAML_TOLERANCE_RAD = 2e-9
TIME_TOLERANCE_S = 1e-6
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


def _fail(where: str, problem: str, expected: str) -> ExportError:
    return ExportError(f"{where}: {problem}; expected {expected}")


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
    cap = _finite_number(index.get("acceleration_cap_rad_s2"), f"{path}: acceleration_cap_rad_s2",
                         "the acceleration cap (rad/s^2)")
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
    if not isinstance(files, dict) or set(files) != {"csv", "urscript", "ros2"} or \
            not all(isinstance(v, str) and v and Path(v).name == v for v in files.values()):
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
        opening = _finite_number(event.get("opening_m", RG2.max_opening_m if event["command"] == "open" else 0.0),
                                 f"{at}.opening_m", "an opening (m)")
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
        if X.shape != (4, 4) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                                        for v in X.reshape(-1)):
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
        raise _fail(f"{name}: row 3", f"sample period {t[1] - t[0]:.6f} s", f"{period:.6f} s ({rate_hz} Hz, index.json)")
    duration = float(action["duration_s"])
    if abs(t[-1] - duration) > period / 2:
        raise _fail(name, f"ends at t = {t[-1]:.4f} s ({len(t)} samples)",
                    f"{duration:.4f} s as index.json says ({int(round(duration * rate_hz)) + 1} samples): cut short?")


def _joint_values(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def check_urscript(path: Path, t: np.ndarray, q: np.ndarray, events: list[dict], period: float) -> None:
    """The URScript parsed: one function; movej to the first sample; one servoj per CSV sample,
    at the CSV's joint values and the sample period; the RG2 widths of the gripper events, in
    order, each before the sample it falls on."""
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
    if start is None or len(start[1]) != 6 or not np.allclose(start[1], q[0], atol=SCRIPT_TOLERANCE_RAD, rtol=0):
        raise _fail(path.name, "its movej is missing or does not go to the CSV's first sample",
                    f"movej to the first sample within {SCRIPT_TOLERANCE_RAD:g} rad")
    if len(samples) != len(t):
        raise _fail(path.name, f"{len(samples)} servoj samples", f"{len(t)}, one per CSV sample")
    for k, (number, values, dt) in enumerate(samples):
        if len(values) != 6 or not np.all(np.isfinite(values)):
            raise _fail(f"{path.name}:{number}", f"joint values {values}", "6 finite numbers")
        error = float(np.max(np.abs(np.asarray(values) - q[k])))
        if error > SCRIPT_TOLERANCE_RAD:
            raise _fail(f"{path.name}:{number}", f"servoj differs from the CSV's row {k + 2} by {error:.2e} rad",
                        f"at most {SCRIPT_TOLERANCE_RAD:g} rad")
        if abs(dt - period) > TIME_TOLERANCE_S * 100:
            raise _fail(f"{path.name}:{number}", f"servoj t = {dt}", f"the sample period {period:.4f} s")
    ordered = sorted(events, key=lambda e: e["t"])
    if len(widths) != len(ordered):
        raise _fail(path.name, f"{len(widths)} RG2 width commands", f"{len(ordered)}, one per gripper event in index.json")
    for (number, width_mm, before_sample), event in zip(widths, ordered):
        wanted = 1000 * (event.get("opening_m", RG2.max_opening_m) if event["command"] == "open" else 0.0)
        if abs(width_mm - wanted) > WIDTH_TOLERANCE_MM:
            raise _fail(f"{path.name}:{number}", f"RG2 width {width_mm} mm", f"{wanted:.1f} mm ({event['command']})")
        due = int(np.searchsorted(t, event["t"] - 1e-9))
        if before_sample != min(due, len(t)):
            raise _fail(f"{path.name}:{number}", f"the RG2 command comes before sample {before_sample}",
                        f"before sample {due} (t = {event['t']:.3f} s)")


def check_ros2_yaml(path: Path, t: np.ndarray, q: np.ndarray, qd: np.ndarray) -> None:
    """The ROS 2 JointTrajectory parsed: the joint names, one point per CSV sample with its
    positions, velocities and time."""
    try:
        message = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise _fail(path.name, "is not UTF-8 text", "the ROS 2 YAML export wrote") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        raise _fail(f"{path.name}:{mark.line + 1}" if mark else path.name, "not valid YAML",
                    "a trajectory_msgs/JointTrajectory") from None
    if not isinstance(message, dict) or message.get("joint_names") != list(ARM_JOINTS) \
            or not isinstance(message.get("points"), list):
        raise _fail(path.name, "is not a JointTrajectory of the UR5e's joints",
                    f"joint_names {list(ARM_JOINTS)} and a list of points")
    points = message["points"]
    if len(points) != len(t):
        raise _fail(path.name, f"{len(points)} points", f"{len(t)}, one per CSV sample")
    for k, point in enumerate(points):
        try:
            p = np.array(point["positions"], float)
            v = np.array(point["velocities"], float)
            stamp = point["time_from_start"]["sec"] + point["time_from_start"]["nanosec"] * 1e-9
        except (TypeError, KeyError, ValueError):
            raise _fail(f"{path.name}: points[{k}]", "is malformed", "positions, velocities, time_from_start") from None
        if p.shape != (6,) or v.shape != (6,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise _fail(f"{path.name}: points[{k}]", "positions or velocities are not 6 finite numbers", "6 each")
        error = max(float(np.max(np.abs(p - q[k]))), float(np.max(np.abs(v - qd[k]))))
        if error > YAML_TOLERANCE_RAD:
            raise _fail(f"{path.name}: points[{k}]", f"differs from the CSV's row {k + 2} by {error:.2e}",
                        f"at most {YAML_TOLERANCE_RAD:g} (rad, rad/s)")
        if abs(stamp - t[k]) > TIME_TOLERANCE_S:
            raise _fail(f"{path.name}: points[{k}]", f"time_from_start {stamp:.6f} s", f"{t[k]:.6f} s (the CSV's row {k + 2})")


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
            raise ExportError(f"{name}: key pose {pose['name']!r} at t={pose['t']:.3f} s: the joint samples put "
                              f"the flange {1000 * moved:.1f} mm and {np.degrees(turned):.2f} deg from index.json's "
                              f"X_BF; expected within {1000 * KEY_POSE_TOLERANCE_M:.0f} mm and "
                              f"{np.degrees(KEY_POSE_TOLERANCE_RAD):.1f} deg")


def replay_dir(directory: Path) -> list[dict]:
    """Drives the station's arm (empty table) along each action's joint samples and reports the
    flange deviation from the recorded key poses."""
    check_dir(directory)  # nothing the check refuses is driven
    index = read_index(Path(directory))
    spec = SceneSpec("case", "replay", (ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.70, 0.20, 0.025),
                                                   (0.0, 0.0, 0.0)),), 0)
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
        station.selector.use_joint_trajectory(station.selector.GetMyMutableContextFromRoot(station.context),
                                              trajectory)
        deviations = []
        for pose in action["key_poses"]:
            station.simulator.AdvanceTo(start + pose["t"])
            X = flange_pose_in_base(station.arm_q(), plant, context)
            deviations.append(float(np.linalg.norm(X[:3, 3] - np.array(pose["X_BF"])[:3, 3])))
        hold_arm(station, station.arm_q(), teleport=False)
        results.append({"action": action["name"], "max_flange_deviation_m": max(deviations),
                        "deviations_m": deviations})
    return results


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m ge_drake.export",
                                     description="Check or replay an exported UR5e action set.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("check", "validate every file against the UR5e's limits"),
                       ("replay", "drive the station's arm along the files; report the flange deviation")):
        p = sub.add_parser(name, help=text)
        p.add_argument("dir", type=Path)
    args = parser.parse_args(argv)
    try:
        if args.command == "check":
            for line in check_dir(args.dir):
                print(line)
        else:
            for r in replay_dir(args.dir):
                print(f"{r['action']}: max flange deviation {1000 * r['max_flange_deviation_m']:.2f} mm")
    except (ExportError, OSError) as error:
        print(f"error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
