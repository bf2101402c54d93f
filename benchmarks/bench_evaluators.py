"""Evaluator latency: one observation with 100 grasp and 300 push candidates, scored by the
`fast` evaluators (one network per primitive) and by the `densenet` ones at each input size of
`--densenet-px` (the maps resized before the network), random weights (the time does not depend
on the values), on this machine's two cores.

    python benchmarks/bench_evaluators.py --repeats 20 --out benchmarks/results/evaluator-latency.json

The observation is a settled 20-object scene; its candidates are the generators' (pushes
repeated to 300 where fewer). Each repeat times the whole call (`Evaluator.__call__`: tensors,
windows or action masks, forward passes); the figure is the median and spread over repeats.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.planning.evaluators import Evaluator
from ge_drake.planning.evaluators.nets import ARCHITECTURES
from ge_drake.planning.generators import Candidates, generate
from ge_drake.sim.station import StationCache
from ge_drake.study.scenes import settled_scene
from ge_drake.study.stats import summary


def padded(candidates: Candidates, n: int) -> Candidates:
    index = np.arange(n) % max(1, len(candidates))
    return candidates.subset(index)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--archs", default="fast,densenet")
    parser.add_argument("--densenet-px", default="112,224", help="densenet input sizes to time")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(2)
    scene = settled_scene(StationCache(Config()), random_scene(20, 900))
    generated = generate(scene.obs.depth_heightmap_m, scene.center, np.random.default_rng(0))
    grasps, pushes = padded(generated.grasps, 100), padded(generated.pushes, 300)
    rows = {}
    variants = [(arch, {}) for arch in args.archs.split(",") if arch != "densenet"]
    if "densenet" in args.archs.split(","):
        variants += [("densenet", {"input_px": int(px)}) for px in args.densenet_px.split(",")]
    for arch, arguments in variants:
        name = arch + (f"@{arguments['input_px']}px" if arguments else "")
        evaluators = {
            p: Evaluator(ARCHITECTURES[arch](primitive=p, **arguments), {"primitive": p}) for p in ("grasp", "push")
        }
        times = {"grasp": [], "push": [], "both": []}
        repeats = args.repeats if arch == "fast" else max(2, args.repeats // 10)
        for r in range(repeats + 1):
            start = time.perf_counter()
            evaluators["grasp"](scene.obs, grasps)
            middle = time.perf_counter()
            evaluators["push"](scene.obs, pushes)
            end = time.perf_counter()
            if r:  # the first call warms up
                times["grasp"].append(middle - start)
                times["push"].append(end - middle)
                times["both"].append(end - start)
        rows[name] = {k: summary(v) for k, v in times.items()}
        print(name, {k: round(v["p50"], 4) for k, v in rows[name].items()}, flush=True)
    atomic_write_json(args.out, {"candidates": {"grasp": 100, "push": 300}, "threads": 2, "results": rows})


if __name__ == "__main__":
    main()
