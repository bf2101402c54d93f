"""Station benchmark: settle time, render + heightmap time, and memory over many episodes.

    python benchmarks/bench_station.py --objects 10 --episodes 50 --out benchmarks/results/station-10.json

Each episode is a seeded random scene (seed = episode index) built in the one station of this
process. Prints a summary with mean, standard deviation and percentiles; writes the raw figures
as JSON (atomically, after every episode, so an interrupted run keeps what it measured and
resumes where it stopped).
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache
from ge_drake.study.stats import summary as stats


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = json.loads(args.out.read_text())["episodes"] if args.out.exists() else []
    cache = StationCache(Config())
    first_rss = None
    for seed in tqdm(
        range(len(rows), args.episodes), desc=f"{args.objects} objects", initial=len(rows), total=args.episodes
    ):
        spec = random_scene(args.objects, seed)
        station = cache.for_scene(spec)
        t_prepare = time.perf_counter()
        settle, _ = prepare_scene(station, spec)  # drop in waves, then settle
        prepare_s = time.perf_counter() - t_prepare
        t0 = time.perf_counter()
        observe(station, spec)
        render_s = time.perf_counter() - t0
        first_rss = first_rss or rss_mb()
        rows.append(
            {
                "seed": seed,
                "drop_and_settle_wall_s": prepare_s,
                "settle_wall_s": settle["wall_time_s"],
                "settle_sim_s": settle["sim_time_s"],
                "settled": settle["settled"],
                "render_heightmap_s": render_s,
                "rss_mb": rss_mb(),
                "station_rebuilds": cache.rebuilds,
            }
        )
        atomic_write_json(args.out, {"objects": args.objects, "episodes": rows})
    summary = {
        "drop_and_settle_wall_s": stats([r["drop_and_settle_wall_s"] for r in rows if "drop_and_settle_wall_s" in r]),
        "settle_wall_s": stats([r["settle_wall_s"] for r in rows]),
        "settle_sim_s": stats([r["settle_sim_s"] for r in rows]),
        "render_heightmap_ms": stats([1000 * r["render_heightmap_s"] for r in rows[1:]]),
        "settled_fraction": float(np.mean([r["settled"] for r in rows])),
        "rss_mb_first": rows[0]["rss_mb"],
        "rss_mb_last": rows[-1]["rss_mb"],
        "station_rebuilds": rows[-1]["station_rebuilds"],
    }
    atomic_write_json(args.out, {"objects": args.objects, "episodes": rows, "summary": summary})
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
