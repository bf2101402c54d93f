"""Mesh objects: what the first load of a mesh costs (reading, the convex hull test, CoACD,
writing the cache) against a cached load, for the five test meshes, in a fresh cache folder.

    python benchmarks/bench_mesh_cache.py --out benchmarks/results/mesh-cache.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import yaml

MESH_DIR = Path(__file__).resolve().parents[1] / "tests" / "data" / "meshes"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--warm-repeats", type=int, default=5)
    args = parser.parse_args()
    os.environ["GE_DRAKE_CACHE"] = tempfile.mkdtemp(prefix="ge_drake_bench_cache_")
    from ge_drake.core.meshes import load_mesh_pieces  # after the cache folder is set

    scales = yaml.safe_load((MESH_DIR / "meshes.yaml").read_text())
    rows = []
    for name, scale in sorted(scales.items()):
        cold = load_mesh_pieces(MESH_DIR / name, scale)
        warm = [load_mesh_pieces(MESH_DIR / name, scale).seconds for _ in range(args.warm_repeats)]
        rows.append(
            {
                "mesh": name,
                "scale": scale,
                "method": cold.method,
                "pieces": len(cold.pieces),
                "extent_mm": [round(1000 * e, 1) for e in cold.extent_m],
                "first_s": cold.seconds,
                "cached_s_median": sorted(warm)[len(warm) // 2],
                "cached_s_max": max(warm),
                # the ratio tests/test_meshes.py once asserted (< 0.1): measured here, not timed in a test
                "cached_over_first": sorted(warm)[len(warm) // 2] / cold.seconds,
            }
        )
        print(
            f"{name}: {cold.method}, {len(cold.pieces)} pieces, first {cold.seconds:.2f} s, cached "
            f"{1000 * rows[-1]['cached_s_median']:.2f} ms (max {1000 * rows[-1]['cached_s_max']:.2f})"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "date": time.strftime("%Y-%m-%d"),
                "machine": platform.processor() or platform.machine(),
                "cpus": os.cpu_count(),
                "rows": rows,
            },
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
