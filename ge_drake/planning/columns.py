"""Scenes of cell columns for the model check: what a heightmap shows (the crosscheck's shadow-blind
scene) and what the camera-only planner perceives, merged into few boxes."""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from ge_drake.core.config import DEFAULT_CONFIG, Workspace
from ge_drake.perception.heightmaps import FOOTPRINT_MIN_M
from ge_drake.planning.fcl_scene import FclScene, make_scene, table_part


def columns_mesh(rows: np.ndarray, cols: np.ndarray, heights_m: np.ndarray, workspace: Workspace) -> fcl.BVHModel:
    """One box per cell column (table top to `heights_m` above it), all in one triangle BVH (a
    separate FCL object per cell would cost a Python callback per overlapping cell). Every
    gripper part is wider than a cell, so it cannot sit inside a column without crossing one of
    its faces: the surface test is exact here."""
    ones = np.ones(len(rows), int)
    return boxes_mesh(rows, rows + ones, cols, cols + ones, heights_m, workspace)


def boxes_mesh(
    row0: np.ndarray,
    row1: np.ndarray,
    col0: np.ndarray,
    col1: np.ndarray,
    heights_m: np.ndarray,
    workspace: Workspace,
    bounds: tuple[np.ndarray, ...] | None = None,
) -> fcl.BVHModel:
    """Boxes over cell ranges [row0, row1) x [col0, col1), table top to `heights_m`, in one BVH;
    with the cells' `bounds` (`side_bounds`), each box's sides drawn in to its cells' points."""
    x, y = box_sides(row0, row1, col0, col1, workspace, bounds)
    return boxes_mesh_at(x, y, heights_m, workspace)


def boxes_mesh_at(x: np.ndarray, y: np.ndarray, heights_m: np.ndarray, workspace: Workspace) -> fcl.BVHModel:
    """Boxes with sides `x` (2, N), `y` (2, N), the table top to `heights_m` above it, in one BVH."""
    n = x.shape[1]
    z = np.stack([np.full(n, workspace.table_top_z_m), workspace.table_top_z_m + heights_m.astype(float)])
    corners = np.stack(
        [np.stack([x[dx], y[dy], z[dz]], axis=-1) for dz in (0, 1) for dy in (0, 1) for dx in (0, 1)], axis=1
    )  # (N, 8, 3)
    triangles = (np.arange(n)[:, None, None] * 8 + _BOX_FACES[None]).reshape(-1, 3)
    mesh = fcl.BVHModel()
    mesh.beginModel(n * 8, len(triangles))
    mesh.addSubModel(corners.reshape(-1, 3), triangles)
    mesh.endModel()
    return mesh


def side_bounds(footprint_m: np.ndarray, workspace: Workspace) -> tuple[np.ndarray, ...]:
    """The cells' footprints (heightmaps.cell_footprints) as the sides a box may take there,
    each flattened for `box_sides`: (left x, right x) in column-major order, (low y, high y) in
    row-major order; a cell with no point keeps its edges, so unseen space stays whole."""
    n, res = footprint_m.shape[0], workspace.resolution_m
    x_edges = workspace.x_min_m + np.arange(n + 1) * res
    y_edges = workspace.y_min_m + np.arange(n + 1) * res
    f = footprint_m
    lo_x = np.where(np.isnan(f[..., 0]), x_edges[None, :-1], f[..., 0])
    hi_x = np.where(np.isnan(f[..., 1]), x_edges[None, 1:], f[..., 1])
    lo_y = np.where(np.isnan(f[..., 2]), y_edges[:-1, None], f[..., 2])
    hi_y = np.where(np.isnan(f[..., 3]), y_edges[1:, None], f[..., 3])
    return lo_x.T.ravel(), hi_x.T.ravel(), lo_y.ravel(), hi_y.ravel()


def box_sides(
    row0: np.ndarray,
    row1: np.ndarray,
    col0: np.ndarray,
    col1: np.ndarray,
    workspace: Workspace,
    bounds: tuple[np.ndarray, ...] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """((2, N) x, (2, N) y): the boxes' sides: the cells' edges, or, with the cells' `bounds`
    (`side_bounds`), each side at the outermost point of the cells along it. Every point of a
    box's cells stays inside it."""
    res = workspace.resolution_m
    x = np.stack([workspace.x_min_m + col0 * res, workspace.x_min_m + col1 * res])
    y = np.stack([workspace.y_min_m + row0 * res, workspace.y_min_m + row1 * res])
    if bounds is None or not len(row0):
        return x, y
    n = workspace.cells
    lo_x, hi_x, lo_y, hi_y = bounds
    # A left side runs down column col0 over rows [row0, row1): contiguous in column-major order.
    x[0] = _range_reduce(np.minimum, lo_x, col0 * n + row0, col0 * n + row1)
    x[1] = _range_reduce(np.maximum, hi_x, (col1 - 1) * n + row0, (col1 - 1) * n + row1)
    y[0] = _range_reduce(np.minimum, lo_y, row0 * n + col0, row0 * n + col1)
    y[1] = _range_reduce(np.maximum, hi_y, (row1 - 1) * n + col0, (row1 - 1) * n + col1)
    return x, y


def _range_reduce(ufunc: np.ufunc, values: np.ndarray, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """ufunc over values[start[i]:stop[i]] for every i (non-empty ranges), in one reduceat: the
    ranges' bounds interleaved, every other result kept."""
    padded = np.r_[values, 0.0]  # reduceat's indices must be below the length, and a stop may be at it
    bounds = np.stack([start, stop], axis=1).ravel()
    return ufunc.reduceat(padded, bounds)[::2]


def merged_columns(mask: np.ndarray, heights_mm: np.ndarray):
    """The cells of `mask` as few boxes: runs of equal height along each row, then equal runs
    of consecutive rows merged. Returns (row0, row1, col0, col1, height_mm) arrays."""
    rows, cols = np.nonzero(mask)
    h = heights_mm[rows, cols]
    start = np.r_[True, (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1] + 1) | (h[1:] != h[:-1])]
    first = np.flatnonzero(start)
    last = np.r_[first[1:] - 1, len(rows) - 1]
    seg_row, seg_c0, seg_c1, seg_h = rows[first], cols[first], cols[last] + 1, h[first]
    order = np.lexsort((seg_row, seg_h, seg_c1, seg_c0))
    seg_row, seg_c0, seg_c1, seg_h = seg_row[order], seg_c0[order], seg_c1[order], seg_h[order]
    same = (seg_c0[1:] == seg_c0[:-1]) & (seg_c1[1:] == seg_c1[:-1]) & (seg_h[1:] == seg_h[:-1])
    begin = np.r_[True, ~(same & (seg_row[1:] == seg_row[:-1] + 1))]
    first = np.flatnonzero(begin)
    last = np.r_[first[1:] - 1, len(seg_row) - 1]
    return seg_row[first], seg_row[last] + 1, seg_c0[first], seg_c1[first], seg_h[first]


_BOX_FACES = np.array(
    [
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ]
)


def column_boxes(
    heights_m: np.ndarray,
    owners: np.ndarray,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    min_height_m: float = FOOTPRINT_MIN_M,
    footprint_m: np.ndarray | None = None,
) -> list[ColumnBoxes]:
    """The merged boxes of `scene_from_columns`, one set per owner (ascending)."""
    column = heights_m > min_height_m
    if not column.any():
        return []
    heights_mm = np.ceil(heights_m * 1000.0 - 1e-6).astype(np.int64)
    bounds = side_bounds(footprint_m, workspace) if footprint_m is not None else None
    # Every owner's cells in one pass: a run breaks where the owner or the height changes (the
    # key), so each box is one owner's, the boxes merging each owner's cells alone would give.
    key = owners.astype(np.int64) * _OWNER_STRIDE + heights_mm
    r0, r1, c0, c1, k = merged_columns(column, key)
    owner = k // _OWNER_STRIDE
    x, y = box_sides(r0, r1, c0, c1, workspace, bounds)
    out = []
    order = np.argsort(owner, kind="stable")
    starts = np.flatnonzero(np.r_[True, owner[order][1:] != owner[order][:-1]])
    for first, last in zip(starts, [*starts[1:], len(order)]):
        i = order[first:last]
        heights = (k[i] - owner[i] * _OWNER_STRIDE) / 1000.0
        out.append(ColumnBoxes(int(owner[i[0]]), r0[i], r1[i], c0[i], c1[i], heights, x[:, i], y[:, i]))
    return out


_OWNER_STRIDE = 1 << 24  # above any column's height in mm


@dataclass
class ColumnBoxes:
    """One owner's merged boxes: cells [row0, row1) x [col0, col1), the table top to
    `heights_m` above it, sides `x` (2, N) and `y` (2, N) in W."""

    owner: int
    row0: np.ndarray
    row1: np.ndarray
    col0: np.ndarray
    col1: np.ndarray
    heights_m: np.ndarray
    x: np.ndarray
    y: np.ndarray

    def mesh(self, workspace: Workspace) -> fcl.BVHModel:
        return boxes_mesh_at(self.x, self.y, self.heights_m, workspace)


def scene_from_columns(
    heights_m: np.ndarray,
    owners: np.ndarray,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    min_height_m: float = FOOTPRINT_MIN_M,
    merge: bool = True,
    footprint_m: np.ndarray | None = None,
) -> FclScene:
    """Cell columns of `heights_m` (H, W) above the table, each owned by the scene object
    `owners` (H, W) names, one BVH per owner; and the table. With `merge`, heights are rounded
    up to whole millimetres (the check can only grow) and equal neighbouring columns merged, so
    that a block's flat top is a few boxes, not hundreds of columns: the BVH builds and answers
    several times faster. Without, each column is exact. With `footprint_m`, the boxes' sides
    are drawn in to the points the camera saw in their cells (`box_sides`)."""
    parts = [table_part(workspace)]
    if merge:
        boxes = column_boxes(heights_m, owners, workspace, min_height_m, footprint_m)
        parts += [(b.mesh(workspace), fcl.Transform(), b.owner) for b in boxes]
    else:
        column = heights_m > min_height_m
        for owner in np.unique(owners[column]):
            rows, cols = np.nonzero(column & (owners == owner))
            parts.append((columns_mesh(rows, cols, heights_m[rows, cols], workspace), fcl.Transform(), int(owner)))
    return make_scene(parts, columns_top_z_m(heights_m, workspace))


def columns_top_z_m(heights_m: np.ndarray, workspace: Workspace) -> float:
    return workspace.table_top_z_m + float(heights_m.max(initial=0.0))


def scene_from_heightmap(
    depth_heightmap_m: np.ndarray,
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    min_height_m: float = FOOTPRINT_MIN_M,
) -> FclScene:
    """What the camera saw, as one object: one box per occupied cell column, and the table (the
    camera cannot tell the blocks apart here: all are object 0)."""
    owners = np.zeros(depth_heightmap_m.shape, int)
    return scene_from_columns(depth_heightmap_m, owners, workspace, min_height_m, merge=False)
