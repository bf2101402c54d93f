"""SCT verdicts against exact FCL collision checks on the RG2's geometry."""

import numpy as np

from ge_drake.collision import ExactChecker, scene_from_boxes, scene_from_heightmap
from ge_drake.config import DEFAULT_CONFIG
from ge_drake.generators import grasp_sct, push_sct, roi_pixels

WS = DEFAULT_CONFIG.workspace


def rasterise(boxes) -> np.ndarray:
    """The heightmap a perfect top-down camera gives of axis-aligned boxes on the table."""
    hm = np.zeros((WS.cells, WS.cells), np.float32)
    rows, cols = np.mgrid[0:WS.cells, 0:WS.cells]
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
CENTRE = WS.pixel_of_xy(-0.5, 0.0)


def test_block_between_open_fingers_is_valid_for_both():
    sct, (descent_free, closes) = verdicts([CUBE], CENTRE, 0.0)
    assert sct and descent_free and closes


def test_grasp_over_empty_table_closes_on_nothing():
    sct, (descent_free, closes) = verdicts([CUBE], (CENTRE[0] + 60, CENTRE[1]), 0.0)
    assert not sct and descent_free and not closes


def test_neighbour_under_a_finger_is_rejected_by_both():
    neighbour = ((0.03, 0.05, 0.05), (-0.5 + 0.062, 0.0, 0.025))
    sct, (descent_free, closes) = verdicts([CUBE, neighbour], CENTRE, 0.0)
    assert not sct and not descent_free


def test_thin_wall_between_the_sct_samples():
    """A 4 mm wall standing 6.2 cm from the centre, between the finger zone's two sample rows
    (5.6 and 6.8 cm): the SCT's samples read the table on both sides of it and accept; the exact
    check finds the finger descending onto the wall and rejects. This is the SCT's known blind
    spot, and why model-checked mode exists."""
    wall = ((0.004, 0.06, 0.08), (-0.5 + 0.062, 0.0, 0.04))
    sct, (descent_free, closes) = verdicts([CUBE, wall], CENTRE, 0.0)
    assert sct, "the SCT samples straddle the wall"
    assert not descent_free and closes


def test_heightmap_geometry_agrees_with_true_geometry_on_boxes():
    boxes = [CUBE, ((0.1, 0.05, 0.025), (-0.42, 0.05, 0.0125))]
    hm = rasterise(boxes)
    pixels = roi_pixels(CENTRE, 40, WS.cells)
    grasps = grasp_sct(hm, pixels)
    pick = np.random.default_rng(0).choice(len(grasps), 2000, replace=False)
    subset = grasps.subset(pick)
    true = ExactChecker(scene_from_boxes(boxes), hm).check(subset)
    from_map = ExactChecker(scene_from_heightmap(hm), hm).check(subset)
    assert (true == from_map).mean() > 0.97


def test_push_start_on_free_table_beside_a_cube():
    hm = rasterise([CUBE])
    checker = ExactChecker(scene_from_boxes([CUBE]), hm)
    pushes = push_sct(hm, roi_pixels(CENTRE, 100, WS.cells), CENTRE)
    beside = np.flatnonzero(np.all(pushes.pixels == (CENTRE[0], CENTRE[1] - 30), axis=1))
    assert pushes.valid[beside].all()
    assert checker.check(pushes.subset(beside)).all()


def test_model_checked_policy_only_passes_on_grasps_the_exact_check_confirms(cache):
    """Model-checked mode: whatever grasp the SCT policy hands on passes the exact check on the
    true geometry; the log counts what the check removed."""
    from ge_drake.collision import scene_from_station
    from ge_drake.episode import observe, prepare_scene
    from ge_drake.policy import sct_grasp_policy
    from ge_drake.scene import random_scene
    checked = 0
    for seed in range(6):
        spec = random_scene(15, 7000 + seed)
        station = cache.for_scene(spec)
        prepare_scene(station, spec)
        obs = observe(station, spec)
        log = []
        decision = sct_grasp_policy(obs, station, model_checked=True, log=log)
        if decision is None:  # the target settled out of the camera's sight
            continue
        assert log[0]["kept"] == int(decision.source == "sct_model_checked")
        if decision.source != "sct_model_checked":
            continue
        checker = ExactChecker(scene_from_station(station), obs.depth_heightmap_m)
        assert all(checker.grasp(decision.pixel, decision.angle_rad))
        checked += 1
        if checked == 2:
            break
    assert checked >= 1
