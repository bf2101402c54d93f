"""Fidelity of the fast settings: the same grasps and pushes, from the same settled state, run
with the fast settings (4 ms step, resting blocks asleep, free-space moves, the free stretch of
the descent and the top of the lift kinematic) and with full fidelity (every block free, the arm
simulated throughout) at 1 ms; pushes also at 0.5 ms, whose difference from 1 ms is the noise
floor of a chaotic push.

    python benchmarks/bench_fidelity.py --trials 160 --shard 0/4 --out benchmarks/results/fidelity-g0.json

Trial k: random scene (10 or 15 objects, seed k) settled in the fast station; a grasp (even k)
of a random visible block at its mask center across its narrow axis, or a push (odd k) towards
the target. Each row stores its start poses and action. Resumable; run shards in parallel to use
both cores (grasps are even k and pushes, which also run at 0.5 ms, odd k: `--shard 0/4` and
`2/4` are grasps, `1/4` and `3/4` pushes, and --trials may differ between them), then --merge.

`--rerun NAMES` runs settings again (or for the first time) on the rows of --out from their
stored starts: `--rerun fast,fast_shifted` after a change to the fast settings; `fast_2ms` and
`fast_3ms` (the fast settings at a 2 or 3 ms step) and `full_1ms_shifted` (full fidelity started
half a step later: the floor of any comparison with it) are extra settings run this way.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ge_drake.core.config import Config, SimConfig
from ge_drake.core.decisions import Decision
from ge_drake.core.scene import random_scene
from ge_drake.planning.baselines import push_towards_target, random_object_grasp
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import FULL_FIDELITY, ExecutionConfig, execute_plan, make_plan
from ge_drake.sim.observe import observe
from ge_drake.sim.sleeping_blocks import Sleeper
from ge_drake.sim.station import StationCache, load_scene
from ge_drake.study.results import (
    load_rows,
    load_skipped,
    merge_rows,
    merge_skipped,
    parse_shard,
    run_resumable,
    save_and_print_summary,
    save_rows,
)
from ge_drake.study.scenes import pose_rows, spec_at_poses, spec_with_pose_rows
from ge_drake.study.stats import summary, wilson_interval


@dataclass(frozen=True)
class Setting:
    time_step_s: float
    execution: ExecutionConfig
    shifted: bool = False  # started half a step later on the clock, nothing else changed


FAST_STEP_S = SimConfig().time_step_s
SETTINGS = {
    "fast": Setting(FAST_STEP_S, ExecutionConfig()),
    "fast_shifted": Setting(FAST_STEP_S, ExecutionConfig(), shifted=True),
    "fast_2ms": Setting(0.002, ExecutionConfig()),
    "fast_3ms": Setting(0.003, ExecutionConfig()),
    "full_1ms": Setting(0.001, FULL_FIDELITY),
    "full_1ms_shifted": Setting(0.001, FULL_FIDELITY, shifted=True),
    "full_0.5ms": Setting(0.0005, FULL_FIDELITY),
}
DEFAULT_SETTINGS = {
    "grasp": ("fast", "fast_shifted", "full_1ms"),
    "push": ("fast", "fast_shifted", "full_1ms", "full_0.5ms"),
}


class Stations:
    """One station per time step, built when first needed."""

    def __init__(self) -> None:
        self._caches: dict[float, StationCache] = {}

    def __getitem__(self, time_step_s: float) -> StationCache:
        if time_step_s not in self._caches:
            self._caches[time_step_s] = StationCache(Config(sim=SimConfig(time_step_s=time_step_s)))
        return self._caches[time_step_s]


def trial_start(k: int, fast: StationCache, row: dict | None = None):
    """Trial k's scene, settled in the fast station, its observation and its action; from the
    row's stored start and action when given (so that a rerun of one setting starts where the
    others did, whatever the settling physics is now)."""
    spec = random_scene(10 if k % 4 < 2 else 15, k)
    station = fast.for_scene(spec)
    if row is not None:
        start = spec_with_pose_rows(spec, row["start"])
        load_scene(station, start)
        return start, observe(station, start), Decision(row["primitive"], tuple(row["pixel"]), row["angle_rad"])
    prepare_scene(station, spec)
    start = spec_at_poses(spec, station.object_poses())
    obs = observe(station, start)
    rng = np.random.default_rng(5000 + k)
    decision = random_object_grasp(obs, rng) if k % 2 == 0 else push_towards_target(obs, rng, station.config.workspace)
    return start, obs, decision


def run_trial(k: int, stations: Stations, row: dict | None = None, names: tuple[str, ...] | None = None) -> dict | None:
    """Trial k (from `row`'s start and action when given) in each named setting (default: the
    primitive's DEFAULT_SETTINGS); returns the row with a result per setting."""
    start, obs, decision = trial_start(k, stations[SETTINGS["fast"].time_step_s], row)
    if decision is None:
        return None
    primitive = decision.primitive
    row = {
        "trial": k,
        "objects": len(start.objects),
        "primitive": primitive,
        "pixel": [int(v) for v in decision.pixel],
        "angle_rad": float(decision.angle_rad),
        "start": pose_rows(start),
    }
    for name in names or DEFAULT_SETTINGS[primitive]:
        setting = SETTINGS[name]
        station = stations[setting.time_step_s].for_scene(start)
        load_scene(station, start)
        if setting.shifted:
            # The same run, started half a step later on the clock (the blocks asleep meanwhile,
            # so nothing else changes): only the phase between the key-pose times and the
            # plant's (and diff IK's) step grid differs. What that flips is chaos: the noise
            # floor of the setting itself.
            sleeper = Sleeper(station, station.config.sleep)
            sleeper.update()
            station.simulator.AdvanceTo(station.context.get_time() + setting.time_step_s / 2)
            sleeper.release()
        plan = make_plan(decision, obs.depth_heightmap_m, station, setting.execution)
        outcome = execute_plan(station, plan, start.target_index, setting.execution)
        row[name] = {
            "lifted_object": outcome.lifted_object,
            "outcome": outcome.outcome,
            "reason": outcome.reason,
            "wall_s": outcome.wall_time_s,
            "awake": outcome.mean_awake_objects,
            "late_wakes": outcome.late_wakes,
            "target_xy": [float(v) for v in station.object_poses()[start.target_index].translation()[:2]],
        }
    return row


def report(rows: list[dict]) -> dict:
    grasps = [r for r in rows if r["primitive"] == "grasp"]
    pushes = [r for r in rows if r["primitive"] == "push"]

    def agreement(a: str, b: str) -> dict:
        both = [r for r in grasps if a in r and b in r]
        agree = sum(r[a]["lifted_object"] == r[b]["lifted_object"] for r in both)
        return {
            "n": len(both),
            "agree": agree,
            "rate": agree / max(1, len(both)),
            "wilson95": list(wilson_interval(agree, len(both))),
        }

    def dist(a: str, b: str) -> dict:
        return summary(
            float(np.linalg.norm(np.subtract(r[a]["target_xy"], r[b]["target_xy"])))
            for r in pushes
            if a in r and b in r
        )

    pairs = {
        f"{a}_vs_{b}": agreement(a, b)
        for a, b in (
            ("fast", "full_1ms"),
            ("fast", "fast_shifted"),
            ("fast_2ms", "full_1ms"),
            ("fast_3ms", "full_1ms"),
            ("full_1ms", "full_1ms_shifted"),
        )
    }
    main = pairs["fast_vs_full_1ms"]
    return {
        "grasps": len(grasps),
        "grasp_agreement": main["rate"],
        "grasp_agreement_wilson95": main["wilson95"],
        "grasp_agreement_pairs": pairs,
        "pushes": len(pushes),
        "push_target_diff_fast_vs_1ms_m": dist("fast", "full_1ms"),
        "push_target_diff_0.5ms_vs_1ms_m": dist("full_0.5ms", "full_1ms"),
        "push_target_diff_fast_vs_shifted_m": dist("fast", "fast_shifted"),
        "push_target_diff_fast_2ms_vs_1ms_m": dist("fast_2ms", "full_1ms"),
        "push_target_diff_fast_3ms_vs_1ms_m": dist("fast_3ms", "full_1ms"),
        "late_wakes_fast": summary(r["fast"].get("late_wakes", 0) for r in rows),
        "wall_s": {name: summary(r[name]["wall_s"] for r in rows if name in r) for name in SETTINGS},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=48)
    parser.add_argument("--shard", default="0/1", help="i/n: run trials k with k %% n == i")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--merge", type=Path, nargs="*", help="shard files to merge into --out")
    parser.add_argument(
        "--rerun",
        help="comma-separated settings (of: " + ", ".join(SETTINGS) + ") to run "
        "again, or for the first time, on the trials already in --out, from their stored "
        "start and action (after a change to the fast settings, say: the full-fidelity "
        "runs do not depend on them)",
    )
    parser.add_argument("--primitive", choices=("grasp", "push"), help="with --rerun: only these trials")
    args = parser.parse_args()
    if args.rerun:
        names = tuple(args.rerun.split(","))
        unknown = [n for n in names if n not in SETTINGS]
        if unknown:
            parser.error(f"--rerun: unknown setting(s) {unknown}; expected some of {list(SETTINGS)}")
        rows, skipped = load_rows(args.out), load_skipped(args.out)
        stations = Stations()
        todo = [r for r in rows if args.primitive in (None, r["primitive"])]
        for row in tqdm(todo, desc=f"rerun {args.rerun}"):
            rerun = run_trial(row["trial"], stations, row=row, names=names)
            row.update({name: rerun[name] for name in names})
            save_rows(args.out, rows, skipped=skipped)
        save_and_print_summary(args.out, rows, report(rows), skipped=skipped)
        return
    if args.merge:
        rows = merge_rows(args.merge, "trial")
        skipped = merge_skipped(args.merge)
        save_and_print_summary(args.out, rows, report(rows), skipped=skipped)
        return
    i, n = parse_shard(args.shard)
    stations = Stations()
    rows, skipped = run_resumable(
        args.out,
        (k for k in range(args.trials) if k % n == i),
        "trial",
        lambda k: run_trial(k, stations),
        desc=f"shard {i}/{n}",
    )
    save_and_print_summary(args.out, rows, report(rows), skipped=skipped)


if __name__ == "__main__":
    main()
