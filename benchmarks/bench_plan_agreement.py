"""`plan` on a saved frame against the episode on that frame (issue 29, part 4): on seeded scenes,
the same decision, and the planned files, replayed in the station from the same state, the same
outcome as the episode's own action.

    python benchmarks/bench_plan_agreement.py --scenes 40 --out benchmarks/results/plan-agreement.json

Per scene (random protocol, 10, 15 and 20 objects in turn, seeds 640000 + k, the d415 camera):
1. the scene settled; its camera frame saved in a real camera's formats (`save_frame`); the
   episode's decision on that frame (`ge`, the d415 weights, policy seed 0) executed by the
   station (diff IK, the grasp closed until the grip is felt);
2. `python -m ge_drake.plan --frame ... --q-start <the arm's joints>` run in this process on the
   saved frame, timed (decision, trajectory, files and picture): its decision compared;
3. the scene settled again (bit-identical: the same state the episode started from) and the
   planned files driven by `export.replay.replay_in_scene` (the joint samples as a real arm's
   controller tracks them, the gripper at the files' event times);
4. the same outcome: a grasp holds the same objects at the top of its lift; a push leaves the
   target within 1 cm of where the episode's push left it. And the flange's closest approach to
   each key pose (within 0.1 s after its time) and its deviation at the key pose's time.
Resumes from `--out` (a scene done is not rerun); the file is rewritten atomically per scene.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ge_drake.core.config import Config, with_camera
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.export.replay import replay_in_scene
from ge_drake.perception.frame_files import save_frame
from ge_drake.plan import main as plan_main
from ge_drake.planning.policy import D415_WEIGHTS, make_policy
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import camera_frame, observe
from ge_drake.sim.station import StationCache
from ge_drake.study.stats import wilson_interval

PUSH_AGREEMENT_M = 0.01
SEED_BASE = 640000
OBJECT_COUNTS = (10, 15, 20)


def one_scene(cache: StationCache, k: int, folder: Path) -> dict:
    n_objects = OBJECT_COUNTS[k % len(OBJECT_COUNTS)]
    spec = random_scene(n_objects, SEED_BASE + k)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    save_frame(folder / "frame", camera_frame(station, spec))
    q_start = station.arm_q().copy()
    obs = observe(station, spec)
    decision = make_policy("ge", D415_WEIGHTS, seed=0)(obs, station, spec, None)
    row = {"scene": k, "objects": n_objects, "seed": SEED_BASE + k}
    if decision is None or not hasattr(decision, "primitive"):
        return {**row, "episode": None}
    episode = execute(station, spec, decision, obs.depth_heightmap_m)
    target_after = station.object_poses()[spec.target_index].translation()
    row["episode"] = {
        "primitive": decision.primitive,
        "pixel": list(decision.pixel),
        "angle_rad": decision.angle_rad,
        "outcome": episode.outcome,
        "held_objects": list(episode.held_objects or []),
        "target_xyz_m": target_after.tolist(),
    }
    started = time.perf_counter()
    args = ["--frame", folder / "frame", "--target", spec.target.label, "--out", folder / "plan"]
    returncode = plan_main([str(a) for a in args] + ["--q-start", *map(str, q_start)])
    row["plan_wall_s"] = time.perf_counter() - started
    record = json.loads((folder / "plan" / "decision.json").read_text())
    planned, row["plan_stages_s"] = record.get("action"), record.get("wall_s")
    row["same_decision"] = bool(planned) and (planned["primitive"], planned["pixel"], planned["angle_rad"]) == (
        decision.primitive,
        list(decision.pixel),
        decision.angle_rad,
    )
    if returncode != 0:
        return {**row, "replay": None, "plan_returncode": returncode}
    prepare_scene(station, spec)
    replayed = replay_in_scene(station, folder / "plan" / "ur5e")[0]
    moved_m = float(np.linalg.norm(np.array(replayed["object_xyz_m"][spec.target_index]) - target_after))
    row["replay"] = {
        "held_objects": replayed["held_objects"],
        "target_moved_from_episode_m": moved_m,
        "max_deviation_at_key_times_m": replayed["max_flange_deviation_m"],
        "max_closest_approach_m": max(replayed["closest_approach_m"]),
    }
    if decision.primitive == "grasp":
        row["same_outcome"] = sorted(replayed["held_objects"]) == sorted(row["episode"]["held_objects"])
    else:
        row["same_outcome"] = moved_m <= PUSH_AGREEMENT_M
    return row


def summary(rows: list[dict]) -> dict:
    decided = [r for r in rows if r.get("episode")]
    replayed = [r for r in decided if r.get("replay")]
    same = sum(r["same_decision"] for r in decided)
    agree = sum(r["same_outcome"] for r in replayed)
    return {
        "scenes": len(rows),
        "decided": len(decided),
        "same_decision": same,
        "same_decision_wilson_95": wilson_interval(same, len(decided)) if decided else None,
        "replayed": len(replayed),
        "same_outcome": agree,
        "same_outcome_wilson_95": wilson_interval(agree, len(replayed)) if replayed else None,
        "by_primitive": {
            p: f"{sum(r['same_outcome'] for r in replayed if r['episode']['primitive'] == p)}"
            f"/{sum(r['episode']['primitive'] == p for r in replayed)}"
            for p in sorted({r["episode"]["primitive"] for r in replayed})
        },
        **{
            f"max_{key}": max((r["replay"][f"max_{key}"] for r in replayed), default=None)
            for key in ("closest_approach_m", "deviation_at_key_times_m")
        },
        "plan_wall_s": sorted(r["plan_wall_s"] for r in decided),
        # Decision plus trajectory: the frame's perception, the policy's stages, the trajectory
        # (IK, clearance, retiming, files, their check); not the picture or reading the files.
        "plan_decision_and_trajectory_s": sorted(
            sum(v for k, v in r["plan_stages_s"].items() if k != "picture") for r in decided if r.get("plan_stages_s")
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = json.loads(args.out.read_text())["rows"] if args.out.is_file() else []
    done = {r["scene"] for r in rows}
    cache = StationCache(with_camera(Config(), "d415"))
    for k in tqdm(range(args.scenes), desc="scenes", file=sys.stderr):
        if k in done:
            continue
        with tempfile.TemporaryDirectory() as folder:
            rows.append(one_scene(cache, k, Path(folder)))
        rows.sort(key=lambda r: r["scene"])
        atomic_write_json(args.out, {"summary": summary(rows), "rows": rows})
    print(json.dumps(summary(rows), indent=1))


if __name__ == "__main__":
    main()
