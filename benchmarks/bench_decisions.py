"""GE-Grasp decision latency: generate + model check + evaluate, stage by stage, on seeded
settled scenes of 10, 15 and 20 objects.

    python benchmarks/bench_decisions.py --weights models/evaluators/fast \
        --densenet-weights /tmp/densenet --out benchmarks/results/decision-latency.json

Each decision is told the scene (as in an episode), so the object-aware model check runs: the
target's probes inside "check", the blocker rule as "blockers" (zero where a target grasp was
left). Each scene is settled once and decided on `--decisions-per-scene` times with different policy
seeds (the generators sample anew each time), so the figure covers 3 x `--scenes` x that many
decisions. The stages are the policy's own timers (`DecisionLog.wall_s`); "total" is their sum,
which is what a decision costs beside observing. The `densenet` evaluator replaces only the
evaluate stage, on the same candidates (the same seeds), over fewer decisions (it is slow).

`--camera ideal|d415` adds the camera-only planner (`ge`, issue 28; the oracle `ge_oracle`) on the same scenes
and seeds, through that camera: its "check" builds the perceived scene (instances, unseen
space, columns), and "perceive" is the frame's heightmaps and the target's color segmentation
(`observation_from_frame`), which an episode does before the decision; its total includes it.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.perception.perceive import observation_from_frame
from ge_drake.planning.evaluators import load_evaluator
from ge_drake.planning.policy import ABLATIONS, GEConfig, GEPolicy
from ge_drake.sim.observe import camera_frame
from ge_drake.sim.station import StationCache
from ge_drake.study.scenes import settled_scene
from ge_drake.study.stats import summary

STAGES = ("generate", "check", "evaluate", "blockers")
CAMERA_STAGES = ("perceive", *STAGES)


def decide(policy: GEPolicy, scene, spec) -> dict[str, float | str]:
    """One decision as an episode makes it: told the scene, so that the object-aware check (the
    target's probes, exclusive grasps, the blocker rule) runs; no failed grasps before it."""
    policy(scene.obs, scene.station, spec, None)
    log = policy.last_log
    times = {stage: log.wall_s.get(stage, 0.0) for stage in STAGES}
    times["total"] = sum(times.values())
    times["scored"] = log.grasp.scored + log.push.scored
    times["probed"] = log.grasp.probed
    return {**times, "rule": log.rule}


def perceive_time(scene, spec, config: Config) -> dict[str, float]:
    """The camera-only planner's perception of the scene's frame, timed; "total" with it."""
    frame = camera_frame(scene.station, spec)
    started = time.perf_counter()
    observation_from_frame(frame, spec.target.label, config.workspace, config.perception)
    return {"perceive": time.perf_counter() - started}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", type=Path, required=True, help="the default (fast) evaluators: grasp/, push/")
    parser.add_argument("--densenet-weights", type=Path, default=None)
    parser.add_argument("--scenes", type=int, default=6, help="scenes per object count")
    parser.add_argument("--decisions-per-scene", type=int, default=3)
    parser.add_argument("--densenet-decisions", type=int, default=9)
    parser.add_argument("--camera", choices=("ideal", "d415"), default=None, help="add the camera-only planner")
    parser.add_argument("--camera-weights", type=Path, default=None, help="its evaluators (default --weights)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(2)
    config = Config()
    if args.camera:
        config = replace(config, camera=replace(config.camera, model=args.camera))
    cache = StationCache(config)
    fast = GEPolicy(
        load_evaluator(args.weights / "grasp"),
        load_evaluator(args.weights / "push"),
        GEConfig(**ABLATIONS["ge_oracle"]),
    )
    # The baseline in the same run: the same evaluators without the model check's object
    # knowledge (ge_geometry_only, GE-Grasp as issue 14 first timed it), decision for decision.
    geometry_only = GEPolicy(fast.grasp_evaluator, fast.push_evaluator, GEConfig(**ABLATIONS["ge_geometry_only"]))
    dense = (
        GEPolicy(load_evaluator(args.densenet_weights / "grasp"), load_evaluator(args.densenet_weights / "push"))
        if args.densenet_weights
        else None
    )
    camera_weights = args.camera_weights or args.weights
    camera = (
        GEPolicy(
            load_evaluator(camera_weights / "grasp"),
            load_evaluator(camera_weights / "push"),
            GEConfig(**ABLATIONS["ge"]),
        )
        if args.camera
        else None
    )
    rows = {"fast": [], "geometry_only": [], "densenet": [], "camera": []}
    started = time.perf_counter()
    for n_objects in (10, 15, 20):
        for k in range(args.scenes):
            spec = random_scene(n_objects, 7000 + 100 * n_objects + k)
            scene = settled_scene(cache, spec)
            if scene is None:
                continue
            for seed in range(args.decisions_per_scene):

                def row(policy: GEPolicy) -> dict:
                    policy.rng = np.random.default_rng(seed)
                    return {"objects": n_objects, "scene": k, "seed": seed, **decide(policy, scene, spec)}

                rows["fast"].append(row(fast))
                rows["geometry_only"].append(row(geometry_only))
                if dense is not None and len(rows["densenet"]) < args.densenet_decisions and seed == 0:
                    rows["densenet"].append(row(dense))
                if camera is not None:
                    decided, perceived = row(camera), perceive_time(scene, spec, config)
                    rows["camera"].append({**decided, **perceived, "total": decided["total"] + perceived["perceive"]})
            print(
                n_objects,
                k,
                {key: round(v, 3) for key, v in rows["fast"][-1].items() if key in STAGES + ("total",)},
                flush=True,
            )
    figures = {
        arch: {
            **{
                stage: summary([r[stage] for r in decisions])
                for stage in (CAMERA_STAGES if arch == "camera" else STAGES) + ("total", "scored", "probed")
            },
            "rules": dict(Counter(r["rule"] for r in decisions)),
        }
        for arch, decisions in rows.items()
        if decisions
    }
    # Paired: each decision's total over the geometry-only decision on the same scene and seed.
    ratios = summary([a["total"] / b["total"] for a, b in zip(rows["fast"], rows["geometry_only"])])
    print(f"fast / geometry_only total, paired: p50 {ratios['p50']:.2f} p95 {ratios['p95']:.2f}")
    for arch, stages in figures.items():
        print(
            arch, {stage: f"p50 {s['p50']:.3f} p95 {s['p95']:.3f}" if "p50" in s else s for stage, s in stages.items()}
        )
    atomic_write_json(
        args.out,
        {
            "threads": 2,
            "decisions": {k: len(v) for k, v in rows.items()},
            "wall_s": time.perf_counter() - started,
            "figures": figures,
            "paired_ratio_total": ratios,
            "rows": rows,
        },
    )


if __name__ == "__main__":
    main()
