"""Scene descriptions: which blocks, of what color, where. Pure data, no simulation.

A `SceneSpec` comes from `random_scene` (the paper's random-clutter protocol, method_notes.md)
or from a file (`scene_files`: peer presets and YAML cases).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from ge_drake.core.blocks import LABEL_COLORS, SHAPES, TARGET_COLORS
from ge_drake.core.config import DEFAULT_CONFIG, SceneConfig, Workspace
from ge_drake.core.validation import (
    OBJECT_COUNT_RANGE,
    InputError,
)


class SceneError(InputError):
    """A scene input is malformed; the message starts with the file:line or the name."""

    def __init__(self, where: str, message: str, expected: str | None = None):
        super().__init__(where, message, expected)


def parse_object_counts(text: str, where: str = "--objects") -> tuple[int, ...]:
    """'10,15,20' -> (10, 15, 20); a SceneError naming `where` otherwise."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise SceneError(
            where, f"{text!r} is not a list of integers", "comma-separated integers such as 10,15,20"
        ) from None
    low, high = OBJECT_COUNT_RANGE
    if not values or any(not low <= v <= high for v in values):
        raise SceneError(where, f"{text!r} is out of range", f"object counts from {low} to {high}")
    return values


@dataclass(frozen=True)
class ObjectSpec:
    """One block. X_WO is the pose of the shape frame O (bounding-box center) in W."""

    shape: str
    label: str  # "block" (grey), a target color name, or "custom"
    rgb: tuple[int, int, int]  # 0-255
    p_WO: tuple[float, float, float]
    rpy_WO: tuple[float, float, float]  # roll, pitch, yaw (rad) of R_WO
    source: str = ""  # where it came from, e.g. "coordination-04.txt:3"

    @property
    def X_WO(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(*self.rpy_WO), np.asarray(self.p_WO))


@dataclass(frozen=True)
class SceneSpec:
    kind: str  # "random", "preset" or "case"
    name: str
    objects: tuple[ObjectSpec, ...]
    target_index: int  # index into objects
    seed: int | None = None
    description: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    drop: bool = False  # True: objects are dropped in waves, their z a drop height

    @property
    def target(self) -> ObjectSpec:
        return self.objects[self.target_index]


def resting_z_m(shape_name: str, R_WO: RotationMatrix, table_z_m: float = 0.0) -> float:
    """Height of O above which the shape, turned by R_WO, just touches the table."""
    p_WV = R_WO.matrix() @ SHAPES[shape_name].vertices_O().T
    return table_z_m - float(p_WV[2].min())


@functools.cache  # a shape's name stands for fixed geometry; random_scene asks for it per object
def bounding_radius_m(shape_name: str) -> float:
    return float(np.linalg.norm(SHAPES[shape_name].vertices_O(), axis=1).max())


# ------------------------------------------------------------------ random clutter
def _mesh_slots(n_objects: int, seed: int, mesh_fraction: float, target_is_mesh: bool, n_colors: int) -> set[int]:
    """The seeded objects of a random scene drawn from meshes; with `target_is_mesh`, one of
    them colored (a target)."""
    n_mesh = max(1, int(round(mesh_fraction * n_objects)))
    slots = {int(k) for k in np.random.default_rng([seed, 7]).permutation(n_objects)[:n_mesh]}
    if target_is_mesh and not slots & set(range(min(n_objects, n_colors))):
        slots = (slots - {max(slots)}) | {0}  # a colored mesh to be the target
    return slots


def random_scene(
    n_objects: int,
    seed: int,
    *,
    target: str | None = None,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    scene: SceneConfig = DEFAULT_CONFIG.scene,
    meshes: tuple[str, ...] = (),
    mesh_fraction: float = 0.5,
    target_is_mesh: bool = False,
) -> SceneSpec:
    """The paper's random clutter: the seven target colors first, grey blocks after, each a
    shape drawn from the random set, uniform in the workspace inset by `drop_inset_m`, uniform
    random Euler angles, dropped from `drop_height_m`. The station drops them in waves of blocks
    that cannot touch in the air, each wave over the blocks already down (`SceneSpec.drop`).

    `meshes` (mesh objects, `mesh_folder`): a seeded `mesh_fraction` of the objects are drawn
    from them instead of the blocks; with `target_is_mesh` the target is a colored mesh."""
    low, high = OBJECT_COUNT_RANGE
    if not low <= n_objects <= high:
        raise SceneError("--objects", f"{n_objects} objects is out of range", f"from {low} to {high}")
    colors = list(TARGET_COLORS)
    if target is not None and target not in TARGET_COLORS:
        raise SceneError("--target", f"unknown color {target!r}; expected one of {colors}")
    rng = np.random.default_rng(seed)
    labels = colors[:n_objects] + ["block"] * max(0, n_objects - len(colors))
    if target is not None and target not in labels:
        labels[0] = target  # fewer objects than colors: make sure the asked-for one is there
    objects = []
    lo = np.array([workspace.x_min_m, workspace.y_min_m]) + scene.drop_inset_m
    hi = np.array([workspace.x_max_m, workspace.y_max_m]) - scene.drop_inset_m
    mesh_slots = _mesh_slots(n_objects, seed, mesh_fraction, target_is_mesh, len(colors)) if meshes else set()
    for i, label in enumerate(labels):
        shape = scene.random_shapes[int(rng.integers(len(scene.random_shapes)))]
        if i in mesh_slots:
            shape = meshes[int(np.random.default_rng([seed, 11, i]).integers(len(meshes)))]
        xy = rng.uniform(lo, hi)
        rpy = rng.uniform(-np.pi, np.pi, size=3)
        # z is the drop height; the station raises it over blocks already dropped.
        z = workspace.table_top_z_m + scene.drop_height_m + bounding_radius_m(shape)
        objects.append(
            ObjectSpec(
                shape,
                label,
                LABEL_COLORS[label],
                (float(xy[0]), float(xy[1]), float(z)),
                tuple(float(a) for a in rpy),
                source=f"random[{i}]",
            )
        )
    target_label = target if target is not None else colors[int(rng.integers(min(n_objects, len(colors))))]
    if target_is_mesh and meshes:
        colored_meshes = sorted(i for i in mesh_slots if i < min(n_objects, len(colors)))
        target_label = labels[colored_meshes[int(np.random.default_rng([seed, 13]).integers(len(colored_meshes)))]]
    target_index = next(i for i, o in enumerate(objects) if o.label == target_label)
    return SceneSpec("random", f"random-{n_objects}-seed{seed}", tuple(objects), target_index, seed=seed, drop=True)
