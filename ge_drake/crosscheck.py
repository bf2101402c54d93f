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
from pathlib import Path

from ge_drake.core.config import load_config
from ge_drake.core.scene import parse_object_counts
from ge_drake.core.validation import SEED_RANGE, InputError, OneLineParser, integer_in_range, one_line, output_file
from ge_drake.sim.station import StationCache
from ge_drake.study.crosscheck import SCENES_RANGE, scene_row, summarise
from ge_drake.study.results import merge_rows, merge_skipped, parse_shard, read_report, run_resumable, save_rows


def print_table(report: dict) -> None:
    print(
        f"{'kind':6} {'objects':>7} {'cands':>9} {'sct ok':>8} {'exact ok':>8} "
        f"{'unsafe %':>9} {'missed %':>9} {'unsafe % (hm)':>13} {'missed % (hm)':>13}"
    )
    for kind, groups in report.items():
        for name, e in groups.items():

            def pct(v):
                return "    -" if v is None else f"{100 * v:8.2f}"

            hm = e["vs_heightmap"]
            print(
                f"{kind:6} {name:>7} {e['n_candidates']:9d} {e['sct_accept']:8d} {e['exact_accept']:8d} "
                f"{pct(e['unsafe_rate']):>9} {pct(e['missed_rate']):>9} {pct(hm['unsafe_rate']):>13} "
                f"{pct(hm['missed_rate']):>13}"
            )


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m ge_drake.crosscheck", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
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
            raise InputError(
                "--shard", f"{args.shard} holds none of the {args.scenes} scenes", "a shard index below --scenes"
            )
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
            args.out,
            (k for k in range(args.scenes) if k % n == i),
            "scene",
            lambda k: scene_row(cache, k, object_counts[k % len(object_counts)], args.seed, config),
            desc="scenes",
        )
    report = summarise(rows) if rows else {}
    save_rows(args.out, rows, skipped=skipped, summary=report)
    if report:
        print_table(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
