"""Scene inputs: presets in both peer formats, the YAML cases, and clear errors for bad input."""

import subprocess
import sys

import numpy as np
import pytest

from ge_drake.scene import SceneError, case_names, load_case, load_preset, random_scene


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ge_drake.run_episode", *args],
                          capture_output=True, text=True, timeout=120)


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
    path.write_text("objects/blocks/4.obj 0.1 0.2 0.3 -0.5 0.0 0.026 0 0 0\n"
                    "objects/blocks/6.obj 0.9 0.9 0.9 -0.6 0.1 -0.5 0 0 0\n"
                    "objects/blocks/8.obj 0.0 1.0 0.0 -0.4 -0.1 0.026 0 0 0\n")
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
    result = run_cli("--scene", "preset", str(path), "--max-motions", "0")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{path}:2" in lines[0] and "unknown mesh" in lines[0]


def test_cli_unknown_case_exits_2_naming_it():
    result = run_cli("--scene", "case", "no_such_case", "--max-motions", "0")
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
