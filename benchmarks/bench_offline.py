"""Offline evaluator metrics on the dataset's validation scenes, with bootstrap intervals.

    python benchmarks/bench_offline.py --data data/train \
        --weights fast=models/evaluators/fast --weights densenet=/tmp/densenet \
        --out benchmarks/results/offline-metrics.json

Each `--weights NAME=DIR` names a folder holding `grasp/` and `push/` evaluators (card.json +
model.safetensors). For each primitive and each set, on the validation scenes, of the values the
policy sees (through the card's calibration map; `NAME raw` rows: the network's own): MAE over all
samples and per label; grasp AUC of label 2 against the rest; push AUC of label 1 against 0.
Every figure has a 95% percentile bootstrap interval that resamples whole validation scenes
(the samples of one scene are not independent). Two reference rows: `trivial`, the training
set's mean label for every sample (its AUC is 0.5 by construction), and for each set its weights
rounded to fp16 (`NAME fp16`), to show what shipping them at half size costs.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

from ge_drake.core.files import atomic_write_json
from ge_drake.learning.samples import EvaluatorSamples
from ge_drake.learning.training import metrics, predict
from ge_drake.planning.evaluators.calibration import apply_calibration
from ge_drake.planning.evaluators.weights import load_weights, save_weights
from ge_drake.study.stats import bootstrap_interval

FIGURES = ("auc", "mae", "mae_label0", "mae_label1", "mae_label2")


def figures_with_intervals(
    primitive: str, values: np.ndarray, labels: np.ndarray, scenes: np.ndarray, n_boot: int
) -> dict[str, dict[str, float]]:
    point = metrics(primitive, values, labels)
    out = {}
    for name in FIGURES:
        if not np.isfinite(point.get(name, float("nan"))):
            continue
        low, high = bootstrap_interval(
            lambda v, y, name=name: metrics(primitive, v, y)[name], values, labels, groups=scenes, n=n_boot
        )
        out[name] = {"value": point[name], "low": low, "high": high}
    return out


def half_rounded(directory: Path) -> torch.nn.Module:
    """The evaluator in `directory` after a round trip through fp16 weights."""
    net, card = load_weights(directory)
    with tempfile.TemporaryDirectory() as tmp:
        save_weights(Path(tmp), net, {k: v for k, v in card.items() if k not in ("format", "dtype")}, half=True)
        return load_weights(Path(tmp))[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--weights", action="append", required=True, metavar="NAME=DIR")
    parser.add_argument("--bootstrap", type=int, default=1000)
    parser.add_argument("--primitives", default="grasp,push")
    parser.add_argument(
        "--camera", default="ideal", help="the observations to score on: the collection's (ideal) or a re-render (d415)"
    )
    parser.add_argument("--no-fp16", action="store_true", help="leave out the fp16 rows")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_flush_denormal(True)
    sets = dict(item.split("=", 1) for item in args.weights)
    report: dict = {
        "data": str(args.data),
        "camera": args.camera,
        "bootstrap": args.bootstrap,
        "resampled": "validation scenes",
        "primitives": {},
    }
    for primitive in args.primitives.split(","):
        train, val = (EvaluatorSamples(args.data, primitive, split, camera=args.camera) for split in ("train", "val"))
        labels = val.labels().astype(float)
        scenes = val.episodes()
        rows = {
            "trivial": figures_with_intervals(
                primitive, np.full(len(val), train.labels().mean()), labels, scenes, args.bootstrap
            )
        }
        cards = {}
        for name, directory in sets.items():
            net, card = load_weights(Path(directory) / primitive)
            cards[name] = {
                k: card.get(k)
                for k in ("architecture", "arguments", "training", "epochs", "best_epoch", "train_samples", "command")
            }
            calibration = card.get("calibration")
            raw = predict(net, val)
            rows[name] = figures_with_intervals(
                primitive, apply_calibration(raw, calibration), labels, scenes, args.bootstrap
            )
            if calibration:
                rows[f"{name} raw"] = figures_with_intervals(primitive, raw, labels, scenes, args.bootstrap)
            if not args.no_fp16:
                half = apply_calibration(predict(half_rounded(Path(directory) / primitive), val), calibration)
                rows[f"{name} fp16"] = figures_with_intervals(primitive, half, labels, scenes, args.bootstrap)
            print(primitive, name, {k: round(v["value"], 3) for k, v in rows[name].items()}, flush=True)
        report["primitives"][primitive] = {
            "val_samples": len(val),
            "val_scenes": int(len(np.unique(scenes))),
            "val_labels": np.bincount(val.labels(), minlength=3).tolist(),
            "train_samples": len(train),
            "rows": rows,
            "cards": cards,
        }
        for name, row in rows.items():
            text = "  ".join(f"{k} {v['value']:.3f} [{v['low']:.3f}, {v['high']:.3f}]" for k, v in row.items())
            print(f"| {primitive} | {name} | {text}")
    atomic_write_json(args.out, report)


if __name__ == "__main__":
    main()
