"""Generators: the spatial correlation test (SCT) for grasp and push candidates, vectorised over
every (source pixel, orientation) of the region of interest at once.

Every sample offset and threshold derives from the gripper model (`gripper.RG2`) and the
workspace (`config.Workspace`); `SCTConfig.finger_offsets` = "reference" selects the reference
release's 24/34-pixel finger rows instead.

Pixel directions: a world direction (dx, dy) is the pixel direction (d_col, d_row).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ge_drake.core.config import DEFAULT_CONFIG, Workspace
from ge_drake.core.gripper import RG2, RG2Geometry
from ge_drake.planning.primitives import PrimitiveConfig

REFERENCE_FINGER_ROWS_PX = (24, 34)
FingerOffsets = Literal["derived", "reference"]
Sampling = Literal["paper", "reference"]
FINGER_OFFSETS = typing.get_args(FingerOffsets)
SAMPLINGS = typing.get_args(Sampling)


@dataclass(frozen=True)
class SCTConfig:
    grasp_height_diff_m: float = 0.025
    push_height_diff_m: float = 0.015
    roi_size_px: int = 100
    n_orientations: int = 16  # over 180 degrees (a parallel-jaw grasp is symmetric under 180)
    push_direction_offsets_deg: tuple[float, ...] = (0.0, 22.5, -22.5)
    finger_offsets: FingerOffsets = "derived"  # from RG2, or the reference's 24 and 34 px
    sampling: Sampling = "paper"  # "paper": 25 per quadrant, all 3 push
    # directions; "reference": pushes 10 per quadrant, one random direction per start
    per_quadrant: int = 25
    max_candidates: int = 100
    fallback_push_offset_px: int = 25

    def __post_init__(self) -> None:
        for name, choices in (("finger_offsets", FINGER_OFFSETS), ("sampling", SAMPLINGS)):
            if getattr(self, name) not in choices:
                raise ValueError(f"SCTConfig.{name}: {getattr(self, name)!r} is not one of {list(choices)}")


@dataclass(frozen=True)
class Candidates:
    """Candidates of one kind: pixels (N, 2) int (row, col), angles_rad (N,) float, valid (N,) bool
    (the SCT's verdict). For grasps the angle is the jaw axis's, for pushes the push direction's."""

    kind: str
    pixels: np.ndarray
    angles_rad: np.ndarray
    valid: np.ndarray
    openings_m: np.ndarray | None = None  # grasps: the pre-grasp opening (N,); None: the full stroke
    raises_m: np.ndarray | None = None  # grasps: T's height above the rule's (N,); None: the rule's

    def __len__(self) -> int:
        return len(self.pixels)

    def subset(self, index: np.ndarray) -> "Candidates":
        openings = None if self.openings_m is None else self.openings_m[index]
        raises = None if self.raises_m is None else self.raises_m[index]
        return Candidates(self.kind, self.pixels[index], self.angles_rad[index], self.valid[index], openings, raises)

    def opening_m(self, k: int) -> float | None:
        return None if self.openings_m is None else float(self.openings_m[k])

    def raise_m(self, k: int) -> float:
        return 0.0 if self.raises_m is None else float(self.raises_m[k])

    def concat(self, other: "Candidates") -> "Candidates":
        """These candidates, then `other`'s (of the same kind). Both or neither must carry
        openings, unless one side is empty; a side without raises grasps at the rule's height."""
        if not len(other):
            return self
        if not len(self):
            return other

        def openings(c: "Candidates") -> np.ndarray:
            return np.full(len(c), np.nan) if c.openings_m is None else c.openings_m

        both = (
            None
            if self.openings_m is None and other.openings_m is None
            else np.concatenate([openings(self), openings(other)])
        )
        if both is not None and np.isnan(both).any():
            raise ValueError("Candidates.concat: one side has openings and the other not")
        raises = (
            None
            if self.raises_m is None and other.raises_m is None
            else np.array([c.raise_m(k) for c in (self, other) for k in range(len(c))])
        )
        return Candidates(
            self.kind,
            np.vstack([self.pixels.reshape(-1, 2), other.pixels.reshape(-1, 2)]).astype(int),
            np.concatenate([self.angles_rad, other.angles_rad]),
            np.concatenate([self.valid, other.valid]),
            both,
            raises,
        )

    def with_openings(self, openings_m: np.ndarray) -> "Candidates":
        return replace(self, openings_m=np.asarray(openings_m, float))

    def with_raises(self, raises_m: np.ndarray) -> "Candidates":
        return replace(self, raises_m=np.asarray(raises_m, float))


def roi_pixels(center: tuple[int, int], size_px: int, cells: int) -> np.ndarray:
    """(N, 2) pixels of the square region of interest centered on `center`, clipped to the map."""
    half = size_px // 2
    r0, r1 = max(0, center[0] - half), min(cells, center[0] - half + size_px)
    c0, c1 = max(0, center[1] - half), min(cells, center[1] - half + size_px)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    return np.column_stack([rows.ravel(), cols.ravel()])


def grasp_angles_rad(cfg: SCTConfig) -> np.ndarray:
    return np.arange(cfg.n_orientations) * np.pi / cfg.n_orientations


def finger_rows_px(
    cfg: SCTConfig, rg2: RG2Geometry, workspace: Workspace, opening_m: float | None = None
) -> tuple[int, int]:
    if cfg.finger_offsets == "reference":
        return REFERENCE_FINGER_ROWS_PX
    return rg2.finger_zone_offsets_px(workspace.resolution_m, opening_m)


def grasp_sample_offsets(
    cfg: SCTConfig, rg2: RG2Geometry, workspace: Workspace, opening_m: float | None = None
) -> np.ndarray:
    """(n_orientations, 15, 2) float pixel offsets (d_row, d_col): 3 center-strip samples, then
    6 for one finger (two rows of 3), then 6 for the other (fingers open to `opening_m`, the
    full stroke by default)."""
    across = np.array(rg2.across_offsets_px(workspace.resolution_m), float)
    rows = finger_rows_px(cfg, rg2, workspace, opening_m)
    along_across = [(0.0, a) for a in across]
    for side in (+1, -1):
        along_across += [(side * r, a) for r in rows for a in across]
    local = np.array(along_across)  # (15, 2): along the jaw axis, across it
    offsets = []
    for theta in grasp_angles_rad(cfg):
        u = np.array([np.sin(theta), np.cos(theta)])  # jaw axis as (d_row, d_col)
        v = np.array([np.cos(theta), -np.sin(theta)])  # across, as (d_row, d_col)
        offsets.append(local[:, :1] * u + local[:, 1:] * v)
    return np.array(offsets)


def _sample(depth_heightmap_m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Heights at rounded pixel positions (..., 2); outside the map reads 0 (empty)."""
    n = depth_heightmap_m.shape[0]
    r = np.rint(points[..., 0]).astype(np.int64)
    c = np.rint(points[..., 1]).astype(np.int64)
    inside = (r >= 0) & (r < n) & (c >= 0) & (c < n)
    flat = np.where(inside, r * n + c, 0)
    return np.where(inside, depth_heightmap_m.reshape(-1)[flat], 0.0)


def grasp_sct(
    depth_heightmap_m: np.ndarray,
    pixels: np.ndarray,
    cfg: SCTConfig = SCTConfig(),
    rg2: RG2Geometry = RG2,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    openings_m: tuple[float, ...] | None = None,
) -> Candidates:
    """Every pixel of a rectangular block of pixels (the ROI, row-major as `roi_pixels` gives
    it) x every orientation. Valid when, for both fingers,
    min(center strip) - max(finger zone) > grasp_height_diff_m.

    `openings_m` (widest first): the test at each pre-grasp opening; a candidate is valid when
    it passes at one, and carries the widest at which it does (`Candidates.openings_m`). None:
    the paper's test, at the full stroke."""
    if openings_m is None:
        return _grasp_sct_at(depth_heightmap_m, pixels, cfg, rg2, workspace, None)
    tests = [_grasp_sct_at(depth_heightmap_m, pixels, cfg, rg2, workspace, w) for w in openings_m]
    passed = np.stack([t.valid for t in tests])  # (openings, N)
    widest = np.argmax(passed, axis=0)  # the first (widest) opening that passes; 0 when none does
    return Candidates(
        "grasp", tests[0].pixels, tests[0].angles_rad, passed.any(axis=0), np.asarray(openings_m, float)[widest]
    )


def _grasp_sct_at(
    depth_heightmap_m: np.ndarray,
    pixels: np.ndarray,
    cfg: SCTConfig,
    rg2: RG2Geometry,
    workspace: Workspace,
    opening_m: float | None,
) -> Candidates:
    offsets = np.rint(grasp_sample_offsets(cfg, rg2, workspace, opening_m)).astype(np.int64)  # (K, 15, 2)
    r0, c0 = pixels.min(axis=0)
    r1, c1 = pixels.max(axis=0) + 1
    if (r1 - r0) * (c1 - c0) != len(pixels):
        raise ValueError("grasp_sct takes a full rectangle of pixels (see roi_pixels)")
    # Each sample offset is one shifted window of a zero-padded map (outside reads as empty):
    # slices, no gathers.
    pad = int(np.abs(offsets).max()) + 1
    padded = np.pad(depth_heightmap_m, pad)

    def window(dr: int, dc: int) -> np.ndarray:
        return padded[r0 + pad + dr : r1 + pad + dr, c0 + pad + dc : c1 + pad + dc]

    valid = np.empty((r1 - r0, c1 - c0, len(offsets)), bool)
    for k, samples in enumerate(offsets):
        center = np.minimum.reduce([window(*o) for o in samples[:3]])
        finger_a = np.maximum.reduce([window(*o) for o in samples[3:9]])
        finger_b = np.maximum.reduce([window(*o) for o in samples[9:15]])
        valid[..., k] = (center - finger_a > cfg.grasp_height_diff_m) & (center - finger_b > cfg.grasp_height_diff_m)
    k = len(offsets)
    return Candidates(
        "grasp", np.repeat(pixels, k, axis=0), np.tile(grasp_angles_rad(cfg), len(pixels)), valid.reshape(-1)
    )


def push_start_offsets_px(rg2: RG2Geometry, workspace: Workspace) -> np.ndarray:
    """The four corners of the closed fingers' footprint, (+-d, +-d) pixels."""
    half = int(round(max(rg2.closed_footprint_m()) / 2 / workspace.resolution_m))
    return np.array([(dr, dc) for dr in (-half, half) for dc in (-half, half)], float)


def push_sct(
    depth_heightmap_m: np.ndarray,
    pixels: np.ndarray,
    target_center: tuple[int, int],
    cfg: SCTConfig = SCTConfig(),
    rg2: RG2Geometry = RG2,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
) -> Candidates:
    """Every pixel x the push directions (towards the target center and +-22.5 degrees). Valid
    start when height(target center) - max(height at the footprint corners) >= push_height_diff_m."""
    corners = pixels[:, None, :].astype(float) + push_start_offsets_px(rg2, workspace)[None]
    start_h = _sample(depth_heightmap_m, corners).max(axis=-1)
    target_h = float(depth_heightmap_m[target_center])
    valid_start = target_h - start_h >= cfg.push_height_diff_m
    d = np.asarray(target_center, float)[None] - pixels
    towards = np.arctan2(d[:, 0], d[:, 1])  # world angle: (dx, dy) = (d_col, d_row)
    offsets = np.deg2rad(np.asarray(cfg.push_direction_offsets_deg))
    angles = (towards[:, None] + offsets[None]).reshape(-1)
    k = len(offsets)
    return Candidates("push", np.repeat(pixels, k, axis=0), angles, np.repeat(valid_start, k))


def fallback_push(target_center: tuple[int, int], cells: int, cfg: SCTConfig = SCTConfig()) -> Candidates:
    """No valid start: a start 25 px from the target on the side of the map center, pushing
    towards the target."""
    center = np.array([cells / 2, cells / 2])
    t = np.asarray(target_center, float)
    d = center - t
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else np.array([0.0, 1.0])
    start = np.clip(np.rint(t + cfg.fallback_push_offset_px * d), 0, cells - 1).astype(int)
    angle = float(np.arctan2(t[0] - start[0], t[1] - start[1]))
    return Candidates("push", start[None], np.array([angle]), np.array([True]))


def quadrant_sample(
    candidates: Candidates, target_center: tuple[int, int], per_quadrant: int, rng: np.random.Generator
) -> Candidates:
    """Up to `per_quadrant` valid candidates from each quadrant around the target center."""
    valid = np.flatnonzero(candidates.valid)
    d = candidates.pixels[valid] - np.asarray(target_center)
    quadrant = (d[:, 0] >= 0).astype(int) * 2 + (d[:, 1] >= 0).astype(int)
    chosen = []
    for q in range(4):
        members = valid[quadrant == q]
        if len(members) > per_quadrant:
            members = rng.choice(members, per_quadrant, replace=False)
        chosen.append(np.sort(members))
    return candidates.subset(np.concatenate(chosen).astype(int))


def reference_push_sample(
    candidates: Candidates, target_center, rng: np.random.Generator, n_directions: int, per_quadrant: int = 10
) -> Candidates:
    """The reference release: one random direction per start, 10 starts per quadrant."""
    n_starts = len(candidates) // n_directions
    pick = np.arange(n_starts) * n_directions + rng.integers(n_directions, size=n_starts)
    return quadrant_sample(candidates.subset(pick), target_center, per_quadrant, rng)


@dataclass(frozen=True)
class Generated:
    grasps: Candidates  # the sampled, SCT-valid grasps
    pushes: Candidates  # the sampled, SCT-valid pushes (or the fallback)
    n_grasp_valid: int
    n_push_valid: int
    used_fallback_push: bool


def generate(
    depth_heightmap_m: np.ndarray,
    target_center: tuple[int, int],
    rng: np.random.Generator,
    cfg: SCTConfig = SCTConfig(),
    rg2: RG2Geometry = RG2,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    openings_m: tuple[float, ...] | None = None,
) -> Generated:
    """The sampled candidates of one decision; `openings_m` as in `grasp_sct`."""
    pixels = roi_pixels(target_center, cfg.roi_size_px, workspace.cells)
    grasps = grasp_sct(depth_heightmap_m, pixels, cfg, rg2, workspace, openings_m)
    pushes = push_sct(depth_heightmap_m, pixels, target_center, cfg, rg2, workspace)
    sampled_grasps = quadrant_sample(grasps, target_center, cfg.per_quadrant, rng)
    if cfg.sampling == "reference":
        sampled_pushes = reference_push_sample(pushes, target_center, rng, len(cfg.push_direction_offsets_deg))
    else:
        sampled_pushes = quadrant_sample(pushes, target_center, cfg.per_quadrant, rng)
    fallback = len(sampled_pushes) == 0
    if fallback:
        sampled_pushes = fallback_push(target_center, workspace.cells, cfg)
    return Generated(sampled_grasps, sampled_pushes, int(grasps.valid.sum()), int(pushes.valid.sum()), fallback)


# ------------------------------------------------------------------ action masks
def grasp_mask(
    pixel: tuple[int, int],
    angle_rad: float,
    cells: int,
    rg2: RG2Geometry = RG2,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
) -> np.ndarray:
    """(cells, cells) float32: 1 over the open gripper's footprint."""
    length, width = rg2.grasp_mask_size_px(workspace.resolution_m)
    return _rectangle_mask(
        np.asarray(pixel, float), angle_rad, -length / 2, length / 2, width, cells, lambda s: np.ones_like(s)
    )


def push_mask(
    pixel: tuple[int, int],
    angle_rad: float,
    cells: int,
    rg2: RG2Geometry = RG2,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    primitives: PrimitiveConfig = PrimitiveConfig(),
) -> np.ndarray:
    """(cells, cells) float32 over the closed fingers' sweep: 0.5 on the first half, 1.0 on the
    second."""
    length, width = rg2.push_mask_size_px(primitives.push_length_m, workspace.resolution_m)
    lead = width / 2  # the footprint reaches half its size behind the start
    return _rectangle_mask(
        np.asarray(pixel, float),
        angle_rad,
        -lead,
        length - lead,
        width,
        cells,
        lambda s: np.where(s < (length / 2 - lead), 0.5, 1.0),
    )


def _rectangle_mask(pixel, angle_rad, s0, s1, width, cells, value_of_s) -> np.ndarray:
    u = np.array([np.sin(angle_rad), np.cos(angle_rad)])  # along, as (d_row, d_col)
    v = np.array([np.cos(angle_rad), -np.sin(angle_rad)])
    rows, cols = np.mgrid[0:cells, 0:cells]
    d = np.stack([rows - pixel[0], cols - pixel[1]], axis=-1).astype(float)
    s, w = d @ u, d @ v
    inside = (s >= s0) & (s < s1) & (np.abs(w) <= width / 2)
    return np.where(inside, value_of_s(s), 0.0).astype(np.float32)


def mask_sizes_px(
    rg2: RG2Geometry = RG2,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    primitives: PrimitiveConfig = PrimitiveConfig(),
) -> dict[str, tuple[int, int]]:
    return {
        "grasp": rg2.grasp_mask_size_px(workspace.resolution_m),
        "push": rg2.push_mask_size_px(primitives.push_length_m, workspace.resolution_m),
    }
