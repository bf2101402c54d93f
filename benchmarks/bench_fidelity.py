"""Fidelity of the fast settings: the same grasps and pushes, from the same settled state, run
with the fast settings (4 ms step, resting blocks asleep, free-space moves and the top of the
lift kinematic) and with full fidelity (every block free, the arm simulated throughout) at
1 ms; pushes also at 0.5 ms, whose difference from 1 ms is the noise floor of a chaotic push.

    python benchmarks/bench_fidelity.py --trials 160 --shard 0/4 --out benchmarks/results/fidelity-g0.json

Trial k: random scene (10 or 15 objects, seed k) settled in the fast station; a grasp (even k)
of a random visible block at its mask centre across its narrow axis, or a push (odd k) towards
the target. Resumable; run shards in parallel to use both cores (grasps are even k and pushes,
which also run at 0.5 ms, odd k: `--shard 0/4` and `2/4` are grasps, `1/4` and `3/4` pushes, and
--trials may differ between them), then --merge.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ge_drake.activity import Sleeper
from ge_drake.benchmark import (load_rows, load_skipped, merge_rows, push_towards_target, random_object_grasp,
                                pose_rows, save_and_print_summary, save_rows, spec_at_poses, spec_with_pose_rows,
                                summary, wilson_interval)
from ge_drake.config import Config, SimConfig
from ge_drake.episode import StationCache, observe, prepare_scene
from ge_drake.execution import FULL_FIDELITY, Decision, ExecutionConfig, execute_plan, make_plan
from ge_drake.scene import random_scene
from ge_drake.station import load_scene


SHIFT_S = 0.002


def trial_start(k: int, fast: StationCache, row: dict | None = None):
    """Trial k's scene, settled in the fast station, its observation and its action; from the
    row's stored start and action when given (so that a rerun of one setting starts where the
    others did, whatever the settling physics is now)."""
    spec = random_scene(10 if k % 4 < 2 else 15, k)
    station = fast.for_scene(spec)
    if row is None:
        prepare_scene(station, spec)
        start = spec_at_poses(spec, station.object_poses())
    else:
        start = spec_with_pose_rows(spec, row["start"])
        load_scene(station, start)
    obs = observe(station, start)
    if row is not None:
        return start, obs, Decision(row["primitive"], tuple(row["pixel"]), row["angle_rad"])
    rng = np.random.default_rng(5000 + k)
    decision = (random_object_grasp(obs, rng) if k % 2 == 0
                else push_towards_target(obs, rng, station.config.workspace))
    return start, obs, decision


def run_trial(k: int, caches: dict[str, StationCache], row: dict | None = None,
              only: tuple[str, ...] | None = None) -> dict | None:
    start, obs, decision = trial_start(k, caches["fast"], row)
    if decision is None:
        return None
    primitive = decision.primitive
    row = {"trial": k, "objects": len(start.objects), "primitive": primitive,
           "pixel": [int(v) for v in decision.pixel], "angle_rad": float(decision.angle_rad),
           "start": pose_rows(start)}
    settings = [("fast", ExecutionConfig()), ("fast_shifted", ExecutionConfig()), ("full_1ms", FULL_FIDELITY)]
    if primitive == "push":
        settings.append(("full_0.5ms", FULL_FIDELITY))
    for name, exec_cfg in settings:
        if only is not None and name not in only:
            continue
        station = caches[name.removesuffix("_shifted")].for_scene(start)
        load_scene(station, start)
        if name.endswith("_shifted"):
            # The same run, started half a step later on the clock (the blocks asleep meanwhile,
            # so nothing else changes): only the phase between the key-pose times and the
            # plant's (and diff IK's) step grid differs. What that flips is chaos: the noise
            # floor of the fast setting itself.
            sleeper = Sleeper(station, station.config.sleep)
            sleeper.update()
            station.simulator.AdvanceTo(station.context.get_time() + SHIFT_S)
            sleeper.release()
        plan = make_plan(decision, obs.depth_heightmap_m, station, exec_cfg)
        outcome = execute_plan(station, plan, start.target_index, exec_cfg)
        row[name] = {"lifted_object": outcome.lifted_object, "outcome": outcome.outcome,
                     "reason": outcome.reason, "wall_s": outcome.wall_time_s,
                     "awake": outcome.mean_awake_objects, "late_wakes": outcome.late_wakes,
                     "target_xy": [float(v) for v in station.object_poses()[start.target_index].translation()[:2]]}
    return row


def report(rows: list[dict]) -> dict:
    grasps = [r for r in rows if r["primitive"] == "grasp"]
    pushes = [r for r in rows if r["primitive"] == "push"]
    agree = sum(r["fast"]["lifted_object"] == r["full_1ms"]["lifted_object"] for r in grasps)
    lo, hi = wilson_interval(agree, len(grasps))
    shifted = [r for r in grasps if "fast_shifted" in r]
    agree_shifted = sum(r["fast"]["lifted_object"] == r["fast_shifted"]["lifted_object"] for r in shifted)
    def dist(r, a, b):
        return float(np.linalg.norm(np.subtract(r[a]["target_xy"], r[b]["target_xy"])))
    return {
        "grasps": len(grasps), "grasp_agreement": agree / max(1, len(grasps)),
        "grasp_agreement_wilson95": [lo, hi],
        "grasps_shifted": len(shifted), "grasp_agreement_fast_vs_shifted": agree_shifted / max(1, len(shifted)),
        "grasp_agreement_fast_vs_shifted_wilson95": list(wilson_interval(agree_shifted, len(shifted))),
        "pushes": len(pushes),
        "push_target_diff_fast_vs_1ms_m": summary(dist(r, "fast", "full_1ms") for r in pushes),
        "push_target_diff_0.5ms_vs_1ms_m": summary(dist(r, "full_0.5ms", "full_1ms") for r in pushes),
        "push_target_diff_fast_vs_shifted_m": summary(dist(r, "fast", "fast_shifted") for r in pushes
                                                      if "fast_shifted" in r),
        "wall_s_fast": summary(r["fast"]["wall_s"] for r in rows),
        "wall_s_full_1ms": summary(r["full_1ms"]["wall_s"] for r in rows),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=48)
    parser.add_argument("--shard", default="0/1", help="i/n: run trials k with k % n == i")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--merge", type=Path, nargs="*", help="shard files to merge into --out")
    parser.add_argument("--refresh-fast", action="store_true",
                        help="rerun only the fast setting (and its shifted twin) of the trials already in "
                             "--out (after a change to the fast settings; the full-fidelity runs do not "
                             "depend on them)")
    args = parser.parse_args()
    if args.refresh_fast:
        rows, skipped = load_rows(args.out), load_skipped(args.out)
        caches = {"fast": StationCache(Config())}
        for row in tqdm(rows, desc="refresh fast"):
            rerun = run_trial(row["trial"], caches, row=row, only=("fast", "fast_shifted"))
            row.update({name: rerun[name] for name in ("fast", "fast_shifted")})
            save_rows(args.out, rows, skipped=skipped)
        save_and_print_summary(args.out, rows, report(rows), skipped=skipped)
        return
    if args.merge:
        rows = merge_rows(args.merge, "trial")
        save_and_print_summary(args.out, rows, report(rows))
        return
    i, n = (int(v) for v in args.shard.split("/"))
    rows, skipped = load_rows(args.out), load_skipped(args.out)
    done = {r["trial"] for r in rows} | set(skipped)
    caches = {"fast": StationCache(Config()),
              "full_1ms": StationCache(Config(sim=SimConfig(time_step_s=0.001))),
              "full_0.5ms": StationCache(Config(sim=SimConfig(time_step_s=0.0005)))}
    for k in tqdm([k for k in range(args.trials) if k % n == i and k not in done], desc=f"shard {i}/{n}"):
        row = run_trial(k, caches)
        if row is None:
            skipped.append(k)
        else:
            rows.append(row)
        save_rows(args.out, rows, skipped=skipped)
    save_and_print_summary(args.out, rows, report(rows), skipped=skipped)


if __name__ == "__main__":
    main()
