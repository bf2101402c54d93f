"""Settling: every block shape comes to rest at its height; random drops stay on the table."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from ge_drake.core.blocks import BLOCK_SHAPES, LABEL_COLORS
from ge_drake.core.scene import ObjectSpec, SceneSpec, random_scene, resting_z_m
from ge_drake.sim.episode import prepare_scene

# Each shape on the face it rests on (the tile's frame stands it on edge).
RESTING = {name: RotationMatrix() for name in BLOCK_SHAPES}
RESTING["tile"] = RotationMatrix.MakeYRotation(np.pi / 2)


def test_every_shape_settles_at_its_expected_height(cache):
    objects = []
    for i, name in enumerate(BLOCK_SHAPES):
        R = RESTING[name]
        x, y = -0.62 + 0.12 * (i % 4), -0.1 + 0.2 * (i // 4)
        objects.append(
            ObjectSpec(
                name,
                "red" if i == 0 else "block",
                LABEL_COLORS["block"],
                (x, y, resting_z_m(name, R) + 0.01),
                tuple(RollPitchYaw(R).vector()),
            )
        )
    spec = SceneSpec("case", "shapes", tuple(objects), 0)
    station = cache.for_scene(spec)
    settle_record, _ = prepare_scene(station, spec)
    assert settle_record["settled"]
    for obj, X in zip(objects, station.object_poses()):
        expected = resting_z_m(obj.shape, RESTING[obj.shape])
        assert X.translation()[2] == pytest.approx(expected, abs=0.002), obj.shape
        tilt = np.arccos(np.clip(X.rotation().col(2) @ RESTING[obj.shape].col(2), -1, 1))
        assert tilt < np.deg2rad(3), obj.shape


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0])  # one seed: every collection and benchmark settles hundreds
def test_random_20_object_drop_settles_on_the_table(cache, seed):
    spec = random_scene(20, seed)
    station = cache.for_scene(spec)
    settle_record, _ = prepare_scene(station, spec)
    ws = station.config.workspace
    for k, X in enumerate(station.object_poses()):
        p = X.translation()
        assert p[2] > ws.table_top_z_m - 0.002, f"object {k} below the table: {p}"
        assert ws.contains_xy(p[0], p[1], margin_m=0.05), f"object {k} flew off: {p}"
    assert not settle_record["below_table"]


def test_start_penetrations_name_the_table_the_robot_and_other_objects(cache):
    sunk = ObjectSpec("cube", "red", LABEL_COLORS["red"], (-0.5, 0.0, 0.025 - 0.005), (0.0, 0.0, 0.0))
    above = ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.5, 0.0, 0.020 + 0.05 - 0.004), (0.0, 0.0, 0.0))
    station = cache.for_scene(SceneSpec("case", "sunk", (sunk, above), 0))
    _, start = prepare_scene(station, SceneSpec("case", "sunk", (sunk, above), 0))
    found = {(p["object"], p["other"]) for p in start}
    assert (0, "table") in found and ((0, "object 1") in found or (1, "object 0") in found)
    assert all(p["other"] != "robot" for p in start)
