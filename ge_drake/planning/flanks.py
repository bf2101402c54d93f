"""The band a round flank may bulge into, hidden, beyond the last point the camera saw of it.

A top-down camera's ray grazing a lying cylinder's flank away from its nadir touches it above
its widest part: the camera sees the table up to there, and a finger coming down in that last
sliver strikes the flank (Table I v10's kind of strike, measured on lone lying cylinders and
half cylinders in BENCHMARKS.md). The scene model gives the sliver to the block: the unseen
cells within `flank_reach_m` of a round flank's seen points (`round_flank_cells`), on the side
away from the nadir, the part of each cell the bulge may cover. A box's side drops straight
from its top and gets no band (a band behind every block cost a fifth of the target's grasps
in clutter).
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.ndimage import find_objects

from ge_drake.core.blocks import SHAPES
from ge_drake.core.config import Workspace
from ge_drake.perception.frame import CameraModel
from ge_drake.perception.heightmaps import pixel_spread_m

# The roundest flank a block has: the half cylinder's radius (the cylinder's is 22.4 mm).
FLANK_RADIUS_M = max(SHAPES["half_cylinder"].extent_m[2], SHAPES["cylinder"].extent_m[0] / 2)
# A seen cell is on a round flank when its block stands this much higher near it (a box's side
# drops straight from its top: no bulge there), within FLANK_TOP_CELLS.
FLANK_DROP_M = 0.004
FLANK_TOP_CELLS = 5
SLIVER_M = 1e-6  # a band thinner than this is the float32 footprints' rounding, no bulge
FLANK_REACH_CELLS = 3  # the band is at most 5.8 mm wide (a flank at the workspace corner, a pixel lost)


def flank_reach_m(camera: CameraModel, workspace: Workspace, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(N,): how far a round flank may reach on, hidden, beyond the last point the camera saw
    of it, at each of the cells (rows, cols). The ray grazing a cylinder of radius r at angle t
    from the vertical touches it r (1 - cos t) short of its widest point (the equator, which it
    hides). On a camera whose flying pixels the heightmaps drop (stepped depth,
    `heightmaps.flying_pixels`), the flank's last pixel may be one of them: one pixel's spread
    (`pixel_spread_m`) more (on lone lying cylinders and half cylinders, the d415's striking
    grasps that passed went 77 -> 11 of 4019 with the bulge alone, 4 with the pixel)."""
    xy = workspace.xy_of_pixel(rows, cols)
    p_C = camera.X_WC.translation()
    reach = np.hypot(xy[0] - p_C[0], xy[1] - p_C[1])
    drop = p_C[2] - workspace.table_top_z_m - FLANK_RADIUS_M  # the camera above the equator
    bulge = FLANK_RADIUS_M * (1.0 - np.cos(np.arctan2(reach, drop)))
    if camera.depth_unit_m <= 0:
        return bulge
    p_equator = np.stack([xy[0], xy[1], np.full(len(xy[0]), workspace.table_top_z_m + FLANK_RADIUS_M)], 1)
    return bulge + pixel_spread_m(p_equator, camera)


def round_flank_cells(tops_m: np.ndarray, instances: np.ndarray) -> np.ndarray:
    """(H, W) bool: the seen block cells (`tops_m` > 0, their heights) that may lie on a round
    flank: their block (`instances`) stands at least `FLANK_DROP_M` higher within
    `FLANK_TOP_CELLS` of them. A box's side drops straight from its top: its edge cells are
    level with the rest (a neighbour's taller top is no evidence)."""
    out = np.zeros(tops_m.shape, bool)
    k, n = FLANK_TOP_CELLS, tops_m.shape[0]
    kernel = np.ones((2 * k + 1, 2 * k + 1), np.uint8)
    for b, box in enumerate(find_objects(np.where(tops_m > 0, instances + 1, 0))):
        if box is None:
            continue
        window = tuple(slice(max(0, side.start - k), min(n, side.stop + k)) for side in box)
        mine = (instances[window] == b) & (tops_m[window] > 0)
        tops = np.where(mine, tops_m[window], 0.0).astype(np.float32)
        # The block's height about a cell: its tops' 3 x 3 medians (a d415's noise on a flat top
        # puts some cell of a window 4 mm above the rest), the highest of them near it.
        higher = cv2.dilate(cv2.medianBlur(tops, 3), kernel)
        out[window] |= mine & (higher - tops >= FLANK_DROP_M)
    return out


def hidden_flanks(
    round_flank: np.ndarray,
    unseen_cast: np.ndarray,
    owners: np.ndarray,
    footprint_m: np.ndarray | None,
    camera: CameraModel,
    workspace: Workspace,
) -> tuple[np.ndarray, np.ndarray]:
    """((H, W) bool, (H, W, 4)): the unseen cells a seen block's round flank may bulge into
    (within `flank_reach_m` of its seen points, `cell_footprints`, on the side away from the
    camera's nadir), and the part of each cell the bulge may cover (x_min, x_max, y_min, y_max);
    the block owns them (it casts their shadow). `unseen_cast`: the unseen cells a block casts.
    A lying cylinder's flank away from the camera hides its widest part: fingers descending
    beside it where the camera saw nothing struck it (Table I v10)."""
    n, res, k = workspace.cells, workspace.resolution_m, FLANK_REACH_CELLS
    near = cv2.dilate(round_flank.astype(np.uint8), np.ones((2 * k + 1, 2 * k + 1), np.uint8)) > 0
    rows, cols = np.nonzero(unseen_cast & near)
    band = np.zeros((n, n), bool)
    out = np.full((n, n, 4), np.nan, np.float32)
    if not len(rows):
        return band, out
    reach = flank_reach_m(camera, workspace, rows, cols)
    x0, y0 = workspace.x_min_m + cols * res, workspace.y_min_m + rows * res
    p_C = camera.X_WC.translation()
    away_x, away_y = x0 + res / 2 - p_C[0], y0 + res / 2 - p_C[1]  # each cell's way from the nadir
    lo = np.stack([x0, y0], 1)  # the cell's (x, y) bounds, to be drawn in to the bulge's
    hi = lo + res
    band_lo, band_hi = np.full_like(lo, np.inf), np.full_like(hi, -np.inf)
    owner = owners[rows, cols]
    for dr, dc in ((dr, dc) for dr in range(-k, k + 1) for dc in range(-k, k + 1) if dr or dc):
        # Only a flank facing away from the camera hides its widest part: the block toward the nadir.
        r, c = rows + dr, cols + dc
        i = np.flatnonzero((dc * away_x + dr * away_y < 0) & (r >= 0) & (r < n) & (c >= 0) & (c < n))
        i = i[round_flank[r[i], c[i]] & (owners[r[i], c[i]] == owner[i])]
        if not len(i):
            continue
        seen_lo, seen_hi = _seen_extent(footprint_m, r[i], c[i], lo[i] + [dc * res, dr * res], res)
        low = np.maximum(lo[i], seen_lo - reach[i, None])
        high = np.minimum(hi[i], seen_hi + reach[i, None])
        met = (high - low > SLIVER_M).all(axis=1)
        i, low, high = i[met], low[met], high[met]
        band_lo[i] = np.minimum(band_lo[i], low)
        band_hi[i] = np.maximum(band_hi[i], high)
    met = np.isfinite(band_lo[:, 0])
    band[rows[met], cols[met]] = True
    out[rows[met], cols[met]] = np.stack([band_lo[met, 0], band_hi[met, 0], band_lo[met, 1], band_hi[met, 1]], 1)
    return band, out


def _seen_extent(footprint_m: np.ndarray | None, rows, cols, cell_lo: np.ndarray, res: float):
    """((N, 2), (N, 2)): the (x, y) bounds of what was seen in each cell: its points'
    (`cell_footprints`), else the whole cell (lower corner `cell_lo`)."""
    lo, hi = cell_lo, cell_lo + res
    if footprint_m is None:
        return lo, hi
    f = footprint_m[rows, cols]
    return np.where(np.isnan(f[:, [0, 2]]), lo, f[:, [0, 2]]), np.where(np.isnan(f[:, [1, 3]]), hi, f[:, [1, 3]])
