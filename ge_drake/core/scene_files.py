"""Scenes read from files: the peer preset files and the project's own YAML cases.

- `load_preset`: the grasping-invisible format (`label mesh x y z a b c`) or the
  visual-pushing-grasping format (`mesh r g b x y z a b c`), recognised from their lines, with
  the peer frame correction.
- `load_case`: YAML scene files (format in README.md, "Scene files"); the built-in adversarial
  cases live in `ge_drake/core/cases/`.

Every error is a `SceneError` whose text names the file and line (or the case name).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydrake.math import RollPitchYaw, RotationMatrix
from tqdm import tqdm

from ge_drake.core.blocks import BLOCK_SHAPES, LABEL_COLORS, SHAPE_BY_PEER_MESH, SHAPES, TARGET_COLORS
from ge_drake.core.config import DEFAULT_CONFIG, Workspace
from ge_drake.core.meshes import MESH_SIZE_RANGE_M, mesh_shape_name, read_obj
from ge_drake.core.scene import ObjectSpec, SceneError, SceneSpec, bounding_radius_m, resting_z_m
from ge_drake.core.validation import (
    ANGLE_LIMIT_DEG,
    ANGLE_LIMIT_RAD,
    SCENE_Z_RANGE_M,
    InputError,
    read_text,
)
from ge_drake.core.validation import number as finite_number

CASES_DIR = Path(__file__).resolve().parent / "cases"


PARKED_BELOW_Z_M = -0.05  # vpg preset lines below this are parked objects, not scene objects


# ------------------------------------------------------------------ peer presets
def _peer_pose(shape: str, numbers: list[float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The peer files' pose (x y z, intrinsic X-Y-Z Euler a b c) as the pose of our frame O,
    with the frame correction world = p + R * Ry(+90 deg) * (v - c) for the pre-rotated meshes."""
    x, y, z, a, b, c = numbers
    R = RotationMatrix.MakeXRotation(a) @ RotationMatrix.MakeYRotation(b) @ RotationMatrix.MakeZRotation(c)
    if SHAPES[shape].peer_prerotate_y90:
        R = R @ RotationMatrix.MakeYRotation(np.pi / 2)
    rpy = RollPitchYaw(R).vector()
    return (x, y, z), tuple(float(v) for v in rpy)


def _parse_floats(tokens: list[str], where: str, what: str) -> list[float]:
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        raise SceneError(where, f"not all numbers: {' '.join(tokens)!r}", f"{len(tokens)} numbers ({what})") from None
    if not all(np.isfinite(values)):
        raise SceneError(
            where, f"a value is not finite: {' '.join(tokens)!r}", f"{len(tokens)} finite numbers ({what})"
        )
    return values


def _check_angles(angles: tuple[float, ...] | list[float], where: str, limit: float, unit: str) -> None:
    if any(abs(a) > limit for a in angles):
        raise SceneError(
            where, f"angle {max(angles, key=abs):g} {unit} is out of range", f"angles within +-{limit:.4g} {unit}"
        )


def _shape_of_mesh(token: str, where: str, folder: Path | None = None) -> str:
    """A preset's mesh token: a peer block mesh's name (1.obj .. 8.obj, any folder), or an OBJ
    file (absolute, or relative to the preset's folder) with an optional scale, PATH.obj@SCALE
    (the file's units times SCALE are metres; default 1)."""
    name = Path(token).name
    if name in SHAPE_BY_PEER_MESH:
        return SHAPE_BY_PEER_MESH[name]
    file, _, scale_text = token.partition("@")
    expected = f"one of the block meshes {sorted(SHAPE_BY_PEER_MESH)} or an OBJ file, PATH.obj[@SCALE]"
    if not file.lower().endswith(".obj"):
        raise SceneError(where, f"unknown mesh {token!r}", expected)
    path = Path(file) if Path(file).is_absolute() or folder is None else folder / file
    if not path.is_file():
        raise SceneError(where, f"unknown mesh {token!r}: {path} is not a file", expected)
    scale = finite_number(scale_text, f"{where}: {token}", "a positive scale after @") if scale_text else 1.0
    return mesh_object(path, scale, where)


def mesh_object(path: Path, scale: float, where: str) -> str:
    """The shape name of a mesh object, its convex pieces made (or read from the cache) now:
    a mesh that cannot be used is refused where it is named, before any simulation."""
    if not scale > 0:
        raise SceneError(where, f"scale {scale:g}", "a positive scale (the file's units times it are metres)")
    name = mesh_shape_name(path, scale)
    try:
        SHAPES[name]
    except InputError as error:
        raise SceneError(where, str(error)) from None
    return name


def mesh_folder(folder: str | Path, where: str = "--mesh-dir", size_mm: float | None = None) -> tuple[str, ...]:
    """The mesh objects of a folder: each *.obj at the scale `meshes.yaml` gives it (a mapping
    file name -> scale, optional; default 1), or with `size_mm` scaled so that its largest
    extent is that many millimetres (the folder's meshes.yaml then ignored)."""
    low, high = (1000 * m for m in MESH_SIZE_RANGE_M)
    if size_mm is not None and not (math.isfinite(size_mm) and low <= size_mm <= high):
        raise SceneError("--mesh-size-mm", f"{size_mm:g}", f"a size from {low:g} to {high:g} mm")
    folder = Path(folder)
    if not folder.is_dir():
        raise SceneError(where, f"{folder} is not a folder", "a folder of OBJ files (and an optional meshes.yaml)")
    files = sorted(folder.glob("*.obj"))
    if not files:
        raise SceneError(where, f"{folder} holds no .obj files", "a folder of OBJ files")
    if size_mm is not None:
        scales = {f.name: size_mm / 1000 / raw_extent(f, where) for f in files}
    else:
        scales = folder_scales(folder)
    # A first use decomposes each mesh (seconds each): a folder of hundreds shows its progress.
    return tuple(
        mesh_object(
            f,
            finite_number(scales.get(f.name, 1.0), f"{folder / 'meshes.yaml'}: {f.name}", "a positive scale"),
            f"{where}: {f.name}",
        )
        for f in tqdm(files, desc=f"{where}: meshes", unit="mesh", leave=False, disable=len(files) < 10)
    )


def folder_scales(folder: Path) -> dict:
    """A mesh folder's meshes.yaml (file name -> scale), {} where it has none."""
    if not (folder / "meshes.yaml").is_file():
        return {}
    try:
        scales = yaml.safe_load(read_text(folder / "meshes.yaml", "meshes.yaml: file name -> scale")) or {}
    except yaml.YAMLError:
        raise SceneError(str(folder / "meshes.yaml"), "not valid YAML", "a mapping of file name to scale") from None
    if not isinstance(scales, dict):
        raise SceneError(str(folder / "meshes.yaml"), "is not a mapping", "file name: scale")
    return scales


def raw_extent(path: Path, where: str) -> float:
    """The largest side of an OBJ file's bounding box, in the file's units."""
    try:
        vertices, _ = read_obj(path)
    except InputError as error:
        raise SceneError(f"{where}: {path.name}", str(error)) from None
    extent = float(np.ptp(vertices, axis=0).max()) if len(vertices) else 0.0
    if not (math.isfinite(extent) and extent > 0):
        raise SceneError(f"{where}: {path.name}", "its vertices span no size", "a solid mesh")
    return extent


def _check_in_workspace(p: tuple[float, ...], where: str, workspace: Workspace) -> None:
    if not workspace.contains_xy(p[0], p[1]):
        raise SceneError(
            where, f"object at x={p[0]:.4f}, y={p[1]:.4f} is outside the workspace {workspace.bounds_text()}"
        )
    _check_height(p, where)


def _check_height(p: tuple[float, ...], where: str) -> None:
    low, high = SCENE_Z_RANGE_M
    if p[2] > high:
        raise SceneError(where, f"object at z={p[2]:.4g} m is above the camera's working range", f"z <= {high} m")
    if p[2] < low:
        raise SceneError(
            where, f"object at z={p[2]:.4g} m is inside or below the table", f"z >= {low} m (the table top is z = 0)"
        )


def _preset_format(lines: list[tuple[int, list[str]]], path: Path) -> str:
    counts = {len(tokens) for _, tokens in lines}
    if counts == {8}:
        return "grasping-invisible"
    if counts == {10}:
        return "visual-pushing-grasping"
    for number, tokens in lines:
        if len(tokens) not in (8, 10):
            raise SceneError(
                f"{path}:{number}",
                f"expected 8 fields (label mesh x y z a b c) or 10 (mesh r g b x y z a b c), got {len(tokens)}",
            )
    number = next(n for n, t in lines if len(t) != len(lines[0][1]))
    raise SceneError(f"{path}:{number}", "lines mix the 8-field and the 10-field preset formats")


def _preset_lines(path: Path) -> list[tuple[int, list[str]]]:
    """The object lines of a preset file (blank lines and comments left out), numbered, split."""
    text = read_text(path, "a preset file (label mesh x y z a b c, or mesh r g b x y z a b c)")
    lines = [
        (n, line.split())
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise SceneError(str(path), "preset file has no object lines")
    return lines


def load_preset(
    path: str | Path,
    *,
    target: str | None = None,
    target_index: int | None = None,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    shift_xy: tuple[float, float] = (0.0, 0.0),
) -> SceneSpec:
    """A peer preset file. `shift_xy` (m) moves every object in the table plane first: peer
    simulators load the same files at different offsets. The peer simulators keep objects on
    the table outside the camera's view; so does this loader: an object outside the workspace
    whose footprint lies on the table is placed there, out of view, and one beyond the table is
    left out, each with a note (`SceneSpec.notes`, written to episode.json). The target must be
    in view."""
    path = Path(path)
    lines = _preset_lines(path)
    fmt = _preset_format(lines, path)
    objects: list[ObjectSpec] = []
    line_of_object: list[int] = []
    notes: list[str] = []
    out_of_view: dict[int, str] = {}  # object index -> why it is not in the camera's view
    left_out: set[int] = set()  # beyond the table
    for k, (number, tokens) in enumerate(lines):
        where = f"{path}:{number}"
        label, rgb, mesh, numbers = _preset_line(tokens, fmt, where)
        shape = _shape_of_mesh(mesh, where, path.parent)
        values = _parse_floats(numbers, where, "x y z a b c")
        _check_angles(values[3:], where, ANGLE_LIMIT_RAD, "rad")
        if fmt == "visual-pushing-grasping" and values[2] < PARKED_BELOW_Z_M:
            notes.append(f"{where}: parked object (z={values[2]:.3f}) skipped")
            if target_index == k:
                raise SceneError(where, f"--target-index {k} names a parked object")
            continue
        p_WO, rpy = _peer_pose(shape, values)
        p_WO = (p_WO[0] + shift_xy[0], p_WO[1] + shift_xy[1], p_WO[2])
        _check_height(p_WO, where)
        if not workspace.contains_xy(p_WO[0], p_WO[1]):
            on_table = workspace.table_holds_xy(p_WO[0], p_WO[1], bounding_radius_m(shape))
            if not on_table:
                left_out.add(len(objects))
            out_of_view[len(objects)] = f"{where}: outside the workspace at x={p_WO[0]:.4f}, y={p_WO[1]:.4f}: " + (
                "placed on the table, out of view" if on_table else "beyond the table, left out"
            )
        objects.append(ObjectSpec(shape, label, rgb, p_WO, rpy, source=where))
        line_of_object.append(k)
    index = _preset_target(objects, line_of_object, fmt, path, target, target_index)
    if index in out_of_view:
        p = objects[index].p_WO
        raise SceneError(
            objects[index].source,
            f"the target at x={p[0]:.4f}, y={p[1]:.4f} is outside "
            f"the workspace {workspace.bounds_text()}; expected the target in view",
        )
    notes += [out_of_view[i] for i in sorted(out_of_view)]
    kept = [i for i in range(len(objects)) if i not in left_out]
    return SceneSpec(
        "preset", path.name, tuple(objects[i] for i in kept), kept.index(index), description=fmt, notes=tuple(notes)
    )


def _preset_line(tokens: list[str], fmt: str, where: str) -> tuple[str, tuple[int, int, int], str, list[str]]:
    """A preset line's label, color (0-255), mesh token and pose tokens."""
    if fmt == "grasping-invisible":
        label, mesh, numbers = tokens[0], tokens[1], tokens[2:]
        if label not in LABEL_COLORS:
            raise SceneError(where, f"unknown label {label!r}; expected one of {sorted(LABEL_COLORS)}")
        return label, LABEL_COLORS[label], mesh, numbers
    mesh, rgb_tokens, numbers = tokens[0], tokens[1:4], tokens[4:]
    rgb01 = _parse_floats(rgb_tokens, where, "r g b in 0-1")
    if not all(0.0 <= c <= 1.0 for c in rgb01):
        raise SceneError(where, f"color {rgb01} is outside 0-1")
    return "custom", tuple(int(round(255 * c)) for c in rgb01), mesh, numbers


def _preset_target(objects, line_of_object, fmt, path, target, target_index) -> int:
    """The target's object index: by line index, by color, or the file's one colored object."""
    if target_index is not None:
        if target_index not in line_of_object:
            raise SceneError(
                "--target-index",
                f"{target_index} is not an object line of {path} (0-based over its {len(line_of_object)} object lines)",
            )
        return line_of_object.index(target_index)
    colored = [i for i, o in enumerate(objects) if o.label in TARGET_COLORS]
    if target is not None:
        matches = [i for i in colored if objects[i].label == target]
        if len(matches) != 1:
            raise SceneError("--target", f"{path} has {len(matches)} objects labelled {target!r}")
        return matches[0]
    if fmt == "visual-pushing-grasping":
        return 0  # its colors are not the target colors; line 0 unless --target-index says
    if len(colored) != 1:
        raise SceneError(
            str(path), f"expected exactly one colored target object, found {len(colored)}; name one with --target"
        )
    return colored[0]


# ------------------------------------------------------------------ YAML cases
def case_names() -> list[str]:
    return sorted(p.stem for p in CASES_DIR.glob("*.yaml"))


def load_case(name_or_path: str | Path, *, workspace: Workspace = DEFAULT_CONFIG.workspace) -> SceneSpec:
    """A scene file in the project's YAML format: a built-in case name or a path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = CASES_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            raise SceneError(str(name_or_path), f"unknown case; expected one of {case_names()}")
    text = read_text(path, "a YAML scene file")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise SceneError(f"{path}{line}", f"not valid YAML ({getattr(error, 'problem', error)})") from None
    if not isinstance(data, dict) or not isinstance(data.get("objects"), list) or not data["objects"]:
        raise SceneError(str(path), "expected a mapping with a non-empty 'objects' list")
    objects = []
    targets = []
    for i, entry in enumerate(data["objects"]):
        where = f"{path}: objects[{i}]"
        objects.append(_case_object(entry, where, workspace, path.parent))
        if isinstance(entry, dict) and entry.get("target", False):
            targets.append(i)
    if len(targets) != 1:
        raise SceneError(str(path), f"expected exactly one object with 'target: true', found {len(targets)}")
    return SceneSpec(
        "case",
        str(data.get("name", path.stem)),
        tuple(objects),
        targets[0],
        description=str(data.get("description", "")).strip(),
    )


_CASE_KEYS = {"shape", "mesh", "scale", "color", "xy", "xyz", "rpy_deg", "target"}


def _case_object(entry: Any, where: str, workspace: Workspace, folder: Path) -> ObjectSpec:
    """One object of a scene file; `folder` is the file's (a mesh's path is relative to it)."""
    if not isinstance(entry, dict):
        raise SceneError(where, "expected a mapping with shape, color and xy or xyz")
    unknown = set(entry) - _CASE_KEYS
    if unknown:
        raise SceneError(where, f"unknown key(s) {sorted(unknown)}; expected some of {sorted(_CASE_KEYS)}")
    if ("shape" in entry) == ("mesh" in entry):
        raise SceneError(
            where, "names both or neither of shape and mesh", "shape: BLOCK, or mesh: FILE.obj (and scale)"
        )
    if "mesh" in entry:
        mesh = entry["mesh"]
        if not isinstance(mesh, str) or not mesh.lower().endswith(".obj"):
            raise SceneError(f"{where}.mesh", f"{mesh!r}", "an OBJ file, absolute or relative to the scene file")
        path = Path(mesh) if Path(mesh).is_absolute() else folder / mesh
        if not path.is_file():
            raise SceneError(f"{where}.mesh", f"{path} is not a file", "an OBJ file")
        shape = mesh_object(
            path, finite_number(entry.get("scale", 1.0), f"{where}.scale", "a positive scale"), f"{where}.mesh"
        )
    else:
        shape = entry.get("shape")
        if not isinstance(shape, str) or shape not in BLOCK_SHAPES:
            raise SceneError(where, f"unknown shape {shape!r}; expected one of {sorted(BLOCK_SHAPES)}")
    color = entry.get("color", "block")
    if not isinstance(color, str) or color not in LABEL_COLORS:
        raise SceneError(where, f"unknown color {color!r}; expected one of {sorted(LABEL_COLORS)}")
    rpy_deg = entry.get("rpy_deg", [0.0, 0.0, 0.0])
    if not (isinstance(rpy_deg, list) and len(rpy_deg) == 3):
        raise SceneError(where, f"rpy_deg is {rpy_deg!r}", "a list of 3 numbers (degrees)")
    degrees = [finite_number(v, f"{where}.rpy_deg[{k}]", "a finite angle in degrees") for k, v in enumerate(rpy_deg)]
    _check_angles(degrees, f"{where}.rpy_deg", ANGLE_LIMIT_DEG, "deg")
    rpy = tuple(float(np.deg2rad(v)) for v in degrees)
    if "xyz" in entry:
        p = entry["xyz"]
        if not (isinstance(p, list) and len(p) == 3):
            raise SceneError(where, f"xyz is {p!r}", "a list of 3 numbers (metres)")
        p_WO = tuple(finite_number(v, f"{where}.xyz[{k}]", "a finite position in metres") for k, v in enumerate(p))
    elif "xy" in entry:
        p = entry["xy"]
        if not (isinstance(p, list) and len(p) == 2):
            raise SceneError(where, f"xy is {p!r}", "a list of 2 numbers (metres)")
        xy = [finite_number(v, f"{where}.xy[{k}]", "a finite position in metres") for k, v in enumerate(p)]
        z = resting_z_m(shape, RollPitchYaw(*rpy).ToRotationMatrix(), workspace.table_top_z_m)
        p_WO = (xy[0], xy[1], z)
    else:
        raise SceneError(where, "needs a position: xy (resting on the table) or xyz")
    _check_in_workspace(p_WO, where, workspace)
    return ObjectSpec(shape, color, LABEL_COLORS[color], p_WO, rpy, source=where)
