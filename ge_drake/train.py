"""python -m ge_drake.train: an evaluator trained on a collected dataset, on the CPU.

    python -m ge_drake.train --data data/train --primitive grasp --arch fast --out models/evaluators/fast-grasp

L1 loss on the label (0, 1, 2); the paper's optimiser by default (SGD, lr 1e-4, momentum 0.9,
weight decay 2e-5; `--optimizer adam` is the alternative, to be chosen on measured evidence).
The task is symmetric under the square's eight rotations and mirrorings, so each training sample
is turned and mirrored at random, heightmap, masks and action together (exact on the grid).
Validation on the dataset's validation scenes after every epoch (MAE per label; grasp AUC of
label 2 against the rest, push AUC of label 1 against 0); a checkpoint after every epoch, from
which the same command resumes; the weights of the best validation epoch are written as
OUT/model.safetensors with OUT/card.json, and the learning curves as OUT/learning_curves.png.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import matplotlib
import torch

from ge_drake.core.signals import Interrupted, command_line, folder_lock, interrupts_raised
from ge_drake.core.validation import OneLineParser, one_line, output_folder
from ge_drake.learning.dataset import read_dataset
from ge_drake.learning.training import TrainOptions, checkpoint_epochs, train
from ge_drake.planning.evaluators.nets import ARCHITECTURES
from ge_drake.planning.evaluators.weights import EvaluatorError
from ge_drake.sim.camera_noise import CAMERA_MODELS

matplotlib.use("Agg")
torch.set_flush_denormal(True)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="python -m ge_drake.train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", type=Path, required=True, help="a dataset folder (with its cache)")
    parser.add_argument("--primitive", choices=("grasp", "push"), required=True)
    parser.add_argument("--arch", choices=sorted(ARCHITECTURES), default="fast")
    parser.add_argument("--out", type=Path, required=True, help="where the weights, card and curves go")
    parser.add_argument("--epochs", type=int, default=TrainOptions.epochs)
    parser.add_argument("--batch", type=int, default=TrainOptions.batch)
    parser.add_argument("--lr", type=float, default=TrainOptions.lr)
    parser.add_argument("--momentum", type=float, default=TrainOptions.momentum)
    parser.add_argument("--weight-decay", type=float, default=TrainOptions.weight_decay)
    parser.add_argument("--optimizer", choices=("sgd", "adam"), default="sgd")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--scene-fraction",
        type=float,
        default=1.0,
        help="train on this seeded fraction of the training scenes (learning curves)",
    )
    parser.add_argument("--no-augment", action="store_true", help="no rotations and mirrorings")
    parser.add_argument(
        "--balance",
        action="store_true",
        help="draw training samples label-balanced (each label equally often per epoch)",
    )
    parser.add_argument(
        "--input-px",
        type=int,
        default=TrainOptions.input_px,
        help="densenet: resize the 224 px maps to this many pixels before the network",
    )
    parser.add_argument(
        "--camera",
        choices=CAMERA_MODELS,
        default="ideal",
        help="train on the observations through this camera (d415: DATA/cache-d415, made by "
        "python -m ge_drake.collect cache --camera d415)",
    )
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    parser.add_argument("--quiet", action="store_true")
    return parser


def check_numbers(args: argparse.Namespace) -> None:
    """The numeric options a parser cannot check by type; sets torch's threads."""
    for name in ("epochs", "batch"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name}: expected a positive integer, got {getattr(args, name)}")
    for name in ("lr", "momentum", "weight_decay"):
        value = getattr(args, name)
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"--{name.replace('_', '-')}: expected a finite number >= 0, got {value}")
    if not 32 <= args.input_px <= 640:
        raise ValueError(f"--input-px: expected 32..640 pixels, got {args.input_px}")
    if args.threads < 0:
        raise ValueError(f"--threads: expected an integer >= 0, got {args.threads}")
    if args.threads:
        torch.set_num_threads(args.threads)
    if not 0 < args.scene_fraction <= 1:
        raise ValueError(f"--scene-fraction: expected a number in (0, 1], got {args.scene_fraction}")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    command = ["-m", "ge_drake.train", *map(str, argv)]
    try:
        check_numbers(args)
        read_dataset(args.data)
        output_folder(args.out, "--out")
        options = TrainOptions(
            args.primitive,
            args.arch,
            args.epochs,
            args.batch,
            args.lr,
            args.momentum,
            args.weight_decay,
            args.optimizer,
            args.seed,
            args.scene_fraction,
            not args.no_augment,
            args.balance,
            args.input_px,
            args.camera,
        )
        with folder_lock(args.out, "--out", command), interrupts_raised():
            card = train(
                args.data,
                args.out,
                options,
                command="python -m ge_drake.train " + " ".join(map(str, argv)),
                progress=not args.quiet,
            )
    except (ValueError, EvaluatorError) as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2
    except OSError as error:  # a full disk, a read-only folder: the checkpoint keeps what finished
        print(
            f"error: {one_line(error)}; the finished epochs are kept: {command_line(command)} resumes",
            file=sys.stderr,
        )
        return 1
    except Interrupted as interrupted:  # every finished epoch is in the checkpoint
        interrupted.done, interrupted.total = checkpoint_epochs(args.out / "checkpoint.pt"), args.epochs
        print(interrupted.line("epochs", args.out / "checkpoint.pt", command), file=sys.stderr)
        return interrupted.exit_code
    print(
        f"{args.out}: {card['architecture']} {card['primitive']}, best epoch {card['best_epoch']} of "
        f"{card['epochs']}: {json.dumps({k: round(v, 4) for k, v in card['validation'].items()})}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
