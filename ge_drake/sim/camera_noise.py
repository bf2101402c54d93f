"""A RealSense D415-class camera's faults, applied to the station's ideal render (`--camera d415`).

The renderer gives exact depth; an active-stereo camera does not. The model, seeded, in the
order a real frame picks them up:

- axial noise, Gaussian with a standard deviation growing with the square of the distance:
  sigma(z) = `axial_sigma_m` (z / `reference_distance_m`)^2. Stereo depth error is
  z^2 sigma_d / (f B) (sigma_d the sub-pixel disparity error, f the focal length in pixels, B
  the baseline); Intel's white paper (Grunnet-Jepsen, Sweetser, Winer, "Tuning depth cameras
  for best performance", 2019) gives sigma_d about 0.08 px for a well-textured scene, about
  0.4 mm at 0.5 m for the D415 (B = 55 mm). Ahn et al. ("Analysis and noise modeling of the
  Intel RealSense D435 for mobile robots", URAI 2019) measured the same quadratic growth. The
  default, 2 mm at 0.5 m, is the pessimistic figure issue 28 measured with: plain plastic
  blocks under a projector-less light are poorly textured.
- the invalid band: the D4xx depth map is aligned to the left imager, and a background point
  that the right imager cannot see past a foreground edge has no depth. A pixel is dropped when
  a pixel to its right, nearer, lands at or left of it in the right image (disparity f B / z).
- flying pixels: beside a depth discontinuity larger than `edge_jump_m`, a pixel takes a
  depth between the two sides with probability `flying_pixel_probability` (stereo matching
  windows straddle the edge).
- holes: a `hole_fraction` of pixels lost at random (specular spots, low texture).
- quantisation: depth in whole `depth_unit_m` (the D415's default depth unit is 1 mm).
- color noise: Gaussian per channel, `color_sigma` on the 0-255 scale.

A dropped pixel reads 0, as the D415 reports it; the heightmaps treat it as unseen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

D415_BASELINE_M = 0.055


@dataclass(frozen=True)
class DepthCameraNoise:
    axial_sigma_m: float = 0.002
    reference_distance_m: float = 0.5
    baseline_m: float = D415_BASELINE_M
    edge_jump_m: float = 0.005
    flying_pixel_probability: float = 0.5
    hole_fraction: float = 0.01
    depth_unit_m: float = 0.001
    color_sigma: float = 2.0

    def axial_sigma_at(self, z_m: np.ndarray | float) -> np.ndarray | float:
        return self.axial_sigma_m * (np.asarray(z_m) / self.reference_distance_m) ** 2


D415 = DepthCameraNoise()
CAMERA_MODELS = ("ideal", "d415")


def camera_noise(model: str) -> DepthCameraNoise | None:
    """The faults of a `--camera` model (`CAMERA_MODELS`); None: the ideal render's exact images."""
    return None if model == "ideal" else D415


def stereo_occluded(depth_m: np.ndarray, fx: float, baseline_m: float) -> np.ndarray:
    """(H, W) bool: pixels of the left-referenced depth map the right imager cannot see. Pixel
    u at disparity d lands at u - d in the right image; it is hidden when some pixel to its
    right lands at or left of it there (that pixel is nearer)."""
    valid = np.isfinite(depth_m) & (depth_m > 0)
    disparity = np.where(valid, fx * baseline_m / np.where(valid, depth_m, 1.0), 0.0)
    u = np.arange(depth_m.shape[1], dtype=float)[None, :]
    landing = np.where(valid, u - disparity, np.inf)
    # The smallest landing of the pixels strictly to the right of each pixel.
    right_min = np.minimum.accumulate(landing[:, ::-1], axis=1)[:, ::-1]
    right_min = np.concatenate([right_min[:, 1:], np.full((depth_m.shape[0], 1), np.inf)], axis=1)
    return valid & (right_min < landing - 1e-9)


def _flying_pixels(depth_m: np.ndarray, noise: DepthCameraNoise, rng: np.random.Generator) -> np.ndarray:
    """The depth with some pixels beside a large discontinuity mixed across it."""
    out = depth_m.copy()
    padded = np.pad(depth_m, 1, mode="edge")
    h, w = depth_m.shape
    neighbours = np.stack(
        [padded[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w] for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))]
    )
    far = neighbours.max(axis=0)
    edge = (far - depth_m > noise.edge_jump_m) & np.isfinite(far)
    fly = edge & (rng.random(depth_m.shape) < noise.flying_pixel_probability)
    mix = rng.random(depth_m.shape)
    out[fly] = depth_m[fly] + mix[fly] * (far[fly] - depth_m[fly])
    return out


def noisy_depth(depth_m: np.ndarray, fx: float, noise: DepthCameraNoise, rng: np.random.Generator) -> np.ndarray:
    """The ideal depth image (float32 m, z-depth) as the noisy camera reports it."""
    depth = np.where(np.isfinite(depth_m), depth_m, 0.0).astype(float)
    occluded = stereo_occluded(depth, fx, noise.baseline_m)
    depth = _flying_pixels(depth, noise, rng)
    depth = depth + rng.standard_normal(depth.shape) * noise.axial_sigma_at(depth)
    depth = np.round(depth / noise.depth_unit_m) * noise.depth_unit_m
    lost = occluded | (rng.random(depth.shape) < noise.hole_fraction) | ~(depth_m > 0) | ~np.isfinite(depth_m)
    return np.where(lost, 0.0, depth).astype(np.float32)


def noisy_color(rgb: np.ndarray, noise: DepthCameraNoise, rng: np.random.Generator) -> np.ndarray:
    channels = rgb[..., :3].astype(float) + rng.standard_normal(rgb[..., :3].shape) * noise.color_sigma
    out = rgb.copy()
    out[..., :3] = np.clip(np.round(channels), 0, 255).astype(rgb.dtype)
    return out
