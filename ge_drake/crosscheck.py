"""python -m ge_drake.crosscheck: the SCT's verdicts against exact FCL collision checks.

For seeded random scenes (object counts cycling over --objects), settled in the station: the SCT
over every candidate of the region of interest (all source pixels x all 16 grasp orientations,
and x the 3 push directions) and the exact checker over the same candidates, against the blocks'
true geometry and against geometry rebuilt from the heightmap.

report.json schema (for "grasp" and "push", per object count and "all"):
  n_candidates, sct_accept, exact_accept, both_accept,
  sct_accept_exact_reject   (unsafe: the SCT accepts what collides or cannot close)
  sct_reject_exact_accept   (missed: the SCT rejects what would work)
  unsafe_rate = sct_accept_exact_reject / sct_accept, with unsafe_rate_wilson95 [lo, hi]
  missed_rate = sct_reject_exact_accept / exact_accept, with missed_rate_wilson95
  vs_heightmap: the same counts and rates with the heightmap geometry as the exact reference
  sct_candidates_per_s, exact_candidates_per_s (true geometry)
Scenes whose target is not visible are skipped and listed under "skipped".
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from .study import (SettledScene, merge_rows, merge_skipped, parse_shard, read_report, run_resumable, save_rows,
                    settled_scene)
from .collision import ExactChecker, scene_from_heightmap, scene_from_station
from .config import load_config
from .inputs import OneLineParser, SEED_RANGE, InputError, integer_in_range, one_line, output_file
from .generators import SCTConfig, grasp_sct, push_sct
from .scene import parse_object_counts, random_scene
from .station import StationCache
from .stats import wilson_interval

KINDS = ("grasp", "push")
COUNT_KEYS = ("n_candidates", "sct_accept", "exact_accept", "both_accept",
              "sct_accept_exact_reject", "sct_reject_exact_accept")


SCENES_RANGE = (1, 100_000)


def counts(sct: np.ndarray, exact: np.ndarray) -> dict[str, int]:
    return {"n_candidates": int(len(sct)), "sct_accept": int(sct.sum()), "exact_accept": int(exact.sum()),
            "both_accept": int((sct & exact).sum()), "sct_accept_exact_reject": int((sct & ~exact).sum()),
            "sct_reject_exact_accept": int((~sct & exact).sum())}


def rates(c: dict[str, int]) -> dict[str, object]:
    out: dict[str, object] = dict(c)
    for name, num, den in (("unsafe_rate", "sct_accept_exact_reject", "sct_accept"),
                           ("missed_rate", "sct_reject_exact_accept", "exact_accept")):
        out[name] = c[num] / c[den] if c[den] else None
        out[f"{name}_wilson95"] = list(wilson_interval(c[num], c[den]))
    return out


def scene_row(cache, k: int, n_objects: int, seed: int, config,
              max_candidates: int | None = None) -> dict | None:
    """One scene's counts. With max_candidates, a seeded uniform subsample of each kind."""
    scene = settled_scene(cache, random_scene(n_objects, seed + k), SCTConfig())
    if scene is None:
        return None
    return row_of_scene(scene, k, n_objects, seed, config, max_candidates)


def row_of_scene(scene: SettledScene, k: int, n_objects: int, seed: int, config,
                 max_candidates: int | None = None) -> dict:
    """The counts of scene k (seed + k), settled and observed."""
    sct_cfg = SCTConfig()
    station, obs, centre, pixels = scene.station, scene.obs, scene.centre, scene.roi
    ws, depth = config.workspace, obs.depth_heightmap_m
    t0 = time.perf_counter()
    candidates = {"grasp": grasp_sct(depth, pixels, sct_cfg, workspace=ws),
                  "push": push_sct(depth, pixels, centre, sct_cfg, workspace=ws)}
    sct_s = time.perf_counter() - t0
    true_checker = ExactChecker(scene_from_station(station), depth, workspace=ws)
    hm_checker = ExactChecker(scene_from_heightmap(depth, ws), depth, workspace=ws)
    row = {"scene": k, "seed": seed + k, "objects": n_objects, "target": list(centre), "sct_s": sct_s}
    rng = np.random.default_rng(seed + k)
    for kind in KINDS:
        c = candidates[kind]
        if max_candidates is not None and len(c) > max_candidates:
            c = c.subset(np.sort(rng.choice(len(c), max_candidates, replace=False)))
        t0 = time.perf_counter()
        exact = true_checker.check(c)
        exact_s = time.perf_counter() - t0
        exact_hm = hm_checker.check(c)
        row[kind] = {"true": counts(c.valid, exact), "heightmap": counts(c.valid, exact_hm),
                     "exact_s": exact_s}
    return row


def summarise(rows: list[dict]) -> dict:
    report: dict = {}
    groups = {str(n): [r for r in rows if r["objects"] == n] for n in sorted({r["objects"] for r in rows})}
    groups["all"] = rows
    for kind in KINDS:
        report[kind] = {}
        for name, group in groups.items():
            true = {key: sum(r[kind]["true"][key] for r in group) for key in COUNT_KEYS}
            hm = {key: sum(r[kind]["heightmap"][key] for r in group) for key in COUNT_KEYS}
            n = true["n_candidates"]
            entry = rates(true)
            entry["vs_heightmap"] = rates(hm)
            entry["scenes"] = len(group)
            entry["sct_candidates_per_s"] = n / max(1e-9, sum(r["sct_s"] for r in group) / len(KINDS))
            entry["exact_candidates_per_s"] = n / max(1e-9, sum(r[kind]["exact_s"] for r in group))
            report[kind][name] = entry
    return report


def print_table(report: dict) -> None:
    print(f"{'kind':6} {'objects':>7} {'cands':>9} {'sct ok':>8} {'exact ok':>8} "
          f"{'unsafe %':>9} {'missed %':>9} {'unsafe % (hm)':>13} {'missed % (hm)':>13}")
    for kind, groups in report.items():
        for name, e in groups.items():
            def pct(v):
                return "    -" if v is None else f"{100 * v:8.2f}"
            hm = e["vs_heightmap"]
            print(f"{kind:6} {name:>7} {e['n_candidates']:9d} {e['sct_accept']:8d} {e['exact_accept']:8d} "
                  f"{pct(e['unsafe_rate']):>9} {pct(e['missed_rate']):>9} {pct(hm['unsafe_rate']):>13} "
                  f"{pct(hm['missed_rate']):>13}")


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m ge_drake.crosscheck", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=10, help="number of seeded scenes")
    parser.add_argument("--objects", default="10,15,20", help="object counts, cycled over the scenes")
    parser.add_argument("--seed", type=int, default=0, help="scene k uses seed S + k")
    parser.add_argument("--out", type=Path, required=True, help="report.json (resumed if present)")
    parser.add_argument("--shard", default="0/1", help="i/n: run scenes k with k %% n == i")
    parser.add_argument("--merge", type=Path, nargs="*", help="merge these shard reports into --out")
    parser.add_argument("--config", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        object_counts = list(parse_object_counts(args.objects))
        integer_in_range(args.scenes, SCENES_RANGE, "--scenes")
        integer_in_range(args.seed, SEED_RANGE, "--seed")
        i, n = parse_shard(args.shard)
        if not args.merge and i >= args.scenes:
            raise InputError("--shard", f"{args.shard} holds none of the {args.scenes} scenes",
                             "a shard index below --scenes")
        output_file(args.out, "--out")
        read_report(args.out)  # a foreign file at --out is refused, not overwritten
        config = load_config(args.config)
        if args.merge:
            rows = merge_rows(args.merge, "scene")
            skipped = merge_skipped(args.merge)
    except ValueError as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2
    if not args.merge:
        cache = StationCache(config)
        rows, skipped = run_resumable(
            args.out, (k for k in range(args.scenes) if k % n == i), "scene",
            lambda k: scene_row(cache, k, object_counts[k % len(object_counts)], args.seed, config), desc="scenes")
    report = summarise(rows) if rows else {}
    save_rows(args.out, rows, skipped=skipped, summary=report)
    if report:
        print_table(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
