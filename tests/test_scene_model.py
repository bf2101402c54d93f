"""The camera-only scene model (planning.scene_model): unseen space is not free, instances come
from the frame, and the segmenter's quality holds on seeded scenes."""

from dataclasses import replace

import numpy as np
import pytest
from pydrake.math import RotationMatrix

from conftest import seen_scene
from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.core.scene import ObjectSpec, SceneSpec, random_scene, resting_z_m
from ge_drake.perception.instances import matched_quality, segment_instances
from ge_drake.perception.perceive import camera_view
from ge_drake.perception.segmentation import TargetColor
from ge_drake.perception.target_instance import judged_target_cells
from ge_drake.planning.candidates import CandidateSettings, camera_checker
from ge_drake.planning.columns import scene_from_heightmap
from ge_drake.planning.fcl_scene import TABLE
from ge_drake.planning.generators import Candidates
from ge_drake.planning.model_check import ExactChecker
from ge_drake.planning.scene_model import BEYOND, UNSEEN, perceived_scene
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import object_heightmap, observe
from ge_drake.sim.truth import scene_from_station


def shadowed_scene() -> SceneSpec:
    """A red long block on end, 10 cm tall, and behind it (away from the camera's nadir at
    x = -0.5) a grey half cylinder lying low, 2.5 cm tall, its near half in the block's shadow."""
    upright = (0.0, 0.0, 0.0)
    tall = ObjectSpec(
        "long_block", "red", LABEL_COLORS["red"], (-0.40, 0.0, resting_z_m("long_block", RotationMatrix())), upright
    )
    low = ObjectSpec(
        "half_cylinder",
        "block",
        LABEL_COLORS["block"],
        (-0.348, 0.0, resting_z_m("half_cylinder", RotationMatrix())),
        upright,
    )
    return SceneSpec("case", "shadowed", (tall, low), 0)


@pytest.fixture(scope="module")
def shadowed(cache):
    spec = shadowed_scene()
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    return station, spec, observe(station, spec)


def grasp_ring(center: tuple[int, int], radius_px: int) -> Candidates:
    """Grasps on a ring of pixels around `center`, at eight jaw angles each."""
    rows, cols = np.mgrid[-radius_px : radius_px + 1, -radius_px : radius_px + 1]
    keep = np.hypot(rows, cols) <= radius_px
    pixels = np.column_stack([rows[keep] + center[0], cols[keep] + center[1]])
    angles = np.arange(8) * np.pi / 8
    pixels, angles = np.repeat(pixels, len(angles), axis=0), np.tile(angles, len(pixels))
    return Candidates("grasp", pixels.astype(int), angles, np.ones(len(angles), bool))


def test_a_grasp_descending_into_a_block_hidden_in_a_shadow_is_refused(shadowed):
    station, spec, obs = shadowed
    ws = station.config.workspace
    hidden = 1
    assert not obs.seen.all()  # the tall block casts a shadow
    truth = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws)
    # The shadow-blind check with 2 mm to spare: a strike it misses is not one at the edge of a
    # seen cell (the heightmap's quantisation), but one in space the camera did not see.
    naive = ExactChecker(
        scene_from_heightmap(obs.depth_heightmap_m, ws), obs.depth_heightmap_m, workspace=ws, clearance_m=0.002
    )
    perceived = perceived_scene(obs, obs.target_mask_segmented, ws)
    camera = ExactChecker(perceived.scene, obs.depth_heightmap_m, workspace=ws)
    candidates = grasp_ring(ws.pixel_of_xy(-0.352, 0.0), 20)  # around the hidden block
    # The grasps whose descent strikes only the hidden block, which the shadow-blind heightmap
    # check lets through: the camera's model must refuse every one of them.
    striking = [
        k
        for k, (p, a) in enumerate(zip(candidates.pixels, candidates.angles_rad))
        if truth.descent_blockers(tuple(p), float(a)) == {hidden} and naive.grasp(tuple(p), float(a))[0]
    ]
    assert len(striking) >= 5
    assert not any(camera.grasp(tuple(candidates.pixels[k]), float(candidates.angles_rad[k]))[0] for k in striking)
    # What they strike in the camera's model is the shadow, owned by the block that casts it.
    met = set().union(
        *(camera.descent_blockers(tuple(candidates.pixels[k]), float(candidates.angles_rad[k])) for k in striking)
    )
    assert perceived.target in met and UNSEEN not in met and TABLE not in met


def test_the_perceived_target_is_the_color_segmenters_and_its_shadow_is_its_own(shadowed):
    station, spec, obs = shadowed
    perceived = perceived_scene(obs, obs.target_mask_segmented, station.config.workspace)
    assert (perceived.instances[obs.target_mask_segmented] == perceived.target).all()
    unseen_columns = ~obs.seen & (perceived.heights_m > 0.002)
    assert unseen_columns.any()
    # The shadow behind the target (toward +x, away from the nadir), up to the hidden block, is
    # the target's; the hidden block's own shadow lies beyond it.
    behind = unseen_columns.copy()
    behind[:, : station.config.workspace.pixel_of_xy(-0.40, 0.0)[1]] = False
    behind[:, station.config.workspace.pixel_of_xy(-0.348, 0.0)[1] :] = False
    assert (perceived.instances[behind] == perceived.target).mean() > 0.9


def test_the_label_instances_ablation_reads_the_label_images_objects(shadowed):
    """`ge_label_instances`: the camera's geometry with the label image's instances. Each
    object's seen cells are one instance, the target the segmented target's; the camera-only
    planner's own view of the frame keeps no label image to read them from."""
    from ge_drake.perception.perceive import camera_view

    station, spec, obs = shadowed
    perceived = perceived_scene(obs, obs.target_mask_segmented, station.config.workspace, label_instances=True)
    truth = object_heightmap(station, obs.label_heightmap, len(spec.objects))
    occupied = obs.seen & (obs.depth_heightmap_m > 0.005)
    for k in range(len(spec.objects)):
        cells = occupied & (truth == k)  # a neighbour's cells in the target's mask are the target's
        ids = np.unique(perceived.instances[cells if k == spec.target_index else cells & ~obs.target_mask_segmented])
        assert len(ids) == 1 and (ids[0] == perceived.target) == (k == spec.target_index), (k, ids)
    assert camera_view(obs).label_heightmap is None and camera_view(obs, keep_labels=True).label_heightmap is not None


# Measured over 102 seeded scenes of 10, 15 and 20 objects with the ideal camera
# (benchmarks/bench_instances.py, BENCHMARKS.md): the bound sits below the spread seen there.
SCENES = [(10, 1), (15, 2), (20, 3)]
MIN_MEAN_IOU, MAX_OVER, MAX_UNDER = 0.7, 0.2, 0.3
# The target's instance, every colored object seen a target in turn, pooled over the three
# scenes: benchmarks/bench_target_instance.py (ideal, 60 scenes) puts three scenes' pooled
# precision at 0.966 or more in 99% of draws and recall at 0.972 or more; on these three,
# 0.991 and 0.994 (whole instances mostly inside the mask: precision 0.948).
MIN_TARGET_PRECISION, MIN_TARGET_RECALL = 0.96, 0.97


@pytest.mark.slow
def test_the_segmenter_keeps_its_measured_quality_on_seeded_scenes(cache):
    results, target_cells = [], np.zeros(3, int)  # the target instances' cells, the target's among them, its own
    for n, seed in SCENES:
        spec = random_scene(n, 710_000 + seed)
        station = cache.for_scene(spec)
        prepare_scene(station, spec)
        obs = observe(station, spec)
        truth = object_heightmap(station, obs.label_heightmap, len(spec.objects))
        instances = segment_instances(obs.color_heightmap, obs.depth_heightmap_m, obs.seen)
        results.append(matched_quality(instances, truth))
        targets = [(k, TargetColor(o.label, o.rgb)) for k, o in enumerate(spec.objects) if o.label != "block"]
        for row in judged_target_cells(obs, instances, truth, targets, station.config.perception):
            if row["rule"] == "color":  # the planner's
                target_cells += (row["cells"], row["true"], row["seen"])
    assert np.mean([r["mean_iou"] for r in results]) >= MIN_MEAN_IOU, results
    assert np.mean([r["over_segmented"] for r in results]) <= MAX_OVER, results
    assert np.mean([r["under_segmented"] for r in results]) <= MAX_UNDER, results
    cells, true, own = target_cells
    assert true / cells >= MIN_TARGET_PRECISION and true / own >= MIN_TARGET_RECALL, target_cells


def test_merged_columns_cover_exactly_the_cells_at_their_heights():
    from ge_drake.planning.columns import merged_columns

    rng = np.random.default_rng(0)
    heights = rng.integers(0, 4, size=(40, 50)) * 7  # mm, with flat runs to merge
    mask = heights > 0
    r0, r1, c0, c1, h = merged_columns(mask, heights)
    painted = np.zeros_like(heights)
    count = np.zeros_like(heights)
    for a, b, c, d, v in zip(r0, r1, c0, c1, h):
        painted[a:b, c:d] = v
        count[a:b, c:d] += 1
    assert (count[mask] == 1).all() and (count[~mask] == 0).all()  # every cell once, no other
    assert np.array_equal(painted, np.where(mask, heights, 0))
    assert len(r0) < mask.sum()  # merged


def test_a_lone_blocks_own_shadow_is_too_thin_to_hide_a_block_and_does_not_refuse_its_grasps(cache):
    """The size prior: the thin shadow behind a block standing alone cannot hold another block,
    so the grasps the true geometry passes (a finger beside the block, in its shadow) pass."""
    tall = shadowed_scene().objects[0]
    spec = SceneSpec("case", "alone", (tall,), 0)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = station.config.workspace
    assert not obs.seen.all()
    truth = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws)
    perceived = perceived_scene(obs, obs.target_mask_segmented, ws)
    camera = ExactChecker(perceived.scene, obs.depth_heightmap_m, workspace=ws)
    candidates = grasp_ring(ws.pixel_of_xy(-0.40, 0.0), 6)
    passing = [
        (tuple(p), float(a))
        for p, a in zip(candidates.pixels, candidates.angles_rad)
        if all(truth.grasp(tuple(p), float(a)))
    ]
    assert len(passing) >= 20
    assert np.mean([all(camera.grasp(*c)) for c in passing]) >= 0.9


def test_the_perceived_columns_hug_a_seen_block_within_a_pixel(shadowed):
    """A block's edge cells are partly empty: the columns' sides are drawn in to the points the
    camera saw there (heightmaps.cell_footprints), so the perceived block is its true footprint
    within one pixel's spacing, where whole cells are up to a cell wider."""
    from ge_drake.planning.columns import box_sides, merged_columns, side_bounds

    station, spec, obs = shadowed
    ws = station.config.workspace
    block = obs.target_mask_segmented & obs.seen & (obs.depth_heightmap_m > 0.002)
    heights_mm = np.ceil(obs.depth_heightmap_m * 1000).astype(int)
    r0, r1, c0, c1, _ = merged_columns(block, heights_mm)
    x, y = box_sides(r0, r1, c0, c1, ws, side_bounds(obs.footprint_m, ws))
    x_cells, y_cells = box_sides(r0, r1, c0, c1, ws)
    true = np.array([-0.40 - 0.025, -0.40 + 0.025, -0.025, 0.025])  # the long block on end: 5 x 5 cm
    hugged = np.array([x[0].min(), x[1].max(), y[0].min(), y[1].max()])
    whole = np.array([x_cells[0].min(), x_cells[1].max(), y_cells[0].min(), y_cells[1].max()])
    pixel_m = station.config.camera.height_above_table_m / station.camera_model.fx
    assert np.abs(hugged - true).max() <= pixel_m, (hugged - true) * 1000
    assert np.abs(hugged - true).sum() < np.abs(whole - true).sum()
    # Every side lies on or inside its cells' edges: the columns never grow.
    assert (x[0] >= x_cells[0] - 1e-9).all() and (x[1] <= x_cells[1] + 1e-9).all()
    assert (y[0] >= y_cells[0] - 1e-9).all() and (y[1] <= y_cells[1] + 1e-9).all()


def test_a_hidden_continuation_must_keep_the_block_convex():
    """A block seen beside a shadow may run on into it, but not where the segment from there
    back to its seen part crosses the bare table the camera saw: a block is convex."""
    from ge_drake.planning.scene_model import convex_continuation

    n = 60
    seen = np.ones((n, n), bool)
    seen[:, 30:] = False  # a shadow over the right half
    block = np.zeros((n, n), bool)
    block[20:30, 20:30] = True  # a block seen at the shadow's edge
    occupied = block.copy()
    rows = np.array([25, 25, 45, 8])
    cols = np.array([32, 40, 35, 35])
    kept = convex_continuation(rows, cols, block, seen, occupied, 0.002)
    # In line with the block: possible. Beside it, past the table seen below and above it: not.
    assert kept.tolist() == [True, True, False, False]
    # Farther than the longest block (11.2 cm) from its far side: not either. 40 cells from it
    # is 8 cm at 2 mm cells, 14 cm at 3.5 mm.
    assert convex_continuation(np.array([25]), np.array([59]), block, seen, occupied, 0.002)[0]
    assert not convex_continuation(np.array([25]), np.array([59]), block, seen, occupied, 0.0035)[0]


def test_a_noisy_flat_top_is_lowered_to_its_median_and_edges_corners_and_spikes_keep_theirs():
    """A 20 x 20-cell top at 50 mm read with the D415's upper-tail noise (up to 3 mm above, as
    each cell keeps its highest point): its inner cells come down to their neighbourhood's
    median, none is raised and none goes below the lowest reading; its corner cells, a lone
    8 mm spike and an unseen cell keep their heights, so the footprint does not shrink."""
    from ge_drake.planning.scene_model import SURFACE_NOISE_M, denoised_tops_m

    rng = np.random.default_rng(3)
    depth = np.zeros((40, 40), np.float32)
    depth[10:30, 10:30] = 0.050 + rng.integers(0, 4, (20, 20)) * 0.001
    depth[20, 20] = 0.058  # a flying pixel over the top: not the camera's noise
    seen = np.ones_like(depth, bool)
    seen[15, 15] = False
    out = denoised_tops_m(depth, seen)
    assert (out <= depth).all() and (out[10:30, 10:30] >= 0.050 - 1e-7).all()
    assert (depth - out).max() <= SURFACE_NOISE_M + 1e-7
    inner = np.s_[11:29, 11:29]
    # The upper tail a finger level with the top would "strike": about a quarter of the cells, then few.
    assert (depth[inner] > 0.0525).mean() > 0.2 and (out[inner] > 0.0525).mean() < 0.05
    for cell in ((10, 10), (10, 29), (29, 10), (29, 29), (20, 20), (15, 15)):
        assert out[cell] == depth[cell], cell
    assert (out[:10] == 0).all() and (out[30:] == 0).all()


def test_fingertips_level_with_a_neighbours_top_pass_on_a_whole_millimetre_camera(d415):
    """A 10 cm block on end and a 5 cm cube beside it, under one finger of the full stroke: the
    grasp puts the fingertips 5 cm up, level with the cube's top, which the true geometry clears.
    A d415 cell keeps its highest point in whole millimetres, so the cube reads up to a step high;
    the check's columns stand the camera's depth step lower and pass the grasp. Read as
    continuous depth (no step), the same frame's columns strike the cube."""
    tall = shadowed_scene().objects[0]
    cube = ObjectSpec(
        "cube", "block", LABEL_COLORS["block"], (-0.315, 0.0, resting_z_m("cube", RotationMatrix())), tall.rpy_WO
    )
    spec = SceneSpec("case", "level", (tall, cube), 0)
    station = d415.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = station.config.workspace
    assert obs.camera.depth_unit_m == 0.001
    grasp = (ws.pixel_of_xy(-0.40, 0.0), 0.0)
    truth = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws)
    assert truth.grasp(*grasp)[0]

    def camera_verdict(observation) -> bool:
        perceived = perceived_scene(observation, observation.target_mask_segmented, ws)
        return ExactChecker(perceived.scene, observation.depth_heightmap_m, workspace=ws).grasp(*grasp)[0]

    continuous = replace(obs, camera=replace(obs.camera, depth_unit_m=0.0))
    assert camera_verdict(obs)
    assert not camera_verdict(continuous)


def test_the_camera_check_asks_the_oracles_clearance_of_continuous_depth(d415):
    """On the d415's whole millimetres the camera's check asks 1.5 mm of sideways clearance (its
    columns keep each cell's highest point); the same frame read as continuous depth, where the
    columns hug the blocks, gets the oracle's 3 mm, as the oracle's check does on either."""
    from ge_drake.perception.perceive import camera_view
    from ge_drake.planning.candidates import CAMERA_CLEARANCE_M, MODEL_CHECK_CLEARANCE_M, checked_candidates
    from ge_drake.planning.policy import ABLATIONS, GEConfig

    spec = shadowed_scene()
    station = d415.for_scene(spec)
    prepare_scene(station, spec)
    stepped = observe(station, spec)
    continuous = replace(stepped, camera=replace(stepped.camera, depth_unit_m=0.0))
    camera, oracle = GEConfig().candidates, GEConfig(**ABLATIONS["ge_oracle"]).candidates

    def clearance(obs, settings) -> float:
        seen = camera_view(obs) if settings.scene_source == "camera" else obs
        return checked_candidates(seen, station, np.random.default_rng(0), settings, 0).checker.clearance_m

    assert clearance(stepped, camera) == CAMERA_CLEARANCE_M < MODEL_CHECK_CLEARANCE_M
    assert clearance(continuous, camera) == MODEL_CHECK_CLEARANCE_M
    assert clearance(stepped, oracle) == clearance(continuous, oracle) == MODEL_CHECK_CLEARANCE_M


def test_an_instance_larger_than_any_block_is_several_merged():
    """A lying slab is one block; a 3 x 3 grid of cubes less its middle one (one instance on a
    camera: same color, same height, packed) covers more than any block can, leaning or not."""
    from ge_drake.core.config import Config
    from ge_drake.planning.scene_model import MOST_BLOCK_AREA_M2, merged_instances

    ws = Config().workspace
    cells = MOST_BLOCK_AREA_M2 / ws.resolution_m**2
    assert 1250 < cells < 5000  # above a slab's 10 x 5 cm face, below eight cubes' 5 x 5 cm
    instances = np.full((ws.cells, ws.cells), -1)
    instances[10:35, 10:60] = 0  # the slab, 5 x 10 cm
    instances[100:175, 100:175] = 1  # the grid, 15 x 15 cm
    instances[125:150, 125:150] = 2  # its middle cube, the target
    assert merged_instances(instances, instances >= 0, ws) == {1}
    assert merged_instances(instances, np.zeros_like(instances, bool), ws) == frozenset()


def lying_cylinder_scene(x: float) -> SceneSpec:
    """A red cylinder lying on its side at (x, 0), its axis along y: its flank toward +x faces
    away from the camera's nadir (x = -0.5) and hides its widest part."""
    R_WO = RotationMatrix.MakeXRotation(np.pi / 2)
    cylinder = ObjectSpec(
        "cylinder", "red", LABEL_COLORS["red"], (x, 0.0, resting_z_m("cylinder", R_WO)), (np.pi / 2, 0, 0)
    )
    return SceneSpec("case", "lying-cylinder", (cylinder,), 0)


@pytest.mark.parametrize("camera", ["cache", "d415"])
def test_a_finger_descending_beside_a_round_flanks_hidden_bulge_is_refused(camera, request, monkeypatch):
    """The ray grazing a lying cylinder's far flank touches it above its widest part: the camera
    sees the table up to there, and a finger coming down in that last sliver strikes the flank
    (grasps whose far finger comes down beside the flank; on the d415 the flank's last pixel is
    often a flying one, dropped). The check's band of the hidden bulge (`hidden_flanks`)
    refuses them; without it, some pass. The grasps the truth passes with room to spare mostly
    stay."""
    from ge_drake.planning import scene_model

    cache = request.getfixturevalue(camera)  # the ideal camera's station, or the d415's
    spec = lying_cylinder_scene(-0.33)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = station.config.workspace
    touching = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws, clearance_m=0.0)
    center = ws.pixel_of_xy(-0.33, 0.0)
    rows, cols = np.mgrid[-16:17, -16:-10]  # grasp centers whose far finger comes down near the far flank
    pixels = np.column_stack([rows.ravel() + center[0], cols.ravel() + center[1]])
    angles = np.arange(8) * np.pi / 8
    candidates = Candidates(
        "grasp", np.repeat(pixels, 8, axis=0), np.tile(angles, len(pixels)), np.ones(8 * len(pixels), bool)
    )
    blockers = touching.descent_blockers_of(candidates)
    striking = [k for k, met in enumerate(blockers) if met == {0}]
    free = [k for k, met in enumerate(blockers) if not met]
    assert len(striking) >= 50 and len(free) >= 500

    def descents_passed(which: list[int]) -> np.ndarray:
        # The planner's own check of this camera's frame (its clearance, the target exclusive).
        view = camera_view(obs)
        settings = CandidateSettings(scene_source="camera")
        camera, _ = camera_checker(view, ws, settings.check_clearance_m(view.camera.depth_unit_m), True)
        return np.array([camera.grasp(tuple(candidates.pixels[k]), float(candidates.angles_rad[k]))[0] for k in which])

    banded = descents_passed(striking)
    kept = descents_passed(free).mean()
    no_band = np.zeros(obs.seen.shape, bool), np.full((*obs.seen.shape, 4), np.nan, np.float32)
    monkeypatch.setattr(scene_model, "hidden_flanks", lambda *args: no_band)
    assert not banded.any()
    assert descents_passed(striking).sum() >= 3  # the band is what refuses them
    assert kept >= 0.9 * descents_passed(free).mean()


def test_a_grasp_whose_finger_comes_down_on_a_block_beyond_the_workspace_is_refused(cache):
    """A block pushed out of the workspace is out of the heightmap but in the camera's view:
    the check's map takes in the ring beyond the workspace (`with_the_ring`), so the outer
    finger of a grasp on a cube at the edge, coming down on the block beyond, is refused; the
    grasp across the other way passes, and the block beyond is nobody's the check knows."""
    upright = (0.0, 0.0, 0.0)
    z = resting_z_m("cube", RotationMatrix())
    target = ObjectSpec("cube", "red", LABEL_COLORS["red"], (-0.305, 0.0, z), upright)
    beyond = ObjectSpec("cube", "block", LABEL_COLORS["block"], (-0.24, 0.0, z), upright)  # wholly past x = -0.276
    station, _, truth, view = seen_scene(cache, SceneSpec("case", "beyond", (target, beyond), 0))
    ws = station.config.workspace
    camera, _ = camera_checker(view, ws, CandidateSettings(scene_source="camera").check_clearance_m(0.0), True)
    pixel = ws.pixel_of_xy(-0.305, 0.0)
    across_x, across_y = (pixel, 0.0), (pixel, np.pi / 2)  # the jaw closing along x, along y
    assert truth.descent_blockers(*across_x) == {1} and not truth.descent_blockers(*across_y)
    assert not camera.grasp(*across_x)[0]
    assert all(camera.grasp(*across_y))
    assert camera.descent_blockers(*across_x) == {BEYOND}
    blind = camera_checker(replace(view, beyond_heightmap_m=None), ws, camera.clearance_m, True)[0]
    assert blind.grasp(*across_x)[0]  # the workspace's heightmap alone sees nothing there
