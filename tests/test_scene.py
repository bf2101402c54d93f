"""Scene inputs: presets in both peer formats, the YAML cases, and clear errors for bad input.

Which test guards which claim (benchmarks/mutation_audit.py breaks each in a copy):
- the peer frame correction (meshes pre-rotated by +90 deg about y):
  `test_peer_frame_correction_puts_every_non_cube_of_the_coordination_cases_where_the_mesh_was`
  and `test_peer_frame_correction_in_a_vpg_file_with_an_arch_a_long_block_and_a_prism`.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from conftest import run_cli
from ge_drake.core.blocks import SHAPES
from ge_drake.core.scene import SceneError, random_scene
from ge_drake.core.scene_files import case_names, load_case, load_preset

VPG_OUT_OF_VIEW = Path(__file__).resolve().parent / "data" / "vpg_out_of_view.txt"
VPG_ARCH_LONG_BLOCK = Path(__file__).resolve().parent / "data" / "vpg_arch_long_block.txt"
# The peer meshes the original simulator pre-rotated by +90 deg about their own y axis on import
# (../shared/peer_cases/README.md), written here apart from ge_drake.blocks on purpose.
PEER_PREROTATED = {"0.obj", "1.obj", "3.obj", "7.obj", "8.obj"}


def run_episode_cli(*args: str):
    return run_cli("run_episode", *args)


def test_grasping_invisible_preset_applies_the_frame_correction(peer_cases):
    spec = load_preset(peer_cases / "gi_coordination" / "coordination-00.txt")
    assert spec.target.label == "red" and spec.target.shape == "cylinder"
    assert len(spec.objects) == 5


def test_all_coordination_cases_load(peer_cases):
    for path in sorted((peer_cases / "gi_coordination").glob("*.txt")):
        spec = load_preset(path)
        assert spec.target.label != "block"


def test_vpg_format_skips_parked_lines_and_takes_the_target_index(tmp_path):
    path = tmp_path / "case.txt"
    path.write_text(
        "objects/blocks/4.obj 0.1 0.2 0.3 -0.5 0.0 0.026 0 0 0\n"
        "objects/blocks/6.obj 0.9 0.9 0.9 -0.6 0.1 -0.5 0 0 0\n"
        "objects/blocks/8.obj 0.0 1.0 0.0 -0.4 -0.1 0.026 0 0 0\n"
    )
    spec = load_preset(path, target_index=2)
    assert len(spec.objects) == 2 and spec.target.shape == "cylinder"
    assert spec.target.rgb == (0, 255, 0)
    assert any("parked" in note for note in spec.notes)


def test_every_builtin_case_loads_and_has_one_target():
    names = case_names()
    assert len(names) >= 8
    for name in names:
        spec = load_case(name)
        assert spec.target.label != "block", name
        assert spec.description


def test_random_scene_is_seeded_and_follows_the_protocol():
    a, b = random_scene(15, 3), random_scene(15, 3)
    assert a == b
    labels = [o.label for o in a.objects]
    assert labels[:7] == ["red", "orange", "yellow", "green", "blue", "indigo", "violet"]
    assert labels[7:] == ["block"] * 8
    assert random_scene(15, 4) != a
    xy = np.array([o.p_WO[:2] for o in a.objects])
    assert xy[:, 0].min() >= -0.624 and xy[:, 0].max() <= -0.376


BAD_PRESETS = [
    ("block 4.obj -0.5 0.0\n", ":1", "expected 8 fields"),
    ("block 4.obj -0.5 0.0 0.03 0 0 0\nred 4.obj -0.5 zero 0.03 0 0 0\n", ":2", "expected"),
    ("block 5.obj -0.5 0.0 0.03 0 0 0\n", ":1", "unknown mesh"),
    ("purple 4.obj -0.5 0.0 0.03 0 0 0\n", ":1", "unknown label"),
    ("red 4.obj 0.5 0.0 0.03 0 0 0\n", ":1", "outside the workspace"),
]


@pytest.mark.parametrize("text, line, message", BAD_PRESETS)
def test_bad_preset_lines_name_file_and_line(tmp_path, text, line, message):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(SceneError) as error:
        load_preset(path)
    assert str(error.value).startswith(f"{path}{line}:")
    assert message in str(error.value)


def test_cli_bad_preset_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("block 4.obj -0.5 0.0 0.03 0 0 0\nred 9.obj -0.5 0.0 0.03 0 0 0\n")
    result = run_episode_cli("--scene", "preset", str(path), "--max-motions", "0")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{path}:2" in lines[0] and "unknown mesh" in lines[0]


def test_cli_unknown_case_exits_2_naming_it():
    result = run_episode_cli("--scene", "case", "no_such_case", "--max-motions", "0")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "no_such_case" in lines[0] and "hemmed_in" in lines[0]


def test_bad_yaml_case_names_file_and_object(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("objects:\n  - {shape: pyramid, color: red, xy: [-0.5, 0], target: true}\n")
    with pytest.raises(SceneError, match=r"bad.yaml: objects\[0\]: unknown shape 'pyramid'"):
        load_case(path)
    path.write_text("objects:\n  - {shape: cube, color: red, xy: [0.5, 0], target: true}\n")
    with pytest.raises(SceneError, match="outside the workspace"):
        load_case(path)


def test_vpg_objects_outside_the_workspace_rest_on_the_table_out_of_view_or_are_left_out():
    spec = load_preset(VPG_OUT_OF_VIEW)
    placed = [n for n in spec.notes if "placed on the table, out of view" in n]
    left_out = [n for n in spec.notes if "beyond the table, left out" in n]
    assert len(placed) == 4 and len(left_out) == 1 and any("parked" in n for n in spec.notes)
    assert len(spec.objects) == 7 and spec.target_index == 0
    assert sum(not (-0.724 <= o.p_WO[0] <= -0.276 and -0.224 <= o.p_WO[1] <= 0.224) for o in spec.objects) == 4
    assert all(abs(o.p_WO[0] + 0.1) > 1e-9 for o in spec.objects)  # the one beyond the table


def test_a_target_out_of_view_is_refused_naming_its_line():
    with pytest.raises(SceneError, match=r"vpg_out_of_view.txt:7: the target .* expected the target in view"):
        load_preset(VPG_OUT_OF_VIEW, target_index=3)


def test_preset_shift_moves_every_object_in_the_table_plane():
    plain = load_preset(VPG_OUT_OF_VIEW)
    shifted = load_preset(VPG_OUT_OF_VIEW, shift_xy=(0.02, -0.03))
    for a, b in zip(plain.objects, shifted.objects):
        assert np.allclose(np.subtract(b.p_WO, a.p_WO), [0.02, -0.03, 0.0])
        assert a.rpy_WO == b.rpy_WO
    with pytest.raises(SceneError, match="expected the target in view"):
        load_preset(VPG_OUT_OF_VIEW, shift_xy=(0.0, 0.3))  # the target leaves the workspace


def test_bounds_in_messages_print_rounded(tmp_path):
    path = tmp_path / "far.yaml"
    path.write_text("objects:\n  - {shape: cube, color: red, xy: [-0.2, 0], target: true}\n")
    with pytest.raises(SceneError) as error:
        load_case(path)
    assert "x in [-0.724, -0.276], y in [-0.224, 0.224]" in str(error.value)


@pytest.mark.slow
def test_cli_runs_a_vpg_file_with_out_of_view_lines_and_records_what_it_did_with_them(tmp_path):
    result = run_episode_cli(
        "--scene",
        "preset",
        str(VPG_OUT_OF_VIEW),
        "--max-motions",
        "1",
        "--preset-shift",
        "0.0",
        "0.01",
        "--out",
        str(tmp_path),
    )
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "episode.json").read_text())
    assert record["settle"]["settled"] and sorted(record["settle"]["outside_workspace"]) == [3, 4, 5, 6]
    assert sum("out of view" in n for n in record["scene"]["notes"]) == 4
    assert record["scene"]["objects"][0]["pose_initial"]["xyz"][1] == pytest.approx(0.01)
    assert len(record["actions"]) == 1


def test_cli_preset_shift_must_be_finite_and_is_for_presets_only():
    result = run_episode_cli(
        "--scene", "preset", str(VPG_OUT_OF_VIEW), "--preset-shift", "nan", "0", "--max-motions", "0"
    )
    assert result.returncode == 2 and "--preset-shift" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    result = run_episode_cli("--preset-shift", "0.1", "0", "--max-motions", "0")
    assert result.returncode == 2 and "preset FILE" in result.stderr


def _obj_vertices(path: Path) -> np.ndarray:
    return np.array(
        [[float(v) for v in line.split()[1:4]] for line in path.read_text().splitlines() if line.startswith("v ")]
    )


def _peer_world_box(mesh_dir: Path, mesh: str, numbers: list[float]) -> np.ndarray:
    """(2, 3) world bounding box of the raw peer mesh placed as the original simulator did:
    centered on its bounding box, pre-rotated where it was, then the file's pose."""
    v = _obj_vertices(mesh_dir / mesh)
    v = v - (v.min(axis=0) + v.max(axis=0)) / 2
    x, y, z, a, b, c = numbers
    R = (RotationMatrix.MakeXRotation(a) @ RotationMatrix.MakeYRotation(b) @ RotationMatrix.MakeZRotation(c)).matrix()
    if mesh in PEER_PREROTATED:
        R = R @ RotationMatrix.MakeYRotation(np.pi / 2).matrix()
    w = v @ R.T + [x, y, z]
    return np.array([w.min(axis=0), w.max(axis=0)])


def _spec_world_box(obj) -> np.ndarray:
    w = (obj.X_WO.rotation().matrix() @ SHAPES[obj.shape].vertices_O().T).T + obj.p_WO
    return np.array([w.min(axis=0), w.max(axis=0)])


def _assert_frames_match(path: Path, mesh_dir: Path, mesh_at: int) -> int:
    """Compares every non-cube object of a preset file (the mesh name at token `mesh_at`, the
    pose in the six tokens after it for the 8-field format, after the color for the 10-field
    one) with the raw mesh; returns how many it compared."""
    numbers_at = mesh_at + 1 if mesh_at == 1 else mesh_at + 4
    spec = load_preset(path)
    lines = [line.split() for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    checked = 0
    for tokens, obj in zip(lines, spec.objects):
        mesh = Path(tokens[mesh_at]).name
        if mesh == "4.obj":
            continue  # a cube looks the same in every frame
        expected = _peer_world_box(mesh_dir, mesh, [float(t) for t in tokens[numbers_at : numbers_at + 6]])
        got = _spec_world_box(obj)
        assert np.abs(got - expected).max() < 0.004, (obj.source, mesh, got.round(3), expected.round(3))
        checked += 1
    return checked


def test_peer_frame_correction_puts_every_non_cube_of_the_coordination_cases_where_the_mesh_was(peer_cases):
    """Guards the frame correction for pre-rotated meshes (an arch stood 10 cm tall without it):
    each non-cube's footprint and height against the raw peer mesh placed by the documented rule."""
    checked = sum(
        _assert_frames_match(path, peer_cases / "blocks", 1)
        for path in sorted((peer_cases / "gi_coordination").glob("*.txt"))
    )
    assert checked >= 30


def test_peer_frame_correction_in_a_vpg_file_with_an_arch_a_long_block_and_a_prism(peer_cases):
    assert _assert_frames_match(VPG_ARCH_LONG_BLOCK, peer_cases / "blocks", 0) == 3
