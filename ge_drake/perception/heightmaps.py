"""Heightmaps from the top-down RGB-D camera.

The depth image is back-projected to world points through the camera's pinhole model, and each
2 mm cell of the workspace keeps its highest point (its color and label come from that point).
Using raw depth as height instead would be off by about 2 cm at the image edge. Cells no ray
reaches (the table in a tall block's perspective shadow) are empty: height 0, color black,
label -1, as in the reference implementation. A sensor's depth (stepped:
`CameraModel.depth_unit_m` > 0) has its holes filled, and its flying pixels are dropped from the
geometry the model check reads, as a real depth pipeline does; the ideal render's continuous
depth has neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ge_drake.core.config import Workspace

NO_LABEL = -1


@dataclass(frozen=True)
class Heightmaps:
    """color_heightmap: (H, W, 3) uint8 RGB; depth_heightmap_m: (H, W) float32, metres above the
    table, 0 where empty; label_heightmap: (H, W) int32 render label of the top point, -1 none
    (None for a frame without a label image: a real camera's); seen: (H, W) bool, the cells a
    measured point reached; footprint_m: (H, W, 4) float32, the (x_min, x_max, y_min, y_max) world
    extent of the cell's points above the table (`cell_footprints`), NaN where it has none;
    surface_heightmap_m: (H, W) float32, the cells' heights from the measured surface alone (a
    sensor's flying pixels dropped), None where that is depth_heightmap_m (continuous depth).
    seen, footprint_m and surface_heightmap_m are the model check's geometry: of the measured
    points only; so is beyond_heightmap_m, the highest measured point above the table in each
    cell of the ring `BEYOND_MAP_M` wide around the workspace (`Workspace.grown`; 0 over the
    workspace itself and where none is). Row index grows with world y, column index with x."""

    color_heightmap: np.ndarray
    depth_heightmap_m: np.ndarray
    label_heightmap: np.ndarray | None
    seen: np.ndarray | None = None
    footprint_m: np.ndarray | None = None
    surface_heightmap_m: np.ndarray | None = None
    beyond_heightmap_m: np.ndarray | None = None


# The ring around the workspace whose objects the model check sees: a finger of a grasp on the
# workspace's edge comes down up to 6 cm beyond it, and the camera sees 6 cm beyond the edge.
BEYOND_MAP_M = 0.06


def back_project(depth_m: np.ndarray, camera) -> tuple[np.ndarray, np.ndarray]:
    """World points p_W (N x 3) of the valid depth pixels and their flat pixel indices (N,)."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    z = depth_m.reshape(-1)
    valid = np.isfinite(z) & (z > 0)
    flat = np.flatnonzero(valid)
    z = z[flat]
    p_C = np.stack(
        [(u.reshape(-1)[flat] - camera.cx) * z / camera.fx, (v.reshape(-1)[flat] - camera.cy) * z / camera.fy, z],
        axis=1,
    )
    X = camera.X_WC
    p_W = p_C @ X.rotation().matrix().T + X.translation()
    return p_W, flat


def fill_depth_holes(depth_m: np.ndarray) -> np.ndarray:
    """The depth image with its zero pixels (a stereo camera's "no depth") filled along each row
    from the farther of the nearest valid pixels on either side, as the RealSense SDK's
    hole-filling filter does ("farthest from around"): most holes are the invalid band left of a
    nearer object, where the left imager saw the background. Rows without a valid pixel, and
    non-finite pixels (nothing in range), are left as they are."""
    hole = depth_m == 0
    if not hole.any():
        return depth_m
    h, w = depth_m.shape
    valid = ~hole & np.isfinite(depth_m)
    index = np.broadcast_to(np.arange(w), (h, w))
    left = np.maximum.accumulate(np.where(valid, index, -1), axis=1)
    right = np.minimum.accumulate(np.where(valid, index, w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.broadcast_to(np.arange(h)[:, None], (h, w))
    from_left = np.where(left >= 0, depth_m[rows, np.clip(left, 0, w - 1)], -np.inf)
    from_right = np.where(right < w, depth_m[rows, np.clip(right, 0, w - 1)], -np.inf)
    farther = np.maximum(from_left, from_right)
    return np.where(hole & np.isfinite(farther), farther, depth_m).astype(depth_m.dtype)


# A pixel that lies this far beyond one of two opposite neighbours and this far short of the
# other is a flying pixel (`flying_pixels`). A 50 mm edge's mixed pixels, on 12 settled d415
# scenes: 82% of those more than 8 mm off their true depth caught at 4 mm, 1.4% of the other
# pixels dropped with them (mostly a block's walls, whose cells keep the top's points); 74%
# and 0.5% at 6 mm.
FLYING_PIXEL_JUMP_M = 0.004


def flying_pixels(depth_m: np.ndarray, jump_m: float = FLYING_PIXEL_JUMP_M) -> np.ndarray:
    """(h, w) bool: the pixels whose depth lies between their two opposite neighbours' (along a
    row or a column) and at least `jump_m` from each: a stereo camera's flying pixels, whose
    matching window straddled an edge. Back-projected, they float in the gap beside an object,
    a few millimetres outside it at half its height, where a finger comes down (a real depth
    pipeline drops them, as its jump-edge or shadow-point filter does). A surface seen edge-on
    (a wall) is caught too; its cells keep the points of its top edge."""
    d = np.where(np.isfinite(depth_m) & (depth_m > 0), depth_m, np.nan).astype(float)
    out = np.zeros(d.shape, bool)
    for before, here, after in (
        ((slice(None), slice(0, -2)), (slice(None), slice(1, -1)), (slice(None), slice(2, None))),
        ((slice(0, -2), slice(None)), (slice(1, -1), slice(None)), (slice(2, None), slice(None))),
    ):
        near, far = np.fmin(d[before], d[after]), np.fmax(d[before], d[after])
        with np.errstate(invalid="ignore"):  # NaN (no depth) compares false: no verdict
            out[here] |= (d[here] - near >= jump_m) & (far - d[here] >= jump_m)
    return out


# A point this far above the table is an object's, not the table's (the model check's columns
# start at the same height: planning.columns).
FOOTPRINT_MIN_M = 0.002


def cell_footprints(cell: np.ndarray, p_W: np.ndarray, height: np.ndarray, workspace: Workspace, camera) -> np.ndarray:
    """(n, n, 4): per cell, the world x and y extent its surface above FOOTPRINT_MIN_M may have
    (NaN where it has no such point): its points' extent, each point grown by the spacing of
    the pixels about it (`pixel_spread_m`, of the `camera`), within the cell's edges. The points
    come sorted by cell (as `make_heightmaps` sorts them). A cell is 2 mm and the pixels land
    about 1.4 mm apart on the table, so a block's edge cells are partly empty: the model check's
    columns shrink to what was seen there instead of covering the whole cell. An edge lies
    between a pixel that saw the block and the next that did not, so each point stands for its
    pixel's spacing."""
    n, res = workspace.cells, workspace.resolution_m
    out = np.full((n * n, 4), np.nan, np.float32)
    above = height > FOOTPRINT_MIN_M
    cell, x, y = cell[above], p_W[above, 0], p_W[above, 1]
    if len(cell):
        spread = pixel_spread_m(p_W[above], camera)
        start = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
        owner = cell[start]
        x0, y0 = workspace.x_min_m + (owner % n) * res, workspace.y_min_m + (owner // n) * res
        out[owner, 0] = np.maximum(np.minimum.reduceat(x - spread, start), x0)
        out[owner, 1] = np.minimum(np.maximum.reduceat(x + spread, start), x0 + res)
        out[owner, 2] = np.maximum(np.minimum.reduceat(y - spread, start), y0)
        out[owner, 3] = np.minimum(np.maximum.reduceat(y + spread, start), y0 + res)
    return out.reshape(n, n, 4)


def pixel_spread_m(p_W: np.ndarray, camera) -> np.ndarray:
    """(N,) how far apart the pixels land about each point on a level surface there: a pixel
    subtends 1/fx, and a ray meeting the level obliquely spreads its pixel by 1/cos: the
    distance squared over fx times the camera's height above the point."""
    p_C = camera.X_WC.translation()
    distance_sq = ((p_W - p_C) ** 2).sum(axis=1)
    return distance_sq / (camera.fx * np.maximum(p_C[2] - p_W[:, 2], 1e-6))


def make_heightmaps(
    rgb: np.ndarray, depth_m: np.ndarray, label: np.ndarray | None, camera, workspace: Workspace
) -> Heightmaps:
    """rgb (h, w, 3|4) uint8, depth_m (h, w) float32 z-depth, label (h, w) int render labels
    (None: a real camera has none)."""
    n = workspace.cells
    depth_m = fill_depth_holes(depth_m)
    p_W, flat = back_project(depth_m, camera)
    row, col = workspace.cells_of_xy(p_W[:, 0], p_W[:, 1])
    inside = (col >= 0) & (col < n) & (row >= 0) & (row < n)
    cell = row[inside] * n + col[inside]
    height = np.maximum(p_W[inside, 2] - workspace.table_top_z_m, 0.0)
    pixel = flat[inside]
    # Highest point per cell: sort by (cell, height); the last of each cell's run wins.
    order = np.lexsort((height, cell))
    cell, height, pixel, points = cell[order], height[order], pixel[order], p_W[inside][order]
    # The geometry's points: a sensor's stepped depth less its flying pixels (the ideal render's
    # continuous depth has none). The evaluators' heightmaps keep every point, as they were
    # trained; the model check's (seen, footprint, surface) take the measured surface only.
    flying = flying_pixels(depth_m).reshape(-1)[flat] if camera.depth_unit_m > 0 else None
    kept = slice(None) if flying is None else ~flying
    beyond = beyond_heightmap(row[kept], col[kept], p_W[kept, 2] - workspace.table_top_z_m, workspace)
    measured = ~flying[inside][order] if flying is not None else None
    geometry = slice(None) if measured is None else measured
    footprint = cell_footprints(cell[geometry], points[geometry], height[geometry], workspace, camera)
    surface_cell, surface_height = cell[geometry], height[geometry]
    top = _last_of_each_cell(surface_cell)
    surface_cell, surface_height = surface_cell[top], surface_height[top]
    last = _last_of_each_cell(cell)
    cell, height, pixel = cell[last], height[last], pixel[last]

    depth_hm = np.zeros(n * n, np.float32)
    depth_hm[cell] = height
    color_hm = np.zeros((n * n, 3), np.uint8)
    color_hm[cell] = rgb.reshape(-1, rgb.shape[-1])[pixel, :3]
    seen = np.zeros(n * n, bool)
    seen[surface_cell] = True
    surface = None
    if measured is not None:
        surface = np.zeros(n * n, np.float32)
        surface[surface_cell] = surface_height
        surface = surface.reshape(n, n)
    label_hm = None
    if label is not None:
        label_hm = np.full(n * n, NO_LABEL, np.int32)
        label_hm[cell] = label.reshape(-1)[pixel]
        label_hm = label_hm.reshape(n, n)
    return Heightmaps(
        color_hm.reshape(n, n, 3), depth_hm.reshape(n, n), label_hm, seen.reshape(n, n), footprint, surface, beyond
    )


def beyond_heightmap(row: np.ndarray, col: np.ndarray, height: np.ndarray, workspace: Workspace) -> np.ndarray:
    """(N, N) float32 over `workspace.grown(BEYOND_MAP_M)`: the highest of the points in each cell
    of the ring around the workspace, 0 elsewhere. The points come as the workspace's cells
    (row, col; unclipped: the ring's lie outside it) and their `height` above the table; only
    those above FOOTPRINT_MIN_M count."""
    n = workspace.cells
    ring = (workspace.grown(BEYOND_MAP_M).cells - n) // 2
    size = n + 2 * ring
    r, c = row + ring, col + ring  # the grown grid is the workspace's, shifted by the ring
    in_grown = (r >= 0) & (r < size) & (c >= 0) & (c < size)
    in_map = (row >= 0) & (row < n) & (col >= 0) & (col < n)
    keep = in_grown & ~in_map & (height > FOOTPRINT_MIN_M)
    out = np.zeros(size * size, np.float32)
    np.maximum.at(out, r[keep] * size + c[keep], height[keep])
    return out.reshape(size, size)


def _last_of_each_cell(cell: np.ndarray) -> np.ndarray:
    """(N,) bool: the last of each cell's run of points sorted by (cell, height), its highest."""
    return np.r_[cell[1:] != cell[:-1], True] if len(cell) else np.zeros(0, bool)
