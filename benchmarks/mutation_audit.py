"""Mutation audit: break one claim at a time in a copy of the package and check that a fast test
fails. Exits 1 if any mutation survives.

    python benchmarks/mutation_audit.py            # every mutation (about 1.5 minutes)
    python benchmarks/mutation_audit.py --only export

Each copy sits beside the repository (so that tests reading ../shared still find it) and is
removed afterwards; the tests run with PYTHONPATH at the copy, subprocesses included.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


MUTATIONS = (
    Mutation("model check removed from sct_grasp_policy", "ge_drake/policy.py",
             "               if model_checked else None)", "               if False else None)",
             ("tests/test_collision.py",)),
    Mutation("the fallback hands on the unchecked baseline grasp", "ge_drake/policy.py",
             "    if checker is None:\n        return Decision(grasp.primitive",
             "    if True:\n        return Decision(grasp.primitive", ("tests/test_collision.py",)),
    Mutation("every exported sample +0.05 rad on shoulder_pan", "ge_drake/export.py",
             "        events = [dict(e) for e in action.gripper_events]",
             "        q = q + np.array([0.05, 0, 0, 0, 0, 0])\n        events = [dict(e) for e in action.gripper_events]",
             ("tests/test_export.py",)),
    Mutation("arm_collisions_at always returns []", "ge_drake/station/queries.py",
             "    plant = station.plant\n    plant_context = plant.GetMyMutableContextFromRoot(snapshot)",
             "    return []\n    plant = station.plant\n    plant_context = plant.GetMyMutableContextFromRoot(snapshot)",
             ("tests/test_export.py",)),
    Mutation("export check skips the key-pose comparison", "ge_drake/export.py",
             "        check_key_poses(path.name, t, q, action.get(\"key_poses\", []), plant, context)\n", "",
             ("tests/test_export.py",)),
    Mutation("peer-preset Ry(90 deg) frame correction removed", "ge_drake/scene.py",
             "    if SHAPES[shape].peer_prerotate_y90:", "    if False:",
             ("tests/test_scene.py", "tests/test_perception.py")),
    Mutation("heightmap columns shifted by 3 cells", "ge_drake/perception.py",
             "    row, col = workspace.cells_of_xy(p_W[:, 0], p_W[:, 1])\n",
             "    row, col = workspace.cells_of_xy(p_W[:, 0], p_W[:, 1])\n    col = col + 3\n",
             ("tests/test_perception.py",)),
    Mutation("SCT never tests the -x finger", "ge_drake/generators.py",
             "                         & (centre - finger_b > cfg.grasp_height_diff_m))", "                         )",
             ("tests/test_generators.py", "tests/test_collision.py")),
    Mutation("a module imports from a floor above it", "ge_drake/generators.py",
             "from .primitives import PrimitiveConfig\n",
             "from .primitives import PrimitiveConfig\nfrom .episode import StationCache  # noqa\n",
             ("tests/test_layers.py",)),
    Mutation("the grasp judge removes everything that rose", "ge_drake/execution.py",
             "    held = [k for k in held if k in risen] if closed_on_something else []",
             "    held = risen if closed_on_something else []", ("tests/test_execution.py",)),
)


def run(mutation: Mutation) -> tuple[bool, str, float]:
    """(caught, the last line pytest printed, seconds)."""
    copy = Path(tempfile.mkdtemp(prefix=".mutation-audit-", dir=REPO.parent))
    try:
        for name in ("ge_drake", "tests", "models"):
            shutil.copytree(REPO / name, copy / name)
        shutil.copy(REPO / "pyproject.toml", copy / "pyproject.toml")
        path = copy / mutation.path
        text = path.read_text()
        if mutation.old not in text:
            return False, f"anchor not found in {mutation.path}: the mutation needs updating", 0.0
        path.write_text(text.replace(mutation.old, mutation.new, 1))
        start = time.perf_counter()
        env = {**os.environ, "PYTHONPATH": str(copy)}
        result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                                 *mutation.tests], cwd=copy, env=env, capture_output=True, text=True)
        last = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else result.stderr.strip()
        return result.returncode == 1, last, time.perf_counter() - start
    finally:
        shutil.rmtree(copy, ignore_errors=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default="", help="run the mutations whose name contains this")
    args = parser.parse_args()
    survivors = 0
    for mutation in MUTATIONS:
        if args.only not in mutation.name:
            continue
        caught, last, seconds = run(mutation)
        survivors += not caught
        print(f"{'caught ' if caught else 'SURVIVED'}  {mutation.name}  [{' '.join(mutation.tests)}: {last}; "
              f"{seconds:.0f} s]", flush=True)
    return 1 if survivors else 0


if __name__ == "__main__":
    raise SystemExit(main())
