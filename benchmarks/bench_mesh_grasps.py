"""The baseline on each test mesh alone: five grasps per mesh (one motion each, the mesh turned by
0, 37, 74, 111 and 148 degrees and moved 1 cm each time), with Wilson intervals.

    python benchmarks/bench_mesh_grasps.py --out benchmarks/results/mesh-grasps.json

This was a test (at least four in five per mesh) until the suite reached its 6-minute bound: it
cost 43 s of worker time. The suite keeps one grasp per mesh (tests/test_meshes.py); the rate is
measured here. The scenes are the tests' own (`tests/test_meshes.py::single`), so both read one
definition of each mesh's scale and upright pose.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

from tqdm import tqdm

from ge_drake.core.files import atomic_write_json

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

YAWS_DEG = (0, 37, 74, 111, 148)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()

    from ge_drake.planning.baselines import baseline_policy
    from ge_drake.sim.episode import run_episode
    from ge_drake.sim.execution import execute
    from ge_drake.study.stats import wilson_interval
    from test_meshes import SCALES, mesh_station, single

    stations = mesh_station()
    rows = []
    for name in tqdm(sorted(SCALES), desc="meshes"):
        outcomes = []
        for trial, yaw in enumerate(YAWS_DEG):
            spec = single(name, yaw_deg=yaw, xy=(-0.5 + 0.01 * trial, 0.01 * trial))
            started = time.perf_counter()
            record = run_episode(stations, spec, max_motions=1, out_dir=None, policy=baseline_policy, executor=execute)
            outcomes.append(
                {"yaw_deg": yaw, "lifted": bool(record.result["success"]), "seconds": time.perf_counter() - started}
            )
        wins = sum(o["lifted"] for o in outcomes)
        low, high = wilson_interval(wins, len(outcomes))
        rows.append({"mesh": name, "lifted": wins, "trials": len(outcomes), "wilson95": [low, high], "each": outcomes})
        print(f"{name}: {wins}/{len(outcomes)} [{100 * low:.0f}, {100 * high:.0f}]")
    machine = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    command = " ".join(sys.argv)
    atomic_write_json(args.out, {"date": time.strftime("%Y-%m-%d"), **machine, "command": command, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
