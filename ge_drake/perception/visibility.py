"""What the camera did not see, and what it can hold.

A top-down camera leaves cells no ray reaches: the table in a block's perspective shadow, a hole
in a noisy depth image. Such a cell is neither empty nor full. The rays that pass over it to
the surfaces beyond it (away from the camera's nadir) sweep everything above the lowest of them
free; below it anything may stand. `unseen_ceiling_m` is that bound per cell: the height the
lowest ray over the cell passes at, so a gripper may descend into an unseen cell only as far as
the camera has seen it free. `shadow_casters` names the object whose shadow an unseen cell is:
the first seen occupied cell on the way back toward the nadir.

The rays over an unseen cell u are taken along the radial line through it: the ray to the top
point of a seen cell v beyond u (horizontal distance S_v from the nadir, height h_v) passes
over u (distance s_u) at h_v + (H - h_v)(1 - s_u / S_v), H the camera's height. Rays to
farther points pass higher, so the nearest seen cells beyond give the bound.
"""

from __future__ import annotations

import cv2
import numpy as np

from ge_drake.core.config import Workspace
from ge_drake.perception.frame import CameraModel

SHADOW_REACH_CELLS = 40  # farthest a shadow reaches: 8 cm, a 10 cm block at the workspace's corner


def _radial_steps(workspace: Workspace, camera: CameraModel, rows: np.ndarray, cols: np.ndarray, steps: np.ndarray):
    """(rows, cols) of the cells `steps` cells outward (positive) or inward (negative) from each
    given cell along its radial line from the camera's nadir, and their horizontal distances."""
    p_nadir = camera.X_WC.translation()[:2]
    xy = workspace.xy_of_pixel(rows, cols).T  # cell centers, (N, 2)
    away = xy - p_nadir
    distance = np.linalg.norm(away, axis=1)
    direction = away / np.maximum(distance, 1e-9)[:, None]
    res = workspace.resolution_m
    points = xy[:, None, :] + steps[None, :, None] * res * direction[:, None, :]  # (N, K, 2)
    r, c = workspace.cells_of_xy(points[..., 0], points[..., 1])
    return r, c, distance[:, None] + steps[None, :] * res, distance


def unseen_ceiling_m(
    depth_heightmap_m: np.ndarray, seen: np.ndarray, camera: CameraModel, workspace: Workspace, cap_m: float
) -> np.ndarray:
    """(H, W) float: for each unseen cell the height above the table up to which it may be
    occupied (at most `cap_m`, where no ray passes over it within reach); for seen cells, their
    height."""
    out = np.where(seen, depth_heightmap_m, 0.0).astype(np.float32)
    rows, cols = np.nonzero(~seen)
    if not len(rows):
        return out
    n = workspace.cells
    steps = np.arange(1, SHADOW_REACH_CELLS + 1, dtype=float)
    r, c, s_v, s_u = _radial_steps(workspace, camera, rows, cols, steps)
    inside = (r >= 0) & (r < n) & (c >= 0) & (c < n)
    r, c = np.clip(r, 0, n - 1), np.clip(c, 0, n - 1)
    # Beyond the map the table goes on (the camera sees it; objects outside the workspace are
    # the rare exception): a ray leaving the map ends on the table top.
    usable = ~inside | seen[r, c]
    h_v = np.where(inside, depth_heightmap_m[r, c], 0.0).astype(float)
    camera_h = camera.X_WC.translation()[2] - workspace.table_top_z_m
    over_u = h_v + (camera_h - h_v) * (1.0 - s_u[:, None] / np.maximum(s_v, 1e-9))
    bound = np.where(usable, over_u, np.inf).min(axis=1)
    out[rows, cols] = np.minimum(bound, cap_m)
    return out


def shadow_casters(
    instances: np.ndarray, seen: np.ndarray, occupied: np.ndarray, camera: CameraModel, workspace: Workspace
) -> np.ndarray:
    """(H, W) int: each unseen cell's caster, the instance of the first seen occupied cell toward
    the nadir (else beyond it, away from the camera); -1 where none is within reach. Seen cells
    keep their instance."""
    out = instances.copy()
    rows, cols = np.nonzero(~seen)
    if not len(rows):
        return out
    n = workspace.cells
    steps = np.concatenate([-np.arange(1, SHADOW_REACH_CELLS + 1), np.arange(1, SHADOW_REACH_CELLS + 1)]).astype(float)
    r, c, _, _ = _radial_steps(workspace, camera, rows, cols, steps)
    inside = (r >= 0) & (r < n) & (c >= 0) & (c < n)
    r, c = np.clip(r, 0, n - 1), np.clip(c, 0, n - 1)
    hit = inside & seen[r, c] & occupied[r, c]
    first = np.argmax(hit, axis=1)
    found = hit[np.arange(len(rows)), first]
    out[rows, cols] = np.where(found, instances[r[np.arange(len(rows)), first], c[np.arange(len(rows)), first]], -1)
    return out


# An unseen region this small with seen cells all round is a hole in the frame (a depth pixel
# lost, a flying pixel dropped at a depth edge), not a shadow.
HOLE_MAX_CELLS = 4


def hole_owners(owners: np.ndarray, seen: np.ndarray, occupied: np.ndarray, heights_m: np.ndarray) -> np.ndarray:
    """`owners` with each hole (an unseen region of at most `HOLE_MAX_CELLS` cells; the cells
    around it are seen, or they would be of it) cell by cell given to the highest object around
    it that fits under the cell's ceiling (`heights_m`: seen cells' heights, unseen cells'
    ceilings, `unseen_ceiling_m`). A cell keeps the highest point that falls in it, and at a
    depth edge that is the taller object's (Table I's 515029: a hole in a leaning block's edge
    beside the target slab went to the slab as its "shadow", and every grasp on the block closed
    on the target); an object standing higher than the rays over the cell is not in it (a block
    lying across the target, over the target's edge). No object fits: the shadow's caster."""
    out = owners.copy()
    count, parts, stats, _ = cv2.connectedComponentsWithStats((~seen).astype(np.uint8), connectivity=8)
    area = stats[:, cv2.CC_STAT_AREA]
    area[0] = 0  # the seen cells
    # A lone cell (most holes: a lost pixel) asks its eight neighbours, all at once.
    rows, cols = np.nonzero(area[parts] == 1)
    out[rows, cols] = _highest_fitting(owners, occupied, heights_m, rows, cols)
    for part in np.flatnonzero((area > 1) & (area <= HOLE_MAX_CELLS)):
        x, y, w, h = stats[part, :4]
        window = (slice(max(y - 1, 0), y + h + 1), slice(max(x - 1, 0), x + w + 1))
        hole = parts[window] == part
        ring = cv2.dilate(hole.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~hole
        tops, around = heights_m[window], ring & occupied[window] & (owners[window] >= 0)
        for r, c in zip(*np.nonzero(hole)):  # each cell under its own ceiling
            fits = around & (tops <= tops[r, c])
            if fits.any():
                out[window][r, c] = owners[window].flat[np.argmax(np.where(fits, tops, -np.inf))]
    return out


def _highest_fitting(
    owners: np.ndarray, occupied: np.ndarray, heights_m: np.ndarray, rows: np.ndarray, cols: np.ndarray
) -> np.ndarray:
    """For each cell (rows, cols), the owner of its highest occupied neighbour (of eight, the
    first in row order among equals) no higher than its own height, else its own owner."""
    best_h, best = np.full(len(rows), -np.inf), owners[rows, cols].copy()
    ceiling = heights_m[rows, cols]
    n_rows, n_cols = owners.shape
    for dr, dc in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
        r, c = rows + dr, cols + dc
        inside = (r >= 0) & (r < n_rows) & (c >= 0) & (c < n_cols)
        r, c = np.clip(r, 0, n_rows - 1), np.clip(c, 0, n_cols - 1)
        h = heights_m[r, c]
        ok = inside & occupied[r, c] & (owners[r, c] >= 0) & (h <= ceiling) & (h > best_h)
        best_h, best = np.where(ok, h, best_h), np.where(ok, owners[r, c], best)
    return best
