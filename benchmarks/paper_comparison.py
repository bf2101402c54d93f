"""The task benchmark's tables beside the paper's figures (method_notes.md, Paper results).

    python benchmarks/paper_comparison.py benchmarks/results/table1 benchmarks/results/table2

Reads each run's summary.json (written by `python -m ge_drake.benchmark run|report`) and prints
one markdown table per run: per policy the success rate with its 95% Wilson interval, motions
per success and over all trials (failures at the budget), strikes on descent, and the paper's
SR and motions for the same row where it has one.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

# (protocol, policy) -> (paper SR %, paper motions); the paper's "GI" and "MASK-VPG" rows have no
# counterpart here, its random-clutter baseline is not this project's centroid baseline.
PAPER = {
    ("random", "ge"): (98.8, 1.38),
    ("random", "no_push"): (98.1, 1.47),
    ("random", "no_nontarget_grasp"): (94.2, 1.49),
    ("random", "random_sampler"): (85.0, 2.08),
    ("random", "random_choice"): (81.2, 2.14),
    ("gi", "ge"): (95.0, 3.02),
    ("gi", "no_push"): (77.2, 4.79),
}


def _pct(value: float) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{100 * value:.1f}"


def table(summary: dict) -> str:
    protocol = summary["protocol"]["name"]
    lines = [
        f"Protocol `{protocol}`, {len(summary['protocol']['cases'])} case(s), budget {summary['protocol']['budget']}:",
        "",
        "| policy | trials | SR % [95% Wilson] | motions/success | motions, all | strikes on descent "
        "| failures | paper SR % | paper motions |",
        "| --- | ---: | --- | ---: | ---: | ---: | --- | ---: | ---: |",
    ]
    for policy, block in summary["policies"].items():
        f = block["all"]
        paper = PAPER.get((protocol, policy))
        failures = ", ".join(f"{k} {v}" for k, v in f["failures"].items()) or "-"
        lines.append(
            f"| {policy} | {f['trials']} | {_pct(f['sr'])} [{_pct(f['sr_low'])}, {_pct(f['sr_high'])}] | "
            f"{f['motions_per_success']:.2f} | {f['motions_all']:.2f} | {f.get('strikes_on_descent', 0)} | "
            f"{failures} | {paper[0] if paper else '-'} | {paper[1] if paper else '-'} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="benchmark run folders (with summary.json)")
    args = parser.parse_args(argv)
    for run in args.runs:
        print(table(json.loads((run / "summary.json").read_text())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
