"""`python -m ge_drake.plan` (issue 29, the decision part): the action from a real camera's files,
the same as the episode's decision on that frame; and every bad input refused with one line."""

import json
import shutil

import cv2
import numpy as np
import pytest
import yaml

from conftest import run_cli
from ge_drake.core.scene import random_scene
from ge_drake.perception.frame_files import save_frame
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import camera_frame


@pytest.fixture(scope="module")
def saved(cache, tmp_path_factory):
    """A settled 10-object scene's frame in real-camera files, and its target color."""
    spec = random_scene(10, 11)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    folder = save_frame(tmp_path_factory.mktemp("frame") / "frame_00", camera_frame(station, spec))
    return folder, spec.target.label


def test_plan_writes_the_decision_its_key_poses_a_picture_and_the_arms_files(saved, tmp_path):
    """The decision, and its trajectory for the UR5e: starting at --q-start, passing `export
    check`, the flange at each key pose where the plan put the tool."""
    folder, target = saved
    q_start = [0.2, -1.5, 0.1, -1.6, 0.05, 0.3]
    result = run_cli(
        "plan", "--frame", folder, "--target", target, "--out", tmp_path, "--q-start", *q_start, "--gain", 500
    )
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "decision.json").read_text())
    action = record["action"]
    assert action["primitive"] in ("grasp", "push") and record["trajectory"]["q_start"] == q_start
    rows = np.loadtxt(tmp_path / "ur5e" / "action_00.csv", delimiter=",", skiprows=1)
    assert np.allclose(rows[0, 1:7], q_start, atol=1e-9) and np.allclose(rows[0, 7:], 0.0, atol=1e-6)
    assert "lookahead_time=0.1, gain=500)" in (tmp_path / "ur5e" / "action_00.script").read_text()
    checked = run_cli("export", "check", tmp_path / "ur5e")
    assert checked.returncode == 0 and checked.stdout.strip().endswith("ok"), checked.stdout + checked.stderr
    index = json.loads((tmp_path / "ur5e" / "index.json").read_text())
    from ge_drake.core.gripper import RG2

    for planned, written in zip(record["key_poses_X_BT"], index["actions"][0]["key_poses"]):
        X_BF = np.asarray(written["X_BF"])
        p_BT = X_BF[:3, :3] @ np.asarray(RG2.p_GT) + X_BF[:3, 3]
        assert written["name"] == planned["name"] and np.linalg.norm(p_BT - planned["xyz"]) < 1e-3
    names = [k["name"] for k in record["key_poses_X_BT"]]
    assert names[:2] in (["pregrasp", "grasp"], ["push_pre", "push_start"])
    # The tool points down (z_T = -z_B) above the table at every key pose.
    assert all(abs(abs(k["rpy"][0]) - np.pi) < 1e-6 and k["xyz"][2] > 0 for k in record["key_poses_X_BT"])
    assert (tmp_path / "decision.png").stat().st_size > 10_000
    assert result.stdout.startswith(action["primitive"])


def write_png(path, image) -> None:
    assert cv2.imwrite(str(path), image)


def test_a_start_posture_in_the_table_is_refused_with_the_decision_and_its_times_kept(saved, tmp_path):
    """The forearm pointing down from a level upper arm lies in the table: the decision stands,
    the trajectory is refused with one line naming the part and the table, exit 1, and
    decision.json keeps the decision, the error and how long the trajectory stage took."""
    folder, target = saved
    result = run_cli("plan", "--frame", folder, "--target", target, "--out", tmp_path, "--q-start", 0, 0, 1.57, 0, 0, 0)
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert "would touch the table at t = 0.00 s (moving from --q-start)" in result.stderr.strip().splitlines()[-1]
    record = json.loads((tmp_path / "decision.json").read_text())
    assert record["action"]["primitive"] in ("grasp", "push") and "the table" in record["trajectory"]["error"]
    assert record["wall_s"]["trajectory"] > 0 and not (tmp_path / "ur5e" / "index.json").exists()


def broken(folder, tmp_path, name: str):
    """A copy of the frame's folder with one input spoiled as `name` says; extra arguments."""
    copy = shutil.copytree(folder, tmp_path / "frame")
    depth = cv2.imread(str(copy / "depth.png"), cv2.IMREAD_UNCHANGED)
    info = yaml.safe_load((copy / "camera_info.yaml").read_text())
    if name == "sizes":
        write_png(copy / "depth.png", depth[:-8])
    elif name == "unit":  # metres written as millimetres: a thousand times too near
        np.save(copy / "depth.npy", depth.astype(np.float64))
        return copy, ["--depth", copy / "depth.npy", "--rgb", copy / "color.png"]
    elif name == "no_intrinsics":
        (copy / "camera_info.yaml").unlink()
    elif name == "bad_intrinsics":
        info["camera_matrix"]["data"] = [0.0] * 9
        (copy / "camera_info.yaml").write_text(yaml.safe_dump(info))
    elif name == "intrinsics_size":
        info["image_width"] = 640
        (copy / "camera_info.yaml").write_text(yaml.safe_dump(info))
    elif name == "looks_away":  # the camera moved a metre sideways: the table leaves the view
        pose = yaml.safe_load((copy / "camera_pose.yaml").read_text())
        pose["X_WC"][0][3] += 1.0
        (copy / "camera_pose.yaml").write_text(yaml.safe_dump(pose))
    elif name == "bad_pose":
        (copy / "camera_pose.yaml").write_text("X_BC: [[1, 0], [0, 1]]\n")
    elif name == "not_an_image":
        (copy / "color.png").write_bytes(b"not a png")
    elif name == "q_start":
        return copy, ["--frame", copy, "--q-start", 0, -1.5, 0, -1.5, 0, 9]
    elif name == "gain":
        return copy, ["--frame", copy, "--gain", 5]
    return copy, []


BAD = [
    ("q_start", r"--q-start: joint 5 = 9.0000 rad outside the UR5e's limits"),
    ("gain", r"--gain: 5.0; expected 100 to 2000 \(servoj's range\)"),
    ("sizes", r"--depth .*depth.png: 400 x 392 pixels but --rgb is 400 x 400; expected frames of the same size"),
    ("unit", r"--depth .*depth.npy: median depth .* m with --depth-scale 1, but the table is 0.50 m from the camera"),
    ("no_intrinsics", r"--camera-info .*camera_info.yaml: not found"),
    ("bad_intrinsics", r"--camera-info .*: camera_matrix .*; expected 9 finite numbers with positive focal lengths"),
    ("intrinsics_size", r"--camera-info .*: 640 x 400 pixels but the frames are 400 x 400"),
    ("looks_away", r"--camera-pose .*: puts [1-5] of the workspace's 4 corners and center outside the image"),
    ("bad_pose", r"--camera-pose .*: no camera pose in it; expected X_BC: a 4 x 4 matrix"),
    ("not_an_image", r"--rgb .*color.png: not an 8-bit color image"),
]


@pytest.mark.parametrize("name,message", BAD, ids=[b[0] for b in BAD])
def test_plan_refuses_bad_input_with_one_line(saved, tmp_path, name, message):
    import re

    folder, target = saved
    copy, extra = broken(folder, tmp_path, name)
    if extra and extra[0] == "--frame":
        args = extra
    elif extra:  # the files named one by one
        args = [*extra, "--camera-info", copy / "camera_info.yaml", "--camera-pose", copy / "camera_pose.yaml"]
    else:
        args = ["--frame", copy]
    result = run_cli("plan", *args, "--target", target, "--out", tmp_path / "out")
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]), lines
    assert not (tmp_path / "out" / "decision.json").exists()


def test_plan_refuses_a_target_not_in_view_naming_those_in_view_and_takes_any_rgb(cache, tmp_path):
    from ge_drake.core.blocks import TARGET_COLORS
    from ge_drake.core.config import Config
    from ge_drake.perception.perceive import observation_from_frame

    spec = random_scene(3, 12)  # three objects: most colors are not in view
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    frame, config = camera_frame(station, spec), Config()
    folder = save_frame(tmp_path / "frame", frame)
    cells = {c: observation_from_frame(frame, c, config.workspace).target_mask.sum() for c in TARGET_COLORS}
    absent = [c for c, n in cells.items() if n == 0]
    assert absent, cells
    result = run_cli("plan", "--frame", folder, "--target", absent[0], "--out", tmp_path / "out")
    assert result.returncode == 2
    line = result.stderr.strip()
    assert f"--target {absent[0]}: no {absent[0]} object in the workspace's view; expected a color in view:" in line
    assert all(c in line for c, n in cells.items() if n >= 10)
    # Named by its RGB instead: the same object; a color that is neither is refused in one line.
    from ge_drake.core.blocks import LABEL_COLORS
    from ge_drake.perception.masks import iou

    shown = max(cells, key=cells.get)
    by_rgb = observation_from_frame(frame, "{},{},{}".format(*LABEL_COLORS[shown]), config.workspace).target_mask
    assert iou(by_rgb, observation_from_frame(frame, shown, config.workspace).target_mask) > 0.8
    result = run_cli("plan", "--frame", folder, "--target", "magenta", "--out", tmp_path / "out2")
    assert result.returncode == 2 and result.stderr.strip().startswith(
        "error: --target: 'magenta'; expected a target color"
    )


def test_the_planned_arm_is_checked_against_the_perceived_scene_at_every_sample():
    """`export.clearance`: over an empty table a planned grasp touches nothing; a block where the
    open gripper passes during the free move from --q-start, or where the elbow is during the
    action, is found at its sample; one where the gripper closes is the grasp's own business."""
    from ge_drake.core.config import DEFAULT_CONFIG
    from ge_drake.export.clearance import arm_contact
    from ge_drake.export.limits import ur5e_limits
    from ge_drake.export.planned import plan_action
    from ge_drake.planning.fcl_scene import scene_from_boxes
    from ge_drake.planning.primitives import plan_grasp
    from ge_drake.sim.station import Q_HOME, make_control_plant

    ws = DEFAULT_CONFIG.workspace
    action = plan_action(plan_grasp((112, 112), 0.3, np.zeros((224, 224)), ws), Q_HOME, ur5e_limits())
    path, free_end = action.joint_trajectory, float(action.key_poses[0]["t"])
    assert arm_contact(path, free_end, scene_from_boxes([], ws)) is None
    plant, tool = make_control_plant()
    context = plant.CreateDefaultContext()

    def point(row, frame_name, offset=(0.0, 0.0, 0.0)):
        plant.SetPositions(context, row[1:])
        return tuple(plant.GetFrameByName(frame_name).CalcPoseInWorld(context).multiply(np.asarray(offset)))

    cube = (0.04, 0.04, 0.04)
    moving = path[np.searchsorted(path[:, 0], free_end / 2)]
    contact = arm_contact(path, free_end, scene_from_boxes([(cube, point(moving, "flange", (0, 0, 0.12)))], ws))
    assert contact is not None and contact.part.startswith("rg2_") and contact.t_s <= free_end and contact.owner == 0
    grasping = path[np.searchsorted(path[:, 0], action.key_poses[1]["t"])]  # at the grasp key pose
    assert (
        arm_contact(path[path[:, 0] > free_end], free_end, scene_from_boxes([(cube, point(grasping, "tool"))], ws))
        is None
    )
    action_only = path[path[:, 0] > free_end]
    contact = arm_contact(action_only, free_end, scene_from_boxes([(cube, point(grasping, "forearm_link"))], ws))
    assert contact is not None and contact.t_s > free_end and ("forearm" in contact.part or "upper_arm" in contact.part)
