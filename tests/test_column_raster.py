"""The camera-only model check's raster of columns (planning.column_raster) answers as FCL does
on the same boxes, and its fast disc opening is scipy's."""

import numpy as np
import pytest
from scipy.ndimage import binary_opening

from ge_drake.core.config import DEFAULT_CONFIG
from ge_drake.core.gripper import RG2
from ge_drake.core.scene import random_scene
from ge_drake.perception.instances import OCCUPIED_MIN_M
from ge_drake.planning.column_raster import ColumnScene
from ge_drake.planning.fcl_scene import TABLE, SweptBox
from ge_drake.planning.generators import Candidates
from ge_drake.planning.model_check import ExactChecker
from ge_drake.planning.primitives import PrimitiveConfig
from ge_drake.planning.scene_model import _disc, disc_opening, perceived_scene
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe


def verdicts(checker: ExactChecker, pixel, angle: float, opening: float):
    return (
        checker.grasp(pixel, angle, opening),
        checker.push(pixel, angle),
        checker.edge_push(pixel, angle),
        checker.closing_owners(pixel, angle, opening),
        checker.descent_blockers(pixel, angle, opening),
    )


def test_the_raster_answers_every_query_as_fcl_on_the_same_perceived_columns(d415):
    """Grasps at several openings, pushes and edge pushes, and which objects a grasp closes on
    and strikes, on a d415 frame's perceived scene (whole-millimetre depth: finger bottoms meet
    column tops to the last bit): the raster and FCL's BVH of the same boxes agree on every one."""
    seed = 9142
    spec = random_scene(12, seed)
    station = d415.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = station.config.workspace
    perceived = perceived_scene(obs, obs.target_mask, ws)
    raster = perceived.scene
    assert isinstance(raster, ColumnScene)
    checkers = [
        ExactChecker(
            scene, obs.depth_heightmap_m, workspace=ws, clearance_m=0.003, target=perceived.target, raise_margin_m=0.001
        )
        for scene in (raster, raster.fcl)
    ]
    rng = np.random.default_rng(seed)
    occupied = np.argwhere(obs.depth_heightmap_m > OCCUPIED_MIN_M)
    pixels = np.concatenate([occupied[rng.integers(len(occupied), size=100)], rng.integers(0, ws.cells, (20, 2))])
    answers = [[], []]
    for row, col in pixels:
        angle, opening = float(rng.uniform(0, np.pi)), float(rng.choice([0.02, 0.05, 0.085]))
        for checker, out in zip(checkers, answers):
            out.append(verdicts(checker, (int(row), int(col)), angle, opening))
    assert answers[0] == answers[1]
    # The sample is not trivial: descents and pushes pass and fail, and meet several objects.
    for verdict in ([a[0][0] for a in answers[0]], [a[1] for a in answers[0]]):
        assert 0 < sum(verdict) < len(verdict)
    assert len(set().union(*(a[4] for a in answers[0])) - {TABLE}) >= 5
    # The batched checks the policy runs (every candidate's query at once) answer the same too.
    openings = (0.085, 0.06, 0.04, 0.025)
    grasps = Candidates("grasp", pixels, rng.uniform(0, np.pi, len(pixels)), np.ones(len(pixels), bool))
    grasps = grasps.with_openings(rng.choice(openings, len(pixels)))
    widest = [checker.widest_safe_openings(grasps, openings) for checker in checkers]
    np.testing.assert_array_equal(*widest)
    assert 0 < np.isfinite(widest[0]).sum() < len(pixels)
    # With raised grasps too: the raster's heights of what a descent meets (ties asked exactly)
    # give FCL's verdicts at each raise, and some grasps pass only raised.
    ladder = PrimitiveConfig().grasp_raises_m
    on_blocks = np.repeat(occupied[rng.integers(len(occupied), size=100)], 8, axis=0)
    on_blocks = Candidates("grasp", on_blocks, np.tile(np.arange(8) * np.pi / 8, 100), np.ones(800, bool))
    for batch, widths in ((grasps, openings), (on_blocks, RG2.pregrasp_openings_m)):
        forms = [checker.safe_grasp_forms(batch, widths, ladder) for checker in checkers]
        for raster_form, fcl_form in zip(*forms):
            np.testing.assert_array_equal(raster_form, fcl_form)
    assert (forms[0][1] > 0).sum() >= 2, forms[0][1]
    # What each grasp's pads would close on, asked as one batch, is each single query's answer.
    one_by_one = [
        checkers[0].closing_owners(tuple(px), float(a), grasps.opening_m(k))
        for k, (px, a) in enumerate(zip(grasps.pixels, grasps.angles_rad))
    ]
    assert checkers[0].closing_owners_of(grasps) == checkers[1].closing_owners_of(grasps) == one_by_one
    assert sum(len(met) > 1 for met in one_by_one) >= 3
    # So is what each grasp's descent strikes (the blocker rule's probes), raised too.
    raised = grasps.with_raises(rng.choice(ladder, len(pixels)))
    struck = [
        checkers[0].descent_blockers(tuple(px), float(a), raised.opening_m(k), raised.raise_m(k))
        for k, (px, a) in enumerate(zip(raised.pixels, raised.angles_rad))
    ]
    assert checkers[0].descent_blockers_of(raised) == checkers[1].descent_blockers_of(raised) == struck
    assert sum(len(met - {TABLE}) > 1 for met in struck) >= 3
    pushes = Candidates("push", pixels, grasps.angles_rad, np.ones(len(pixels), bool))
    np.testing.assert_array_equal(*(checker.check(pushes) for checker in checkers))
    # The FCL scene built only near a query (the arm's clearance check) answers it as the whole.
    for row, col in pixels[:40]:
        x, y = ws.xy_of_pixel(int(row), int(col))
        around = np.array([[x - 0.02, x + 0.02, y - 0.02, y + 0.02]])
        probe = SweptBox.of_size((0.03, 0.03, 0.04))
        pose = (np.eye(3), np.array([x, y, 0.02]))
        assert raster.fcl_near(around).owners_met(probe, *pose) == raster.fcl.owners_met(probe, *pose)


def test_the_raster_refuses_a_tilted_box():
    """The raster's footprint test holds for boxes with a vertical axis only: any other is an error."""
    raster = ColumnScene(np.zeros((4, 4)), np.zeros((4, 4), int), DEFAULT_CONFIG.workspace, OCCUPIED_MIN_M)
    tilted = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    box = SweptBox.of_size((0.01, 0.01, 0.01))
    with pytest.raises(ValueError, match="vertical axis"):
        raster.hits(box, tilted, np.zeros(3))
    with pytest.raises(ValueError, match="vertical axis"):
        raster.hits_many(box, tilted[None], np.zeros((1, 3)))


@pytest.mark.parametrize("diameter", [1, 2, 3, 11, 21, 24])
def test_the_disc_opening_is_scipys(diameter):
    rng = np.random.default_rng(diameter)
    for density in (0.5, 0.8, 0.95, 0.99):
        mask = rng.random((60, 70)) < density
        assert np.array_equal(disc_opening(mask, diameter), binary_opening(mask, structure=_disc(diameter)))


def test_a_column_on_the_maps_edge_runs_on_beyond_it():
    """The heightmap ends at the workspace's edge; a block standing on it need not. With
    `beyond_edge_m`, a box beyond the edge beside an edge column meets it (raster and FCL
    alike); without, and beside a column short of the edge, it does not."""
    ws = DEFAULT_CONFIG.workspace
    n, res = ws.cells, ws.resolution_m
    heights = np.zeros((n, n))
    owners = np.full((n, n), -1)
    heights[100:110, n - 6 :], owners[100:110, n - 6 :] = 0.04, 3  # a block on the +x edge
    heights[140:150, n - 12 : n - 2], owners[140:150, n - 12 : n - 2] = 0.04, 4  # one 4 mm short of it
    box = SweptBox.of_size((0.01, 0.01, 0.02))
    x_out = ws.x_min_m + n * res + 0.02  # 2 cm beyond the edge
    R = np.eye(3)
    for beyond, met_edge in ((0.05, {3}), (0.0, set())):
        scene = ColumnScene(heights, owners, ws, 0.002, beyond_edge_m=beyond)
        for row, met in ((105, met_edge), (145, set())):
            p = np.array([x_out, ws.y_min_m + (row + 0.5) * res, 0.04])  # across the tops (FCL asks faces)
            assert scene.owners_met(box, R, p, blocks_only=True) == met
            assert scene.fcl.owners_met(box, R, p, blocks_only=True) == met
