"""python -m ge_drake.plan: the next action from a real camera's frame, as the camera-only
GE-Grasp planner (`ge`, the camera-only one) chooses it.

    python -m ge_drake.plan --frame runs/r3/frame_00 --target red --out runs/plan
    python -m ge_drake.plan --rgb color.png --depth depth.png --camera-info camera_info.yaml \\
        --camera-pose camera_pose.yaml --target red --out runs/plan

The inputs are the files a RealSense and ROS write (`perception.frame_inputs`): an 8-bit color
PNG, depth as a 16-bit PNG (`--depth-scale` metres per count, 0.001 by default) or a `.npy` in
metres, the intrinsics as a ROS `camera_info` YAML, and the camera's pose in the UR base frame
(a hand-eye calibration's `X_BC`, as a 4 x 4 matrix or xyz + quaternion). `--frame DIR` reads a
folder of them as `run_episode --save-frames` writes it (color.png, depth.png, camera_info.yaml,
camera_pose.yaml). The workspace is the configuration's (`--config`), in the base frame.

Written to --out: `decision.json` (the action: primitive, heightmap pixel, jaw angle, opening,
value, the rule that chose it; its key poses X_BT of the tool frame in the base frame, metres;
the stage times), `decision.png` (the scored candidates on the color heightmap), and `ur5e/`:
the action planned for the arm from `--q-start` (`export.planned`: a joint-space move to the
first key pose, then IK along the key poses), retimed by TOPP-RA within the UR5e's limits and
written as `run_episode --export` writes an executed action (CSV, URScript, ROS 2 YAML,
index.json), validated as `export check` validates it; the arm checked against the perceived
scene at every planned sample (`export.clearance`: the free move from --q-start with the open
gripper, the arm's links all along).

Exit codes: 0 an action chosen and its files written; 1 no action (none left that the model
check passes, or no arm posture reaches it; the reason is printed and written, and no arm
files); 2 bad input (one line naming the file and what was expected).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from ge_drake.core.blocks import TARGET_COLORS
from ge_drake.core.config import Config, load_config
from ge_drake.core.decisions import Decision, NoAction
from ge_drake.core.files import atomic_write_json, pose_record
from ge_drake.core.timing import timed
from ge_drake.core.validation import InputError, OneLineParser, one_line, output_folder
from ge_drake.export.checks import check_dir
from ge_drake.export.clearance import arm_contact
from ge_drake.export.limits import ExportError, ur5e_limits
from ge_drake.export.planned import check_q_start, plan_action
from ge_drake.export.writers import ServoSettings, write_actions
from ge_drake.perception.frame import CameraFrame
from ge_drake.perception.frame_inputs import load_user_frame
from ge_drake.perception.observation import Observation
from ge_drake.perception.perceive import observation_from_frame
from ge_drake.perception.segmentation import TargetColor, parse_target, segment_color
from ge_drake.planning.evaluators.weights import EvaluatorError
from ge_drake.planning.fcl_scene import TABLE
from ge_drake.planning.policy import D415_WEIGHTS, PlanningContext, make_policy
from ge_drake.planning.primitives import plan_decision
from ge_drake.sim.station import Q_HOME
from ge_drake.study.plots import decision_figure

FRAME_FILES = {
    "rgb": "color.png",
    "depth": "depth.png",
    "camera_info": "camera_info.yaml",
    "camera_pose": "camera_pose.yaml",
}
MIN_TARGET_CELLS = 10  # fewer segmented cells than this is noise, not an object in view


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="python -m ge_drake.plan", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frame", type=Path, default=None, help="a folder of the four files, as --save-frames writes")
    parser.add_argument("--rgb", type=Path, default=None, help="8-bit color PNG")
    parser.add_argument("--depth", type=Path, default=None, help="16-bit depth PNG (or .npy in metres)")
    parser.add_argument("--camera-info", type=Path, default=None, help="ROS camera_info YAML")
    parser.add_argument("--camera-pose", type=Path, default=None, help="X_BC YAML: the camera in the UR base frame")
    parser.add_argument(
        "--depth-scale",
        type=float,
        default=None,
        help="metres per depth count (default 0.001 for a PNG: RealSense, ROS 16UC1; 1 for a .npy)",
    )
    parser.add_argument(
        "--target",
        required=True,
        help=f"the target's color: one of {', '.join(sorted(TARGET_COLORS))}, or any RGB as '#c83232' or '200,50,50'",
    )
    parser.add_argument(
        "--weights",
        type=Path,
        default=D415_WEIGHTS,
        help="evaluators (grasp/, push/); default: those trained on the d415 camera model's frames, "
        "the nearest to a real RealSense's",
    )
    parser.add_argument("--config", type=Path, default=None, help="YAML overriding the default configuration")
    parser.add_argument("--policy-seed", type=int, default=0, help="the generators' sampling seed")
    parser.add_argument(
        "--q-start",
        type=float,
        nargs=6,
        default=None,
        metavar="Q",
        help="the arm's joint angles now (rad, UR order shoulder_pan..wrist_3); default: the station's home",
    )
    parser.add_argument("--export-rate", type=int, default=500, choices=[500, 125], help="servo rate of the files (Hz)")
    parser.add_argument(
        "--lookahead-time",
        type=float,
        default=ServoSettings.lookahead_time_s,
        help="URScript servoj lookahead_time (s)",
    )
    parser.add_argument("--gain", type=float, default=ServoSettings.gain, help="URScript servoj gain")
    parser.add_argument("--out", type=Path, required=True, help="where decision.json and decision.png go")
    return parser


def frame_paths(args: argparse.Namespace) -> dict[str, Path]:
    """The four files, from --frame or each named; every one is needed."""
    given = {name: getattr(args, name) for name in FRAME_FILES}
    if args.frame is not None:
        if any(given.values()):
            raise InputError("--frame", "given with --rgb/--depth/--camera-info/--camera-pose", "one or the other")
        return {name: args.frame / file for name, file in FRAME_FILES.items()}
    missing = [f"--{name.replace('_', '-')}" for name, path in given.items() if path is None]
    if missing:
        raise InputError(missing[0], "missing", "--frame DIR, or --rgb, --depth, --camera-info and --camera-pose")
    return given


def read_inputs(args: argparse.Namespace, config: Config) -> CameraFrame:
    paths = frame_paths(args)
    scale = args.depth_scale if args.depth_scale is not None else (1.0 if paths["depth"].suffix == ".npy" else 0.001)
    if not np.isfinite(scale) or scale <= 0:
        raise InputError("--depth-scale", f"{scale}", "a positive number of metres per depth count")
    return load_user_frame(
        paths["rgb"], paths["depth"], paths["camera_info"], paths["camera_pose"], scale, config.workspace
    )


def check_target_in_view(obs: Observation, config: Config, target: TargetColor) -> None:
    if obs.target_mask.sum() >= MIN_TARGET_CELLS:
        return
    seen = [  # the same heightmaps, each color's segmentation
        color
        for color in sorted(TARGET_COLORS)
        if segment_color(obs.color_heightmap, color, config.perception).sum() >= MIN_TARGET_CELLS
    ]
    raise InputError(
        f"--target {target}",
        f"no {target} object in the workspace's view",
        f"a color in view: {', '.join(seen)}" if seen else "a target color in view (none of them is)",
    )


def decision_record(decision: Decision, obs: Observation, config: Config, policy, frame_s: float):
    """(decision.json's record, the primitive's plan)."""
    plan = plan_decision(decision, obs.depth_heightmap_m, config.workspace)
    log = policy.last_log
    return {
        "action": {
            "primitive": decision.primitive,
            "pixel": list(decision.pixel),
            "angle_rad": decision.angle_rad,
            "opening_m": plan.initial_opening_m,
            "raise_m": decision.raise_m,
            "value": decision.score,
            "rule": log.rule if log is not None else None,
        },
        "key_poses_X_BT": [{"name": k.name, "t_s": k.t, **pose_record(k.X_WT)} for k in plan.key_poses],
        "gripper_events": [{"t_s": e.t, "command": e.command, "opening_m": e.opening_m} for e in plan.gripper_events],
        "wall_s": {"perceive": frame_s, **(log.wall_s if log is not None else {})},
    }, plan


def clear_of_the_scene(action, scene) -> None:
    """ExportError where the planned arm would touch what the camera perceived
    (`export.clearance`): the free move from --q-start, the arm's links all along."""
    free_move_end_s = float(action.key_poses[0]["t"])
    contact = arm_contact(action.joint_trajectory, free_move_end_s, scene) if scene is not None else None
    if contact is not None:
        what = "the table" if contact.owner == TABLE else f"perceived object {contact.owner}"
        phase = "moving from --q-start" if contact.t_s <= free_move_end_s else "during the action"
        raise ExportError(f"the arm's {contact.part} would touch {what} at t = {contact.t_s:.2f} s ({phase})")


def value_text(decision: Decision) -> str:
    return f", value {decision.score:.2f}" if decision.score is not None else ""


def arm_files(plan, q_start: np.ndarray, scene, args: argparse.Namespace, servo, wall_s: dict):
    """(the index of the arm's files, None) or (None, why not): the action planned from q_start,
    clear of the perceived scene, written and checked; timed into `wall_s` either way."""
    with timed(wall_s, "trajectory"):
        try:
            actions = [plan_action(plan, q_start, ur5e_limits())]
            clear_of_the_scene(actions[0], scene)
            index = write_actions(actions, args.out / "ur5e", rate_hz=args.export_rate, servo=servo)
            check_dir(index.parent)
        except ExportError as error:
            return None, one_line(error)
    return index, None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    torch.set_flush_denormal(True)
    try:
        output_folder(args.out, "--out")
        config = load_config(args.config)
        target = parse_target(args.target)
        frame = read_inputs(args, config)
        started = time.perf_counter()
        obs = observation_from_frame(frame, target, config.workspace, config.perception)
        perceive_s = time.perf_counter() - started
        check_target_in_view(obs, config, target)
        policy = make_policy("ge", args.weights, seed=args.policy_seed)
        q_start = np.asarray(args.q_start if args.q_start is not None else Q_HOME, float)
        check_q_start(q_start, ur5e_limits())
        servo = ServoSettings(args.lookahead_time, args.gain)
        servo.check()
    except EvaluatorError as error:
        print(f"error: --weights: {one_line(error)}", file=sys.stderr)
        return 2
    except ValueError as error:  # InputError, ExportError (--q-start)
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2
    decision = policy(obs, PlanningContext(config), None, None)
    args.out.mkdir(parents=True, exist_ok=True)
    if not isinstance(decision, Decision):
        reason = decision.reason if isinstance(decision, NoAction) else "no target in view"
        atomic_write_json(args.out / "decision.json", {"action": None, "reason": reason})
        print(f"no action: {reason}", file=sys.stderr)
        return 1
    record, plan = decision_record(decision, obs, config, policy, perceive_s)
    index, failure = arm_files(plan, q_start, policy.last_scene, args, servo, record["wall_s"])
    if failure is not None:
        record["trajectory"] = {"error": failure}
        atomic_write_json(args.out / "decision.json", record)
        print(f"no arm trajectory: {failure}", file=sys.stderr)
        return 1
    record["trajectory"] = {"index": str(index.relative_to(args.out)), "q_start": q_start.tolist()}
    with timed(record["wall_s"], "picture"):
        decision_figure(
            obs.color_heightmap,
            obs.target_mask,
            policy.last_scored,
            decision,
            args.out / "decision.png",
            f"{target} target: {decision.primitive}{value_text(decision)}",
        )
    atomic_write_json(args.out / "decision.json", record)
    print(
        f"{decision.primitive} at pixel {tuple(decision.pixel)}, {np.degrees(decision.angle_rad):.0f} deg"
        f"{value_text(decision)}: {args.out / 'decision.json'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
