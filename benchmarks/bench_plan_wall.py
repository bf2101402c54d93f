"""`python -m ge_drake.plan`'s wall time per frame (issue 29: at most 1 s, decision plus
trajectory), on saved d415 frames of seeded scenes, in one process as a user's loop runs it
(the first call, which loads the weights and builds the arm's models, is timed apart).

    python benchmarks/bench_plan_wall.py --frames 15 --out benchmarks/results/plan-wall.json

Per frame: the command's whole wall (reading the files, the decision, the trajectory, its
files and check, the picture) and its own stage times (decision.json's wall_s): "decision
plus trajectory" is the perception, the policy's stages and the trajectory, without the picture.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from ge_drake.core.config import Config, with_camera
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.perception.frame_files import save_frame
from ge_drake.plan import main as plan_main
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import camera_frame
from ge_drake.sim.station import StationCache
from ge_drake.study.stats import summary

OBJECT_COUNTS = (10, 15, 20)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=15)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    cache = StationCache(with_camera(Config(), "d415"))
    folder = Path(tempfile.mkdtemp())
    frames = []
    for k in range(args.frames):
        spec = random_scene(OBJECT_COUNTS[k % 3], 650000 + k)
        station = cache.for_scene(spec)
        prepare_scene(station, spec)
        save_frame(folder / f"frame_{k}", camera_frame(station, spec))
        frames.append((folder / f"frame_{k}", spec.target.label))
    rows = []
    for k, (frame, target) in enumerate([frames[0], *frames]):
        out = folder / f"plan_{k}"
        started = time.perf_counter()
        code = plan_main(["--frame", str(frame), "--target", target, "--out", str(out)])
        wall = time.perf_counter() - started
        # A frame whose target the scene buried is refused in one line (exit 2): not timed.
        record = out / "decision.json"
        stages = json.loads(record.read_text()).get("wall_s", {}) if code == 0 and record.is_file() else {}
        rows.append({"first_call": k == 0, "returncode": code, "wall_s": wall, "stages_s": stages})
    timed = [r for r in rows[1:] if r["stages_s"]]
    figures_refused = sum(not r["stages_s"] for r in rows[1:])
    core = [sum(v for key, v in r["stages_s"].items() if key != "picture") for r in timed]
    figures = {
        "first_call_wall_s": rows[0]["wall_s"],
        "frames_refused": figures_refused,
        "wall_s": summary([r["wall_s"] for r in timed]),
        "decision_and_trajectory_s": summary(core),
        "stages_s": {key: summary([r["stages_s"].get(key, 0.0) for r in timed]) for key in timed[0]["stages_s"]},
        "machine": platform.processor() or platform.machine(),
    }
    atomic_write_json(args.out, {"figures": figures, "rows": rows})
    print(json.dumps({k: v for k, v in figures.items() if k != "stages_s"}, indent=1))
    print({key: round(s["p50"], 3) for key, s in figures["stages_s"].items()}, np.round(core, 3).tolist())


if __name__ == "__main__":
    main()
