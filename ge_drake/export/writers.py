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
- action_KK.yaml: a ROS 2 trajectory_msgs/JointTrajectory (positions, velocities, accelerations;
  written as JSON, which any YAML reader takes).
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ge_drake.core.files import atomic_write_json, atomic_write_text
from ge_drake.core.gripper import RG2
from ge_drake.export.limits import SERVO_RATES_HZ, ExportError, Limits, ur5e_limits, validate
from ge_drake.export.retiming import retime_factor, retime_toppra, smooth_executed
from ge_drake.sim.station import ARM_JOINTS, X_WB, make_control_plant

CSV_COLUMNS = ["t"] + [f"q{i}" for i in range(6)] + [f"qd{i}" for i in range(6)]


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


@dataclass(frozen=True)
class ServoSettings:
    """URScript `servoj`'s smoothing: `lookahead_time` (s, UR's range 0.03-0.2) and `gain`
    (100-2000); 0.1 s and 300 are the common choices (and UR's examples')."""

    lookahead_time_s: float = 0.1
    gain: float = 300.0

    def check(self) -> None:
        if not 0.03 <= self.lookahead_time_s <= 0.2:
            raise ExportError(f"--lookahead-time: {self.lookahead_time_s} s; expected 0.03 to 0.2 s (servoj's range)")
        if not 100 <= self.gain <= 2000:
            raise ExportError(f"--gain: {self.gain}; expected 100 to 2000 (servoj's range)")


def urscript_text(name: str, t, q, events: list[dict], period: float, servo: ServoSettings = ServoSettings()) -> str:
    lines = [
        f"def {name}():",
        "  # RG2 hook: replace the body with your RG2 URCap's call, e.g. rg_grip(width_mm, force_n).",
        "  def ge_rg2_set_width(width_mm, force_n):",
        '    textmsg("ge_drake RG2 width (mm): ", width_mm)',
        "  end",
        f"  movej([{', '.join(f'{v:.6f}' for v in q[0])}], a=1.0, v=0.5)",
    ]
    pending = sorted(events, key=lambda e: e["t"])
    force = RG2.max_grip_force_n
    for k, (tk, qk) in enumerate(zip(t, q)):
        while pending and pending[0]["t"] <= tk + 1e-9:
            event = pending.pop(0)
            width = 1000 * (event.get("opening_m", RG2.max_opening_m) if event["command"] == "open" else 0.0)
            lines.append(f"  ge_rg2_set_width({width:.1f}, {force:.1f})  # t = {event['t']:.3f} s")
        lines.append(
            f"  servoj([{', '.join(f'{v:.6f}' for v in qk)}], t={period:.4f}, "
            f"lookahead_time={servo.lookahead_time_s:g}, gain={servo.gain:g})"
        )
    lines.append("  stopj(2.0)")
    lines.append("end")
    lines.append(f"{name}()")
    return "\n".join(lines) + "\n"


def ros2_yaml_text(t, q, qd) -> str:
    """A trajectory_msgs/JointTrajectory: one point per sample, with positions, velocities,
    accelerations (the velocities' central differences) and its time. Written as JSON, which is
    YAML too (any ROS 2 YAML reader takes it), one point per line: as block YAML a 7 s action's
    3700 points took 3 s to write and 4 s to read back; as JSON, hundredths."""
    qdd = np.gradient(qd, t, axis=0) if len(t) > 1 else np.zeros_like(qd)
    sec = np.floor(np.asarray(t) + 1e-12).astype(int)
    nanosec = np.rint((np.asarray(t) - sec) * 1e9).astype(int)
    points = ",\n".join(
        f'  {{"positions": {_json_floats(qk)}, "velocities": {_json_floats(vk)}, '
        f'"accelerations": {_json_floats(ak)}, "time_from_start": {{"sec": {sk}, "nanosec": {nk}}}}}'
        for qk, vk, ak, sk, nk in zip(q, qd, qdd, sec, nanosec)
    )
    joints = json.dumps(list(ARM_JOINTS))
    return (
        "# trajectory_msgs/JointTrajectory (JSON, which is YAML)\n"
        f'{{"header": {{"frame_id": "base"}}, "joint_names": {joints}, "points": [\n{points}\n]}}\n'
    )


def _json_floats(values) -> str:
    """Floats exactly (repr's shortest round trip, as the json module writes them) as a JSON list."""
    return json.dumps(np.asarray(values, float).tolist())


def _retimed_motion(name: str, action, rate_hz: int, limits: Limits):
    """The executed motion at the servo rate, retimed by TOPP-RA where too fast: (t, q, qd, the
    gripper events and key-pose times on the new clock, how it was retimed, the executed
    duration, the smoothing's largest deviation)."""
    t, q, qd, smoothing = smooth_executed(action.joint_trajectory[:, 0], action.joint_trajectory[:, 1:], rate_hz)
    events = [dict(e) for e in action.gripper_events]
    key_times = [kp["t"] for kp in action.key_poses]
    duration_executed, retimed = float(t[-1]), "none"
    if retime_factor(q, qd, 1.0 / rate_hz, limits) > 1.0:
        toppra = retime_toppra(action.joint_trajectory[:, 0], action.joint_trajectory[:, 1:], rate_hz, limits)
        if toppra is None:
            raise ExportError(f"{name}: TOPP-RA found no timing within the UR5e's limits")
        t, q, qd, time_of = toppra
        events = [{**e, "t": time_of(e["t"])} for e in events]
        key_times = [time_of(kt) for kt in key_times]
        retimed = "toppra"
    return t, q, qd, events, key_times, retimed, duration_executed, smoothing


def _exported_action(
    name: str, action, rate_hz: int, limits: Limits, plant, context, servo: ServoSettings = ServoSettings()
) -> tuple[dict, dict]:
    """One action's files (name -> text) and its index.json entry, validated first."""
    t, q, qd, events, key_times, retimed, duration_executed, smoothing = _retimed_motion(name, action, rate_hz, limits)
    validate(f"{name}.csv", t, q, qd, limits)
    if action.key_pose_collisions:
        raise ExportError(f"{name}: the arm overlaps {sorted(set(action.key_pose_collisions))} at a key pose")
    key_poses = []
    for pose, kt in zip(action.key_poses, key_times):
        qk = np.array([np.interp(kt, t, q[:, j]) for j in range(6)])
        key_poses.append(
            {"name": pose["name"], "t": float(kt), "X_BF": flange_pose_in_base(qk, plant, context).tolist()}
        )
    files = {
        f"{name}.csv": csv_text(t, q, qd),
        f"{name}.script": urscript_text(f"ge_drake_{name}", t, q, events, 1.0 / rate_hz, servo),
        f"{name}.yaml": ros2_yaml_text(t, q, qd),
    }
    entry = {
        "name": name,
        "primitive": action.primitive,
        "retimed": retimed,
        "duration_executed_s": duration_executed,
        "duration_s": float(t[-1]),
        "max_smoothing_deviation_rad": smoothing,
        "files": {"csv": f"{name}.csv", "urscript": f"{name}.script", "ros2": f"{name}.yaml"},
        "gripper_events": [
            {"t": float(e["t"]), "command": e["command"], "opening_m": float(e.get("opening_m", 0.0))} for e in events
        ],
        "key_poses": key_poses,
    }
    return files, entry


def export_episode(station, record, out_dir: Path, *, rate_hz: int = 500) -> Path:
    """Validates every executed action of an episode and writes its files; writes nothing at
    all if any action is invalid."""
    return write_actions(record.executed, out_dir, rate_hz=rate_hz)


def write_actions(actions, out_dir: Path, *, rate_hz: int = 500, servo: ServoSettings = ServoSettings()) -> Path:
    """Validates the actions (executed ones, or `planned.PlannedAction`s) and writes their files
    and index.json; nothing at all if any is invalid."""
    if rate_hz not in SERVO_RATES_HZ:
        raise ExportError(f"--export-rate: {rate_hz} Hz; expected one of {SERVO_RATES_HZ}")
    limits = ur5e_limits()
    plant, _ = make_control_plant()
    context = plant.CreateDefaultContext()
    files: dict[Path, str] = {}
    index = {
        "format": "ge_drake.export/1",
        "rate_hz": rate_hz,
        "joint_names": list(ARM_JOINTS),
        "X_WB": X_WB.GetAsMatrix4().tolist(),
        "p_FT_m": [float(v) for v in RG2.p_GT],
        "acceleration_cap_rad_s2": limits.acceleration,
        "actions": [],
    }
    for k, action in enumerate(actions):
        name = f"action_{k:02d}"
        texts, entry = _exported_action(name, action, rate_hz, limits, plant, context, servo)
        files.update({out_dir / file: text for file, text in texts.items()})
        index["actions"].append(entry)
    for path, text in files.items():
        atomic_write_text(path, text)
    atomic_write_json(out_dir / "index.json", index)
    return out_dir / "index.json"
