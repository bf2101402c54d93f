"""SCT verdicts against exact FCL collision checks on the RG2's geometry, and the model-checked
policy against an independent check.

Which test guards which claim (a mutation audit broke each in a copy):
- the model check in `policy.sct_grasp_policy`, fallback included:
  `test_model_checked_policy_hands_on_nothing_the_stations_own_geometry_finds_striking`;
- nothing unchecked when every candidate fails: `test_model_checked_fallback_says_no_action...`;
- the SCT tests both fingers, at every orientation:
  `test_sct_rejects_an_obstacle_under_either_finger_at_every_orientation...`.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from ge_drake.core.config import DEFAULT_CONFIG
from ge_drake.core.decisions import Decision, NoAction
from ge_drake.core.scene import random_scene
from ge_drake.planning.baselines import _fallback, sct_grasp_policy
from ge_drake.planning.columns import scene_from_heightmap
from ge_drake.planning.fcl_scene import TABLE, scene_from_boxes
from ge_drake.planning.generators import SCTConfig, fallback_push, grasp_sct, push_sct, roi_pixels
from ge_drake.planning.model_check import ExactChecker
from ge_drake.planning.primitives import PrimitiveConfig
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from ge_drake.sim.truth import scene_from_station
from independent_check import descent_strikes

WS = DEFAULT_CONFIG.workspace


def rasterise(boxes) -> np.ndarray:
    """The heightmap a perfect top-down camera gives of axis-aligned boxes on the table."""
    hm = np.zeros((WS.cells, WS.cells), np.float32)
    rows, cols = np.mgrid[0 : WS.cells, 0 : WS.cells]
    x = WS.x_min_m + (cols + 0.5) * WS.resolution_m
    y = WS.y_min_m + (rows + 0.5) * WS.resolution_m
    for (sx, sy, sz), (cx, cy, cz) in boxes:
        inside = (np.abs(x - cx) <= sx / 2) & (np.abs(y - cy) <= sy / 2)
        hm = np.where(inside, np.maximum(hm, cz + sz / 2), hm)
    return hm


def verdicts(boxes, pixel, angle):
    hm = rasterise(boxes)
    exact = ExactChecker(scene_from_boxes(boxes), hm).grasp(pixel, angle)
    pixels = roi_pixels(pixel, 1, WS.cells)
    sct = grasp_sct(hm, pixels)
    k = int(round(angle / (np.pi / 16)))
    return bool(sct.valid[k]), exact


CUBE = ((0.05, 0.05, 0.05), (-0.5, 0.0, 0.025))
CENTER = WS.pixel_of_xy(-0.5, 0.0)


def test_block_between_open_fingers_is_valid_for_both():
    sct, (descent_free, closes) = verdicts([CUBE], CENTER, 0.0)
    assert sct and descent_free and closes


def test_grasp_over_empty_table_closes_on_nothing():
    sct, (descent_free, closes) = verdicts([CUBE], (CENTER[0] + 60, CENTER[1]), 0.0)
    assert not sct and descent_free and not closes


def test_neighbour_under_a_finger_is_rejected_by_both():
    neighbour = ((0.03, 0.05, 0.05), (-0.5 + 0.062, 0.0, 0.025))
    sct, (descent_free, closes) = verdicts([CUBE, neighbour], CENTER, 0.0)
    assert not sct and not descent_free


def test_thin_wall_between_the_sct_samples():
    """A 4 mm wall standing 6.2 cm from the center, between the finger zone's two sample rows
    (5.6 and 6.8 cm): the SCT's samples read the table on both sides of it and accept; the exact
    check finds the finger descending onto the wall and rejects. This is the SCT's known blind
    spot, and why model-checked mode exists."""
    wall = ((0.004, 0.06, 0.08), (-0.5 + 0.062, 0.0, 0.04))
    sct, (descent_free, closes) = verdicts([CUBE, wall], CENTER, 0.0)
    assert sct, "the SCT samples straddle the wall"
    assert not descent_free and closes


def test_heightmap_geometry_agrees_with_true_geometry_on_boxes():
    boxes = [CUBE, ((0.1, 0.05, 0.025), (-0.42, 0.05, 0.0125))]
    hm = rasterise(boxes)
    pixels = roi_pixels(CENTER, 40, WS.cells)
    grasps = grasp_sct(hm, pixels)
    pick = np.random.default_rng(0).choice(len(grasps), 2000, replace=False)
    subset = grasps.subset(pick)
    true = ExactChecker(scene_from_boxes(boxes), hm).check(subset)
    from_map = ExactChecker(scene_from_heightmap(hm), hm).check(subset)
    assert (true == from_map).mean() > 0.97


def test_push_start_on_free_table_beside_a_cube():
    hm = rasterise([CUBE])
    checker = ExactChecker(scene_from_boxes([CUBE]), hm)
    pushes = push_sct(hm, roi_pixels(CENTER, 100, WS.cells), CENTER)
    beside = np.flatnonzero(np.all(pushes.pixels == (CENTER[0], CENTER[1] - 30), axis=1))
    assert pushes.valid[beside].all()
    assert checker.check(pushes.subset(beside)).all()


# Seeded scenes where the check matters (the independent Drake check finds the unchecked choice
# striking): 7000, the nearest SCT grasp strikes block 0; 7004, no SCT grasp lies on the target
# and the centroid fallback strikes three blocks.
@pytest.mark.parametrize("n_objects, seed", [(10, 7000), (15, 7004)])
def test_model_checked_policy_hands_on_nothing_the_stations_own_geometry_finds_striking(cache, n_objects, seed):
    """Guards: the model check in `sct_grasp_policy`, and its fallback when no SCT grasp is left
    (which handed on the unchecked baseline grasp). The verdict comes from `descent_strikes`
    (Drake's geometry of the RG2 posed by IK), not from the checker under test."""
    spec = random_scene(n_objects, seed)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    unchecked = sct_grasp_policy(obs, station, model_checked=False)
    assert descent_strikes(station, unchecked, obs.depth_heightmap_m), "a scene where the check matters"
    log = []
    decision = sct_grasp_policy(obs, station, model_checked=True, log=log)
    assert isinstance(decision, Decision), decision
    assert descent_strikes(station, decision, obs.depth_heightmap_m) == []
    checker = ExactChecker(scene_from_station(station), obs.depth_heightmap_m)
    if decision.primitive == "grasp":
        assert all(checker.grasp(decision.pixel, decision.angle_rad))
    else:
        assert checker.push(decision.pixel, decision.angle_rad)
    assert log[0]["kept"] == int(decision.source == "sct_model_checked")
    if seed == 7004:
        assert log[0]["kept"] == 0 and decision.source == log[0]["fallback"] != "baseline_fallback"


def test_model_checked_fallback_says_no_action_when_every_candidate_fails():
    """A target 1 cm tall (no push start can be 15 mm below it, and the grasp's closing region,
    2 cm up at the least, meets nothing) with a tall block beside the cell where the fixed
    fallback push would start: nothing may go on, and the answer says why."""
    target = ((0.04, 0.04, 0.01), (-0.5, 0.0, 0.005))
    center = WS.pixel_of_xy(-0.5, 0.0)
    start_row, start_col = fallback_push(center, WS.cells).pixels[0]
    xy = WS.xy_of_pixel(start_row + 12, start_col)  # beside the start cell, under the closed gripper
    wall = ((0.04, 0.04, 0.08), (float(xy[0]), float(xy[1]), 0.04))
    hm = rasterise([target, wall])
    mask = np.zeros_like(hm, bool)
    mask[rasterise([target]) > 0] = True
    obs = SimpleNamespace(target_mask=mask & (hm < 0.02), depth_heightmap_m=hm)
    checker = ExactChecker(scene_from_boxes([target, wall]), hm)
    answer = _fallback(obs, center, roi_pixels(center, 100, WS.cells), checker, SCTConfig(), WS)
    assert isinstance(answer, NoAction) and "rejected every" in answer.reason
    unchecked = _fallback(obs, center, roi_pixels(center, 100, WS.cells), None, SCTConfig(), WS)
    assert unchecked.source == "baseline_fallback"


# SCT known answers: an obstacle under one finger zone at a time (either finger, either edge of
# the pad or its center line), at several orientations. Guards: the SCT tests both fingers.
SCT_CASES = [(k, side, across) for k in (0, 3, 6, 10, 13) for side in (+1, -1) for across in (-6, 0, 6)]


def _obstacle_map(k: int, side: int, across_px: int) -> np.ndarray:
    hm = rasterise([CUBE])
    theta = k * np.pi / 16
    u = np.array([np.sin(theta), np.cos(theta)])  # the jaw axis as (d_row, d_col)
    v = np.array([np.cos(theta), -np.sin(theta)])  # across it
    rows, cols = np.mgrid[0 : WS.cells, 0 : WS.cells]
    d = np.stack([rows - CENTER[0], cols - CENTER[1]], axis=-1).astype(float)
    along, side_off = d @ u, d @ v
    pillar = (side * along >= 26) & (side * along <= 36) & (np.abs(side_off - across_px) <= 2.5)
    hm[pillar] = 0.05
    return hm


def test_sct_rejects_an_obstacle_under_either_finger_at_every_orientation_and_the_exact_check_agrees():
    wrong = []
    for k, side, across in SCT_CASES:
        hm = _obstacle_map(k, side, across)
        sct = grasp_sct(hm, roi_pixels(CENTER, 1, WS.cells))
        checker = ExactChecker(scene_from_heightmap(hm), hm)
        angle = k * np.pi / 16
        exact_blocked = not checker.grasp(CENTER, angle)[0]
        exact_across_ok = all(checker.grasp(CENTER, angle + np.pi / 2))
        if sct.valid[k] or not sct.valid[(k + 8) % 16] or not exact_blocked or not exact_across_ok:
            wrong.append(
                (k, side, across, bool(sct.valid[k]), bool(sct.valid[(k + 8) % 16]), exact_blocked, exact_across_ok)
            )
    assert not wrong, wrong


def test_the_exact_check_finds_the_widest_opening_that_clears_the_neighbours():
    """The block of the ladder test in the generators, as true boxes: the fully open fingers'
    descent hits a neighbour, 90 mm still does (fingers 45-58 mm out, neighbours from 52 mm),
    70 mm passes; with no neighbours the full stroke passes."""
    from ge_drake.core.gripper import RG2
    from ge_drake.planning.generators import Candidates

    ws = DEFAULT_CONFIG.workspace
    center = ws.xy_of_pixel(112, 112)
    block = ((0.05, 0.05, 0.05), (center[0], center[1], 0.025))
    neighbours = [((0.046, 0.05, 0.05), (center[0] + s * 0.075, center[1], 0.025)) for s in (-1, 1)]
    depth = np.zeros((ws.cells, ws.cells))
    depth[100:125, 100:125] = 0.05
    grasp_x = Candidates("grasp", np.array([[112, 112]]), np.array([0.0]), np.array([True]))
    crowded = ExactChecker(scene_from_boxes([block, *neighbours], ws), depth, workspace=ws)
    assert crowded.grasp((112, 112), 0.0) == (False, True)
    assert crowded.grasp((112, 112), 0.0, RG2.min_pregrasp_opening_m) == (True, True)
    assert crowded.widest_safe_openings(grasp_x, RG2.pregrasp_openings_m)[0] == pytest.approx(0.07)
    alone = ExactChecker(scene_from_boxes([block], ws), depth, workspace=ws)
    assert alone.widest_safe_openings(grasp_x, RG2.pregrasp_openings_m)[0] == pytest.approx(RG2.max_opening_m)
    too_narrow = grasp_x.with_openings(np.array([0.04]))  # narrower than the block: the fingers land on it
    assert not alone.check_grasps(too_narrow).descent_free[0]


def test_the_exact_check_raises_a_grasp_only_as_far_as_it_must_to_clear_a_neighbour():
    """A 10 cm block and, under one finger of the full stroke, a box 5.3 cm tall: the rule's
    height puts the fingertips 5 cm up, into the box; 2 mm higher still strikes it, 4 mm clears
    it and the pads still close on the block. The decision at that raise plans the grasp 4 mm up."""
    from ge_drake.core.decisions import Decision
    from ge_drake.core.gripper import RG2
    from ge_drake.planning.generators import Candidates
    from ge_drake.planning.primitives import PrimitiveConfig, plan_decision, plan_grasp

    ws = DEFAULT_CONFIG.workspace
    center = ws.xy_of_pixel(112, 112)
    block = ((0.05, 0.05, 0.10), (center[0], center[1], 0.05))
    neighbour = ((0.046, 0.05, 0.053), (center[0] + 0.075, center[1], 0.0265))
    depth = np.zeros((ws.cells, ws.cells))
    depth[100:125, 100:125] = 0.10
    checker = ExactChecker(scene_from_boxes([block, neighbour], ws), depth, workspace=ws)
    assert checker.grasp((112, 112), 0.0) == (False, True)
    assert checker.grasp((112, 112), 0.0, raise_m=0.002)[0] is False
    assert checker.grasp((112, 112), 0.0, raise_m=0.004) == (True, True)
    grasp_x = Candidates("grasp", np.array([[112, 112]]), np.array([0.0]), np.array([True]))
    assert PrimitiveConfig().grasp_raises_m == (0.0, 0.002, 0.004)
    openings, raises = checker.safe_grasp_forms(grasp_x, (RG2.max_opening_m,), PrimitiveConfig().grasp_raises_m)
    assert (openings[0], raises[0]) == (pytest.approx(RG2.max_opening_m), pytest.approx(0.004))
    assert np.isnan(checker.safe_grasp_forms(grasp_x, (RG2.max_opening_m,), (0.0, 0.002))[1][0])
    # The camera's check asks a raised descent to be free a depth step lower (the box's 3 mm
    # above the tips is then a tie, refused), and never raises a finger off the target's flank.
    ladder = PrimitiveConfig().grasp_raises_m
    for margin, target in ((0.001, 0), (0.0, 1)):
        strict = ExactChecker(
            scene_from_boxes([block, neighbour], ws), depth, workspace=ws, target=target, raise_margin_m=margin
        )
        assert np.isnan(strict.safe_grasp_forms(grasp_x, (RG2.max_opening_m,), ladder)[1][0])
        assert strict.grasp((112, 112), 0.0, raise_m=0.004)[0] is False
    # A batch that never needed a height grasps at the rule's beside one that did.
    both = grasp_x.concat(grasp_x.with_raises(raises))
    assert [both.raise_m(k) for k in range(2)] == [0.0, pytest.approx(0.004)]
    raised = plan_decision(Decision("grasp", (112, 112), 0.0, raise_m=0.004), depth, ws)
    rule = plan_grasp((112, 112), 0.0, depth, ws)
    for name in ("pregrasp", "grasp", "lift"):
        dz = raised.key_pose(name).X_WT.translation()[2] - rule.key_pose(name).X_WT.translation()[2]
        assert dz == pytest.approx(0.004)
    with pytest.raises(ValueError, match="grasp raise"):
        plan_grasp((112, 112), 0.0, depth, ws, raise_m=0.01)


def test_a_target_beside_a_block_between_the_pads_is_refused_when_the_check_knows_the_target():
    """Two blocks side by side along the jaw axis: the pads would lift both. Knowing the target
    (object 0), the check refuses that grasp and keeps the one across the other axis."""
    neighbour = ((0.02, 0.05, 0.05), (-0.5 + 0.037, 0.0, 0.025))
    boxes = [CUBE, neighbour]
    scene, hm = scene_from_boxes(boxes), rasterise(boxes)
    blind, knowing = ExactChecker(scene, hm), ExactChecker(scene, hm, target=0)
    assert blind.closing_owners(CENTER, 0.0) == {0, 1}
    assert blind.grasp(CENTER, 0.0) == (True, True)
    assert knowing.grasp(CENTER, 0.0) == (True, False)
    assert knowing.closing_owners(CENTER, np.pi / 2) == {0}
    assert knowing.grasp(CENTER, np.pi / 2) == (True, True)
    # The neighbour alone between the pads is a grasp of a non-target block: still fine.
    beside = WS.pixel_of_xy(-0.5 + 0.045, 0.0)  # the closing region (24 mm wide) clear of the cube
    assert knowing.closing_owners(beside, np.pi / 2) == {1}
    assert knowing.grasp(beside, np.pi / 2)[1]


def test_the_descent_names_the_blocks_it_strikes():
    """The ladder scene: the fully open fingers strike both neighbours (objects 1 and 2) across
    x and nothing across y; a grasp pressed into the table names the table."""
    ws = DEFAULT_CONFIG.workspace
    center = ws.xy_of_pixel(112, 112)
    block = ((0.05, 0.05, 0.05), (center[0], center[1], 0.025))
    neighbours = [((0.046, 0.05, 0.05), (center[0] + s * 0.075, center[1], 0.025)) for s in (-1, 1)]
    boxes = [block, *neighbours]
    checker = ExactChecker(scene_from_boxes(boxes, ws), rasterise(boxes), workspace=ws)
    assert checker.descent_blockers((112, 112), 0.0) == {1, 2}
    assert checker.descent_blockers((112, 112), np.pi / 2) == set()
    deep = PrimitiveConfig(grasp_min_height_m=-0.01)  # lets the pads go below the table top
    sunk = ExactChecker(scene_from_boxes(boxes, ws), np.zeros((ws.cells, ws.cells)), workspace=ws, primitives=deep)
    assert TABLE in sunk.descent_blockers((10, 10), 0.0)


@pytest.mark.parametrize("gap_mm, free_at_3mm", [(2.0, False), (4.0, True)])
def test_the_3mm_clearance_changes_the_verdict_on_a_block_2mm_from_a_finger(gap_mm, free_at_3mm):
    """README: the model check asks 3 mm of sideways clearance of the descending gripper. A
    block 2 mm beyond the open finger's outer face passes the exact geometry and fails at the
    policy's clearance; 4 mm away it passes both."""
    from ge_drake.core.gripper import RG2
    from ge_drake.planning.candidates import MODEL_CHECK_CLEARANCE_M

    assert MODEL_CHECK_CLEARANCE_M == 0.003
    center = WS.xy_of_pixel(*CENTER)
    outer_face = RG2.max_opening_m / 2 + RG2.finger_thickness_m  # x_G of the right finger's outer face
    neighbour = ((0.02, 0.05, 0.05), (center[0] + outer_face + gap_mm / 1000 + 0.01, center[1], 0.025))
    boxes = [((0.05, 0.05, 0.05), (center[0], center[1], 0.025)), neighbour]
    scene, hm = scene_from_boxes(boxes), rasterise(boxes)
    exact = ExactChecker(scene, hm)
    checked = ExactChecker(scene, hm, clearance_m=MODEL_CHECK_CLEARANCE_M)
    assert exact.grasp(CENTER, 0.0) == (True, True)
    assert checked.grasp(CENTER, 0.0) == (free_at_3mm, True)
    assert checked.grasp(CENTER, np.pi / 2) == (True, True)  # across the other axis the block is far
