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

import argparse
import csv
import io
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
from pydrake.trajectories import PiecewisePolynomial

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
    with open(path) as f:
        rows = list(csv.reader(f))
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
    data = np.array(values)
    return data[:, 0], data[:, 1:7], data[:, 7:13]


def check_dir(directory: Path) -> list[str]:
    index_path = directory / "index.json"
    if not index_path.is_file():
        raise ExportError(f"{index_path}: not found (is {directory} an export directory?)")
    index = json.loads(index_path.read_text())
    limits = ur5e_limits()
    limits = Limits(limits.lower, limits.upper, acceleration=index.get("acceleration_cap_rad_s2",
                                                                       ACCELERATION_CAP_RAD_S2))
    plant, _ = make_control_plant()
    context = plant.CreateDefaultContext()
    report = []
    for action in index["actions"]:
        path = directory / action["files"]["csv"]
        if not path.is_file():
            raise ExportError(f"{path}: listed in index.json but missing")
        t, q, qd = read_csv(path)
        validate(path.name, t, q, qd, limits)
        check_key_poses(path.name, t, q, action.get("key_poses", []), plant, context)
        report.append(f"{path.name}: {len(t)} samples, {t[-1]:.3f} s, ok")
    return report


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
    index = json.loads((directory / "index.json").read_text())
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
    parser = argparse.ArgumentParser(prog="python -m ge_drake.export",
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
    except (ExportError, OSError, json.JSONDecodeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
