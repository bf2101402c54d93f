"""The target hidden beneath a block lying across it (planning.beneath): the camera sees the
block and the target's two ends, and a grasp on the block whose pads reach down to the target
would lift both."""

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from conftest import seen_scene
from ge_drake.core.blocks import LABEL_COLORS, SHAPES
from ge_drake.core.scene import ObjectSpec, SceneSpec, resting_z_m
from ge_drake.planning import scene_model
from ge_drake.planning.candidates import CandidateSettings, camera_checker

X_M = -0.45  # the pile's center, near the camera's nadir (x = -0.5)


def bridged_scene() -> SceneSpec:
    """A red slab lying along x, and a grey slab lying across its middle along y (its ends
    overhang the red one's sides, 2.5 cm above the table)."""
    z_low = resting_z_m("slab", RotationMatrix())
    target = ObjectSpec("slab", "red", LABEL_COLORS["red"], (X_M, 0.0, z_low), (0.0, 0.0, 0.0))
    z_top = SHAPES["slab"].extent_m[2] + z_low
    across = ObjectSpec("slab", "block", LABEL_COLORS["block"], (X_M, 0.0, z_top), (0.0, 0.0, np.pi / 2))
    return SceneSpec("case", "bridged", (target, across), 0)


@pytest.mark.parametrize("camera", ["cache", "d415"])
def test_a_grasp_on_a_block_lying_across_the_target_is_refused_where_its_pads_reach_the_target(
    camera, request, monkeypatch
):
    cache = request.getfixturevalue(camera)  # the ideal camera's station, or the d415's
    station, _, truth, view = seen_scene(cache, bridged_scene())
    ws = station.config.workspace
    clearance = CandidateSettings(scene_source="camera").check_clearance_m(view.camera.depth_unit_m)
    # Grasps on the grey slab's middle closing along its length (y): the pads come down over
    # the red slab, 4 cm below the grey one's top, beside the red one's hidden middle.
    center = ws.pixel_of_xy(X_M, 0.0)
    across = [((center[0], center[1] + dc), np.pi / 2) for dc in (-3, 0, 3)]
    assert all(truth.closing_owners(*g) == {0, 1} for g in across)
    camera_check, target = camera_checker(view, ws, clearance, True)
    assert target in camera_check.closing_owners(*across[1])
    assert not any(camera_check.grasp(*g)[1] for g in across)
    end = (ws.pixel_of_xy(X_M - 0.04, 0.0), np.pi / 2)  # the red slab's own grasp on its seen end
    assert truth.closing_owners(*end) == {0} and camera_check.closing_owners(*end) == {target}
    # Without the space beneath, the camera's columns give the pads the grey slab alone; the
    # target's own grasp is the same either way.
    monkeypatch.setattr(scene_model, "target_beneath_m", lambda heights, *a: np.zeros(heights.shape, np.float32))
    blind, _ = camera_checker(view, ws, clearance, True)
    assert all(blind.grasp(*g)[1] for g in across)
    assert blind.grasp(*end) == camera_check.grasp(*end)


def test_the_target_lies_beneath_a_higher_block_inside_its_hull_and_not_beside_it():
    """On a 2 mm map: the target's two seen ends with a block 3 cm higher lying across between
    them (inside the hull of its seen parts), a block as high standing 2 cm beside it (beyond the
    hull's 6 mm), and a block level with it at its far end."""
    heights = np.zeros((60, 60), np.float32)
    owners = np.full((60, 60), -1)
    heights[20:30, 5:15] = heights[20:30, 25:35] = 0.025  # the target's seen ends
    owners[20:30, 5:15] = owners[20:30, 25:35] = 7
    heights[12:36, 15:25], owners[12:36, 15:25] = 0.055, 1  # lying across its middle
    heights[40:50, 5:35], owners[40:50, 5:35] = 0.055, 2  # standing beside it, 2 cm away
    heights[20:30, 35:45], owners[20:30, 35:45] = 0.027, 3  # level with it
    beneath = scene_model.target_beneath_m(heights, owners, 7, heights > 0, 0.002)
    assert np.allclose(beneath[17:33, 15:25], 0.025)  # the middle and 6 mm on, up to the target's top
    assert not beneath[:17].any() and not beneath[33:].any()  # farther from the hull, and the block beside
    assert not beneath[:, 35:].any()  # the level block
    assert not beneath[owners == 7].any()  # the target's own cells are its columns already
