"""The D415-class camera model: its statistics match its stated parameters (sim.camera_noise)."""

import numpy as np
import pytest

from ge_drake.sim.camera_noise import D415, DepthCameraNoise, noisy_color, noisy_depth, stereo_occluded

FX = 346.4  # the station camera's focal length in pixels (400 px over a 60 degree field of view)


def plane(z_m: float, size: int = 400) -> np.ndarray:
    return np.full((size, size), z_m, np.float32)


@pytest.mark.parametrize("z_m", [0.45, 0.8])
def test_the_axial_noise_grows_with_the_square_of_the_distance(z_m):
    depth = noisy_depth(plane(z_m), FX, D415, np.random.default_rng(0))
    seen = depth > 0
    error = depth[seen] - z_m
    sigma = D415.axial_sigma_m * (z_m / D415.reference_distance_m) ** 2
    expected = np.sqrt(sigma**2 + D415.depth_unit_m**2 / 12)  # with the 1 mm quantisation
    assert np.std(error) == pytest.approx(expected, rel=0.03)
    assert abs(np.mean(error)) < 0.1 * sigma
    assert np.allclose(depth[seen] / D415.depth_unit_m, np.round(depth[seen] / D415.depth_unit_m), atol=1e-3)


def test_a_flat_frame_loses_the_stated_fraction_of_pixels():
    depth = noisy_depth(plane(0.5), FX, D415, np.random.default_rng(1))
    assert np.mean(depth == 0) == pytest.approx(D415.hole_fraction, abs=0.0015)


def test_the_invalid_band_lies_left_of_a_nearer_block_and_is_as_wide_as_the_disparity_step():
    depth = plane(0.5)
    depth[150:250, 200:260] = 0.45  # a block's top, 5 cm above the table
    occluded = stereo_occluded(depth, FX, D415.baseline_m)
    band = FX * D415.baseline_m * (1 / 0.45 - 1 / 0.5)  # 4.2 px
    row = occluded[200]
    assert not row[200:].any()  # nothing right of the block's left edge
    width = int(row[:200].sum())
    assert abs(width - band) <= 1 and row[200 - width : 200].all()


def test_flying_pixels_fall_between_the_two_sides_of_an_edge_and_only_there():
    noise = DepthCameraNoise(axial_sigma_m=0.0, hole_fraction=0.0, baseline_m=0.0, depth_unit_m=1e-6)
    depth = plane(0.5)
    depth[:, 200:] = 0.45
    out = noisy_depth(depth, FX, noise, np.random.default_rng(2))
    changed = np.abs(out - depth) > 1e-5
    assert changed[:, 199:201].mean() == pytest.approx(noise.flying_pixel_probability / 2, abs=0.1)
    assert not changed[:, :199].any() and not changed[:, 201:].any()
    assert ((out[changed] >= 0.45 - 1e-6) & (out[changed] <= 0.5 + 1e-6)).all()


def test_the_noise_is_seeded_and_the_color_noise_has_its_stated_sigma():
    a = noisy_depth(plane(0.5), FX, D415, np.random.default_rng(3))
    assert np.array_equal(a, noisy_depth(plane(0.5), FX, D415, np.random.default_rng(3)))
    assert not np.array_equal(a, noisy_depth(plane(0.5), FX, D415, np.random.default_rng(4)))
    rgb = np.full((200, 200, 4), 128, np.uint8)
    noisy = noisy_color(rgb, D415, np.random.default_rng(5))
    assert np.std(noisy[..., :3].astype(float) - 128) == pytest.approx(D415.color_sigma, rel=0.05)
    assert (noisy[..., 3] == 128).all()  # alpha untouched


def test_the_hole_filling_takes_the_farther_side_as_the_realsense_filter_does():
    from ge_drake.perception.heightmaps import fill_depth_holes

    depth = plane(0.5)
    depth[150:250, 200:260] = 0.45
    noisy = np.where(stereo_occluded(depth, FX, D415.baseline_m), 0.0, depth).astype(np.float32)
    assert (noisy == 0).any()
    filled = fill_depth_holes(noisy)
    assert np.array_equal(filled, depth)  # the band was background: the farther neighbour's depth
    assert fill_depth_holes(depth) is depth  # nothing to fill, nothing copied


def test_the_flying_pixel_filter_drops_the_mixed_pixels_of_an_edge_and_keeps_flat_noise():
    from ge_drake.perception.heightmaps import FLYING_PIXEL_JUMP_M, fill_depth_holes, flying_pixels

    # Every pixel beside the edge mixed across it, nothing else disturbed.
    noise = DepthCameraNoise(
        axial_sigma_m=0.0, hole_fraction=0.0, baseline_m=0.0, depth_unit_m=1e-6, flying_pixel_probability=1.0
    )
    depth = plane(0.5)
    depth[:, 200:] = 0.45
    out = noisy_depth(depth, FX, noise, np.random.default_rng(2))
    mixed = np.abs(out - depth) > 1e-5
    middling = mixed & (out - 0.45 > FLYING_PIXEL_JUMP_M + 1e-5) & (0.5 - out > FLYING_PIXEL_JUMP_M + 1e-5)
    assert middling.sum() > 300  # of the 400 beside the edge
    flagged = flying_pixels(out)
    assert flagged[middling].all()
    assert not flagged[~mixed].any()  # neither side of the edge
    # The d415 camera's noise on a flat table at 0.5 m: under 0.5% of its pixels dropped.
    flat = fill_depth_holes(noisy_depth(plane(0.5), FX, D415, np.random.default_rng(0)))
    assert flying_pixels(flat).mean() < 0.005
