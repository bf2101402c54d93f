"""Exported UR5e files: consistent with UR's kinematics, inside the limits, replayable, and
corrupted files rejected with the file, the row and the limit named.

Which test guards which claim (a mutation audit broke each in a copy):
- the exported joint values put the tool where the primitive planned it (an offset on one joint
  in every sample): `test_exported_key_poses_are_where_the_primitive_planned_them`;
- `export check` catches a CSV whose joints no longer reach index.json's key poses:
  `test_check_rejects_a_joint_column_shifted_in_every_row`;
- arm overlap at a key pose is detected by the real detector, `station.arm_collisions_at`:
  `test_the_real_detector_finds_the_housing_inside_a_block_at_the_grasp_pose` and
  `test_an_action_whose_arm_overlaps_a_block_at_a_key_pose_is_refused_and_nothing_written`.
"""

import csv
import json
import re
import shutil

import numpy as np
import pytest
import yaml
from pydrake.math import RollPitchYaw, RotationMatrix

from conftest import run_cli
from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.core.config import Workspace
from ge_drake.core.decisions import Decision
from ge_drake.core.scene import ObjectSpec, SceneSpec, random_scene, resting_z_m
from ge_drake.export.checks import check_dir, read_csv
from ge_drake.export.limits import ACCELERATION_CAP_RAD_S2, VELOCITY_LIMIT_RAD_S, ExportError, ur5e_limits
from ge_drake.export.replay import replay_dir
from ge_drake.export.writers import export_episode
from ge_drake.planning.baselines import baseline_policy
from ge_drake.planning.primitives import plan_grasp
from ge_drake.sim.episode import prepare_scene, run_episode
from ge_drake.sim.execution import execute, solve_ik
from ge_drake.sim.observe import observe
from ge_drake.sim.station import arm_collisions_at, copy_scene_positions, geometry_context
from test_models import dh_forward_kinematics

# The check's tolerances as README states them (servoj within 2e-6 rad of the CSV, the ROS 2 YAML
# within 2e-9) and as the URScript writes widths (to 0.1 mm: the check allows 0.06 mm). Written
# here, not imported: a check loosened in the code must fail the refusal tests below.
SCRIPT_TOLERANCE_RAD, YAML_TOLERANCE_RAD, WIDTH_TOLERANCE_MM = 2e-6, 2e-9, 0.06


@pytest.fixture(scope="module")
def episodes(cache, tmp_path_factory):
    """Two seeded episodes of up to two motions each, recorded (step_KK.npz: what each decision
    saw) and exported. (Seed 0's second grasp closes on the target and a neighbour; seed 0's
    first grasp once put the RG2's housing inside a standing long block.)"""
    out = []
    for seed in (1, 4):
        spec = random_scene(10, seed)
        steps = tmp_path_factory.mktemp(f"episode{seed}")
        record = run_episode(cache, spec, max_motions=2, out_dir=steps, policy=baseline_policy, executor=execute)
        directory = tmp_path_factory.mktemp(f"export{seed}")
        export_episode(cache.station, record, directory)
        out.append((record, steps, directory))
    return out


@pytest.fixture(scope="module")
def exported(episodes):
    return [directory for _, _, directory in episodes]


def housing_meets_tower() -> tuple[SceneSpec, Decision]:
    """A red slab standing on its long edge, grasped across it; a standing long block beside it,
    clear of the fingers' path by 2 mm but 4 mm inside the RG2 housing's footprint, and 10 cm
    tall: at the grasp pose the housing's underside (9.5 cm up) sits inside it."""
    R_edge = RotationMatrix.MakeXRotation(np.pi / 2)
    slab = ObjectSpec(
        "slab",
        "red",
        LABEL_COLORS["red"],
        (-0.5, 0.0, resting_z_m("slab", R_edge) + 0.0005),
        tuple(RollPitchYaw(R_edge).vector()),
    )
    tower = ObjectSpec("long_block", "block", LABEL_COLORS["block"], (-0.5 + 0.039, 0.0395, 0.0505), (0, 0, 0))
    pixel = Workspace().pixel_of_xy(-0.5, 0.0)
    return SceneSpec("case", "housing-meets-tower", (slab, tower), 0), Decision("grasp", pixel, np.pi / 2)


def test_the_real_detector_finds_the_housing_inside_a_block_at_the_grasp_pose(cache):
    spec, decision = housing_meets_tower()
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    plan = plan_grasp(decision.pixel, decision.angle_rad, obs.depth_heightmap_m, station.config.workspace)
    snapshot = copy_scene_positions(station, geometry_context(station))
    hits = {k.name: arm_collisions_at(station, snapshot, solve_ik(station, k.X_WT)) for k in plan.key_poses}
    assert hits["pregrasp"] == [] and hits["lift"] == []
    assert any("long_block" in h for h in hits["grasp"]), hits


def test_an_action_whose_arm_overlaps_a_block_at_a_key_pose_is_refused_and_nothing_written(cache, tmp_path):
    spec, decision = housing_meets_tower()
    record = run_episode(cache, spec, max_motions=1, out_dir=None, policy=lambda *_: decision, executor=execute)
    assert any(c.startswith("grasp: long_block") for c in record.executed[0].key_pose_collisions)
    with pytest.raises(ExportError, match="action_00: the arm overlaps .*long_block"):
        export_episode(cache.station, record, tmp_path / "refused")
    assert not (tmp_path / "refused").exists() or not any((tmp_path / "refused").iterdir())


def planned_tool_points(action: dict, depth_heightmap_m: np.ndarray) -> dict[str, tuple[np.ndarray, float]]:
    """Where the primitive was to put the grasp point T at each key pose, and the jaw axis's
    angle, from the decision's pixel and angle and the heightmap it saw, by the rules the README
    states (not through the planner): a grasp goes to 4 cm below the surface at its pixel, at
    least 2 cm above the table, with 15 cm approach and lift; a push runs 1 cm of fingertip
    (2 cm of T) above its start cell for 0.1 m, the jaw axis across it."""
    ws = Workspace()
    pixel, angle = tuple(action["pixel"]), action["angle_rad"]
    surface = float(depth_heightmap_m[pixel])
    x, y = ws.xy_of_pixel(*pixel)
    if action["primitive"] == "grasp":
        z = max(surface - 0.04, 0.02)
        return {
            "pregrasp": (np.array([x, y, z + 0.15]), angle),
            "grasp": (np.array([x, y, z]), angle),
            "grasp_closed": (np.array([x, y, z]), angle),
            "lift": (np.array([x, y, z + 0.15]), angle),
        }
    z = surface + 0.02
    end = np.clip(
        [x + 0.1 * np.cos(angle), y + 0.1 * np.sin(angle)], [ws.x_min_m, ws.y_min_m], [ws.x_max_m, ws.y_max_m]
    )
    return {
        "push_pre": (np.array([x, y, z + 0.15]), angle + np.pi / 2),
        "push_start": (np.array([x, y, z]), angle + np.pi / 2),
        "push_end": (np.array([*end, z]), angle + np.pi / 2),
    }


# Key poses where the arm is at rest (the start, the grasp after its closing dwell) are reached
# within 2 mm; at the end of a moving segment (the descent at 0.5 m/s, the lift, a push) the
# simulated arm still lags its diff-IK target by about 6-7 mm (measured), and the recording ends
# at the lift's key time, so the exported lift ends that much short of 15 cm.
AT_REST = {"pregrasp", "grasp_closed", "push_pre"}
AT_REST_TOLERANCE_M = 0.002
MOVING_TOLERANCE_M = 0.010


def test_exported_key_poses_are_where_the_primitive_planned_them(episodes):
    """Guards the exported joint values themselves (a joint offset in every sample keeps the
    files consistent with each other, but moves the tool): the tool point of each key pose in
    index.json against the decision's pixel, height and angle, within 2 mm (at rest; 1 cm while
    moving, see above) and 0.5 deg."""
    p_FT = np.array([0.0, 0.0, 0.197, 1.0])
    checked = 0
    for record, steps, directory in episodes:
        index = json.loads((directory / "index.json").read_text())
        for k, (action, exported_action) in enumerate(zip(record.to_json()["actions"], index["actions"])):
            depth = np.load(steps / f"step_{k:02d}.npz")["depth_heightmap"]
            planned = planned_tool_points(action, depth)
            poses = {p["name"]: np.array(p["X_BF"]) for p in exported_action["key_poses"]}
            for name, (p_WT, jaw_angle) in planned.items():
                X_BF = poses[name]
                p_BT = (X_BF @ p_FT)[:3]
                tolerance = AT_REST_TOLERANCE_M if name in AT_REST else MOVING_TOLERANCE_M
                assert np.linalg.norm(p_BT - p_WT) < tolerance, (directory.name, k, name, p_BT - p_WT)
                x_axis = X_BF[:3, 0]
                turned = (np.arctan2(x_axis[1], x_axis[0]) - jaw_angle + np.pi / 2) % np.pi - np.pi / 2
                assert abs(np.degrees(turned)) < 0.5, (directory.name, k, name, np.degrees(turned))
                assert X_BF[2, 2] == pytest.approx(-1.0, abs=1e-4)  # top-down
                checked += 1
    assert checked >= 8


def test_key_poses_match_independent_forward_kinematics(exported):
    for directory in exported:
        index = json.loads((directory / "index.json").read_text())
        assert index["actions"]
        for action in index["actions"]:
            t, q, _ = read_csv(directory / action["files"]["csv"])
            for pose in action["key_poses"]:
                qk = np.array([np.interp(pose["t"], t, q[:, j]) for j in range(6)])
                T = dh_forward_kinematics(qk)
                X = np.array(pose["X_BF"])
                assert np.linalg.norm(T[:3, 3] - X[:3, 3]) < 1e-3
                cos = (np.trace(T[:3, :3].T @ X[:3, :3]) - 1) / 2
                assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 0.5


def exports_to_check(exported, default_runs) -> list:
    """The two baseline episodes' exports and the quick start's (GE-Grasp, adaptive openings)."""
    return [*exported, default_runs[0] / "export"]


def servoj_rows(script_path) -> list[list[float]]:
    lines = script_path.read_text().splitlines()
    return [
        [float(v) for v in m.group(1).split(",")] for line in lines if (m := re.search(r"servoj\(\[([^\]]*)\]", line))
    ]


def test_limits_hold_on_every_exported_sample_by_finite_differences(exported, default_runs):
    """What `servoj` follows is the positions: their finite differences (velocity, then
    acceleration) within the UR5e's limits, and the velocity column too; every servoj line and
    every ROS 2 point says what the CSV says."""
    limits = ur5e_limits()
    for directory in exports_to_check(exported, default_runs):
        check_dir(directory)  # raises on any violation
        index = json.loads((directory / "index.json").read_text())
        for action in index["actions"]:
            t, q, qd = read_csv(directory / action["files"]["csv"])
            dt = 1.0 / index["rate_hz"]
            np.testing.assert_allclose(np.diff(t), dt, atol=1e-6)
            assert np.all(q >= limits.lower - 1e-12) and np.all(q <= limits.upper + 1e-12)
            velocity = np.diff(q, axis=0) / dt
            acceleration = np.diff(velocity, axis=0) / dt
            assert np.abs(velocity).max() <= VELOCITY_LIMIT_RAD_S * 1.001, (directory.name, np.abs(velocity).max())
            assert np.abs(acceleration).max() <= ACCELERATION_CAP_RAD_S2 * 1.02, (
                directory.name,
                np.abs(acceleration).max(),
            )
            assert np.abs(qd).max() <= VELOCITY_LIMIT_RAD_S + 1e-9
            # The velocity column is the positions' derivative (servoj follows q; ROS gets both).
            assert np.abs(velocity - (qd[1:] + qd[:-1]) / 2).max() <= 0.02, (
                directory.name,
                np.abs(velocity - (qd[1:] + qd[:-1]) / 2).max(),
            )
            assert np.abs(np.diff(qd, axis=0)).max() / dt <= ACCELERATION_CAP_RAD_S2 + 1e-6
            servo = np.array(servoj_rows(directory / action["files"]["urscript"]))
            assert servo.shape == q.shape and np.abs(servo - q).max() <= SCRIPT_TOLERANCE_RAD
            points = yaml.safe_load((directory / action["files"]["ros2"]).read_text())["points"]
            assert len(points) == len(t)
            assert np.abs(np.array([p["positions"] for p in points]) - q).max() <= YAML_TOLERANCE_RAD
            assert np.abs(np.array([p["velocities"] for p in points]) - qd).max() <= YAML_TOLERANCE_RAD
            stamps = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in points])
            np.testing.assert_allclose(stamps, t, atol=1e-6)
            for kind in ("csv", "urscript", "ros2"):
                assert (directory / action["files"][kind]).is_file()
            assert {e["command"] for e in action["gripper_events"]} <= {"open", "close"}


def test_urscript_and_ros2_files_are_well_formed(exported):
    directory = exported[0]
    script = (directory / "action_00.script").read_text()
    assert script.count("servoj(") == len(read_csv(directory / "action_00.csv")[0])
    assert "movej(" in script and "def ge_rg2_set_width" in script
    message = yaml.safe_load((directory / "action_00.yaml").read_text())
    assert message["joint_names"][0] == "shoulder_pan_joint" and message["joint_names"][-1] == "wrist_3_joint"
    assert len(message["points"]) == script.count("servoj(")


@pytest.mark.slow
def test_replay_deviation_at_most_2mm(exported):
    for directory in exported:
        for result in replay_dir(directory):
            assert result["max_flange_deviation_m"] <= 0.002, result


def corrupt(directory, tmp_path, edit):
    target = tmp_path / "corrupt"
    shutil.copytree(directory, target)
    path = target / "action_00.csv"
    rows = list(csv.reader(open(path)))
    edit(rows)
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)
    result = run_cli("export", "check", target)
    assert result.returncode == 2, result.stdout
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    return result.stderr.strip()


JUMP_LIMIT_RAD = VELOCITY_LIMIT_RAD_S * 0.002 * 1.5  # export.validate: 1.5 samples' travel at the limit


def test_check_rejects_a_jump(exported, tmp_path):
    """A step 10% over the jump limit in one sample (no joint limit, no velocity column touched)."""

    def edit(rows):
        before, here = float(rows[39][1]), float(rows[40][1])
        direction = 1.0 if here >= before else -1.0
        rows[40][1] = f"{before + direction * 1.1 * JUMP_LIMIT_RAD:.9f}"  # the file's row 41 (row 1 is the header)

    error = corrupt(exported[0], tmp_path, edit)
    assert "action_00.csv" in error and "row 41" in error and "jumps" in error


def test_check_rejects_a_limit_violation(exported, tmp_path):
    upper = float(ur5e_limits().upper[2])

    def edit(rows):
        rows[30][3] = f"{upper + 1e-3:.9f}"  # the elbow 1 mrad past its limit, in the file's rows 31 and 32
        rows[31][3] = f"{upper + 1e-3:.9f}"

    error = corrupt(exported[0], tmp_path, edit)
    assert "action_00.csv" in error and "row 31" in error and "elbow_joint" in error and "limits" in error


def test_check_rejects_a_joint_column_shifted_in_every_row(exported, tmp_path):
    """Guards `export check`'s key-pose check: +0.005 rad on shoulder_pan everywhere (no jump, no
    limit) moves the tool 2-3 mm (at 0.4-0.6 m from the base's axis) from where index.json says it
    was planned: twice the 1 mm tolerance."""

    def edit(rows):
        for row in rows[1:]:
            row[1] = f"{float(row[1]) + 0.005:.9f}"

    error = corrupt(exported[0], tmp_path, edit)
    assert "action_00.csv" in error and "key pose" in error and "mm" in error


def test_check_rejects_a_missing_column(exported, tmp_path):
    def edit(rows):
        for row in rows:
            del row[12]

    error = corrupt(exported[0], tmp_path, edit)
    assert "action_00.csv" in error and "row 1" in error and "qd5" in error


def test_an_adaptive_grasp_plans_and_exports_its_own_opening():
    """A grasp opened to 70 mm: the plan opens to 70 mm, closes sooner (the pads travel 40 mm
    less), and the URScript tells the RG2 70 mm, not the full stroke."""
    from ge_drake.core.config import DEFAULT_CONFIG
    from ge_drake.core.gripper import RG2
    from ge_drake.export.writers import urscript_text
    from ge_drake.planning.primitives import plan_grasp

    ws = DEFAULT_CONFIG.workspace
    depth = np.zeros((ws.cells, ws.cells))
    depth[100:125, 100:125] = 0.05
    full = plan_grasp((112, 112), 0.0, depth, ws)
    narrow = plan_grasp((112, 112), 0.0, depth, ws, opening_m=0.07)
    assert full.initial_opening_m == RG2.max_opening_m and narrow.initial_opening_m == 0.07
    assert [e.opening_m for e in narrow.gripper_events] == [0.07, 0.0]
    saved = full.key_pose("grasp_closed").t - narrow.key_pose("grasp_closed").t
    assert saved == pytest.approx(0.04 / RG2.finger_speed_m_s)
    events = [{"t": e.t, "command": e.command, "opening_m": e.opening_m} for e in narrow.gripper_events]
    script = urscript_text("a", np.array([0.0, 1.0]), np.zeros((2, 6)), events, 0.002)
    assert "ge_rg2_set_width(70.0," in script and "ge_rg2_set_width(110.0," not in script
    with pytest.raises(ValueError, match="opening"):
        plan_grasp((112, 112), 0.0, depth, ws, opening_m=0.2)


def copy_export(directory, tmp_path):
    target = tmp_path / "copy"
    shutil.copytree(directory, target)
    return target


def refused(directory) -> str:
    with pytest.raises(ExportError) as error:
        check_dir(directory)
    return str(error.value)


def edit_text(path, edit):
    path.write_text(edit(path.read_text()))


def test_check_passes_the_export_as_written_and_names_the_three_files_agreeing(exported):
    for directory in exported:
        assert all("CSV, URScript and ROS 2 YAML agree" in line for line in check_dir(directory))


@pytest.mark.parametrize(
    "corruption, message",
    [
        ("nan_joint", "row 51: q2 is nan"),
        ("csv_cut_short", "cut short"),
        ("script_differs", "servoj differs from the CSV's row 101"),
        ("script_drops_a_sample", "servoj samples"),
        ("script_wrong_width", "RG2 width"),
        ("yaml_garbage", "not valid YAML"),
        ("yaml_differs", "points[20]: positions differ from the CSV's row 22"),
        ("yaml_acceleration", "points[30]: accelerations differ from the CSV's row 32"),
        ("yaml_binary", "not UTF-8"),
        ("index_list", "holds a list"),
        ("index_bad_rate", "rate_hz"),
        ("index_nan_key_pose", "X_BF"),
        ("index_missing_file", "listed in index.json but missing"),
        ("index_path_escape", "files"),
        ("index_garbage", "not valid JSON"),
    ],
)
def test_check_refuses_every_hand_corrupted_file(exported, tmp_path, corruption, message):
    """Each fault a controller must never receive, made by hand in one file of a good export."""
    d = copy_export(exported[0], tmp_path)
    csv_path, script, ros2, index = d / "action_00.csv", d / "action_00.script", d / "action_00.yaml", d / "index.json"

    def csv_rows(edit):
        rows = list(csv.reader(open(csv_path)))
        edit(rows)
        with open(csv_path, "w", newline="") as f:
            csv.writer(f, lineterminator="\n").writerows(rows)

    def index_edit(edit):
        data = json.loads(index.read_text())
        index.write_text(json.dumps(edit(data)))

    if corruption == "nan_joint":
        csv_rows(lambda rows: rows[50].__setitem__(3, "nan"))
    elif corruption == "csv_cut_short":
        csv_rows(lambda rows: rows.__delitem__(slice(len(rows) // 2, None)))
    elif corruption == "script_differs":
        lines = script.read_text().splitlines()
        servo = [k for k, line in enumerate(lines) if "servoj(" in line][99]
        head, rest = lines[servo].split("[", 1)
        values, tail = rest.split("]", 1)
        shifted = [float(v) for v in values.split(",")]
        shifted[2] += 2 * SCRIPT_TOLERANCE_RAD  # the elbow twice the tolerance off what the CSV says
        lines[servo] = f"{head}[{', '.join(f'{v:.6f}' for v in shifted)}]{tail}"
        script.write_text("\n".join(lines) + "\n")
    elif corruption == "script_drops_a_sample":
        lines = script.read_text().splitlines()
        servo = [k for k, line in enumerate(lines) if "servoj(" in line][10]
        script.write_text("\n".join(lines[:servo] + lines[servo + 1 :]) + "\n")
    elif corruption == "script_wrong_width":  # the first width twice the tolerance off
        edit_text(
            script,
            lambda s: re.sub(
                r"ge_rg2_set_width\(([-0-9.]+),",
                lambda m: f"ge_rg2_set_width({float(m.group(1)) + 2 * WIDTH_TOLERANCE_MM:.2f},",
                s,
                count=1,
            ),
        )
    elif corruption == "yaml_garbage":
        ros2.write_text("{[: garbage\n")
    elif corruption == "yaml_differs":  # rewritten as block YAML, as a user's tool might: read as YAML
        trajectory = yaml.safe_load(ros2.read_text())
        trajectory["points"][20]["positions"][0] += 2 * YAML_TOLERANCE_RAD
        ros2.write_text(yaml.safe_dump(trajectory))
    elif corruption == "yaml_acceleration":  # the JSON the export writes, one value changed
        head, body = ros2.read_text().split("\n", 1)
        trajectory = json.loads(body)
        trajectory["points"][30]["accelerations"][2] += 1e-3
        ros2.write_text(head + "\n" + json.dumps(trajectory) + "\n")
    elif corruption == "yaml_binary":
        ros2.write_bytes(b"\xff\xfe\x00garbage")
    elif corruption == "index_list":
        index.write_text("[1, 2, 3]")
    elif corruption == "index_bad_rate":
        index_edit(lambda data: {**data, "rate_hz": 250})
    elif corruption == "index_nan_key_pose":

        def nan_pose(data):
            data["actions"][0]["key_poses"][0]["X_BF"][0][3] = float("nan")
            return data

        index_edit(nan_pose)
    elif corruption == "index_missing_file":
        ros2.unlink()
    elif corruption == "index_path_escape":

        def escape(data):
            data["actions"][0]["files"]["csv"] = "../../etc/passwd"
            return data

        index_edit(escape)
    elif corruption == "index_garbage":
        index.write_text("{not json")
    assert message in refused(d)


def test_replay_refuses_what_check_refuses_first(exported, tmp_path):
    d = copy_export(exported[0], tmp_path)
    rows = list(csv.reader(open(d / "action_00.csv")))
    rows[5][1] = "nan"
    with open(d / "action_00.csv", "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)
    result = run_cli("export", "replay", d)
    assert result.returncode == 2 and "q0 is nan" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
