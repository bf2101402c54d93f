"""Grasp outcomes: how often an episode ends in "no target in view" because a grasp lifted the
target together with a neighbour (one resting on it, or wedged beside it), with the baseline
policy on the project's adversarial cases, the grasping-invisible coordination cases (where
`../shared` has them) and seeded 20-object clutter.

    python benchmarks/bench_grasp_outcomes.py --random 30 --out benchmarks/results/grasp-outcomes.json

It reads only what every version of the station reports (which objects left the scene, and
`fell_back` where the version records it), so the same script measures the code before and
after a change to the grasp judge: run it with `PYTHONPATH=<a checkout of the old commit>`.
An object *rose with the target* when it left the scene with it (the old judge removed every
object that rose) or rose and fell back (the new judge). Resumable: finished episodes are kept.
"""

from __future__ import annotations

import argparse
import subprocess
import time
from collections import Counter
from pathlib import Path

from tqdm import tqdm

import ge_drake
from ge_drake.core.config import Config
from ge_drake.core.scene import random_scene
from ge_drake.core.scene_files import case_names, load_case, load_preset
from ge_drake.planning.baselines import baseline_policy
from ge_drake.sim.episode import run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.station import StationCache
from ge_drake.study.results import load_rows, save_and_print_summary, save_rows
from ge_drake.study.stats import wilson_interval

PEER_COORDINATION = Path(__file__).resolve().parents[2] / "shared" / "peer_cases" / "gi_coordination"


def episode_names(n_random: int) -> list[str]:
    names = [f"case:{name}" for name in case_names()]
    names += [f"gi:{p.name}" for p in sorted(PEER_COORDINATION.glob("*.txt"))]
    return names + [f"random20:{seed}" for seed in range(n_random)]


def spec_of(name: str):
    kind, arg = name.split(":", 1)
    if kind == "case":
        return load_case(arg)
    if kind == "gi":
        return load_preset(PEER_COORDINATION / arg)
    return random_scene(20, int(arg))


def run_one(name: str, cache: StationCache) -> dict:
    spec = spec_of(name)
    grasps: list[dict] = []

    def executor(station, spec_, decision):
        in_scene_before = {k for k, o in enumerate(station.blocks.active) if o.in_scene}
        outcome = execute(station, spec_, decision)
        removed = sorted(k for k in in_scene_before if not station.blocks.active[k].in_scene)
        fell_back = list(getattr(outcome, "fell_back", []))
        rose = sorted(set(removed) | set(fell_back))
        grasps.append(
            {
                "primitive": outcome.primitive,
                "outcome": outcome.outcome,
                "reason": outcome.reason,
                "removed": removed,
                "fell_back": fell_back,
                "target_rose_with_another": spec_.target_index in rose and len(rose) > 1,
                "target_removed": spec_.target_index in removed,
            }
        )
        return outcome

    start = time.perf_counter()
    record = run_episode(cache, spec, max_motions=5, out_dir=None, policy=baseline_policy, executor=executor)
    stop = record.result.get("stop_reason") or ""
    last = grasps[-1] if grasps else {}
    return {
        "name": name,
        "objects": len(spec.objects),
        "success": bool(record.result["success"]),
        "motions": record.result["motions"],
        "stop_reason": stop,
        "actions": grasps,
        "no_target_after_lift_with_neighbour": stop.startswith("no_action")
        and bool(last.get("target_rose_with_another")),
        "wall_s": time.perf_counter() - start,
    }


def summarise(rows: list[dict], commit: str) -> dict:
    def group(rows_):
        n = len(rows_)
        bad = sum(r["no_target_after_lift_with_neighbour"] for r in rows_)
        no_target = sum(r["stop_reason"].startswith("no_action") for r in rows_)
        successes = sum(r["success"] for r in rows_)
        return {
            "episodes": n,
            "no_target_in_view_after_lift_with_neighbour": bad,
            "rate_wilson95": [bad / n if n else None, *wilson_interval(bad, n)],
            "no_target_in_view_any_cause": no_target,
            "grasps_where_target_rose_with_another": sum(
                a["target_rose_with_another"] for r in rows_ for a in r["actions"]
            ),
            "successes": successes,
            "success_wilson95": list(wilson_interval(successes, n)),
            "stop_reasons": dict(Counter(r["stop_reason"].split(":")[0] or "none" for r in rows_)),
        }

    kinds = sorted({r["name"].split(":")[0] for r in rows})
    return {
        "commit": commit,
        "all": group(rows),
        **{kind: group([r for r in rows if r["name"].startswith(kind + ":")]) for kind in kinds},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--random", type=int, default=30, help="seeded 20-object episodes (seeds 0..N-1)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    package_dir = Path(ge_drake.__file__).resolve().parent
    commit = subprocess.run(
        ["git", "-C", str(package_dir), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "-C", str(package_dir), "status", "--porcelain", "ge_drake"], capture_output=True, text=True
    ).stdout.strip()
    commit += "+uncommitted" if dirty else ""
    rows = load_rows(args.out)
    done = {r["name"] for r in rows}
    cache = StationCache(Config())
    todo = [n for n in episode_names(args.random) if n not in done]
    for name in tqdm(todo, desc="episodes"):
        rows.append(run_one(name, cache))
        save_rows(args.out, rows, commit=commit)
    save_and_print_summary(args.out, rows, summarise(rows, commit), commit=commit)


if __name__ == "__main__":
    main()
