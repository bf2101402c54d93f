"""A benchmark's figures from its trial logs: success with Wilson intervals, motions, why
trials failed; summary.json, summary.md and the plots.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from ge_drake.core.files import atomic_write_json, atomic_write_text
from ge_drake.core.jobs import ResultLog
from ge_drake.core.validation import (
    read_text,
)
from ge_drake.study.benchmark import (
    TRIAL_STRIDE,
    BenchmarkError,
    TrialFailure,
)
from ge_drake.study.plots import plot_motions, plot_summary
from ge_drake.study.stats import wilson_interval

matplotlib.use("Agg")


# ------------------------------------------------------------------ the figures
def figures(trials: list[dict[str, Any]], budget: int, crashed: int = 0) -> dict[str, Any]:
    """SR with its Wilson interval, motions both ways, grasp success, pushes, failures."""
    n = len(trials) + crashed
    wins = [t for t in trials if t["success"]]
    low, high = wilson_interval(len(wins), n)
    grasps = [a for t in trials for a in t["actions"] if a["primitive"] == "grasp"]
    failures = Counter(t["failure"] for t in trials if t["failure"])
    if crashed:
        failures[TrialFailure.CRASHED.value] += crashed
    return {
        "trials": n,
        "successes": len(wins),
        "sr": len(wins) / n if n else float("nan"),
        "sr_low": low,
        "sr_high": high,
        "motions_per_success": float(np.mean([t["motions"] for t in wins])) if wins else float("nan"),
        "motions_all": float(np.mean([t["motions"] if t["success"] else budget for t in trials] + [budget] * crashed))
        if n
        else float("nan"),
        # Grasps that lifted one object alone (the target or another), of all grasps.
        "grasp_success": (sum(a.get("outcome") == "success" for a in grasps) / len(grasps)) if grasps else float("nan"),
        "pushes_per_trial": (sum(a["primitive"] != "grasp" for t in trials for a in t["actions"]) / len(trials))
        if trials
        else float("nan"),
        # Grasps whose fingers touched a block on the way down (what the model check prevents).
        "strikes_on_descent": sum(bool(a.get("struck_on_descent")) for a in grasps),
        "failures": dict(sorted(failures.items())),
    }


def memory_of(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Each worker process's resident memory after its first and its last trial (records in the
    order they finished), and the largest growth: a worker that leaks shows it here."""
    workers: dict[int, list[float]] = {}
    for record in records:
        worker = record.get("worker") or {}
        if worker.get("rss_mb") is not None:
            workers.setdefault(worker["pid"], []).append(float(worker["rss_mb"]))
    rows = [
        {"pid": pid, "trials": len(rss), "rss_first_mb": rss[0], "rss_last_mb": rss[-1], "growth_mb": rss[-1] - rss[0]}
        for pid, rss in workers.items()
    ]
    return {
        "workers": rows,
        "max_trials_per_worker": max((r["trials"] for r in rows), default=0),
        "max_growth_mb": max((r["growth_mb"] for r in rows), default=float("nan")),
    }


def summarise(out: Path) -> dict[str, Any]:
    """Figures per policy, overall and per case, from the logs under `out`."""
    run = read_run(out)
    budget = run["protocol"]["budget"]
    policies = {}
    for policy in run["policies"]:
        records = ResultLog(out / policy / "trials.jsonl").records()
        trials = [r["result"] for r in records.values() if r["ok"]]
        crashed = {job: r for job, r in records.items() if not r["ok"]}
        cases = {}
        for index, case in enumerate(run["protocol"]["cases"]):
            mine = [t for t in trials if t["case"] == case]
            crashed_here = sum(1 for job in crashed if job // TRIAL_STRIDE == index)
            cases[case] = figures(mine, budget, crashed_here)
        policies[policy] = {
            "all": figures(trials, budget, len(crashed)),
            "cases": cases,
            "crashed": {str(j): r["error"] for j, r in crashed.items()},
            "memory": memory_of(list(records.values())),
            "wall_s": sum(r.get("wall_s", 0.0) for r in records.values()),
            "motions_histogram": motions_histogram(trials, budget),
        }
    return {
        "protocol": run["protocol"],
        "policies": policies,
        "weights": run.get("weights"),
        "weights_digest": run.get("weights_digest"),
    }


def motions_histogram(trials: list[dict[str, Any]], budget: int) -> dict[str, int]:
    """Successful trials by their number of motions ("1" .. budget), and the failures."""
    counts = Counter(str(t["motions"]) for t in trials if t["success"])
    return {
        **{str(m): counts.get(str(m), 0) for m in range(1, budget + 1)},
        "failed": sum(1 for t in trials if not t["success"]),
    }


def _pct(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{100 * value:.1f}"


def markdown(summary: dict[str, Any]) -> str:
    lines = [
        "| policy | case | trials | SR % [95% Wilson] | motions/success | motions, all | grasps lifting one object % "
        "| pushes/trial | strikes on descent | failures |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for policy, block in summary["policies"].items():
        rows = [("all", block["all"])] + (list(block["cases"].items()) if len(block["cases"]) > 1 else [])
        for case, f in rows:
            failures = ", ".join(f"{k} {v}" for k, v in f["failures"].items()) or "-"
            lines.append(
                f"| {policy} | {Path(case).stem if case != 'all' else 'all'} | {f['trials']} | "
                f"{_pct(f['sr'])} [{_pct(f['sr_low'])}, {_pct(f['sr_high'])}] | "
                f"{f['motions_per_success']:.2f} | {f['motions_all']:.2f} | {_pct(f['grasp_success'])} | "
                f"{f['pushes_per_trial']:.2f} | {f.get('strikes_on_descent', 0)} | {failures} |"
            )
    lines.append("")
    for policy, block in summary["policies"].items():
        memory = block.get("memory") or {}
        workers = ", ".join(
            f"{w['rss_first_mb']:.0f} -> {w['rss_last_mb']:.0f} MB over {w['trials']}"
            for w in memory.get("workers", [])
        )
        if workers:
            lines.append(
                f"- {policy}: worker memory (RSS after the first and the last trial) {workers}; "
                f"trial compute {block.get('wall_s', 0.0) / 3600:.2f} h"
            )
    return "\n".join(lines) + "\n"


def write_summary(out: Path) -> dict[str, Any]:
    summary = summarise(out)
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "summary.md", markdown(summary))
    plot_summary(summary, out)
    plot_motions(summary, out)
    return summary


def read_run(out: Path) -> dict[str, Any]:
    """OUT/run.json, refused with its name when it is not one this command wrote."""
    path = out / "run.json"
    expected = "the run.json python -m ge_drake.benchmark run writes"
    text = read_text(path, expected)
    try:
        run = json.loads(text)
    except json.JSONDecodeError as error:
        raise BenchmarkError(f"{path}:{error.lineno}: not valid JSON ({error.msg}); expected {expected}") from None
    if (
        not isinstance(run, dict)
        or not isinstance(run.get("protocol"), dict)
        or not isinstance(run.get("policies"), list)
        or "trials" not in run["protocol"]
    ):
        raise BenchmarkError(f"{path}: is not a benchmark run; expected {expected}")
    return run
