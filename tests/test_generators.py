"""The SCT generators: offsets from the gripper model, sampling, masks, speed-independent facts."""

import numpy as np
import pytest

from ge_drake.core.config import DEFAULT_CONFIG
from ge_drake.core.gripper import RG2
from ge_drake.planning.generators import (
    SCTConfig,
    fallback_push,
    generate,
    grasp_mask,
    grasp_sample_offsets,
    grasp_sct,
    mask_sizes_px,
    push_mask,
    push_sct,
    quadrant_sample,
    roi_pixels,
)

WS = DEFAULT_CONFIG.workspace


def cube_map(center=(112, 112), half=12, h=0.05):
    hm = np.zeros((224, 224), np.float32)
    hm[center[0] - half : center[0] + half + 1, center[1] - half : center[1] + half + 1] = h
    return hm


def test_offsets_derive_from_the_gripper_model():
    inner, outer = RG2.finger_zone_offsets_px(WS.resolution_m)
    assert (inner, outer) == (
        round(RG2.max_opening_m / 2 / 0.002),
        round((RG2.max_opening_m / 2 + RG2.finger_thickness_m) / 0.002),
    )
    offsets = grasp_sample_offsets(SCTConfig(), RG2, WS)
    assert offsets.shape == (16, 15, 2)
    along = np.abs(offsets[0, 3:, 1])  # angle 0: the jaw axis is +col
    assert set(np.round(along).astype(int)) == {inner, outer}
    reference = grasp_sample_offsets(SCTConfig(finger_offsets="reference"), RG2, WS)
    assert set(np.round(np.abs(reference[0, 3:, 1])).astype(int)) == {24, 34}


def test_roi_is_clipped_and_candidates_cover_every_pixel_and_orientation():
    pixels = roi_pixels((5, 220), 100, 224)
    assert pixels[:, 0].min() == 0 and pixels[:, 1].max() == 223
    grasps = grasp_sct(cube_map(), roi_pixels((112, 112), 100, 224))
    assert len(grasps) == 100 * 100 * 16


def test_grasp_sct_accepts_a_lone_cube_at_its_center_in_every_orientation():
    grasps = grasp_sct(cube_map(), roi_pixels((112, 112), 100, 224))
    at_center = np.all(grasps.pixels == (112, 112), axis=1)
    assert grasps.valid[at_center].all()
    far = np.all(grasps.pixels == (70, 70), axis=1)
    assert not grasps.valid[far].any()


def test_grasp_sct_rejects_a_finger_over_a_neighbour():
    hm = cube_map()
    hm[106:119, 140:147] = 0.05  # a block where the +x finger of a 0-degree grasp lands
    grasps = grasp_sct(hm, roi_pixels((112, 112), 3, 224))
    center = np.all(grasps.pixels == (112, 112), axis=1)
    by_angle = dict(zip(np.round(np.degrees(grasps.angles_rad[center]), 1), grasps.valid[center]))
    assert not by_angle[0.0] and by_angle[90.0]


def test_push_sct_and_directions():
    hm = cube_map()
    pushes = push_sct(hm, roi_pixels((112, 112), 100, 224), (112, 112))
    assert len(pushes) == 100 * 100 * 3
    start = np.flatnonzero(np.all(pushes.pixels == (112, 80), axis=1))  # 32 px to the -x side
    assert pushes.valid[start].all()
    np.testing.assert_allclose(np.degrees(pushes.angles_rad[start]), [0.0, 22.5, -22.5], atol=1e-9)
    on_cube = np.all(pushes.pixels == (112, 112), axis=1)
    assert not pushes.valid[on_cube].any()


def test_quadrant_sampling_caps_each_quadrant():
    rng = np.random.default_rng(0)
    grasps = grasp_sct(cube_map(), roi_pixels((112, 112), 100, 224))
    sampled = quadrant_sample(grasps, (112, 112), 25, rng)
    assert len(sampled) <= 100 and sampled.valid.all()
    d = sampled.pixels - (112, 112)
    quadrants = (d[:, 0] >= 0) * 2 + (d[:, 1] >= 0)
    assert max(np.bincount(quadrants, minlength=4)) <= 25


def test_generate_falls_back_to_the_fixed_push_when_no_start_is_valid():
    hm = np.full((224, 224), 0.05, np.float32)  # everything as tall as the target
    gen = generate(hm, (112, 60), np.random.default_rng(1))
    assert gen.used_fallback_push and len(gen.pushes) == 1
    start = gen.pushes.pixels[0]
    assert start[1] > 60 and abs(int(start[1]) - 60) == 25  # towards the map center
    assert fallback_push((112, 60), 224).pixels[0].tolist() == start.tolist()


def test_action_masks_have_the_derived_sizes():
    sizes = mask_sizes_px()
    assert sizes["grasp"] == (68, 12) and sizes["push"] == (62, 13)
    g = grasp_mask((112, 112), 0.0, 224)
    rows, cols = np.nonzero(g)
    assert cols.max() - cols.min() + 1 == 68 and rows.max() - rows.min() + 1 in (12, 13)
    p = push_mask((112, 100), 0.0, 224)
    assert set(np.unique(p)) == {0.0, 0.5, 1.0}
    cols_half = np.nonzero(p == 0.5)[1]
    cols_full = np.nonzero(p == 1.0)[1]
    assert cols_half.max() < cols_full.min()  # the first half of the path is 0.5


def test_sct_options_refuse_a_typo_instead_of_taking_the_default():
    import pytest

    with pytest.raises(
        ValueError, match=r"SCTConfig.finger_offsets: 'referense' is not one of \['derived', 'reference'\]"
    ):
        SCTConfig(finger_offsets="referense")
    with pytest.raises(ValueError, match=r"SCTConfig.sampling: 'papr' is not one of \['paper', 'reference'\]"):
        SCTConfig(sampling="papr")


def test_the_sct_at_each_opening_finds_the_grasp_a_fully_open_hand_has_no_room_for():
    """A 50 mm block with neighbours 26 mm from its sides: the fully open fingers' zones (56-68 mm
    out) and the 90 mm ones (44-58 mm) fall on the neighbours, the 70 mm ones (36-48 mm) between.
    The ladder's verdict is the widest opening that passes."""
    from ge_drake.core.gripper import RG2
    from ge_drake.planning.generators import SCTConfig, grasp_sct, roi_pixels

    ws = DEFAULT_CONFIG.workspace
    depth = np.zeros((ws.cells, ws.cells))
    depth[100:125, 100:125] = 0.05  # the block, 50 mm square, center (112, 112)
    depth[100:125, 64:87] = 0.05  # neighbours along x (columns), from 50 mm out
    depth[100:125, 138:161] = 0.05
    pixels = roi_pixels((112, 112), 1, ws.cells)
    paper = grasp_sct(depth, pixels, SCTConfig(), workspace=ws)
    ladder = grasp_sct(depth, pixels, SCTConfig(), workspace=ws, openings_m=RG2.pregrasp_openings_m)
    across_x = int(np.argmin(np.abs(paper.angles_rad)))  # jaw axis along x: towards the neighbours
    assert not paper.valid[across_x] and paper.openings_m is None
    assert ladder.valid[across_x] and ladder.openings_m[across_x] == pytest.approx(RG2.min_pregrasp_opening_m)
    along_y = int(np.argmin(np.abs(paper.angles_rad - np.pi / 2)))  # jaw axis along y: open table
    assert paper.valid[along_y] and ladder.openings_m[along_y] == pytest.approx(RG2.max_opening_m)
    assert RG2.pregrasp_openings_m[0] == RG2.max_opening_m and list(RG2.pregrasp_openings_m) == sorted(
        RG2.pregrasp_openings_m, reverse=True
    )
