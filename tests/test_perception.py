"""Heightmaps from the rendered camera: geometry within a cell, masks that agree.

Which test guards which claim (benchmarks/mutation_audit.py breaks each in a copy):
- the heightmap's registration to the world: `test_coordination_04_shows_each_cube_where_the_file_puts_it`
  and `test_single_cube_footprint_within_one_cell_and_height_within_2mm`.
"""

import numpy as np
import pytest

from ge_drake.blocks import LABEL_COLORS, TARGET_COLORS
from ge_drake.episode import observe, prepare_scene
from ge_drake.perception import iou
from ge_drake.scene import ObjectSpec, SceneSpec, load_preset, resting_z_m
from pydrake.math import RotationMatrix

WS_X0, WS_Y0, RES = -0.724, -0.224, 0.002


def scene_of(*objects: ObjectSpec, target: int = 0) -> SceneSpec:
    return SceneSpec("case", "test", tuple(objects), target)


def cube(x: float, y: float, label: str = "red", yaw: float = 0.0) -> ObjectSpec:
    return ObjectSpec("cube", label, LABEL_COLORS[label], (x, y, 0.025), (0.0, 0.0, yaw))


def test_empty_table_reads_zero_and_the_arm_is_out_of_view(cache):
    spec = scene_of(cube(-0.70, 0.20))  # a scene needs a target; keep it in a corner
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    far = obs.depth_heightmap_m[:150, :150]
    assert np.abs(far).max() < 1e-3


def test_single_cube_footprint_within_one_cell_and_height_within_2mm(cache):
    x, y = -0.4731, 0.0437
    spec = scene_of(cube(x, y))
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    rows, cols = np.nonzero(obs.depth_heightmap_m > 0.01)
    # The cells the true 5 cm footprint touches, first and last, against those the map filled.
    first_col, last_col = np.floor([(x - 0.025 - WS_X0) / RES, (x + 0.025 - WS_X0) / RES - 1e-9])
    first_row, last_row = np.floor([(y - 0.025 - WS_Y0) / RES, (y + 0.025 - WS_Y0) / RES - 1e-9])
    assert abs(cols.min() - first_col) <= 1 and abs(cols.max() - last_col) <= 1
    assert abs(rows.min() - first_row) <= 1 and abs(rows.max() - last_row) <= 1
    top = obs.depth_heightmap_m[rows, cols]
    assert abs(np.median(top) - 0.05) < 0.002 and abs(top.max() - 0.05) < 0.002
    assert obs.target_mask.sum() == pytest.approx(25 * 25, rel=0.1)


def test_coordination_04_shows_each_cube_where_the_file_puts_it(cache, peer_cases):
    """Guards the heightmap's registration (a map shifted by a few cells still shows every cube
    somewhere): each cube's footprint centroid in the label heightmap within one cell of the
    cell centre its file position falls in, and 5 cm tall there."""
    path = peer_cases / "gi_coordination" / "coordination-04.txt"
    spec = load_preset(path)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    lines = [line.split() for line in path.read_text().splitlines() if line.strip()]
    cubes = [(k, tokens) for k, tokens in enumerate(lines) if tokens[1] == "4.obj"]
    assert len(cubes) >= 9
    for k, tokens in cubes:
        x, y = float(tokens[2]), float(tokens[3])
        expected = np.array([(y - WS_Y0) / RES - 0.5, (x - WS_X0) / RES - 0.5])  # (row, col) of the point
        rows, cols = np.nonzero(obs.label_heightmap == int(station.blocks.active[k].body.index()))
        assert len(rows) > 100, tokens
        centroid = np.array([rows.mean(), cols.mean()])
        assert np.abs(centroid - expected).max() <= 1.0, (tokens, centroid, expected)
        assert np.median(obs.depth_heightmap_m[rows, cols]) == pytest.approx(0.05, abs=0.003), tokens


def test_colour_segmenter_agrees_with_the_label_mask_for_every_colour(cache):
    colours = list(TARGET_COLORS)
    shapes = ["cube", "arch", "cylinder", "slab", "prism", "tile", "half_cylinder"]
    objects = []
    for i, (colour, shape) in enumerate(zip(colours, shapes)):
        R = RotationMatrix.MakeYRotation(np.pi / 2) if shape == "tile" else RotationMatrix()
        x, y = -0.62 + 0.08 * (i % 4), -0.08 + 0.16 * (i // 4)
        from pydrake.math import RollPitchYaw
        objects.append(ObjectSpec(shape, colour, LABEL_COLORS[colour],
                                  (x, y, resting_z_m(shape, R) + 0.002), tuple(RollPitchYaw(R).vector())))
    objects.append(ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.35, 0.15, 0.026), (0, 0, 0.3)))
    for target in range(len(colours)):
        spec = scene_of(*objects, target=target)
        station = cache.for_scene(spec)
        if target == 0:
            prepare_scene(station, spec)
        obs = observe(station, spec)
        assert obs.target_mask.sum() > 100, colours[target]
        assert iou(obs.target_mask, obs.target_mask_segmented) > 0.9, colours[target]
