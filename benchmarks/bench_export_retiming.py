"""Export retiming: the exported duration of each action that needed retiming, with TOPP-RA
(`export.retime_toppra`: only the parts too fast for the UR5e slow down) against the uniform
slow-down it replaced (the whole action slowed by the smallest factor that meets the limits,
repeated up to 8 times), on the same executed trajectories.

    python benchmarks/bench_export_retiming.py --episodes 12 --out benchmarks/results/export-retiming.json

Episodes: seeded 10- and 20-object clutter (seed k, objects 10 or 20 alternating), the baseline
policy, up to 3 motions; every executed action is exported at 500 Hz.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial
from tqdm import tqdm

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.export.limits import ExportError, ur5e_limits, validate
from ge_drake.export.retiming import retime_factor, retime_toppra, smooth_executed
from ge_drake.planning.baselines import baseline_policy
from ge_drake.sim.episode import run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.station import StationCache
from ge_drake.study.stats import summary

RATE_HZ = 500


# The uniform time-scaling the export used before TOPP-RA: the comparison's baseline.
def resample(t: np.ndarray, q: np.ndarray, qd: np.ndarray, rate_hz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic Hermite through the executed samples (positions and velocities), at rate_hz."""
    t = np.asarray(t, float)
    keep = np.r_[True, np.diff(t) > 1e-9]
    t, q, qd = t[keep], q[keep], qd[keep]
    trajectory = PiecewisePolynomial.CubicHermite(t, q.T, qd.T)
    n = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-6)) + 1
    times = t[0] + np.arange(n) / rate_hz
    positions = np.array([trajectory.value(s)[:, 0] for s in times])
    velocities = np.array([trajectory.EvalDerivative(s, 1)[:, 0] for s in times])
    return times - t[0], positions, velocities


def uniform_retime(t, q, qd, limits):
    """The previous rule: slow the whole action uniformly until both limits hold."""
    period, total = 1.0 / RATE_HZ, 1.0
    for _ in range(8):
        factor = retime_factor(q, qd, period, limits)
        if factor <= 1.0:
            break
        t, q, qd = resample(t * factor, q, qd / factor, RATE_HZ)
        total *= factor
    return t, q, qd, total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    cache, limits = StationCache(Config()), ur5e_limits()
    rows = []
    for k in tqdm(range(args.episodes), desc="episodes"):
        spec = random_scene(10 if k % 2 == 0 else 20, k)
        record = run_episode(cache, spec, max_motions=3, out_dir=None, policy=baseline_policy, executor=execute)
        for a, action in enumerate(record.executed):
            t, q, qd, _ = smooth_executed(action.joint_trajectory[:, 0], action.joint_trajectory[:, 1:], RATE_HZ)
            row = {
                "episode": k,
                "action": a,
                "primitive": action.primitive,
                "executed_s": float(t[-1]),
                "needs_retiming": retime_factor(q, qd, 1.0 / RATE_HZ, limits) > 1.0,
            }
            if row["needs_retiming"]:
                tu, qu, qdu, factor = uniform_retime(t, q, qd, limits)
                start = time.perf_counter()
                toppra = retime_toppra(action.joint_trajectory[:, 0], action.joint_trajectory[:, 1:], RATE_HZ, limits)
                row["toppra_wall_s"] = time.perf_counter() - start
                row.update(uniform_s=float(tu[-1]), uniform_factor=factor)
                if toppra is not None:
                    tt, qt, qdt, _ = toppra
                    row["toppra_s"] = float(tt[-1])
                    try:
                        validate("toppra", tt, qt, qdt, limits)
                        row["toppra_valid"] = True
                    except ExportError as error:
                        row["toppra_valid"], row["toppra_error"] = False, str(error)
            rows.append(row)
        atomic_write_json(args.out, {"rows": rows})
    retimed = [r for r in rows if r["needs_retiming"] and "toppra_s" in r]
    result = {
        "rows": rows,
        "summary": {
            "actions": len(rows),
            "needing_retiming": sum(r["needs_retiming"] for r in rows),
            "toppra_failed": sum(r["needs_retiming"] and "toppra_s" not in r for r in rows),
            "toppra_invalid": sum(not r.get("toppra_valid", True) for r in rows),
            "executed_s": summary(r["executed_s"] for r in retimed),
            "uniform_s": summary(r["uniform_s"] for r in retimed),
            "toppra_s": summary(r["toppra_s"] for r in retimed),
            "toppra_over_uniform": summary(r["toppra_s"] / r["uniform_s"] for r in retimed),
            "toppra_wall_s": summary(r["toppra_wall_s"] for r in retimed),
        },
    }
    atomic_write_json(args.out, result)
    print(result["summary"])


if __name__ == "__main__":
    main()
