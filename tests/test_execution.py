"""Primitives carried out by the simulated UR5e: grasps lift, pushes push, diff IK reaches.

Which test guards which claim (benchmarks/mutation_audit.py breaks each in a copy):
- only the object between the pads leaves the scene, what rose with it falls back:
  `test_a_grasp_removes_only_the_object_between_the_pads_and_the_rest_falls_back` and
  `test_the_same_grasp_on_the_resting_block_lifts_it_and_leaves_the_target`.
"""

import json
import re

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from conftest import run_cli
from ge_drake.core.blocks import BLOCK_SHAPES, LABEL_COLORS
from ge_drake.core.config import Workspace
from ge_drake.core.decisions import Decision
from ge_drake.core.gripper import RG2
from ge_drake.core.scene import ObjectSpec, SceneSpec, random_scene, resting_z_m
from ge_drake.planning.baselines import baseline_policy
from ge_drake.planning.primitives import PrimitiveConfig, plan_grasp
from ge_drake.sim.episode import prepare_scene, run_episode
from ge_drake.sim.execution import execute, solve_ik
from ge_drake.sim.observe import observe
from ge_drake.sim.outcomes import Failure

RESTING = {name: RotationMatrix() for name in BLOCK_SHAPES}
RESTING["tile"] = RotationMatrix.MakeYRotation(np.pi / 2)


def lone_block(shape: str, x: float, y: float, yaw: float) -> SceneSpec:
    R = RotationMatrix.MakeZRotation(yaw) @ RESTING[shape]
    obj = ObjectSpec(
        shape, "red", LABEL_COLORS["red"], (x, y, resting_z_m(shape, R) + 0.001), tuple(RollPitchYaw(R).vector())
    )
    return SceneSpec("case", f"lone-{shape}", (obj,), 0)


@pytest.mark.slow
def test_isolated_blocks_of_every_shape_are_lifted_by_a_center_grasp(cache):
    rng = np.random.default_rng(11)
    results = []
    for shape in BLOCK_SHAPES:
        for _ in range(3):
            x, y = rng.uniform(-0.62, -0.38), rng.uniform(-0.12, 0.12)
            spec = lone_block(shape, x, y, rng.uniform(-np.pi, np.pi))
            station = cache.for_scene(spec)
            prepare_scene(station, spec)
            obs = observe(station, spec)
            outcome = execute(station, spec, baseline_policy(obs), obs.depth_heightmap_m)
            results.append((shape, outcome.lifted_target, outcome.reason))
    rate = np.mean([lifted for _, lifted, _ in results])
    assert rate >= 0.95, [r for r in results if not r[1]]


def test_grasp_over_empty_table_is_reported_failed(cache):
    spec = lone_block("cube", -0.68, 0.18, 0.0)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    outcome = execute(station, spec, Decision("grasp", (112, 112), 0.0), obs.depth_heightmap_m)
    assert outcome.outcome == "failed" and not outcome.lifted_target
    assert outcome.failure is Failure.FINGERS_CLOSED_FULLY and outcome.reason == "fingers_closed_fully"
    assert outcome.joint_trajectory.shape[1] == 7 and len(outcome.joint_trajectory) > 100


def _settle_and_grasp_target(cache, spec: SceneSpec):
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    outcome = execute(station, spec, baseline_policy(obs), obs.depth_heightmap_m)
    return np.array([X.GetAsMatrix4() for X in station.object_poses()]), outcome


def test_a_scene_plays_out_bit_identically_whatever_the_process_ran_before(cache):
    spec, other = random_scene(6, 3), random_scene(8, 11)
    poses, outcome = _settle_and_grasp_target(cache, spec)
    _settle_and_grasp_target(cache, other)  # leaves the clock off the plant's step grid
    poses_again, outcome_again = _settle_and_grasp_target(cache, spec)
    assert np.array_equal(poses, poses_again)
    assert (outcome.reason, outcome.grip_time_s) == (outcome_again.reason, outcome_again.grip_time_s)
    assert np.array_equal(outcome.joint_trajectory, outcome_again.joint_trajectory)


def test_planners_are_looked_up_by_kind_and_key_poses_by_name():
    from ge_drake.planning.primitives import planner_for

    ws = Workspace()
    flat = np.zeros((ws.cells, ws.cells), np.float32)
    with pytest.raises(ValueError, match=r"unknown primitive 'poke'; expected one of \['edge_push', 'grasp', 'push'\]"):
        planner_for("poke")
    grasp = planner_for("grasp")((100, 100), 0.3, flat, ws)
    push = planner_for("push")((100, 100), 0.3, flat, ws)
    assert grasp.key_pose_in_role("lift_end").name == "lift" and push.key_pose_in_role("approach").name == "push_pre"
    assert grasp.key_pose("grasp_closed").t > grasp.key_pose("grasp").t
    with pytest.raises(KeyError, match="push plan has no key pose 'lift'"):
        push.key_pose("lift")


def test_the_free_stretch_of_a_descent_ends_its_clearance_above_the_highest_block_in_reach():
    ws, cfg = Workspace(), PrimitiveConfig()
    heightmap = np.zeros((ws.cells, ws.cells))
    heightmap[100:125, 100:125] = 0.05  # a 5 cm block, 5 cells from the grasp's center
    plan = plan_grasp((95, 95), 0.0, heightmap, ws, cfg)
    pregrasp, grasp = plan.key_poses[:2]
    z_free = pregrasp.X_WT.translation()[2] - plan.free_descent_s / grasp.t * cfg.approach_height_m
    assert z_free - RG2.tool_above_fingertip_m == pytest.approx(0.05 + cfg.free_space_clearance_m)
    far = plan_grasp((20, 20), 0.0, heightmap, ws, cfg)  # nothing in reach: only the clearance of the table
    assert far.free_descent_s > plan.free_descent_s
    heightmap[100:125, 100:125] = 0.15  # a tower beside the grasp: no free stretch at all
    assert plan_grasp((95, 95), 0.0, heightmap, ws, cfg).free_descent_s == 0.0


def test_a_kinematic_stretch_of_descent_is_in_the_recorded_trajectory(cache):
    spec = lone_block("cube", -0.5, 0.0, 0.3)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    decision = baseline_policy(obs)
    plan = plan_grasp(decision.pixel, decision.angle_rad, obs.depth_heightmap_m, station.config.workspace)
    outcome = execute(station, spec, decision, obs.depth_heightmap_m)
    assert plan.free_descent_s > 0.1 and outcome.lifted_target
    t, q = outcome.joint_trajectory[:, 0], outcome.joint_trajectory[:, 1:]
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert np.allclose(q[0], solve_ik(station, plan.key_poses[0].X_WT), atol=1e-6)
    # IK samples every 3 cm, then the simulation, from rest: no jump in between, and no joint
    # faster than the UR5e's pi rad/s.
    assert np.abs(np.diff(q, axis=0)).max() < 0.1
    assert (np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]).max() < np.pi
    assert outcome.sim_time_s == pytest.approx(outcome.key_poses[-1]["t"] - plan.free_descent_s, abs=1e-3)


def slab_across_target(x0: float = -0.50, y0: float = 0.0) -> SceneSpec:
    """A red long block lying along y; a grey slab lying across its top (along x), off its
    center toward +y, so that a grasp at the target's -y end closes on the target alone."""
    R_lying = RotationMatrix(RollPitchYaw(np.pi / 2, 0.0, 0.0))
    target = ObjectSpec(
        "long_block",
        "red",
        LABEL_COLORS["red"],
        (x0, y0, resting_z_m("long_block", R_lying) + 0.0005),
        (np.pi / 2, 0.0, 0.0),
    )
    slab = ObjectSpec("slab", "block", LABEL_COLORS["block"], (x0, y0 + 0.01, 0.05 + 0.0125 + 0.001), (0.0, 0.0, 0.0))
    return SceneSpec("case", "slab-across-target", (target, slab), 0)


def _grasp_at(cache, spec: SceneSpec, xy: tuple[float, float], angle_rad: float = 0.0):
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    pixel = station.config.workspace.pixel_of_xy(*xy)
    return station, execute(station, spec, Decision("grasp", pixel, angle_rad), obs.depth_heightmap_m)


def test_a_grasp_removes_only_the_object_between_the_pads_and_the_rest_falls_back(cache):
    spec = slab_across_target()
    station, outcome = _grasp_at(cache, spec, (-0.50, -0.035))  # the target's end, clear of the slab
    assert outcome.outcome == "success" and outcome.lifted_target, outcome.reason
    assert outcome.held_objects == [0] and outcome.fell_back == [1]  # the slab rode up on it
    target, slab = station.blocks.active
    assert not target.in_scene and slab.in_scene
    slab_z = station.plant.EvalBodyPoseInWorld(station.plant_context, slab.body).translation()[2]
    assert slab_z < 0.02  # fell back onto the table (a lying slab's center is 1.25 cm up)


def test_the_same_grasp_on_the_resting_block_lifts_it_and_leaves_the_target(cache):
    spec = slab_across_target()
    station, outcome = _grasp_at(cache, spec, (-0.50, 0.01))  # the slab's center, jaws on its ends
    assert outcome.outcome == "success" and not outcome.lifted_target
    assert outcome.lifted_object == 1 and outcome.held_objects == [1] and outcome.fell_back == []
    assert station.blocks.active[0].in_scene and not station.blocks.active[1].in_scene


def test_two_blocks_side_by_side_between_the_pads_are_held_together(cache):
    y0 = 0.02
    red = ObjectSpec("cube", "red", LABEL_COLORS["red"], (-0.5255, y0, 0.0255), (0.0, 0.0, 0.0))
    grey = ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.4745, y0, 0.0255), (0.0, 0.0, 0.0))
    spec = SceneSpec("case", "pair", (red, grey), 0)
    station, outcome = _grasp_at(cache, spec, (-0.50, y0))  # jaws along x, around both cubes
    assert outcome.held_objects == [0, 1] and not outcome.lifted_target
    assert outcome.failure is Failure.TARGET_LIFTED_WITH_ANOTHER and outcome.stop_episode
    assert outcome.reason == f"target_lifted_with_another: {outcome.held_objects}"
    assert not any(o.in_scene for o in station.blocks.active)


@pytest.mark.parametrize("neighbour_x, struck", [(0.060, True), (0.120, False)])
def test_the_strike_detector_reports_a_finger_landing_on_a_block_and_not_a_free_descent(cache, neighbour_x, struck):
    """README: the strike detector counts a finger pad touching a block before the close. A
    cube 6 cm from the target along the jaw axis sits under the fully open right finger (its
    center 61.5 mm out): struck. The same cube 12 cm away: a free descent, and the target lifted."""
    target = ObjectSpec("cube", "red", LABEL_COLORS["red"], (-0.5, 0.0, 0.0255), (0.0, 0.0, 0.0))
    block = ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.5 + neighbour_x, 0.0, 0.0255), (0.0, 0.0, 0.0))
    station, outcome = _grasp_at(cache, SceneSpec("case", f"strike-{neighbour_x}", (target, block), 0), (-0.5, 0.0))
    assert outcome.struck_on_descent is struck, outcome.reason
    if not struck:
        assert outcome.lifted_target, outcome.reason


def test_ik_returns_the_solution_nearest_q_near(cache):
    """solve_ik pulls toward q_near, not toward a fixed seed: the same tool pose reached with
    wrist 3 a full turn away (a different joint solution, the same pose) stays there."""
    station = cache.station or cache.for_scene(lone_block("cube", -0.5, 0.0, 0.0))
    ws = station.config.workspace
    flat = np.zeros((ws.cells, ws.cells), np.float32)
    for pixel, angle in (((60, 60), 0.3), ((160, 120), 2.0), ((112, 200), 1.1)):
        X_WT = plan_grasp(pixel, angle, flat, ws).key_poses[0].X_WT
        q = solve_ik(station, X_WT)
        assert q is not None
        q_turned = q.copy()
        q_turned[5] += -2 * np.pi if q[5] > 0 else 2 * np.pi
        near = solve_ik(station, X_WT, q_near=q_turned + 0.02)
        assert np.abs(near - q_turned).max() < 0.05, (pixel, near - q_turned)


def test_push_moves_a_lone_cube_by_push_length_less_the_gap(cache):
    x0, y0 = -0.50, 0.02
    spec = lone_block("cube", x0, y0, 0.0)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = station.config.workspace
    start_x = x0 - 0.025 - 0.03 - 0.012  # fingers' front face 3 cm before the cube's face
    row, col = ws.pixel_of_xy(start_x, y0)
    start_xy = ws.xy_of_pixel(row, col)
    gap = (x0 - 0.025) - (start_xy[0] + 0.012)
    before = station.object_poses()[0].translation()
    outcome = execute(station, spec, Decision("push", (row, col), 0.0), obs.depth_heightmap_m)
    after = station.object_poses()[0].translation()
    assert outcome.outcome == "done", outcome.reason
    moved = after - before
    assert moved[0] == pytest.approx(0.10 - gap, abs=0.01)
    assert abs(moved[1]) < 0.01


def test_diff_ik_reaches_every_top_down_grasp_pose_over_the_workspace(cache):
    """The station's own differential IK (the integrator in its diagram, with its parameters),
    stepped alone from each pre-grasp to its grasp pose."""
    station = cache.station or cache.for_scene(lone_block("cube", -0.5, 0.0, 0.0))
    diff_ik = station.diff_ik
    context = diff_ik.CreateDefaultContext()
    simulator = Simulator(diff_ik, context)
    ws = station.config.workspace
    flat = np.zeros((ws.cells, ws.cells), np.float32)
    worst = 0.0
    for row in np.linspace(2, ws.cells - 3, 4).astype(int):
        for col in np.linspace(2, ws.cells - 3, 4).astype(int):
            for angle in np.arange(16) * np.pi / 16:
                plan = plan_grasp((row, col), angle, flat, ws)
                q_pre = solve_ik(station, plan.key_poses[0].X_WT)
                assert q_pre is not None, (row, col, angle)
                X_grasp = plan.key_poses[1].X_WT
                context.SetTime(0.0)
                diff_ik.SetPositions(context, q_pre)
                diff_ik.GetInputPort("X_AE_desired").FixValue(context, X_grasp)
                simulator.Initialize()
                simulator.AdvanceTo(0.6)  # the descent takes 0.3 s
                X = diff_ik.ForwardKinematics(context)
                worst = max(worst, float(np.linalg.norm(X.translation() - X_grasp.translation())))
    assert worst < 1e-3


def test_an_episode_whose_policy_finds_no_target_ends_cleanly_with_its_reason(cache):
    def executor(*_):
        raise AssertionError("nothing may be executed without a decision")

    spec = lone_block("cube", -0.5, 0.0, 0.0)
    record = run_episode(cache, spec, max_motions=3, out_dir=None, policy=lambda *_: None, executor=executor)
    assert record.actions == []
    assert record.result["success"] is False and record.result["motions"] == 0
    assert record.result["stop_reason"].startswith("no_action")


def test_run_episode_on_its_defaults_tells_the_quick_starts_story_and_its_export_passes_check(default_runs):
    """The quick start's episode, as the README tells it: one line naming random-10-seed0, GE-Grasp
    with the shipped weights (every action carries its decision) first lifting a neighbour out
    of the target's way, then the target; files for every step; an export that `export check`
    accepts (the baseline's grasp at seed 0 once put the gripper housing inside a block)."""
    folder = default_runs[0]
    stdout = (folder / "stdout.txt").read_text()
    assert re.search(
        r"^random-10-seed0: target .*; SUCCESS after 2 motion\(s\) \[grasp:success, grasp:success\]", stdout, re.M
    ), stdout
    checked = run_cli("export", "check", folder / "export")
    assert checked.returncode == 0 and "agree; ok" in checked.stdout, checked.stdout + checked.stderr
    record = json.loads((folder / "episode.json").read_text())
    target = record["scene"]["target"]["index"]
    first, second = record["actions"]
    assert first["primitive"] == "grasp" and not first["lifted_target"]
    assert first["lifted_object"] is not None and first["lifted_object"] != target, "a neighbour first"
    assert second["primitive"] == "grasp" and second["lifted_target"] and second["lifted_object"] == target
    assert record["result"]["success"] and all(a["decision"]["rule"] for a in record["actions"])
    assert record["result"]["motions"] == len(record["actions"]) == 2
    for action in record["actions"]:
        assert {
            "primitive",
            "pixel",
            "angle_rad",
            "outcome",
            "reason",
            "sim_time_s",
            "wall_time_s",
            "key_poses",
        } <= set(action)
    for k in range(record["result"]["motions"] + 1):  # one before every action, and one after the last
        step = np.load(folder / f"step_{k:02d}.npz")
        assert step["color_heightmap"].shape == (224, 224, 3)
        assert step["depth_heightmap"].dtype == np.float32
        assert step["target_mask"].dtype == bool


def without_wall_times(value):
    if isinstance(value, dict):
        return {k: without_wall_times(v) for k, v in value.items() if "wall" not in k}
    if isinstance(value, list):
        return [without_wall_times(v) for v in value]
    return value


def test_the_same_episode_in_two_processes_writes_the_same_files(default_runs):
    """Bit-identical per seed across processes: two interpreters ran the quick start's episode at
    once; every step_KK.npz is the same bytes, and episode.json the same but for wall times."""
    a, b = default_runs
    steps = sorted(p.name for p in a.glob("step_*.npz"))
    assert len(steps) >= 3 and steps == sorted(p.name for p in b.glob("step_*.npz"))
    for name in steps:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    first, second = (json.loads((f / "episode.json").read_text()) for f in (a, b))
    assert without_wall_times(first) == without_wall_times(second)
    assert first["actions"][0]["wall_time_s"] != second["actions"][0]["wall_time_s"], "wall times are real"
