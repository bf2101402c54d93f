"""Heightmaps from the rendered camera: geometry within a cell, masks that agree.

Which test guards which claim (benchmarks/mutation_audit.py breaks each in a copy):
- the heightmap's registration to the world: `test_coordination_04_shows_each_cube_where_the_file_puts_it`
  and `test_single_cube_footprint_within_one_cell_and_height_within_2mm`.
"""

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from ge_drake.core.blocks import LABEL_COLORS, TARGET_COLORS
from ge_drake.core.scene import ObjectSpec, SceneSpec, resting_z_m
from ge_drake.core.scene_files import load_preset
from ge_drake.perception.masks import iou
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe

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


def readme_cell(x: float, y: float) -> tuple[int, int]:
    """README: row = floor((y + 0.224) / 0.002), col = floor((x + 0.724) / 0.002)."""
    return int(np.floor((y - WS_Y0) / RES)), int(np.floor((x - WS_X0) / RES))


def test_a_single_cube_fills_exactly_the_cells_of_its_footprint_over_the_whole_map(cache):
    """A 5 cm cube placed with its edges on cell centers (1 mm from every cell boundary), every
    cell of the map judged by the README's formula against its settled top face: the 24 x 24
    cells wholly inside the face read its height within 2 mm and are in the target mask; every
    cell wholly outside reads the table (below 1 mm) and is not; the ring of cells the edges
    cross (half covered: the camera may see the face's rim or the side below it there) reads
    between the table and the top."""
    x, y = WS_X0 + 120 * RES + RES / 2 + 0.025, WS_Y0 + 120 * RES + RES / 2 + 0.025
    spec = scene_of(cube(x, y))
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    X_WO = station.object_poses()[0]
    corners = X_WO.multiply(np.array([[sx, sy, 0.025] for sx in (-0.025, 0.025) for sy in (-0.025, 0.025)]).T)
    low, high = corners[:2].min(axis=1), corners[:2].max(axis=1)
    margins = np.concatenate([(low - [WS_X0, WS_Y0]) % RES, (high - [WS_X0, WS_Y0]) % RES])
    assert np.all((margins > 0.0004) & (margins < RES - 0.0004)), (
        "the settled cube's edges stay off the cell boundaries"
    )
    (first_row, first_col), (last_row, last_col) = readme_cell(*low), readme_cell(*high)
    touched = np.zeros_like(obs.target_mask)
    touched[first_row : last_row + 1, first_col : last_col + 1] = True
    inside = np.zeros_like(touched)
    inside[first_row + 1 : last_row, first_col + 1 : last_col] = True
    ring = touched & ~inside
    assert inside.sum() == 24 * 24 and ring.sum() == 4 * 25
    top = float(corners[2].max())
    depth = obs.depth_heightmap_m
    assert np.abs(depth[inside] - top).max() < 0.002
    assert np.abs(depth[~touched]).max() < 0.001
    assert depth[ring].min() >= -0.001 and depth[ring].max() < top + 0.002
    assert obs.target_mask[inside].all() and not obs.target_mask[~touched].any()
    # The ring's cells are half covered, and what the camera's pixels catch there depends on
    # where they fall; so the map's cell of a world point is checked against the formula itself,
    # on points all over the workspace and just either side of cell boundaries.
    rng = np.random.default_rng(0)
    xs = np.concatenate(
        [
            rng.uniform(WS_X0, WS_X0 + 224 * RES, 5000),
            WS_X0 + RES * np.arange(224) + 1e-9,
            WS_X0 + RES * np.arange(1, 224) - 1e-9,
        ]
    )
    ys = rng.permutation(
        np.resize(
            np.concatenate([rng.uniform(WS_Y0, WS_Y0 + 224 * RES, 5000), WS_Y0 + RES * np.arange(224) + 1e-9]), len(xs)
        )
    )
    rows, cols = station.config.workspace.cells_of_xy(xs, ys)
    expected_cells = np.array([readme_cell(x_, y_) for x_, y_ in zip(xs, ys)])
    assert np.array_equal(np.stack([rows, cols], 1), expected_cells)


def test_coordination_04_shows_each_cube_where_the_file_puts_it(cache, peer_cases):
    """Guards the heightmap's registration (a map shifted by a few cells still shows every cube
    somewhere): each cube's footprint centroid in the label heightmap within one cell of the
    cell center its file position falls in, and 5 cm tall there."""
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


def laid_out(colored: list[tuple[str, tuple[int, int, int]]], columns: int, x0: float, y0: float, dx: float, dy: float):
    """One object per (label, rgb), a shape each from the block set, in a grid of `columns`, each
    turned a little (a tile stood on edge); and a grey cube beside them."""
    from pydrake.math import RollPitchYaw

    shapes = ["cube", "arch", "cylinder", "slab", "prism", "tile", "half_cylinder", "cube", "slab"]
    objects = []
    for i, ((label, rgb), shape) in enumerate(zip(colored, shapes)):
        R = RotationMatrix.MakeYRotation(np.pi / 2) if shape == "tile" else RotationMatrix(RollPitchYaw(0, 0, 0.4 * i))
        x, y = x0 + dx * (i % columns), y0 + dy * (i // columns)
        objects.append(
            ObjectSpec(shape, label, rgb, (x, y, resting_z_m(shape, R) + 0.002), tuple(RollPitchYaw(R).vector()))
        )
    objects.append(ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.33, 0.16, 0.026), (0, 0, 0.3)))
    return objects


def segmented_ious(cache, objects, targets: int) -> list[float]:
    """Each of the first `targets` objects as the target in turn: its segmented mask's IoU with
    the label image's (the scene settled once)."""
    ious = []
    for target in range(targets):
        spec = scene_of(*objects, target=target)
        station = cache.for_scene(spec)
        if target == 0:
            prepare_scene(station, spec)
        obs = observe(station, spec)
        assert obs.target_mask.sum() > 100, spec.objects[target]
        ious.append(iou(obs.target_mask, obs.target_mask_segmented))
    return ious


def test_color_segmenter_agrees_with_the_label_mask_for_every_color(cache):
    colors = list(TARGET_COLORS)
    objects = laid_out([(c, LABEL_COLORS[c]) for c in colors], 4, -0.62, -0.08, 0.08, 0.16)
    ious = segmented_ious(cache, objects, len(colors))
    assert min(ious) > 0.9, dict(zip(colors, ious))


# Nine colors of a peer scene's kind (each object its own, none of the named seven), from
# saturated to greyish and dark; neighbours close in hue (the two reds, the two blues); a light
# violet whose shadow is the table's own color.
CUSTOM_COLORS = [
    (216, 44, 22),
    (230, 90, 60),
    (69, 78, 10),
    (128, 155, 248),
    (60, 80, 200),
    (186, 161, 139),
    (8, 195, 186),
    (19, 4, 44),
    (208, 166, 233),
]


def test_any_rgb_target_is_segmented_as_the_lighting_shows_it(cache):
    """A target the user names by its RGB (peer scenes give every object its own color): its
    mask from the color image alone agrees with the label image's for each of nine colors,
    beside a grey block; and the names and forms `--target` takes parse, the rest are refused."""
    from ge_drake.core.validation import InputError
    from ge_drake.perception.segmentation import parse_target

    objects = laid_out([("custom", rgb) for rgb in CUSTOM_COLORS], 5, -0.66, -0.1, 0.08, 0.17)
    ious = segmented_ious(cache, objects, len(CUSTOM_COLORS))
    assert min(ious) > 0.85, dict(zip(CUSTOM_COLORS, ious))
    assert parse_target("red").rgb == tuple(LABEL_COLORS["red"])
    assert parse_target("#d82c16") == parse_target("216,44,22") and parse_target("216,44,22").name == "custom"
    assert str(parse_target("216, 44, 22")) == "#d82c16"
    for bad in ("magenta", "#12345", "1,2", "256,0,0", "a,b,c"):
        with pytest.raises(InputError, match="--target"):
            parse_target(bad)


def test_the_segmenter_keeps_a_targets_top_and_a_sliver_whole_and_removes_speckle():
    """A sliver of the target between its neighbours (one 3 x 3 core and a one-cell-wide tail, the
    shape scene 520013's target showed) is kept with its tail, which the opening trims under the
    size bound; a target seen in full keeps the opening's mask (its one-cell bumps trimmed); lone
    cells and a two-cell pair, the color noise's speckle, are removed either way."""
    from ge_drake.perception.segmentation import cleaned_mask, segment_color

    sliver = np.zeros((20, 20), bool)
    sliver[5:8, 5:8] = True  # the core
    sliver[8:14, 6] = True  # the tail, one cell wide
    speckle = np.zeros_like(sliver)
    speckle[15, 15] = speckle[2, 17] = speckle[17, 2] = speckle[17, 3] = True
    assert np.array_equal(cleaned_mask(sliver | speckle), sliver)
    image = np.full((20, 20, 3), 90, np.uint8)  # grey: no target color
    image[sliver | speckle] = LABEL_COLORS["blue"]
    # 15 cells; the opening alone leaves the core's 9, under the size bound
    assert np.array_equal(segment_color(image, "blue"), sliver)
    top = np.zeros_like(sliver)
    top[4:10, 4:10] = True
    rim = top.copy()
    rim[10, 6] = rim[3, 6] = rim[6, 10] = True  # one-cell bumps: a rim no 3 x 3 square fits in
    assert np.array_equal(cleaned_mask(rim | speckle), top)


def test_a_d415_frame_keeps_no_flying_pixels_in_the_gap_beside_a_block(cache):
    """A stepped (sensor's) depth's flying pixels are dropped from the model check's geometry:
    the mixed pixels of a cube's edges no longer float in the cells beside it, where fingers
    come down, while the evaluators' heightmap keeps every point (as they were trained). The
    cube stands far off the camera's axis, so its mixed pixels' rays land cells away from it."""
    from dataclasses import replace

    from scipy.ndimage import binary_dilation

    from ge_drake.perception.heightmaps import make_heightmaps
    from ge_drake.sim.camera_noise import D415, noisy_depth
    from ge_drake.sim.station import render

    spec = scene_of(cube(-0.62, 0.12))
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    images, ws = render(station), station.config.workspace
    ideal = make_heightmaps(images.rgb, images.depth_m, None, station.camera_model, ws)
    assert ideal.surface_heightmap_m is None  # continuous depth: nothing to drop
    beside = binary_dilation(ideal.depth_heightmap_m > 0.001, iterations=4)
    beside &= ~binary_dilation(ideal.depth_heightmap_m > 0.001, iterations=1)
    sensor = replace(station.camera_model, depth_unit_m=D415.depth_unit_m)
    floating = {"surface": 0, "every point": 0}
    for seed in range(3):
        depth = noisy_depth(images.depth_m, sensor.fx, D415, np.random.default_rng(seed))
        hm = make_heightmaps(images.rgb, depth, None, sensor, ws)
        floating["surface"] += int((hm.surface_heightmap_m[beside] > 0.008).sum())
        floating["every point"] += int((hm.depth_heightmap_m[beside] > 0.008).sum())
        assert (hm.surface_heightmap_m <= hm.depth_heightmap_m).all()
    assert floating["every point"] >= 30  # the camera model's flying pixels are there to be caught
    assert floating["surface"] <= floating["every point"] / 4
