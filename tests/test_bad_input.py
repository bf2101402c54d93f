"""Bad input never crashes and never passes: a corpus of malformed inputs, one row each (the
command, its arguments, a pattern the one stderr line must hold), each run through the
command's own entry point in this process with everything that would simulate patched to
raise, and checked for exit code 2, exactly one stderr line starting `error:` that names the
input, no exception, nothing simulated and nothing written to its output folder. A sample runs
as a person runs it, in fresh interpreters. Then a seeded fuzz of preset and configuration
files, each of which must be accepted (exit 0) or refused in one line (exit 2).
"""

from __future__ import annotations

import contextlib
import csv
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import cli_module, run_cli, run_subprocess
from ge_drake.core.config import DEFAULT_CONFIG

SCRIPT_TOLERANCE_RAD = 2e-6  # README: each servoj within 2e-6 rad of its CSV sample

GOOD_GI = (
    "red 8.obj -0.5046 -0.0121 0.0260 1.5710 -0.5003 -1.5701\n"
    "block 4.obj -0.6398 -0.0022 0.0260 -1.5741 -1.0352 3.1377\n"
)
GOOD_CASE = (
    "name: two\nobjects:\n  - {shape: cube, color: red, xy: [-0.5, 0.0], target: true}\n"
    "  - {shape: cube, color: block, xy: [-0.6, 0.05]}\n"
)
READ_ONLY = Path("/sys/ge_drake_cannot_write_here")  # sysfs: no new files, even for root


def gi(line_red: str) -> str:
    return line_red + "\n" + GOOD_GI.splitlines()[1] + "\n"


def case_with(entry: str) -> str:
    return f"objects:\n  - {entry}\n  - {{shape: cube, color: block, xy: [-0.6, 0.05]}}\n"


FILES = {  # name -> content (str or bytes), written once into the corpus folder
    "binary.bin": bytes(range(256)) * 4,
    "latin1.txt": "red 8.obj -0.5 0.0 0.026 0 0 0  # caf\xe9\n".encode("latin-1"),
    "good.txt": GOOD_GI,
    "empty.txt": "# only a comment\n",
    "nan_z.txt": gi("red 8.obj -0.5 0.0 nan 0 0 0"),
    "inf_z.txt": gi("red 8.obj -0.5 0.0 inf 0 0 0"),
    "nan_angle.txt": gi("red 8.obj -0.5 0.0 0.026 nan 0 0"),
    "huge_negative_z.txt": gi("red 8.obj -0.5 0.0 -1e300 0 0 0"),
    "below_table.txt": gi("red 8.obj -0.5 0.0 -0.5 0 0 0"),
    "above_camera.txt": gi("red 8.obj -0.5 0.0 3.0 0 0 0"),
    "text_value.txt": gi("red 8.obj -0.5 abc 0.026 0 0 0"),
    "unknown_mesh.txt": gi("red fork.obj -0.5 0.0 0.026 0 0 0"),
    "unknown_label.txt": gi("purple 8.obj -0.5 0.0 0.026 0 0 0"),
    "seven_fields.txt": gi("red 8.obj -0.5 0.0 0.026 0 0"),
    "huge_angle.txt": gi("red 8.obj -0.5 0.0 0.026 1e6 0 0"),
    "target_outside.txt": gi("red 8.obj -1.5 0.0 0.026 0 0 0"),
    "two_targets.txt": gi("red 8.obj -0.5 0.0 0.026 0 0 0") + "red 4.obj -0.4 0.1 0.026 0 0 0\n",
    "mixed_formats.txt": gi("red 8.obj -0.5 0.0 0.026 0 0 0") + "8.obj 1 0 0 -0.4 0.1 0.026 0 0 0\n",
    "case_good.yaml": GOOD_CASE,
    "case_bad_yaml.yaml": "objects: [{shape: cube, color: red\n  xy: [",
    "case_rpy_text.yaml": case_with("{shape: cube, color: red, xy: [-0.5, 0.0], rpy_deg: [abc, 0, 0], target: true}"),
    "case_xy_nan.yaml": case_with("{shape: cube, color: red, xy: [.nan, 0.0], target: true}"),
    "case_xyz_inf.yaml": case_with("{shape: cube, color: red, xyz: [-0.5, 0.0, .inf], target: true}"),
    "case_no_target.yaml": case_with("{shape: cube, color: red, xy: [-0.5, 0.0]}"),
    "case_list_shape.yaml": case_with("{shape: [cube], color: red, xy: [-0.5, 0.0], target: true}"),
    "case_outside.yaml": case_with("{shape: cube, color: red, xy: [-2.0, 0.0], target: true}"),
    "case_unknown_key.yaml": case_with("{shape: cube, color: red, xy: [-0.5, 0.0], mass: 3, target: true}"),
    "case_not_mapping.yaml": "- just\n- a list\n",
    "config_bad_yaml.yaml": "sim:\n  time_step_s: [0.004\n",
    "config_negative_dt.yaml": "sim:\n  time_step_s: -0.004\n",
    "config_zero_dt.yaml": "sim:\n  time_step_s: 0\n",
    "config_nan.yaml": "sim:\n  friction: .nan\n",
    "config_text.yaml": "sim:\n  time_step_s: fast\n",
    "config_unknown_section.yaml": "physics:\n  gravity: 9.81\n",
    "config_unknown_key.yaml": "sim:\n  time_step: 0.004\n",
    "config_list.yaml": "- sim\n- camera\n",
    "config_bad_choice.yaml": "sim:\n  contact_model: magic\n",
    "config_huge_camera.yaml": "camera:\n  width_px: 100000\n",
    "config_bool_for_int.yaml": "sim:\n  pool_per_shape: true\n",
    "report_garbage.json": "{not json",
    "report_list.json": "[1, 2, 3]",
    "run_json_garbage/run.json": '{"protocol": ',
    "garbage.obj": "v 0 0 0\nv 1 0 0\nf 1 2 9\n",
    "flat.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n",
    "cube.obj": "".join(f"v {x} {y} {z}\n" for x in (0, 1) for y in (0, 1) for z in (0, 1))
    + "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n",
    "mesh_missing.txt": gi("red nothing_here.obj -0.5 0.0 0.026 0 0 0"),
    "mesh_garbage.txt": gi("red garbage.obj -0.5 0.0 0.026 0 0 0"),
    "mesh_flat.txt": gi("red flat.obj@0.05 -0.5 0.0 0.026 0 0 0"),
    "mesh_huge.txt": gi("red cube.obj@10 -0.5 0.0 0.026 0 0 0"),
    "mesh_negative_scale.txt": gi("red cube.obj@-0.04 -0.5 0.0 0.026 0 0 0"),
    "mesh_text_scale.txt": gi("red cube.obj@big -0.5 0.0 0.026 0 0 0"),
    "empty_mesh_dir/readme.txt": "no meshes here\n",
    "case_shape_and_mesh.yaml": case_with("{shape: cube, mesh: cube.obj, color: red, xy: [-0.5, 0.0], target: true}"),
}

# (command, arguments, pattern in the stderr line). {name} is a corpus file, {out} a fresh
# output folder (that must stay empty or absent), {file} a regular file, {dir} a folder, {ro} a
# path where nothing can be written, {export:KIND} a corrupted copy of a real export.
CORPUS = [
    # run_episode: scene files
    ("run_episode", "--scene preset {binary.bin} --out {out}", r"binary\.bin: is a binary file"),
    ("run_episode", "--scene preset {latin1.txt} --out {out}", r"latin1\.txt:1: is not UTF-8"),
    ("run_episode", "--scene preset {dir}/missing.txt --out {out}", r"missing\.txt: not found"),
    ("run_episode", "--scene preset {dir} --out {out}", r"a_dir: is not a regular file; expected a preset file"),
    ("run_episode", "--scene preset {empty.txt} --out {out}", r"empty\.txt: preset file has no object lines"),
    ("run_episode", "--scene preset {nan_z.txt} --out {out}", r"nan_z\.txt:1: a value is not finite"),
    ("run_episode", "--scene preset {inf_z.txt} --out {out}", r"inf_z\.txt:1: a value is not finite"),
    ("run_episode", "--scene preset {nan_angle.txt} --out {out}", r"nan_angle\.txt:1: a value is not finite"),
    ("run_episode", "--scene preset {huge_negative_z.txt} --out {out}", r"huge_negative_z\.txt:1: .*below the table"),
    ("run_episode", "--scene preset {below_table.txt} --out {out}", r"below_table\.txt:1: .*below the table"),
    ("run_episode", "--scene preset {above_camera.txt} --out {out}", r"above_camera\.txt:1: .*above the camera"),
    ("run_episode", "--scene preset {text_value.txt} --out {out}", r"text_value\.txt:1: not all numbers"),
    ("run_episode", "--scene preset {unknown_mesh.txt} --out {out}", r"unknown_mesh\.txt:1: unknown mesh 'fork\.obj'"),
    ("run_episode", "--scene preset {unknown_label.txt} --out {out}", r"unknown_label\.txt:1: unknown label"),
    ("run_episode", "--scene preset {seven_fields.txt} --out {out}", r"seven_fields\.txt:1: expected 8 fields"),
    ("run_episode", "--scene preset {huge_angle.txt} --out {out}", r"huge_angle\.txt:1: angle .* out of range"),
    ("run_episode", "--scene preset {target_outside.txt} --out {out}", r"target_outside\.txt:1: the target .* outside"),
    ("run_episode", "--scene preset {two_targets.txt} --out {out}", r"two_targets\.txt: expected exactly one colored"),
    ("run_episode", "--scene preset {mixed_formats.txt} --out {out}", r"mixed_formats\.txt:3: lines mix"),
    (
        "run_episode",
        "--scene preset {good.txt} --target-index 9 --out {out}",
        r"--target-index: 9 is not an object line",
    ),
    (
        "run_episode",
        "--scene preset {good.txt} --preset-shift nan 0 --out {out}",
        r"--preset-shift: expected two finite",
    ),
    ("run_episode", "--scene case {binary.bin} --out {out}", r"binary\.bin: is a binary file"),
    ("run_episode", "--scene case {case_bad_yaml.yaml} --out {out}", r"case_bad_yaml\.yaml:\d+: not valid YAML"),
    (
        "run_episode",
        "--scene case {case_rpy_text.yaml} --out {out}",
        r"objects\[0\]\.rpy_deg\[0\]: 'abc' is not a number",
    ),
    ("run_episode", "--scene case {case_xy_nan.yaml} --out {out}", r"objects\[0\]\.xy\[0\]: nan is not finite"),
    ("run_episode", "--scene case {case_xyz_inf.yaml} --out {out}", r"objects\[0\]\.xyz\[2\]: inf is not finite"),
    (
        "run_episode",
        "--scene case {case_no_target.yaml} --out {out}",
        r"expected exactly one object with 'target: true'",
    ),
    ("run_episode", "--scene case {case_list_shape.yaml} --out {out}", r"objects\[0\]: unknown shape \['cube'\]"),
    ("run_episode", "--scene case {case_outside.yaml} --out {out}", r"objects\[0\]: object at x=-2\.0000.*outside"),
    ("run_episode", "--scene case {case_unknown_key.yaml} --out {out}", r"objects\[0\]: unknown key\(s\) \['mass'\]"),
    ("run_episode", "--scene case {case_not_mapping.yaml} --out {out}", r"case_not_mapping\.yaml: expected a mapping"),
    ("run_episode", "--scene case no_such_case --out {out}", r"no_such_case: unknown case"),
    ("run_episode", "--scene bogus --out {out}", r"--scene: unknown scene kind 'bogus'"),
    (
        "run_episode",
        "--scene preset {mesh_missing.txt} --out {out}",
        r"mesh_missing\.txt:1: unknown mesh 'nothing_here\.obj'",
    ),
    ("run_episode", "--scene preset {mesh_garbage.txt} --out {out}", r"garbage\.obj:3: malformed 'f' line"),
    ("run_episode", "--scene preset {mesh_flat.txt} --out {out}", r"flat\.obj: its vertices are flat"),
    (
        "run_episode",
        "--scene preset {mesh_huge.txt} --out {out}",
        r"cube\.obj@10: the scaled mesh is 10000\.0 mm across",
    ),
    (
        "run_episode",
        "--scene preset {mesh_negative_scale.txt} --out {out}",
        r"mesh_negative_scale\.txt:1: scale -0\.04",
    ),
    ("run_episode", "--scene preset {mesh_text_scale.txt} --out {out}", r"cube\.obj@big: 'big' is not a number"),
    ("run_episode", "--scene case {case_shape_and_mesh.yaml} --out {out}", r"names both or neither of shape and mesh"),
    ("run_episode", "--mesh-dir {dir}/no_meshes --out {out}", r"--mesh-dir: .*no_meshes is not a folder"),
    ("run_episode", "--mesh-dir {empty_mesh_dir} --out {out}", r"--mesh-dir: .*holds no \.obj files"),
    ("benchmark", "run --protocol novel --out {out}", r"--mesh-dir: needed by --protocol novel"),
    ("run_episode", "--mesh-size-mm 60 --out {out}", r"--mesh-size-mm: .*--mesh-dir, which was not given"),
    (
        "run_episode",
        "--mesh-dir {empty_mesh_dir} --mesh-size-mm 1000 --out {out}",
        r"--mesh-size-mm: 1000; .*5 to 300 mm",
    ),
    (
        "benchmark",
        "run --protocol random --mesh-size-mm 60 --out {out}",
        r"--mesh-size-mm: applies to --protocol novel",
    ),
    ("run_episode", "--scene random extra --out {out}", r"--scene: 'random' takes no argument"),
    # run_episode: numbers
    ("run_episode", "--objects 500 --out {out}", r"--objects: 500 objects is out of range"),
    ("run_episode", "--objects 0 --out {out}", r"--objects: 0 objects is out of range"),
    ("run_episode", "--objects abc --out {out}", r"argument --objects: invalid int value: 'abc'"),
    ("run_episode", "--seed -1 --out {out}", r"--seed: -1 is out of range"),
    ("run_episode", "--policy-seed -5 --out {out}", r"--policy-seed: -5 is out of range"),
    ("run_episode", "--max-motions -1 --out {out}", r"--max-motions: -1 is out of range"),
    ("run_episode", "--max-motions 1000 --out {out}", r"--max-motions: 1000 is out of range"),
    ("run_episode", "--policy magic --out {out}", r"argument --policy: invalid choice"),
    ("run_episode", "--export-rate 250 --out {out}", r"argument --export-rate: invalid choice"),
    ("run_episode", "--weights {dir}/no_weights --out {out}", r"--weights: \S*no_weights/grasp/card\.json: not found"),
    ("run_episode", "--plots", r"--plots: needs --out"),
    # run_episode: configuration
    ("run_episode", "--config {binary.bin} --out {out}", r"binary\.bin: is a binary file"),
    ("run_episode", "--config {dir}/missing.yaml --out {out}", r"missing\.yaml: not found"),
    ("run_episode", "--config {config_bad_yaml.yaml} --out {out}", r"config_bad_yaml\.yaml:\d+: not valid YAML"),
    ("run_episode", "--config {config_negative_dt.yaml} --out {out}", r"sim\.time_step_s: -0\.004 is out of range"),
    ("run_episode", "--config {config_zero_dt.yaml} --out {out}", r"sim\.time_step_s: 0\.0 is out of range"),
    ("run_episode", "--config {config_nan.yaml} --out {out}", r"sim\.friction: expected a finite number"),
    (
        "run_episode",
        "--config {config_text.yaml} --out {out}",
        r"sim\.time_step_s: expected a finite number, got 'fast'",
    ),
    ("run_episode", "--config {config_unknown_section.yaml} --out {out}", r"unknown key\(s\) \['physics'\]"),
    ("run_episode", "--config {config_unknown_key.yaml} --out {out}", r"sim: unknown key\(s\) \['time_step'\]"),
    ("run_episode", "--config {config_list.yaml} --out {out}", r"config_list\.yaml: expected a mapping"),
    ("run_episode", "--config {config_bad_choice.yaml} --out {out}", r"sim\.contact_model: 'magic' is not one of"),
    ("run_episode", "--config {config_huge_camera.yaml} --out {out}", r"camera\.width_px: 100000 is out of range"),
    ("run_episode", "--config {config_bool_for_int.yaml} --out {out}", r"sim\.pool_per_shape: expected an integer"),
    # run_episode: output paths, all refused before any simulation
    ("run_episode", "--out {file}", r"--out: .* is an existing file"),
    ("run_episode", "--out {file}/below", r"--out: .* is a file, not a folder"),
    ("run_episode", "--out {ro}", r"--out: .* is not writable"),
    ("run_episode", "--html {dir}", r"--html: .* is a folder"),
    ("run_episode", "--html {file}/recording.html", r"--html: .* is a file, not a folder"),
    ("run_episode", "--html {ro}/recording.html", r"--html: .* is not writable"),
    ("run_episode", "--export {file}", r"--export: .* is an existing file"),
    ("run_episode", "--export {file}/below", r"--export: .* is a file, not a folder"),
    ("run_episode", "--export {ro}", r"--export: .* is not writable"),
    # crosscheck
    ("crosscheck", "--scenes 0 --out {out}/report.json", r"--scenes: 0 is out of range"),
    ("crosscheck", "--scenes -1 --out {out}/report.json", r"--scenes: -1 is out of range"),
    ("crosscheck", "--shard 3/2 --out {out}/report.json", r"--shard: '3/2' is out of range"),
    ("crosscheck", "--shard abc --out {out}/report.json", r"--shard: 'abc' is not i/n"),
    ("crosscheck", "--shard 5/10 --scenes 3 --out {out}/report.json", r"--shard: 5/10 holds none of the 3 scenes"),
    ("crosscheck", "--merge {dir}/missing.json --out {out}/report.json", r"missing\.json: not found"),
    ("crosscheck", "--merge {binary.bin} --out {out}/report.json", r"binary\.bin: is a binary file"),
    ("crosscheck", "--merge {report_list.json} --out {out}/report.json", r"report_list\.json: is not a results file"),
    ("crosscheck", "--objects 0 --out {out}/report.json", r"--objects: '0' is out of range"),
    ("crosscheck", "--objects abc --out {out}/report.json", r"--objects: 'abc' is not a list of integers"),
    ("crosscheck", "--out {report_garbage.json}", r"report_garbage\.json:1: not valid JSON"),
    ("crosscheck", "--out {dir}", r"--out: .* is a folder"),
    ("crosscheck", "--out {ro}/report.json", r"--out: .* is not writable"),
    ("crosscheck", "--config {config_zero_dt.yaml} --out {out}/report.json", r"sim\.time_step_s: 0\.0 is out of range"),
    # export
    ("export", "check {dir}/no_export", r"no_export: is not a folder"),
    ("export", "check {dir}", r"index\.json: not found"),
    ("export", "check {export:nan}", r"action_00\.csv: row 31: q1 is nan"),
    ("export", "check {export:cut_short}", r"action_00\.csv: ends at .* cut short"),
    ("export", "check {export:script_differs}", r"action_00\.script:\d+: servoj differs from the CSV"),
    ("export", "check {export:yaml_garbage}", r"action_00\.yaml(:\d+)?: not valid YAML"),
    ("export", "check {export:index_list}", r"index\.json: holds a list"),
    ("export", "check {export:index_binary}", r"index\.json: is not UTF-8"),
    ("export", "replay {export:nan}", r"action_00\.csv: row 31: q1 is nan"),
    ("export", "verify {dir}", r"argument command: invalid choice"),
    # collect and train
    ("collect", "--samples 0 --out {out}", r"--samples: 0 is out of range; expected an integer from 1 to"),
    ("collect", "--seed -1 --out {out}", r"--seed: -1 is out of range; expected an integer from 0 to 1000000"),
    ("collect", "--steps 0 --out {out}", r"--steps: 0 is out of range"),
    ("collect", "--workers 0 --out {out}", r"--workers: 0 is out of range"),
    ("collect", "--objects 99 --out {out}", r"--objects: '99' is out of range"),
    ("collect", "--out {file}", r"--out: .* is an existing file"),
    ("collect", "--out {ro}", r"--out: .* is not writable"),
    ("collect", "--config {config_bad_yaml.yaml} --out {out}", r"config_bad_yaml\.yaml:\d+: not valid YAML"),
    (
        "train",
        "--data {dir}/no_data --primitive grasp --out {out}",
        r"no_data/manifest\.json: not found; expected a dataset",
    ),
    ("train", "--data {dir}/no_data --primitive grasp --epochs 0 --out {out}", r"--epochs: expected a positive"),
    ("train", "--data {dir}/no_data --primitive grasp --lr nan --out {out}", r"--lr: expected a finite number"),
    ("train", "--data {dir}/no_data --primitive lift --out {out}", r"argument --primitive: invalid choice"),
    # benchmark
    ("benchmark", "run --trials 0 --out {out}", r"--trials: 0 is out of range"),
    ("benchmark", "run --budget 0 --out {out}", r"--budget: 0 is out of range"),
    ("benchmark", "run --objects abc --out {out}", r"--objects: 'abc' is not a list of integers"),
    ("benchmark", "run --jitter-mm nan --out {out}", r"--jitter-mm: nan is not finite"),
    ("benchmark", "run --jitter-deg 90 --out {out}", r"--jitter-deg: 90 deg is out of range"),
    ("benchmark", "run --workers 0 --out {out}", r"--workers: 0 is out of range"),
    ("benchmark", "run --out {file}", r"--out: .* is an existing file"),
    ("benchmark", "run --out {ro}", r"--out: .* is not writable"),
    ("benchmark", "run --out {run_json_garbage}", r"run\.json:1: not valid JSON"),
    ("benchmark", "run --protocol gi --cases-dir {dir}/none --out {out}", r"--cases-dir: .*none: no preset files"),
    ("benchmark", "run --protocol files --files {dir}/missing.txt --out {out}", r"--files: .*missing\.txt: not found"),
    ("benchmark", "run --protocol files --files {nan_z.txt} --out {out}", r"nan_z\.txt:1: a value is not finite"),
    ("benchmark", "run --config {config_negative_dt.yaml} --out {out}", r"sim\.time_step_s: -0\.004 is out of range"),
    ("benchmark", "report {dir}/nothing", r"nothing: no run\.json"),
]


def _export_corruptions(good: Path, corpus: Path) -> None:
    def copy(kind: str) -> Path:
        target = corpus / f"export_{kind}"
        shutil.copytree(good, target)
        return target

    def edit_csv(path: Path, edit) -> None:
        rows = list(csv.reader(open(path)))
        edit(rows)
        with open(path, "w", newline="") as f:
            csv.writer(f, lineterminator="\n").writerows(rows)

    edit_csv(copy("nan") / "action_00.csv", lambda rows: rows[30].__setitem__(2, "nan"))
    edit_csv(copy("cut_short") / "action_00.csv", lambda rows: rows.__delitem__(slice(len(rows) - 40, None)))
    script = copy("script_differs") / "action_00.script"
    lines = script.read_text().splitlines()
    k = [i for i, line in enumerate(lines) if "servoj(" in line][50]
    # twice the stated tolerance off the CSV's value, printed as the export prints it
    lines[k] = re.sub(
        r"\[([-0-9.]+),", lambda m: f"[{float(m.group(1)) + 2 * SCRIPT_TOLERANCE_RAD:.6f},", lines[k], count=1
    )
    script.write_text("\n".join(lines) + "\n")
    (copy("yaml_garbage") / "action_00.yaml").write_text("{[: garbage\n")
    (copy("index_list") / "index.json").write_text("[1, 2, 3]")
    (copy("index_binary") / "index.json").write_bytes(b"\xff\xfe\x00\x01")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory, default_runs) -> Path:
    folder = tmp_path_factory.mktemp("corpus")
    for name, content in FILES.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
    (folder / "a_file").write_text("a regular file\n")
    (folder / "a_dir").mkdir()
    good = folder / "export_good"
    # The quick-start episode's export (it passes the check: tests/test_execution.py).
    shutil.copytree(default_runs[0] / "export", good)
    _export_corruptions(good, folder)
    return folder


def _expand(arguments: str, corpus: Path, out: Path) -> list[str]:
    def value(match: re.Match) -> str:
        key = match.group(1)
        if key == "out":
            return str(out)
        if key == "file":
            return str(corpus / "a_file")
        if key == "dir":
            return str(corpus / "a_dir")
        if key == "ro":
            return str(READ_ONLY)
        if key.startswith("export:"):
            return str(corpus / f"export_{key.split(':')[1]}")
        return str(corpus / key)

    return [re.sub(r"\{([^}]+)\}", value, token) for token in arguments.split()]


COMMANDS = sorted({c for c, _, _ in CORPUS})
# What would start a simulation or a pool of workers, by name, in whichever ge_drake module holds it.
SIMULATES = ("build_station", "run_jobs")


def _simulation_refused(*args, **kwargs):
    raise AssertionError("a bad input reached the simulation: it must be refused before any station is built")


@contextlib.contextmanager
def nothing_simulates():
    """Every CLI module imported, then every ge_drake module's station builder and job runner
    replaced by a function that fails the test."""
    for command in COMMANDS:
        cli_module(command)
    with pytest.MonkeyPatch.context() as patch:
        for name, module in list(sys.modules.items()):
            if name == "ge_drake" or name.startswith("ge_drake."):
                for attribute in SIMULATES:
                    if hasattr(module, attribute):
                        patch.setattr(module, attribute, _simulation_refused)
        yield


def _run(row, corpus: Path, out: Path):
    command, arguments, _ = row
    return run_cli(command, *_expand(arguments, corpus, out))


def test_the_corpus_is_large_and_covers_every_entry_point():
    assert len(CORPUS) >= 60
    assert {c for c, _, _ in CORPUS} == {"run_episode", "crosscheck", "export", "collect", "train", "benchmark"}


@pytest.fixture(scope="module")
def corpus_results(corpus, tmp_path_factory):
    """Every row run once, in this process, with nothing allowed to simulate."""
    outs = [tmp_path_factory.mktemp("out") / "result" for _ in CORPUS]
    results = []
    with nothing_simulates():
        for row, out in zip(CORPUS, outs):
            try:
                results.append(_run(row, corpus, out))
            except AssertionError as reached:  # the row's own test names it
                results.append(reached)
    return list(zip(results, outs))


def test_a_patched_station_builder_fails_a_row_that_would_simulate(corpus, tmp_path):
    """The guard itself: a good input reaches the builder, and the patched builder fails it."""
    with nothing_simulates(), pytest.raises(AssertionError, match="reached the simulation"):
        run_cli(
            "run_episode",
            "--scene",
            "preset",
            str(corpus / "good.txt"),
            "--max-motions",
            "0",
            "--out",
            str(tmp_path / "o"),
        )


def test_every_command_module_exits_with_its_mains_code():
    """`python -m ge_drake.COMMAND` runs `raise SystemExit(main())`: the in-process calls above
    test `main`, and this the one line between it and the console (three commands also run in
    fresh interpreters below; run_episode's quick start does in tests/test_execution.py)."""
    import ast

    for command in COMMANDS:
        tree = ast.parse(Path(cli_module(command).__file__).read_text())
        guard = tree.body[-1]
        assert isinstance(guard, ast.If) and ast.unparse(guard.test) == "__name__ == '__main__'", command
        assert [ast.unparse(s) for s in guard.body] == ["raise SystemExit(main())"], command


IN_FRESH_INTERPRETERS = [[c for c, _, _ in CORPUS].index(command) for command in ("benchmark", "collect", "export")]


@pytest.mark.parametrize("k", IN_FRESH_INTERPRETERS, ids=lambda k: CORPUS[k][0])
def test_a_sample_of_the_corpus_as_a_person_runs_it(corpus, tmp_path, k):
    """The console entry itself (a fresh interpreter): exit 2, one line, no traceback."""
    command, arguments, pattern = CORPUS[k]
    result = run_subprocess(command, *_expand(arguments, corpus, tmp_path / "out"), timeout=300)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert len(lines) == 1 and re.search(pattern, lines[0]), result.stderr


def _read_only_exists() -> bool:
    try:
        handle, probe = tempfile.mkstemp(dir=READ_ONLY.parent)
    except OSError:
        return True
    os.close(handle)
    os.unlink(probe)
    return False


@pytest.mark.parametrize("k", range(len(CORPUS)), ids=[f"{c}:{a[:60]}" for c, a, _ in CORPUS])
def test_each_bad_input_is_refused_in_one_line(corpus_results, k):
    (result, out), (_, arguments, pattern) = corpus_results[k], CORPUS[k]
    if isinstance(result, AssertionError):
        pytest.fail(str(result))
    if "{ro}" in arguments and not _read_only_exists():
        pytest.skip(f"{READ_ONLY.parent} is writable here: no read-only place to test")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert not out.exists() or not any(out.iterdir()), f"{out} was written: {list(out.iterdir())}"


# ------------------------------------------------------------------ the fuzz
def _corrupt(text: str, rng: np.random.Generator) -> bytes:
    """One seeded corruption of a text file: a cut, swapped fields, random bytes, an extreme
    number, a lost or doubled line, shuffled lines, or nothing left."""
    lines = text.splitlines()
    kind = int(rng.integers(9))
    if kind == 0 and lines:  # a line cut short
        k = int(rng.integers(len(lines)))
        lines[k] = lines[k][: int(rng.integers(len(lines[k]) + 1))]
    elif kind == 1 and lines:  # two fields swapped
        k = int(rng.integers(len(lines)))
        fields = lines[k].split()
        if len(fields) > 1:
            i, j = rng.choice(len(fields), 2, replace=False)
            fields[i], fields[j] = fields[j], fields[i]
        lines[k] = " ".join(fields)
    elif kind == 2:  # random bytes somewhere
        data = bytearray("\n".join(lines).encode())
        at = int(rng.integers(len(data) + 1))
        return (
            bytes(data[:at])
            + rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes()
            + bytes(data[at:])
        )
    elif kind == 3 and lines:  # an extreme number in place of one
        extreme = str(
            rng.choice(
                [
                    "1e308",
                    "-1e308",
                    "nan",
                    "inf",
                    "-inf",
                    "1e-320",
                    "0",
                    "-0",
                    "99999999999999999999",
                    ".nan",
                    ".inf",
                    "1e400",
                    "-1e300",
                    "0x10",
                ]
            )
        )
        k = int(rng.integers(len(lines)))
        numbers = list(re.finditer(r"-?\d+\.?\d*(e[-+]?\d+)?", lines[k]))
        if numbers:
            m = numbers[int(rng.integers(len(numbers)))]
            lines[k] = lines[k][: m.start()] + extreme + lines[k][m.end() :]
    elif kind == 4 and lines:
        del lines[int(rng.integers(len(lines)))]
    elif kind == 5 and lines:
        k = int(rng.integers(len(lines)))
        lines.insert(k, lines[k])
    elif kind == 6:
        rng.shuffle(lines)
    elif kind == 7:
        return b""
    else:  # a number made a word
        lines = [re.sub(r"\d\.\d+", "x.y", line, count=1) for line in lines]
    return ("\n".join(lines) + "\n").encode()


def _fuzz_bases() -> list[tuple[str, str]]:
    """(kind, text): preset files (the peer cases when present, the test data, a case file) and
    a full configuration file."""
    from ge_drake.study.benchmark import DEFAULT_GI_DIR

    bases = [("preset", GOOD_GI), ("case", GOOD_CASE)]
    bases += [("preset", p.read_text()) for p in sorted(Path(__file__).parent.joinpath("data").glob("*.txt"))]
    bases += [("preset", p.read_text()) for p in sorted(DEFAULT_GI_DIR.glob("*.txt"))[:3]]
    bases += [("config", yaml.safe_dump(DEFAULT_CONFIG.to_dict()))]
    return bases


FUZZ_CASES = 500


def test_fuzzed_preset_case_and_configuration_files_are_accepted_or_refused_in_one_line(tmp_path, capsys):
    """500 seeded corruptions through run_episode's own entry (in this process, --check-inputs:
    everything a run reads is parsed and checked, nothing simulated), each under 10 s: exit 0,
    or exit 2 with one line; any other exception fails the test."""
    import signal

    from ge_drake.run_episode import main

    def too_slow(signum, frame):
        raise TimeoutError("a fuzzed input took more than 10 s to check")

    signal.signal(signal.SIGALRM, too_slow)
    rng = np.random.default_rng(20261215)
    bases = _fuzz_bases()
    outcomes = {0: 0, 2: 0}
    for k in range(FUZZ_CASES):
        kind, text = bases[k % len(bases)]
        path = tmp_path / f"fuzz_{k:03d}.{'yaml' if kind != 'preset' else 'txt'}"
        path.write_bytes(_corrupt(text, rng))
        args = {
            "preset": ["--scene", "preset", str(path)],
            "case": ["--scene", "case", str(path)],
            "config": ["--config", str(path)],
        }[kind]
        signal.alarm(10)
        try:
            code = main([*args, "--max-motions", "0", "--check-inputs"])
        except SystemExit as exit_:  # argparse's refusals
            code = exit_.code
        finally:
            signal.alarm(0)
        captured = capsys.readouterr()
        assert code in (0, 2), (path, code, captured.err)
        if code == 2:
            lines = captured.err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: "), (path.read_bytes()[:300], captured.err)
        outcomes[code] += 1
    assert outcomes[0] > 20 and outcomes[2] > 100, outcomes  # the corruptions hit both ways


def test_a_sample_of_the_fuzz_through_the_command_line(tmp_path):
    """A fuzzed preset file as a person runs it (a fresh interpreter): exit 0 or 2, one line, no
    signal."""
    rng = np.random.default_rng(7)
    path = tmp_path / "cli.txt"
    path.write_bytes(_corrupt([b for b in _fuzz_bases() if b[0] == "preset"][0][1], rng))
    result = run_subprocess(
        "run_episode", "--scene", "preset", path, "--max-motions", "0", "--check-inputs", timeout=120
    )
    assert result.returncode in (0, 2) and "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 0 or len(result.stderr.strip().splitlines()) == 1, result.stderr
