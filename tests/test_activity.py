"""Sleeping blocks: resting blocks far from anything moving are locked, and wake when it comes near."""

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.core.decisions import Decision
from ge_drake.core.scene import ObjectSpec, SceneSpec, resting_z_m
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import observe
from ge_drake.sim.sleeping_blocks import Sleeper


def cubes(*xy) -> SceneSpec:
    z = resting_z_m("cube", RotationMatrix()) + 0.001
    objects = tuple(ObjectSpec("cube", "red", LABEL_COLORS["red"], (x, y, z), (0.0, 0.0, 0.0)) for x, y in xy)
    return SceneSpec("case", "cubes", objects, 0)


def test_resting_blocks_sleep_stay_put_and_wake_on_release(cache):
    spec = cubes((-0.6, -0.1), (-0.5, 0.0), (-0.4, 0.1))
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    sleeper = Sleeper(station, station.config.sleep)
    assert sleeper.update() == 0 and sleeper.all_asleep()
    context = station.plant_context
    assert all(o.body.is_locked(context) for o in station.blocks.active)
    before = [X.translation() for X in station.object_poses()]
    station.simulator.AdvanceTo(station.context.get_time() + 0.2)
    after = [X.translation() for X in station.object_poses()]
    assert np.allclose(before, after, atol=1e-9)
    sleeper.release()
    assert not any(o.body.is_locked(context) for o in station.blocks.active)
    # The table contacts, filtered while asleep, are back: the cubes stay on the table.
    station.simulator.AdvanceTo(station.context.get_time() + 0.2)
    heights = [X.translation()[2] for X in station.object_poses()]
    assert np.allclose(heights, before[0][2], atol=1e-3)


def test_a_pushed_cube_wakes_the_cube_it_pushes(cache):
    x0, y0, spacing = -0.52, 0.0, 0.06  # the second cube 1 cm behind the first
    spec = cubes((x0, y0), (x0 + spacing, y0))
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = station.config.workspace
    row, col = ws.pixel_of_xy(x0 - 0.025 - 0.03 - 0.012, y0)
    before = [X.translation() for X in station.object_poses()]
    outcome = execute(station, spec, Decision("push", (row, col), 0.0), obs.depth_heightmap_m)
    after = [X.translation() for X in station.object_poses()]
    assert outcome.outcome == "done", outcome.reason
    first, second = (a[0] - b[0] for a, b in zip(after, before))
    assert first > 0.05
    # Asleep at the start (nothing near it), the second cube must wake and be pushed along.
    assert second == pytest.approx(first - (spacing - 0.05), abs=0.01)
    assert outcome.mean_awake_objects < 2.0  # ... and sleep while the gripper is far


@pytest.mark.parametrize("gap_m", [0.003, 0.008])
def test_a_block_struck_into_a_close_neighbour_wakes_it_before_they_touch(cache, gap_m):
    # Pushed at 0.2 m/s, the first cube closes a gap of a few mm within one 20 ms check: its
    # neighbour must wake on the first cube's measured travel, not once they already touch
    # (struck while locked, it would act as a wall for up to one check).
    x0 = -0.52
    spec = cubes((x0, 0.0), (x0 + 0.05 + gap_m, 0.0))
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    row, col = station.config.workspace.pixel_of_xy(x0 - 0.025 - 0.03 - 0.012, 0.0)
    before = [X.translation() for X in station.object_poses()]
    outcome = execute(station, spec, Decision("push", (row, col), 0.0), obs.depth_heightmap_m)
    first, second = (a[0] - b[0] for a, b in zip((X.translation() for X in station.object_poses()), before))
    assert outcome.late_wakes == 0
    assert second == pytest.approx(first - gap_m, abs=0.01)
