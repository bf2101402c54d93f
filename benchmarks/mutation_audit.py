"""Mutation audit: break one claim at a time in a copy of the package and check that a fast test
fails. Exits 1 if any mutation survives.

    python benchmarks/mutation_audit.py            # every mutation (about 20 minutes)
    python benchmarks/mutation_audit.py --only export

The mutations after the first ten are the breaks that the replaced and new tests of issue 26
were shown to catch (each names the tests that must fail; the tests before them passed on it).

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
    also: tuple[tuple[str, str, str], ...] = ()  # more edits: (path, old, new)


MUTATIONS = (
    Mutation(
        "model check removed from sct_grasp_policy",
        "ge_drake/planning/baselines.py",
        "MODEL_CHECK_CLEARANCE_M) if model_checked else None",
        "MODEL_CHECK_CLEARANCE_M) if False else None",
        ("tests/test_collision.py",),
    ),
    Mutation(
        "the fallback hands on the unchecked baseline grasp",
        "ge_drake/planning/baselines.py",
        "    if checker is None:\n        return Decision(grasp.primitive",
        "    if True:\n        return Decision(grasp.primitive",
        ("tests/test_collision.py",),
    ),
    # After the retiming (which resamples the executed joints): the offset reaches every file.
    Mutation(
        "every exported sample +0.05 rad on shoulder_pan",
        "ge_drake/export/writers.py",
        '    validate(f"{name}.csv", t, q, qd, limits)\n',
        '    validate(f"{name}.csv", t, q, qd, limits)\n    q = q + np.array([0.05, 0, 0, 0, 0, 0])\n',
        ("tests/test_export.py",),
    ),
    Mutation(
        "arm_collisions_at always returns []",
        "ge_drake/sim/station/queries.py",
        "    plant = station.plant\n    plant_context = plant.GetMyMutableContextFromRoot(snapshot)",
        "    return []\n    plant = station.plant\n    plant_context = plant.GetMyMutableContextFromRoot(snapshot)",
        ("tests/test_export.py",),
    ),
    Mutation(
        "export check skips the key-pose comparison",
        "ge_drake/export/checks.py",
        '        check_key_poses(name, t, q, action["key_poses"], plant, context)\n',
        "",
        ("tests/test_export.py",),
    ),
    Mutation(
        "peer-preset Ry(90 deg) frame correction removed",
        "ge_drake/core/scene_files.py",
        "    if SHAPES[shape].peer_prerotate_y90:",
        "    if False:",
        ("tests/test_scene.py", "tests/test_perception.py"),
    ),
    Mutation(
        "heightmap columns shifted by 3 cells",
        "ge_drake/perception/heightmaps.py",
        "    row, col = workspace.cells_of_xy(p_W[:, 0], p_W[:, 1])\n",
        "    row, col = workspace.cells_of_xy(p_W[:, 0], p_W[:, 1])\n    col = col + 3\n",
        ("tests/test_perception.py",),
    ),
    Mutation(
        "SCT never tests the -x finger",
        "ge_drake/planning/generators.py",
        "(center - finger_a > cfg.grasp_height_diff_m) & (center - finger_b > cfg.grasp_height_diff_m)",
        "(center - finger_a > cfg.grasp_height_diff_m)",
        ("tests/test_generators.py", "tests/test_collision.py"),
    ),
    Mutation(
        "a module imports from a floor above it",
        "ge_drake/planning/generators.py",
        "from ge_drake.planning.primitives import PrimitiveConfig\n",
        "from ge_drake.planning.primitives import PrimitiveConfig\n"
        "from ge_drake.sim.episode import StationCache  # noqa\n",
        ("tests/test_layers.py",),
    ),
    Mutation(
        "the grasp judge removes everything that rose",
        "ge_drake/sim/grasp_judge.py",
        "    held = [k for k in held if k in risen] if closed_on_something else []",
        "    held = risen if closed_on_something else []",
        ("tests/test_execution.py",),
    ),
    # ---- issue 26: the replaced and new tests, each with a break it catches
    Mutation(
        "the model check ignores its 3 mm clearance",
        "ge_drake/planning/candidates.py",
        "station, obs.depth_heightmap_m, settings.clearance_m, target if",
        "station, obs.depth_heightmap_m, 0.0, target if",
        (
            "tests/test_policy.py::test_model_checked_mode_scores_only_candidates_drakes_geometry_passes",
            "tests/test_collision.py::test_the_3mm_clearance_changes_the_verdict_on_a_block_2mm_from_a_finger",
        ),
    ),
    Mutation(
        "the policy's pushes skip the model check",
        "ge_drake/planning/candidates.py",
        "    pushes = pushes.subset(np.flatnonzero(checker.check(pushes))) if len(pushes) else pushes",
        "    pushes = pushes",
        ("tests/test_policy.py::test_model_checked_mode_scores_only_candidates_drakes_geometry_passes",),
    ),
    Mutation(
        "the swept parts are not grown by the clearance",
        "ge_drake/planning/model_check.py",
        "            size[:2] += 2 * clearance_m",
        "            size[:2] += 0 * clearance_m",
        ("tests/test_collision.py::test_the_3mm_clearance_changes_the_verdict_on_a_block_2mm_from_a_finger",),
    ),
    Mutation(
        "the summary's Wilson interval at 90%, not 95%",
        "ge_drake/study/summary.py",
        "    low, high = wilson_interval(len(wins), n)",
        "    low, high = wilson_interval(len(wins), n, 0.90)",
        ("tests/test_benchmark.py::test_a_small_run_reports_what_its_trial_log_holds_and_a_rerun_runs_nothing",),
    ),
    Mutation(
        "each policy's trials draw their own scenes",
        "ge_drake/study/benchmark.py",
        "        spec = self.protocol.scene(job, self.config)",
        "        spec = self.protocol.scene(job + len(self.policy), self.config)",
        ("tests/test_benchmark.py::test_two_policies_logs_hold_the_same_scenes_trial_by_trial",),
    ),
    Mutation(
        "random scenes depend on the process's string hashing",
        "ge_drake/core/scene.py",
        "    rng = np.random.default_rng(seed)",
        "    rng = np.random.default_rng(seed + hash(str(seed)) % 1000)",
        (
            "tests/test_benchmark.py::test_a_trial_gives_the_same_record_in_another_process",
            "tests/test_execution.py::test_the_same_episode_in_two_processes_writes_the_same_files",
        ),
    ),
    Mutation(
        "the policy's sampling is not seeded",
        "ge_drake/planning/policy.py",
        "        self.rng = np.random.default_rng(seed)",
        "        self.rng = np.random.default_rng()",
        ("tests/test_execution.py::test_the_same_episode_in_two_processes_writes_the_same_files",),
    ),
    Mutation(
        "the exported velocity column 10% slower than the positions",
        "ge_drake/export/retiming.py",
        "    velocities = np.array([path.EvalDerivative(x, 1)[:n_joints, 0] for x in tau]) * tau_dot[:, None]",
        "    velocities = np.array([path.EvalDerivative(x, 1)[:n_joints, 0] for x in tau]) * tau_dot[:, None] * 0.9",
        ("tests/test_export.py::test_limits_hold_on_every_exported_sample_by_finite_differences",),
    ),
    Mutation(
        "export check lets the URScript differ by 5e-6 rad",
        "ge_drake/export/checks.py",
        "SCRIPT_TOLERANCE_RAD = 2e-6",
        "SCRIPT_TOLERANCE_RAD = 5e-6",
        ("tests/test_export.py::test_check_refuses_every_hand_corrupted_file",),
    ),
    Mutation(
        "export check lets the ROS 2 YAML differ by 1e-8",
        "ge_drake/export/ros2_file.py",
        "YAML_TOLERANCE_RAD = 2e-9",
        "YAML_TOLERANCE_RAD = 1e-8",
        ("tests/test_export.py::test_check_refuses_every_hand_corrupted_file",),
    ),
    Mutation(
        "export check lets the RG2 width differ by 0.2 mm",
        "ge_drake/export/checks.py",
        "WIDTH_TOLERANCE_MM = 0.06",
        "WIDTH_TOLERANCE_MM = 0.2",
        ("tests/test_export.py::test_check_refuses_every_hand_corrupted_file",),
    ),
    Mutation(
        "export check lets a key pose be 4 mm off",
        "ge_drake/export/checks.py",
        "KEY_POSE_TOLERANCE_M = 1e-3",
        "KEY_POSE_TOLERANCE_M = 4e-3",
        ("tests/test_export.py::test_check_rejects_a_joint_column_shifted_in_every_row",),
    ),
    Mutation(
        "export check allows a jump of 1.7 samples' travel",
        "ge_drake/export/limits.py",
        "    for row, joint in zip(*np.nonzero(step > limits.velocity * period * 1.5 + 1e-9)):",
        "    for row, joint in zip(*np.nonzero(step > limits.velocity * period * 1.7 + 1e-9)):",
        ("tests/test_export.py::test_check_rejects_a_jump",),
    ),
    Mutation(
        "export check gives the joint limits 5 mrad of slack",
        "ge_drake/export/limits.py",
        "    for row, joint in zip(*np.nonzero((q < limits.lower) | (q > limits.upper))):",
        "    for row, joint in zip(*np.nonzero((q < limits.lower - 0.005) | (q > limits.upper + 0.005))):",
        ("tests/test_export.py::test_check_rejects_a_limit_violation",),
    ),
    Mutation(
        "the collector writes its log only when its pool ends",
        "ge_drake/core/jobs.py",
        "                del in_flight[future]\n                _record(log, record, on_record)",
        "                del in_flight[future]\n                held.append(record)",
        ("tests/test_collect.py::test_a_collector_killed_mid_run_and_restarted_ends_with_the_same_samples",),
        also=(
            ("ge_drake/core/jobs.py", "    in_flight: dict = {}\n", "    in_flight: dict = {}\n    held = []\n"),
            (
                "ge_drake/core/jobs.py",
                "        pool.shutdown(wait=True, cancel_futures=True)\n",
                "        pool.shutdown(wait=True, cancel_futures=True)\n        for record in held:\n"
                "            _record(log, record, on_record)\n",
            ),
        ),
    ),
    Mutation(
        "the observation cache never compares fingerprints",
        "ge_drake/learning/dataset.py",
        '            if observation_fingerprint(obs) != sample["observed"]:',
        "            if False:",
        ("tests/test_collect.py::test_a_tampered_fingerprint_is_reported_by_the_cache",),
    ),
    Mutation(
        "the validation split hashes another string",
        "ge_drake/learning/dataset.py",
        'f"ge_drake.episode/{episode}"',
        'f"ge_drake.episodes/{episode}"',
        ("tests/test_collect.py::test_the_split_is_by_episode_and_pinned",),
    ),
    Mutation(
        "run_episode builds a station before checking its inputs",
        "ge_drake/run_episode.py",
        "        config = load_config(args.config)\n",
        "        config = load_config(args.config)\n        StationCache(config).for_scene(random_scene(1, 0))\n",
        ("tests/test_bad_input.py::test_each_bad_input_is_refused_in_one_line",),
    ),
    Mutation(
        "heightmap cells rounded, not floored",
        "ge_drake/core/config.py",
        "        col = np.floor((np.asarray(x) - self.x_min_m) / self.resolution_m).astype(np.int64)",
        "        col = np.round((np.asarray(x) - self.x_min_m) / self.resolution_m).astype(np.int64)",
        ("tests/test_perception.py::test_a_single_cube_fills_exactly_the_cells_of_its_footprint_over_the_whole_map",),
    ),
    Mutation(
        "the station's differential IK at a tenth of the joint speed",
        "ge_drake/sim/station/model.py",
        "    v_max = control_plant.GetVelocityUpperLimits()",
        "    v_max = 0.1 * control_plant.GetVelocityUpperLimits()",
        ("tests/test_execution.py::test_diff_ik_reaches_every_top_down_grasp_pose_over_the_workspace",),
    ),
    Mutation(
        "the strike detector never reports a strike",
        "ge_drake/sim/execution.py",
        "        struck |= any(a in finger_bodies and b in block_bodies for a, b in _touching_pairs(station))",
        "        struck |= False",
        (
            "tests/test_execution.py::test_the_strike_detector_reports_a_finger_landing_on_a_block_and_not_a_free_descent",
        ),
    ),
    Mutation(
        "GE-Grasp without its blocker rule by default",
        "ge_drake/planning/policy.py",
        "    blocker_aware: bool = True",
        "    blocker_aware: bool = False",
        (
            "tests/test_execution.py::test_run_episode_on_its_defaults_tells_the_quick_starts_story_and_its_export_passes_check",
        ),
    ),
    Mutation(
        "notebook 05 draws the interval's low end as the success rate",
        "notebooks_exported/05_results.py",
        '    sr = np.array([summary["policies"][p]["all"]["sr"] for p in policies]) * 100',
        '    sr = np.array([summary["policies"][p]["all"]["sr_low"] for p in policies]) * 100',
        ("tests/test_notebooks.py::test_05_bars_are_the_committed_benchmarks_success_rates",),
    ),
    Mutation(
        "a mesh's cached pieces are never read",
        "ge_drake/core/meshes.py",
        '    if not (folder / "pieces.npz").is_file():',
        "    if True:",
        ("tests/test_meshes.py::test_the_decomposition_is_made_once_and_then_read_from_the_cache",),
    ),
    Mutation(
        "the pieces' recipe changed without remaking tests/data/mesh_cache",
        "ge_drake/core/meshes.py",
        "DECOMPOSITION_VERSION = 2",
        "DECOMPOSITION_VERSION = 3",
        ("tests/test_meshes.py::test_the_shipped_pieces_are_the_ones_the_recipe_names",),
    ),
    Mutation(
        "random drops from 0.11 m, the crosscheck's pins not remade",
        "ge_drake/core/config.py",
        "    drop_height_m: float = 0.1",
        "    drop_height_m: float = 0.11",
        ("tests/test_crosscheck.py::test_the_pinned_scenes_are_what_the_station_settles_today",),
    ),
    Mutation(
        "the grasp evaluator's card describes another training run",
        "models/evaluators/fast/grasp/card.json",
        '  "train_samples": 4007,',
        '  "train_samples": 4008,',
        ("tests/test_evaluators.py::test_the_shipped_evaluators_card_matches_its_files_and_the_dataset",),
    ),
)


def run(mutation: Mutation) -> tuple[bool, str, float]:
    """(caught, the last line pytest printed, seconds)."""
    copy = Path(tempfile.mkdtemp(prefix=".mutation-audit-", dir=REPO.parent))
    try:
        for name in ("ge_drake", "tests", "models", "data", "notebooks_exported", "benchmarks"):
            shutil.copytree(REPO / name, copy / name, ignore=shutil.ignore_patterns("cache", "__pycache__"))
        shutil.copy(REPO / "pyproject.toml", copy / "pyproject.toml")
        for where, old, new in ((mutation.path, mutation.old, mutation.new), *mutation.also):
            path = copy / where
            text = path.read_text()
            if old not in text:
                return False, f"anchor not found in {where}: the mutation needs updating", 0.0
            path.write_text(text.replace(old, new, 1))
        start = time.perf_counter()
        env = {**os.environ, "PYTHONPATH": str(copy)}
        result = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-x", "-n", "0", "-p", "no:cacheprovider", *mutation.tests],
            cwd=copy,
            env=env,
            capture_output=True,
            text=True,
        )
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
        print(
            f"{'caught ' if caught else 'SURVIVED'}  {mutation.name}  [{' '.join(mutation.tests)}: {last}; "
            f"{seconds:.0f} s]",
            flush=True,
        )
    return 1 if survivors else 0


if __name__ == "__main__":
    raise SystemExit(main())
