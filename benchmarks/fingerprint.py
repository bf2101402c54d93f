"""Fingerprints of seeded episodes, to show that a restructuring changed no result: SHA-256 of
the plant's positions after each action, of every step's heightmaps and masks, and of each
exported CSV (the retiming, which a change may mean to alter, is fingerprinted apart).

    python benchmarks/fingerprint.py --out /tmp/before.json
    python benchmarks/fingerprint.py --out /tmp/after.json --compare /tmp/before.json

Same machine, same seeds: Drake is bit-identical, so any difference is a change of behaviour.
`--compare` prints each differing entry and exits 1 if there is one (`--ignore-export` leaves the
exported files out, for a change that retimes them on purpose).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.scene import random_scene
from ge_drake.core.scene_files import load_case, load_preset
from ge_drake.planning.baselines import baseline_policy, sct_grasp_policy
from ge_drake.planning.policy import DEFAULT_WEIGHTS, make_policy
from ge_drake.sim.episode import run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.station import StationCache

PEER = Path(__file__).resolve().parents[2] / "shared" / "peer_cases" / "gi_coordination"


def digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def episodes():
    yield "random10-seed1-baseline", random_scene(10, 1), baseline_policy
    yield "random10-seed4-baseline", random_scene(10, 4), baseline_policy
    yield "random20-seed2-baseline", random_scene(20, 2), baseline_policy
    yield "random15-seed7004-sct", random_scene(15, 7004), sct_grasp_policy
    yield "case-stacked_on_target-baseline", load_case("stacked_on_target"), baseline_policy
    # GE-Grasp itself: generators, model check, evaluators, the conditional-greedy rule; the
    # oracle's check (`ge_oracle`, named `ge` before issue 28's switch: the keys kept it).
    yield "random15-seed7004-ge", random_scene(15, 7004), make_policy("ge_oracle", DEFAULT_WEIGHTS)
    yield "case-hemmed_in-ge", load_case("hemmed_in"), make_policy("ge_oracle", DEFAULT_WEIGHTS)
    if PEER.is_dir():
        yield "gi-coordination-04-sct", load_preset(PEER / "coordination-04.txt"), sct_grasp_policy


def fingerprint_episode(cache: StationCache, spec, policy) -> dict:
    from ge_drake.export.limits import ExportError
    from ge_drake.export.writers import export_episode

    states: list[str] = []

    def executor(station, spec_, decision):
        outcome = execute(station, spec_, decision)
        states.append(digest(station.plant.GetPositions(station.plant_context)))
        return outcome

    with tempfile.TemporaryDirectory() as tmp:
        steps = Path(tmp) / "steps"
        record = run_episode(cache, spec, max_motions=3, out_dir=steps, policy=policy, executor=executor)
        step_hashes = []
        for path in sorted(steps.glob("step_*.npz")):
            data = np.load(path)
            step_hashes.append({key: digest(data[key]) for key in sorted(data.files)})
        exported: dict = {}
        try:
            export_episode(cache.station, record, Path(tmp) / "export")
            for path in sorted((Path(tmp) / "export").glob("action_*.csv")):
                exported[path.name] = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        except ExportError as error:
            exported["refused"] = str(error)
    actions = [{k: a[k] for k in ("primitive", "pixel", "angle_rad", "outcome", "reason")} for a in record.actions]
    for action, full in zip(actions, record.actions):
        if "decision" in full:  # GEPolicy's log of its stages, less the wall-clock times
            action["decision"] = {k: v for k, v in full["decision"].items() if k != "wall_s"}
    return {
        "states_after_actions": states,
        "steps": step_hashes,
        "actions": actions,
        "result": {k: record.result[k] for k in ("success", "motions", "stop_reason")},
        "export": exported,
    }


def differences(a: dict, b: dict, path: str = "", ignore: tuple[str, ...] = ()) -> list[str]:
    if any(path.endswith(f"/{key}") for key in ignore):
        return []
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            out += differences(a.get(key), b.get(key), f"{path}/{key}", ignore)
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{path}[{i}]", ignore)]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--compare", type=Path, default=None, help="a fingerprint file to compare with")
    parser.add_argument("--ignore-export", action="store_true", help="leave the exported files out of --compare")
    args = parser.parse_args()
    cache = StationCache(Config())
    result = {name: fingerprint_episode(cache, spec, policy) for name, spec, policy in episodes()}
    atomic_write_json(args.out, result)
    if args.compare is None:
        return 0
    found = differences(json.loads(args.compare.read_text()), result, ignore=("export",) if args.ignore_export else ())
    print("\n".join(found) if found else f"identical: {len(result)} episodes")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
