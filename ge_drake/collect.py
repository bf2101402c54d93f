"""python -m ge_drake.collect: training data for the evaluators, as the paper collected it:
generator candidates executed in seeded random clutter and labelled 0, 1 or 2 (labels.py).

    python -m ge_drake.collect --out data/train --samples 8800 --workers 2 --seed 0
    python -m ge_drake.collect cache --data data/train        # re-render every sample's observation

Episode k (the job id) is a random scene of n objects (n drawn from --objects), seed
SEED * 1000000 + k, settled in the station; if its drawn target ended out of the camera's view,
another colored object in view becomes the target. At each step the generators propose candidates
(the SCT's 100 sampled grasps in the target's region of interest and up to 100 push starts with
their directions), the exact checker removes every one whose gripper would strike the scene
(model-checked, as everywhere), and one of the rest is drawn:

- a push or a grasp with equal odds (the paper's dataset has as many of each), the other when
  one kind has no candidate left;
- of grasps, half are drawn from those centered on the target (when there are any) and half from
  all of them. The generators' ROI is mostly other blocks, so grasps drawn uniformly would lift
  the target rarely, and label 2, the value the policy's grasp rule turns on, would be too rare
  to learn; the target-centered half keeps it common while the uniform half keeps the 0s and 1s
  of non-target grasps.

The action is executed, the scene observed again once settled, and the action labelled. A
target's episode ends when it is lifted (or lifted with another block), leaves the camera's view,
or no candidate is left. When the target was lifted, the scene goes on as the next episode, with
another colored object in view as the target (in a seeded order), until --steps actions in the
scene: the drop and settle, half of what a sample costs, then serve about twice the samples.
Each sample records its target; a job (an "episode" in the files) is one scene, and the
training/validation split is by scene.

Files in --out (the canonical dataset, small enough to commit; README "Training data"):
- manifest.json: format version, the configuration and options, seeds, code commit, counts per
  primitive, label and object count; the episodes that make up the dataset (0..E-1, the fewest
  holding --samples samples, at least half of them grasps and half pushes);
- episodes.jsonl: one line per finished episode (the runner's log), with its scene and its
  samples: the state before each action (every object in the scene: its index and its floating
  joint's 7 positions, base64 of float64, so that a re-render is exact), the action, the label
  and its evidence, and fingerprints of the observation it was chosen on.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from ge_drake.core.config import load_config
from ge_drake.core.scene import parse_object_counts
from ge_drake.core.signals import RunStopped, command_line, folder_lock
from ge_drake.core.validation import OneLineParser, integer_in_range, one_line, output_folder
from ge_drake.learning.collection import build_cache, collect
from ge_drake.learning.dataset import cache_dir
from ge_drake.learning.manifest import CollectError, CollectOptions
from ge_drake.sim.camera_noise import CAMERA_MODELS


def cache_main(argv: list[str]) -> int:
    parser = OneLineParser(
        prog="python -m ge_drake.collect cache",
        description="Re-render every sample's observation of a dataset into "
        "DATA/cache, checking each against its collection fingerprint; or, with --camera d415, "
        "through the noisy camera into DATA/cache-d415 (the target mask the camera-only planner reads).",
    )
    parser.add_argument("--data", type=Path, required=True, help="the dataset folder")
    parser.add_argument("--camera", choices=CAMERA_MODELS, default="ideal", help="the camera to render through")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    command = ["-m", "ge_drake.collect", "cache", *map(str, argv)]
    try:
        if args.workers < 1:
            raise CollectError(f"--workers: expected a positive integer, got {args.workers}")
        with folder_lock(cache_dir(args.data, args.camera), "--data", command):
            result = build_cache(args.data, workers=args.workers, progress=not args.quiet, camera=args.camera)
    except (CollectError, ValueError) as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2
    except RunStopped as stopped:
        print(stopped.line("episodes rendered", cache_dir(args.data, args.camera), command), file=sys.stderr)
        return stopped.exit_code
    except OSError as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 1
    print(
        f"{cache_dir(args.data, args.camera)}: {result['samples']} samples of "
        f"{result['rendered']}/{result['episodes']} episodes; "
        f"{len(result['mismatched'])} episode(s) rendered differently from their collection"
    )
    return 1 if result["mismatched"] or result["failed"] else 0


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="python -m ge_drake.collect", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, required=True, help="the dataset folder (continued if it exists)")
    parser.add_argument(
        "--samples",
        type=int,
        default=8800,
        help="labelled samples to collect, at least half of them grasps and half pushes",
    )
    parser.add_argument("--workers", type=int, default=2, help="worker processes, one station each")
    parser.add_argument("--seed", type=int, default=0, help="collection seed")
    parser.add_argument("--objects", default="10,15,20", help="object counts to draw each episode's from")
    parser.add_argument("--steps", type=int, default=CollectOptions.steps, help="actions per scene at most")
    parser.add_argument("--config", type=Path, default=None, help="YAML overriding the default configuration")
    parser.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run the episodes as Ray tasks: 'auto' (a running cluster), an address, or "
        "'local' (start Ray here); needs the cluster extra (pip install -e .[cluster])",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["cache"]:
        return cache_main(argv[1:])
    args = build_parser().parse_args(argv)
    command = ["-m", "ge_drake.collect", *map(str, argv)]
    try:
        integer_in_range(args.samples, (1, 10**7), "--samples")
        integer_in_range(args.workers, (1, 256), "--workers")
        integer_in_range(args.steps, (1, 100), "--steps")
        integer_in_range(args.seed, (0, 10**6), "--seed")
        options = CollectOptions(seed=args.seed, objects=parse_object_counts(args.objects), steps=args.steps)
        output_folder(args.out, "--out")
        config = load_config(args.config)
        if args.ray is not None and importlib.util.find_spec("ray") is None:
            raise CollectError("--ray: Ray is not installed; expected pip install -e .[cluster]")
        with folder_lock(args.out, "--out", command):
            manifest = collect(
                args.out,
                samples=args.samples,
                workers=args.workers,
                options=options,
                config=config,
                ray_address=args.ray,
                progress=not args.quiet,
            )
    except (CollectError, ValueError) as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2
    except RunStopped as stopped:
        print(stopped.line("episodes", args.out, command, of_total=False), file=sys.stderr)
        return stopped.exit_code
    except OSError as error:
        print(
            f"error: {one_line(error)}; the finished episodes are kept: {command_line(command)} resumes",
            file=sys.stderr,
        )
        return 1
    c = manifest["counts"]
    print(
        f"{args.out}: {c.get('samples', 0)} samples in {manifest['episodes']} episodes "
        f"(push {c.get('push', 0)}: labels {[c.get(f'push/label{k}', 0) for k in range(3)]}; "
        f"grasp {c.get('grasp', 0)}: labels {[c.get(f'grasp/label{k}', 0) for k in range(3)]}); "
        f"{'complete' if manifest['complete'] else 'not complete'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
