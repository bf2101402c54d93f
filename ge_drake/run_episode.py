"""python -m ge_drake.run_episode: build a scene, settle it, run an episode, record it.

Exit codes: 0 done, 2 bad input (a one-line error naming the file and line, or the name).
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
from pathlib import Path

from ge_drake.core.blocks import TARGET_COLORS, shape_label
from ge_drake.core.config import load_config, with_camera
from ge_drake.core.scene import SceneError, SceneSpec, random_scene
from ge_drake.core.scene_files import case_names, load_case, load_preset, mesh_folder
from ge_drake.core.validation import (
    MAX_MOTIONS_RANGE,
    SEED_RANGE,
    InputError,
    OneLineParser,
    integer_in_range,
    one_line,
    output_file,
    output_folder,
)
from ge_drake.export.limits import ExportError
from ge_drake.export.writers import export_episode
from ge_drake.planning.evaluators.weights import EvaluatorError
from ge_drake.planning.policy import POLICIES, default_weights, make_policy
from ge_drake.sim.camera_noise import CAMERA_MODELS
from ge_drake.sim.episode import run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.recording import EpisodeStory, start_meshcat
from ge_drake.sim.station import StationCache
from ge_drake.study.plots import decision_plotter


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="python -m ge_drake.run_episode",
        description="Run one GE-Grasp episode in the Drake station (UR5e + RG2 over toy-block "
        "clutter) and optionally record it.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    scene = parser.add_argument_group("scene")
    scene.add_argument(
        "--scene",
        nargs="+",
        default=["random"],
        metavar="KIND [ARG]",
        help="'random'; 'preset FILE' (grasping-invisible or visual-pushing-grasping "
        "format, recognised from its lines); 'case NAME' (built-in: "
        f"{', '.join(case_names())}) or 'case FILE.yaml'",
    )
    scene.add_argument("--objects", type=int, default=10, help="objects in a random scene")
    scene.add_argument("--seed", type=int, default=0, help="random-scene seed")
    scene.add_argument(
        "--mesh-dir",
        type=Path,
        default=None,
        help="random scenes: draw half the objects from this folder of OBJ meshes (scales in its "
        "meshes.yaml: file name -> scale to metres)",
    )
    scene.add_argument(
        "--mesh-size-mm",
        type=float,
        default=None,
        help="with --mesh-dir: scale each mesh so that its largest extent is this many mm (meshes.yaml ignored)",
    )
    scene.add_argument(
        "--target",
        choices=sorted(TARGET_COLORS),
        default=None,
        help="target color (default: drawn from the seed for random scenes, the file's one colored object for presets)",
    )
    scene.add_argument(
        "--target-index",
        type=int,
        default=None,
        help="target by 0-based object-line index (visual-pushing-grasping presets)",
    )
    scene.add_argument(
        "--preset-shift",
        type=float,
        nargs=2,
        default=(0.0, 0.0),
        metavar=("DX", "DY"),
        help="move a preset file's objects by (DX, DY) metres in the table plane "
        "(peer simulators load the same files at different offsets)",
    )
    run = parser.add_argument_group("run")
    run.add_argument("--max-motions", type=int, default=5, help="action budget; 0 only settles and observes")
    run.add_argument(
        "--policy",
        choices=POLICIES,
        default="ge",
        help="ge (GE-Grasp: generators, model check, evaluators, conditional greedy), one of its "
        "ablations, baseline (centroid grasp) or sct (model-checked nearest SCT grasp)",
    )
    run.add_argument(
        "--weights",
        type=Path,
        default=None,
        help="evaluator weights: a folder holding grasp/ and push/ (model.safetensors, card.json); "
        "default: the shipped ones trained on the camera's frames (fast, or fast-d415 with --camera d415)",
    )
    run.add_argument(
        "--rule",
        choices=("paper", "reference"),
        default="paper",
        help="GE-Grasp's rule below a best grasp of 1.0: the best candidate (paper) or a push (reference)",
    )
    run.add_argument("--policy-seed", type=int, default=0, help="seed of the policy's candidate sampling")
    run.add_argument(
        "--plots",
        action="store_true",
        help="with --out: step_KK.png of each decision (the scored candidates colored by value)",
    )
    run.add_argument("--out", type=Path, default=None, help="write step_KK.npz and episode.json here")
    run.add_argument(
        "--save-frames",
        action="store_true",
        help="with --out: frame_KK/ of each step, as a real camera writes it (color.png, 16-bit depth.png in mm, "
        "camera_info.yaml, camera_pose.yaml)",
    )
    run.add_argument("--config", type=Path, default=None, help="YAML overriding the default configuration")
    run.add_argument(
        "--camera",
        choices=CAMERA_MODELS,
        default=None,
        help="the camera: ideal (exact render, the default) or d415 (a RealSense D415's noise and holes)",
    )
    run.add_argument(
        "--export",
        type=Path,
        default=None,
        help="write the executed actions as UR5e files (CSV, URScript, ROS 2 YAML) here",
    )
    run.add_argument("--export-rate", type=int, default=500, choices=[500, 125], help="export sample rate (Hz)")
    run.add_argument(
        "--meshcat",
        action="store_true",
        help="show the station in Meshcat, served on this machine's loopback interface only "
        "(http://localhost:7000 or the next free port)",
    )
    run.add_argument(
        "--meshcat-remote",
        action="store_true",
        help="with --meshcat: serve Meshcat on every network interface instead, so another machine's "
        "browser can connect; anyone who can reach this machine can then watch, with no authentication",
    )
    run.add_argument("--html", type=Path, default=None, help="save a Meshcat recording a browser can open offline")
    run.add_argument(
        "--check-inputs",
        action="store_true",
        help="check the scene, configuration, weights and output paths, print the scene, and exit",
    )
    return parser


def check_args(args: argparse.Namespace) -> None:
    """The arguments a parser cannot check by type: ranges and output paths, before anything runs."""
    integer_in_range(args.max_motions, MAX_MOTIONS_RANGE, "--max-motions")
    integer_in_range(args.seed, SEED_RANGE, "--seed")
    integer_in_range(args.policy_seed, SEED_RANGE, "--policy-seed")
    if args.plots and args.out is None:
        raise InputError("--plots", "needs --out", "--out FOLDER for the pictures")
    if args.save_frames and args.out is None:
        raise InputError("--save-frames", "needs --out", "--out FOLDER for the frames")
    if args.meshcat_remote and not args.meshcat:
        raise InputError("--meshcat-remote", "needs --meshcat", "--meshcat --meshcat-remote")
    output_folder(args.out, "--out")
    output_folder(args.export, "--export")
    output_file(args.html, "--html")


def scene_from_args(args: argparse.Namespace, config) -> SceneSpec:
    kind, rest = args.scene[0], args.scene[1:]
    if kind != "preset" and any(args.preset_shift):
        raise SceneError("--preset-shift", "applies to 'preset FILE' scenes only")
    if kind == "random":
        if rest:
            raise SceneError("--scene", "'random' takes no argument; use --objects and --seed")
        if args.mesh_size_mm is not None and args.mesh_dir is None:
            raise SceneError("--mesh-size-mm", "scales the meshes of --mesh-dir, which was not given")
        meshes = mesh_folder(args.mesh_dir, size_mm=args.mesh_size_mm) if args.mesh_dir is not None else ()
        return random_scene(
            args.objects, args.seed, target=args.target, workspace=config.workspace, scene=config.scene, meshes=meshes
        )
    if kind == "preset":
        if len(rest) != 1:
            raise SceneError("--scene", "expected 'preset FILE'")
        if not all(math.isfinite(v) for v in args.preset_shift):
            raise SceneError("--preset-shift", f"expected two finite numbers (m), got {list(args.preset_shift)}")
        return load_preset(
            rest[0],
            target=args.target,
            target_index=args.target_index,
            workspace=config.workspace,
            shift_xy=tuple(args.preset_shift),
        )
    if kind == "case":
        if len(rest) != 1:
            raise SceneError("--scene", f"expected 'case NAME' with NAME one of {case_names()}")
        return load_case(rest[0], workspace=config.workspace)
    raise SceneError("--scene", f"unknown scene kind {kind!r}; expected random, preset or case")


def summary_line(spec: SceneSpec, record) -> str:
    result = record.result
    settle = record.settle
    actions = ", ".join(f"{a['primitive']}:{a['outcome']}" for a in record.actions) or "none"
    return (
        f"{spec.name}: target {spec.target.label} {shape_label(spec.target.shape)}; "
        f"{'SUCCESS' if result['success'] else 'no success'} after {result['motions']} motion(s) "
        f"[{actions}]; settled={settle['settled']} in {settle['sim_time_s']:.2f} s sim; "
        f"wall {result['wall_time_s']:.1f} s" + (f"; {result['stop_reason']}" if result.get("stop_reason") else "")
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_args(args)
        config = with_camera(load_config(args.config), args.camera)
        args.weights = args.weights or default_weights(config.camera.model)
        spec = scene_from_args(args, config)
    except (SceneError, ValueError) as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2
    policy = executor = None
    if args.max_motions > 0:
        try:
            policy = make_policy(args.policy, args.weights, args.rule, args.policy_seed)
        except EvaluatorError as error:
            print(f"error: --weights: {one_line(error)}", file=sys.stderr)
            return 2
        executor = execute
    if args.check_inputs:
        print(
            f"inputs ok: {spec.name}: {len(spec.objects)} objects, target {spec.target.label} "
            f"{shape_label(spec.target.shape)}"
        )
        return 0
    meshcat = None
    if args.meshcat or args.html:
        meshcat = start_meshcat(remote=args.meshcat_remote)
        print(f"meshcat: {meshcat.web_url()}")
    cache = StationCache(config, meshcat=meshcat)
    story = None if meshcat is None else functools.partial(EpisodeStory, budget=args.max_motions)
    record = run_episode(
        cache,
        spec,
        max_motions=args.max_motions,
        out_dir=args.out,
        policy=policy,
        executor=executor,
        story=story,
        on_decision=decision_plotter(args.out, spec.name) if args.plots else None,
        save_frames=args.save_frames,
    )
    if record.result.get("stop") == "simulator_fault":
        print(f"error: the simulator failed on {spec.name}: {record.result['stop_reason']}", file=sys.stderr)
        return 1
    if meshcat is not None:
        cache.station.visualizer.PublishRecording()  # recorded by the story
        if args.html:
            args.html.parent.mkdir(parents=True, exist_ok=True)
            args.html.write_text(meshcat.StaticHtml())
            print(f"recording: {args.html}")
    print(summary_line(spec, record))
    if args.export is not None:
        try:
            index = export_episode(cache.station, record, args.export, rate_hz=args.export_rate)
        except ExportError as error:
            print(f"error: export: {error}", file=sys.stderr)
            return 2
        print(f"exported {len(record.executed)} action(s): {index}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
