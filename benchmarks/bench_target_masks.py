"""The color segmenter's target masks against the label image's, object by object: how often an
object the label image shows (the protocol's "in view") the segmenter does not see at all, and
the mask's IoU with the label masks of every object of that color (what a color can name).

    python benchmarks/bench_target_masks.py --camera d415 --scenes 60 \
        --out benchmarks/results/target-masks-d415.json

Scenes: seeded random clutter of 10, 15 and 20 objects in turn (seeds 750000 + k, none in the
training data nor the Table I scenes), settled. Variants: `opening` (a plain 3 x 3 opening, the
segmenter before 2026-12-21), `reconstruction` (the parts that survive it, kept whole, always)
and `opening_else_whole` (the opening's mask; the whole parts only when it leaves none: today's
`segmentation.cleaned_mask`).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ge_drake.core.blocks import TARGET_COLORS
from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.perception import segmentation
from ge_drake.perception.masks import iou, keep_if_large
from ge_drake.perception.segmentation import TargetColor, segment_target
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache, render_label_of

CLEANED = segmentation.cleaned_mask


def plain_opening(mask: np.ndarray, perception=None) -> np.ndarray:
    return keep_if_large(segmentation.opening(mask))


def whole_parts(mask: np.ndarray, perception=None) -> np.ndarray:
    return keep_if_large(segmentation.whole_parts(mask, segmentation.opening(mask)))


VARIANTS = {"opening": plain_opening, "reconstruction": whole_parts, "opening_else_whole": CLEANED}


def scene_rows(cache: StationCache, config: Config, k: int) -> list[dict]:
    """One row per colored object the label image shows in scene k."""
    spec = random_scene((10, 15, 20)[k % 3], 750_000 + k, workspace=config.workspace, scene=config.scene)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    labels = {i: obs.label_heightmap == render_label_of(station, i) for i in range(len(spec.objects))}
    rows = []
    for i, o in enumerate(spec.objects):
        seen = keep_if_large(labels[i], config.perception)
        if o.label not in TARGET_COLORS or not seen.any():
            continue
        same_color = np.any([labels[j] for j, p in enumerate(spec.objects) if p.label == o.label], axis=0)
        row = {"scene": k, "object": i, "color": o.label, "label_cells": int(seen.sum())}
        for name, clean in VARIANTS.items():
            segmentation.cleaned_mask = clean
            mask = segment_target(obs.color_heightmap, obs.depth_heightmap_m, TargetColor(o.label, o.rgb))
            row[name] = {"missed": bool(not (mask & seen).any()), "iou": round(iou(mask, same_color), 4)}
        segmentation.cleaned_mask = CLEANED
        rows.append(row)
    return rows


def totals(rows: list[dict]) -> dict:
    out = {"objects": len(rows)}
    for name in VARIANTS:
        ious = np.array([r[name]["iou"] for r in rows])
        missed = [r for r in rows if r[name]["missed"]]
        out[name] = {
            "missed": len(missed),
            "missed_label_cells": sorted(r["label_cells"] for r in missed),
            "iou_mean": round(float(ious.mean()), 4),
            "iou_p5": round(float(np.percentile(ious, 5)), 4),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--camera", choices=("ideal", "d415"), default="d415")
    parser.add_argument("--scenes", type=int, default=60)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    config = Config()
    config = replace(config, camera=replace(config.camera, model=args.camera))
    cache = StationCache(config)
    rows = [row for k in tqdm(range(args.scenes), unit="scene") for row in scene_rows(cache, config, k)]
    summary = {"camera": args.camera, "scenes": args.scenes, "totals": totals(rows)}
    atomic_write_json(args.out, {**summary, "rows": rows})
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
