"""The one configuration object: every parameter the paper names, defined once.

World frame W: the original simulator's frame, so the peer preset files need no translation.
The table top is the plane z = 0; the UR5e base frame B sits at the origin of W.
The workspace is the 0.448 m square x in [-0.724, -0.276], y in [-0.224, 0.224], seen as a
224 x 224 heightmap of 2 mm cells with column from x and row from y.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from ge_drake.core.blocks import BLOCK_SHAPES
from ge_drake.core.validation import InputError, one_line, read_text

ContactModel = Literal["hydroelastic_with_fallback", "hydroelastic", "point"]
DiscreteContactApproximation = Literal["lagged", "similar", "sap", "tamsi"]
ShapeName = Literal[tuple(BLOCK_SHAPES)]  # the block shapes of ge_drake.blocks


@dataclass(frozen=True)
class Workspace:
    """The square of table the heightmap covers (metres, world frame W)."""

    x_min_m: float = -0.724
    y_min_m: float = -0.224
    size_m: float = 0.448
    resolution_m: float = 0.002
    table_top_z_m: float = 0.0
    table_margin_m: float = 0.1  # the table top reaches this far beyond the workspace, all round
    table_thickness_m: float = 0.05

    @property
    def cells(self) -> int:
        return int(round(self.size_m / self.resolution_m))

    @property
    def x_max_m(self) -> float:
        return self.x_min_m + self.size_m

    @property
    def y_max_m(self) -> float:
        return self.y_min_m + self.size_m

    @property
    def center_xy_m(self) -> np.ndarray:
        half = self.size_m / 2
        return np.array([self.x_min_m + half, self.y_min_m + half])

    def contains_xy(self, x: float, y: float, margin_m: float = 0.0) -> bool:
        return (
            self.x_min_m - margin_m <= x <= self.x_max_m + margin_m
            and self.y_min_m - margin_m <= y <= self.y_max_m + margin_m
        )

    @property
    def table_size_m(self) -> float:
        """Side of the square table top, centered on the workspace."""
        return self.size_m + 2 * self.table_margin_m

    def grown(self, margin_m: float) -> Workspace:
        """This square grown by `margin_m` all round, on the same grid and the same table (its
        margin less `margin_m`): the model check's map with the ring beyond the workspace."""
        cells = round(margin_m / self.resolution_m)
        margin = cells * self.resolution_m
        return replace(
            self,
            x_min_m=self.x_min_m - margin,
            y_min_m=self.y_min_m - margin,
            size_m=self.size_m + 2 * margin,
            table_margin_m=self.table_margin_m - margin,
        )

    def table_holds_xy(self, x: float, y: float, radius_m: float = 0.0) -> bool:
        """Whether a disc of radius_m at (x, y) lies on the table top."""
        return self.contains_xy(x, y, margin_m=self.table_margin_m - radius_m)

    def bounds_text(self) -> str:
        """The workspace's bounds as a person reads them (rounded to 0.1 mm)."""
        return f"x in [{self.x_min_m:.4g}, {self.x_max_m:.4g}], y in [{self.y_min_m:.4g}, {self.y_max_m:.4g}]"

    def cells_of_xy(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) int64 of the cells holding world points (x, y) (arrays; unclipped)."""
        col = np.floor((np.asarray(x) - self.x_min_m) / self.resolution_m).astype(np.int64)
        row = np.floor((np.asarray(y) - self.y_min_m) / self.resolution_m).astype(np.int64)
        return row, col

    def pixel_of_xy(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding world point (x, y)."""
        row, col = self.cells_of_xy(x, y)
        return int(row), int(col)

    def xy_of_pixel(self, row: float, col: float) -> np.ndarray:
        """World (x, y) of a cell's center: the inverse of pixel_of_xy."""
        return np.array(
            [self.x_min_m + (col + 0.5) * self.resolution_m, self.y_min_m + (row + 0.5) * self.resolution_m]
        )


@dataclass(frozen=True)
class CameraConfig:
    """Top-down RGB-D camera: 0.5 m above the workspace center, looking straight down."""

    height_above_table_m: float = 0.5
    width_px: int = 400
    height_px: int = 400
    fov_y_rad: float = float(np.deg2rad(60.0))
    near_m: float = 0.05
    far_m: float = 1.5
    # "ideal": the renderer's exact images; "d415": a RealSense D415-class camera's depth noise,
    # invalid bands, flying pixels, holes and color noise (sim.camera_noise), seeded by
    # `noise_seed`, the scene and the time of the frame.
    model: Literal["ideal", "d415"] = "ideal"
    noise_seed: int = 0


@dataclass(frozen=True)
class SimConfig:
    """MultibodyPlant and settling parameters."""

    time_step_s: float = 0.004  # lagged hydroelastic held every clutter grasp tried at 4 ms
    contact_model: ContactModel = "hydroelastic_with_fallback"
    discrete_contact_approximation: DiscreteContactApproximation = "lagged"
    settle_window_s: float = 0.1
    settle_translation_tol_m: float = 0.001
    settle_rotation_tol_rad: float = 0.02
    settle_time_cap_s: float = 3.0
    pool_per_shape: int = 6  # of each random-scene shape (1 of the others); a rebuild grows it
    # Soft enough that a block's contact period (about 5 ms for a cube on the table) is longer
    # than the 4 ms step: at 1e7 Pa (about 2 ms) SAP's near-rigid regularisation stood in for
    # the stiffness, and marginal grasps held or slipped depending on the step (4 ms agreed
    # with 2 ms on 72 of 80 seeded grasps; at 1e6, 78). A resting block sinks in by microns.
    object_hydroelastic_modulus_pa: float = 1.0e6
    object_dissipation_s_per_m: float = 5.0
    friction: float = 0.6
    block_density_kg_m3: float = 600.0


@dataclass(frozen=True)
class SleepConfig:
    """Which blocks an action simulates (activity.Sleeper): a block at rest, with no moving body
    near it, sleeps (its floating joint is locked and its contacts with other sleepers and the
    table are filtered out) until a moving body comes near. A block counts as at rest when, for
    `rest_checks` checks in a row, it moved less than the settling tolerances scaled to one check
    (SimConfig: 1 mm and 0.02 rad per 0.1 s). Displacement, not speed: compliant contact at a
    4 ms step leaves some resting blocks chattering at 1-2 cm/s in place, microns of motion."""

    check_period_s: float = 0.02
    robot_margin_m: float = 0.02  # the gripper moves <= 1 cm per check: woken >= 1 cm ahead
    contact_margin_m: float = 0.002  # a block this close to a moving one is its neighbour ...
    lookahead_checks: float = 2.0  # ... plus this many checks of the moving block's travel
    rest_checks: int = 2


@dataclass(frozen=True)
class SceneConfig:
    """Random-clutter protocol of the paper (method_notes.md)."""

    drop_height_m: float = 0.1
    drop_inset_m: float = 0.1
    random_shapes: tuple[ShapeName, ...] = ("arch", "tile", "slab", "cube", "long_block", "cylinder")


@dataclass(frozen=True)
class PerceptionConfig:
    min_class_pixels: int = 10


LabelRule = Literal["paper", "reference"]


@dataclass(frozen=True)
class LabelConfig:
    """How an executed action is labelled 0, 1 or 2 (labels.py; method_notes.md, Labels). The
    paper's rule is the default; "reference" is its authors' release (occlusion at 25%, and 1 for
    any grasp aimed at the target, effective or not)."""

    rule: LabelRule = "paper"
    occlusion_growth: float = 0.20  # the target mask grew by more than this fraction (reference 0.25)
    ring_px: int = 10  # the crowdedness ring: the target mask dilated this far (diamond), less the mask
    ring_min_height_m: float = 0.02  # a ring cell is occupied between these heights
    ring_max_height_m: float = 0.30
    crowdedness_drop: float = 0.1  # the ring's occupied fraction fell by more than this


@dataclass(frozen=True)
class Config:
    workspace: Workspace = field(default_factory=Workspace)
    camera: CameraConfig = field(default_factory=CameraConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    sleep: SleepConfig = field(default_factory=SleepConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    labels: LabelConfig = field(default_factory=LabelConfig)

    def to_dict(self) -> dict[str, Any]:
        return _to_plain(self)

    def replace(self, **sections: Any) -> "Config":
        return dataclasses.replace(self, **sections)


def _to_plain(obj: Any) -> Any:
    if is_dataclass(obj):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple):
        return list(obj)
    return obj


def _from_plain(cls: type, data: Any, where: str) -> Any:
    """A dataclass from a YAML mapping, every value checked against its field's type: a
    Literal's choices, an int that is an integer, a finite number, a list for a tuple; errors
    name the file and the key."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; expected some of {sorted(known)}")
    hints = typing.get_type_hints(cls, globalns={**globals(), "ShapeName": ShapeName})
    defaults = cls()
    kwargs = {
        name: _typed(hints[name], getattr(defaults, name), value, _key(where, name)) for name, value in data.items()
    }
    return cls(**kwargs)


def _key(where: str, name: str) -> str:
    """'FILE: section.key': the file once, then the key's path."""
    return f"{where}.{name}" if ": " in where else f"{where}: {name}"


def _typed(hint: Any, default: Any, value: Any, where: str) -> Any:
    if is_dataclass(default):
        return _from_plain(type(default), value, where)
    origin = typing.get_origin(hint)
    if origin is Literal:
        choices = typing.get_args(hint)
        if value not in choices:
            raise ValueError(f"{where}: {value!r} is not one of {list(choices)}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise ValueError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        item = typing.get_args(hint)[0]
        return tuple(_typed(item, None, v, f"{where}[{i}]") for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value
    raise TypeError(f"{where}: no loader for the type {hint!r}")


# Where a value can be wrong although finite: the ranges a configuration file may set (section.key:
# low, high). Outside them the plant asserts, the simulation hangs or the camera sees nothing.
RANGES: dict[str, tuple[float, float]] = {
    "sim.time_step_s": (1e-4, 0.02),
    "sim.settle_window_s": (0.01, 5.0),
    "sim.settle_translation_tol_m": (1e-6, 0.05),
    "sim.settle_rotation_tol_rad": (1e-5, 1.0),
    "sim.settle_time_cap_s": (0.01, 60.0),
    "sim.pool_per_shape": (1, 40),
    "sim.object_hydroelastic_modulus_pa": (1e4, 1e10),
    "sim.object_dissipation_s_per_m": (0.0, 100.0),
    "sim.friction": (0.0, 5.0),
    "sim.block_density_kg_m3": (10.0, 20000.0),
    "sleep.check_period_s": (1e-3, 1.0),
    "sleep.robot_margin_m": (0.0, 0.5),
    "sleep.contact_margin_m": (0.0, 0.1),
    "sleep.lookahead_checks": (0.0, 100.0),
    "sleep.rest_checks": (1, 100),
    "camera.height_above_table_m": (0.2, 2.0),
    "camera.width_px": (16, 4096),
    "camera.height_px": (16, 4096),
    "camera.fov_y_rad": (0.1, 3.0),
    "camera.near_m": (0.001, 1.0),
    "camera.far_m": (0.5, 10.0),
    "workspace.size_m": (0.1, 2.0),
    "workspace.resolution_m": (0.0005, 0.02),
    "workspace.table_margin_m": (0.0, 1.0),
    "workspace.table_thickness_m": (0.005, 0.5),
    "workspace.x_min_m": (-2.0, 2.0),
    "workspace.y_min_m": (-2.0, 2.0),
    "workspace.table_top_z_m": (-0.5, 0.5),
    "scene.drop_height_m": (0.0, 0.4),
    "scene.drop_inset_m": (0.0, 0.2),
    "perception.min_class_pixels": (1, 10000),
    "labels.occlusion_growth": (0.0, 10.0),
    "labels.ring_px": (1, 100),
    "labels.ring_min_height_m": (0.0, 0.5),
    "labels.ring_max_height_m": (0.0, 1.0),
    "labels.crowdedness_drop": (0.0, 1.0),
}


def _check_ranges(config: "Config", where: str) -> None:
    for key, (low, high) in RANGES.items():
        section, name = key.split(".")
        value = getattr(getattr(config, section), name)
        if not low <= value <= high:
            raise InputError(f"{where}: {key}", f"{value!r} is out of range", f"a value from {low:g} to {high:g}")
    ws = config.workspace
    if ws.size_m / ws.resolution_m > 2048:
        raise InputError(
            f"{where}: workspace",
            f"{ws.size_m / ws.resolution_m:.0f} cells a side",
            "at most 2048 (size_m / resolution_m)",
        )


def config_from_dict(data: Any, where: str) -> Config:
    """A Config from plain data (a parsed YAML file, a stored manifest), type-checked and
    range-checked."""
    config = _from_plain(Config, data, where)
    _check_ranges(config, where)
    return config


def load_config(path: str | Path | None) -> Config:
    """Defaults, overridden by the sections of a YAML file if one is given."""
    if path is None:
        return Config()
    path = Path(path)
    text = read_text(path, "a YAML configuration file")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise InputError(
            where,
            f"not valid YAML ({one_line(getattr(error, 'problem', None) or error)})",
            "a mapping of configuration sections",
        ) from None
    return config_from_dict(data if data is not None else {}, str(path))


def with_camera(config: Config, model: str | None) -> Config:
    """The configuration with its camera model replaced (`--camera`); unchanged for None."""
    return config if model is None else replace(config, camera=replace(config.camera, model=model))


def plain_config(data: Any, where: str = "config") -> dict[str, Any]:
    """A stored configuration with today's defaults filled in, as JSON: two records compare
    equal when they describe the same configuration, also when one was written before a field
    existed (it ran with that field's default)."""
    return json.loads(json.dumps(config_from_dict(data, where).to_dict()))


DEFAULT_CONFIG = Config()
