"""Camera frames on disk (perception.frame_files) and the camera-only decision made from one: the
same heightmaps and the same decision as the episode's own, from files a real camera writes."""

import numpy as np
import pytest

from ge_drake.core.scene import random_scene
from ge_drake.export.replay import replay_in_scene
from ge_drake.perception.frame_files import load_frame, save_frame
from ge_drake.perception.frame_inputs import load_user_frame
from ge_drake.perception.heightmaps import make_heightmaps
from ge_drake.perception.perceive import observation_from_frame
from ge_drake.planning.policy import D415_WEIGHTS, PlanningContext, make_policy
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import camera_frame, observe


def scene(cache, n: int, seed: int):
    spec = random_scene(n, seed)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    return station, spec


def test_a_saved_frame_round_trips_to_the_same_heightmaps(d415, tmp_path):
    station, spec = scene(d415, 15, 3)
    frame = camera_frame(station, spec)
    loaded = load_frame(save_frame(tmp_path / "frame", frame))
    assert np.array_equal(loaded.rgb, frame.rgb[..., :3]) and np.array_equal(loaded.depth_m, frame.depth_m)
    assert loaded.camera.X_WC.IsExactlyEqualTo(frame.camera.X_WC)
    assert (loaded.camera.fx, loaded.camera.cy) == (frame.camera.fx, frame.camera.cy)
    # The depth's step travels with the camera: whole millimetres, as the file holds them.
    assert loaded.camera.depth_unit_m == frame.camera.depth_unit_m == 0.001
    ws = station.config.workspace
    folder = tmp_path / "frame"
    files = (folder / "color.png", folder / "depth.png", folder / "camera_info.yaml", folder / "camera_pose.yaml")
    assert load_user_frame(*files, 0.001, ws).camera.depth_unit_m == 0.001
    np.save(folder / "depth.npy", loaded.depth_m)  # float metres: continuous
    npy = load_user_frame(files[0], folder / "depth.npy", *files[2:], 1.0, ws)
    assert npy.camera.depth_unit_m == 0.0 and np.array_equal(npy.depth_m, loaded.depth_m)
    a = make_heightmaps(frame.rgb, frame.depth_m, None, frame.camera, ws)
    b = make_heightmaps(loaded.rgb, loaded.depth_m, None, loaded.camera, ws)
    assert np.array_equal(a.depth_heightmap_m, b.depth_heightmap_m) and np.array_equal(a.seen, b.seen)
    assert np.array_equal(a.color_heightmap, b.color_heightmap)


def test_the_ideal_cameras_float_depth_is_kept_to_the_millimetre(cache, tmp_path):
    station, spec = scene(cache, 10, 4)
    frame = camera_frame(station, spec)
    loaded = load_frame(save_frame(tmp_path / "frame", frame))
    seen = frame.depth_m > 0
    assert np.abs(loaded.depth_m[seen] - frame.depth_m[seen]).max() <= 0.0005 + 1e-7
    # The render's depth is continuous; the file's is in millimetre steps.
    assert (frame.camera.depth_unit_m, loaded.camera.depth_unit_m) == (0.0, 0.001)


@pytest.mark.slow
def test_the_decision_from_a_saved_frame_is_the_episodes_decision(d415, tmp_path):
    """ge (the camera-only planner) in the episode (given the station, reading only its configuration) and from the
    frame's files (given only the configuration) choose the same action."""
    station, spec = scene(d415, 15, 5)
    in_episode = make_policy("ge", D415_WEIGHTS, seed=0)(observe(station, spec), station, spec, None)
    loaded = load_frame(save_frame(tmp_path / "frame", camera_frame(station, spec)))
    obs = observation_from_frame(loaded, spec.target.label, station.config.workspace, station.config.perception)
    from_files = make_policy("ge", D415_WEIGHTS, seed=0)(obs, PlanningContext(station.config), None, None)
    assert from_files.primitive == in_episode.primitive and from_files.pixel == in_episode.pixel
    assert from_files.angle_rad == in_episode.angle_rad and from_files.opening_m == in_episode.opening_m
    assert from_files.score == pytest.approx(in_episode.score, abs=1e-6)
    # And `python -m ge_drake.plan` on the same files, as a user runs it.
    import json

    from conftest import run_cli

    result = run_cli("plan", "--frame", tmp_path / "frame", "--target", spec.target.label, "--out", tmp_path / "plan")
    assert result.returncode == 0, result.stderr
    action = json.loads((tmp_path / "plan" / "decision.json").read_text())["action"]
    assert (action["primitive"], tuple(action["pixel"]), action["angle_rad"]) == (
        in_episode.primitive,
        tuple(in_episode.pixel),
        in_episode.angle_rad,
    )
    assert action["value"] == pytest.approx(in_episode.score, abs=1e-6)
    # The files, driven in the station from the state the episode started from (the scene
    # settled again: bit-identical), do what the episode's own action does, the flange passing
    # each key pose within 1 mm (issue 29, part 4; bench_plan_agreement.py runs 40 scenes).
    prepare_scene(station, spec)
    replayed = replay_in_scene(station, tmp_path / "plan" / "ur5e")[0]
    assert max(replayed["closest_approach_m"]) < 1e-3, replayed["closest_approach_m"]
    prepare_scene(station, spec)
    episode = execute(station, spec, in_episode)
    if in_episode.primitive == "grasp":
        assert episode.held_objects and replayed["held_objects"] == episode.held_objects
    else:
        target = station.object_poses()[spec.target_index].translation()
        assert np.linalg.norm(np.array(replayed["object_xyz_m"][spec.target_index]) - target) < 0.01


def test_run_episode_saves_each_steps_frame_in_real_camera_formats(tmp_path):
    from conftest import run_cli

    result = run_cli(
        "run_episode", "--objects", "10", "--seed", "2", "--max-motions", "0", "--out", tmp_path, "--save-frames"
    )
    assert result.returncode == 0, result.stderr
    frame = load_frame(tmp_path / "frame_00")
    assert frame.rgb.shape[2] == 3 and frame.depth_m.dtype == np.float32 and (frame.depth_m > 0).mean() > 0.9
    refused = run_cli("run_episode", "--save-frames", "--max-motions", "0")
    assert refused.returncode == 2 and "--save-frames" in refused.stderr and "needs --out" in refused.stderr
