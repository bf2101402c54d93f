"""Makes tests/data/crosscheck_scenes.json: the settled poses of the crosscheck test's seeded
scenes (random_scene(10, 100 + k) for k < 20, dropped and settled in the station), so that the
test checks the SCT against the exact checker on them without simulating 20 drops. One scene is
settled again by the test and must match its pin exactly: remake the pins after any change to
the simulation (the test says so).

    python tests/data/make_crosscheck_scenes.py
"""

from __future__ import annotations

import json
from pathlib import Path

from pydrake.math import RollPitchYaw

from ge_drake.core.config import Config
from ge_drake.sim.station import StationCache
from ge_drake.sim.episode import prepare_scene
from ge_drake.core.scene import random_scene

OUT = Path(__file__).resolve().parent / "crosscheck_scenes.json"
SCENES, OBJECTS, SEED = 20, 10, 100


def settled_poses(cache: StationCache, k: int) -> dict:
    spec = random_scene(OBJECTS, SEED + k)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    poses = station.object_poses()
    return {"k": k, "name": spec.name, "target_index": spec.target_index,
            "objects": [{"shape": o.shape, "label": o.label, "rgb": list(o.rgb),
                         "xyz": [float(v) for v in X.translation()],
                         "rpy": [float(v) for v in RollPitchYaw(X.rotation()).vector()]}
                        for o, X in zip(spec.objects, poses)]}


def main() -> int:
    cache = StationCache(Config())
    scenes = [settled_poses(cache, k) for k in range(SCENES)]
    OUT.write_text(json.dumps({"objects": OBJECTS, "seed": SEED, "scenes": scenes}, indent=1) + "\n")
    print(f"{OUT}: {len(scenes)} scenes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
