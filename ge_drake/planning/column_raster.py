"""The perceived scene's columns as a raster for the model check: the geometry of
`columns.scene_from_columns` (merged boxes, sides drawn in), answered without FCL.

Every box the check sweeps has a vertical axis (the tool points straight down) and every
perceived part is a vertical column standing on the table, so a box touches a column exactly when
its bottom is at or below the column's top and their footprints overlap: a rotated rectangle
against an axis-aligned one, four separating axes. Each cell of a merged box carries the box's
top and the part of the box over that cell (the box's drawn-in sides on its outer cells); the
cells' union is the box, so the raster answers as the boxes do. Building the BVH of a noisy
camera's thousands of columns was half of a camera-only decision (issue 28); the raster is a few
array passes. A test checks its verdicts against FCL's on the same boxes. One difference by
design: the raster's columns are solid, so a box wholly inside a merged column touches it, where
FCL's test of the column's faces would not (no query of the test's met that case).
"""

from __future__ import annotations

import math
from functools import cached_property

import fcl
import numpy as np

from ge_drake.core.config import Workspace
from ge_drake.planning.columns import ColumnBoxes, boxes_mesh_at, column_boxes, columns_top_z_m
from ge_drake.planning.fcl_scene import TABLE, TOUCH_TOLERANCE_M, FclScene, SweptBox, make_scene, table_part

# Boxes this close count as touching. The grasp depth and a d415 column's top are both whole
# millimetres, so a finger's bottom often meets a top to the last bit, where FCL's closed-set
# test answers by its rounding; the raster says touching there. (At 1e-9 it refused pushes that
# FCL passes; at 1e-12 the two agree on every query of the test's scenes.)
CONTACT_EPS_M = 1e-12


def _run_on_beyond_the_map(boxes: ColumnBoxes, shape: tuple[int, int], beyond_m: float) -> None:
    """The boxes standing on the map's edge made `beyond_m` longer outward: the heightmap ends
    there, the block need not."""
    if beyond_m <= 0:
        return
    boxes.x[0, boxes.col0 == 0] -= beyond_m
    boxes.x[1, boxes.col1 == shape[1]] += beyond_m
    boxes.y[0, boxes.row0 == 0] -= beyond_m
    boxes.y[1, boxes.row1 == shape[0]] += beyond_m


class ColumnScene:
    """Columns of `heights_m` owned by `owners` (as `scene_from_columns` takes them, merged),
    and the table, for `ExactChecker`; with `beyond_edge_m`, the columns on the map's edge run
    on that far beyond it. The map may be larger than the workspace (`Workspace.grown`) whose
    table it stands on (`table_workspace`). `fcl` is the same scene as FCL objects, built on demand (the test's
    reference), and `fcl_near` the part of it near given places (the arm's clearance check poses
    cylinders, which the raster does not answer)."""

    def __init__(
        self,
        heights_m: np.ndarray,
        owners: np.ndarray,
        workspace: Workspace,
        min_height_m: float,
        footprint_m: np.ndarray | None = None,
        beyond_edge_m: float = 0.0,
        table_workspace: Workspace | None = None,
    ) -> None:
        self.workspace = workspace
        table_workspace = workspace if table_workspace is None else table_workspace
        self.top_z_m = columns_top_z_m(heights_m, workspace)
        self._boxes = column_boxes(heights_m, owners, workspace, min_height_m, footprint_m)
        for boxes in self._boxes:
            _run_on_beyond_the_map(boxes, heights_m.shape, beyond_edge_m)
        self._tops = np.full(heights_m.shape, -np.inf)  # a cell's column top in W; -inf: no column
        self._owners = np.full(heights_m.shape, TABLE, dtype=np.int64)
        self._cells = np.zeros((*heights_m.shape, 4))  # (center x, center y, half x, half y) of its column
        for boxes in self._boxes:
            self._paint(boxes)
        self._table_workspace = table_workspace
        size, (cx, cy) = table_workspace.table_size_m, table_workspace.center_xy_m
        self._table_cell = np.array([[cx, cy, size / 2, size / 2]])
        # The FCL table's top face is sunk by the touch tolerance (model_check.table_part).
        self._table_top_z_m = table_workspace.table_top_z_m - TOUCH_TOLERANCE_M

    def _paint(self, boxes: ColumnBoxes) -> None:
        """Every cell of every box: its top, owner and its share of the box."""
        n_rows, n_cols = boxes.row1 - boxes.row0, boxes.col1 - boxes.col0
        counts = n_rows * n_cols
        k = np.repeat(np.arange(len(counts)), counts)
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        rows, cols = boxes.row0[k] + local // n_cols[k], boxes.col0[k] + local % n_cols[k]
        ws, res = self.workspace, self.workspace.resolution_m
        # Inner cell edges from the same formula as the boxes' own (columns.box_sides): the
        # cells of a box tile it without gaps or overlaps.
        x_lo = np.where(cols == boxes.col0[k], boxes.x[0][k], ws.x_min_m + cols * res)
        x_hi = np.where(cols == boxes.col1[k] - 1, boxes.x[1][k], ws.x_min_m + (cols + 1) * res)
        y_lo = np.where(rows == boxes.row0[k], boxes.y[0][k], ws.y_min_m + rows * res)
        y_hi = np.where(rows == boxes.row1[k] - 1, boxes.y[1][k], ws.y_min_m + (rows + 1) * res)
        self._tops[rows, cols] = ws.table_top_z_m + boxes.heights_m[k]
        self._owners[rows, cols] = boxes.owner
        center, half = ((x_lo + x_hi) / 2, (y_lo + y_hi) / 2), ((x_hi - x_lo) / 2, (y_hi - y_lo) / 2)
        self._cells[rows, cols] = np.stack([*center, *half], axis=1)

    @cached_property
    def fcl(self) -> FclScene:
        parts = [table_part(self._table_workspace)]
        parts += [(b.mesh(self.workspace), fcl.Transform(), b.owner) for b in self._boxes]
        return make_scene(parts, self.top_z_m)

    def fcl_near(self, xy_boxes_m: np.ndarray) -> FclScene:
        """The scene as FCL objects, less every box outside all of `xy_boxes_m` (M, 4: x low,
        x high, y low, y high): what a query within them can touch, built in a fraction of the
        time the whole scene takes (the arm's clearance check asks only near its parts)."""
        near = np.zeros(self._tops.shape, bool)
        ws, res = self.workspace, self.workspace.resolution_m
        n_rows, n_cols = near.shape
        for x0, x1, y0, y1 in xy_boxes_m:
            c0, c1 = max(math.floor((x0 - ws.x_min_m) / res), 0), min(math.floor((x1 - ws.x_min_m) / res), n_cols - 1)
            r0, r1 = max(math.floor((y0 - ws.y_min_m) / res), 0), min(math.floor((y1 - ws.y_min_m) / res), n_rows - 1)
            near[r0 : r1 + 1, c0 : c1 + 1] = True
        table = np.zeros((n_rows + 1, n_cols + 1), np.int64)
        table[1:, 1:] = near.cumsum(0).cumsum(1)
        parts = [table_part(self._table_workspace)]
        for b in self._boxes:
            inside = table[b.row1, b.col1] - table[b.row0, b.col1] - table[b.row1, b.col0] + table[b.row0, b.col0]
            keep = np.flatnonzero(inside > 0)
            if len(keep):
                mesh = boxes_mesh_at(b.x[:, keep], b.y[:, keep], b.heights_m[keep], self.workspace)
                parts.append((mesh, fcl.Transform(), b.owner))
        return make_scene(parts, self.top_z_m)

    def hits(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> bool:
        """Whether `box` at (R, p) touches a column (or, unless `blocks_only`, the table)."""
        bottom, footprint = _footprint(box, R, p)
        if not blocks_only and self._touches_table(bottom, footprint):
            return True
        cells, _ = self._columns_under(bottom, footprint)
        return bool(len(cells)) and bool(_overlaps(footprint, cells).any())

    def hits_many(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> np.ndarray:
        """(N,) `hits` at each of the poses R (N, 3, 3), p (N, 3)."""
        on_table, k, _, _ = self._contacts_many(box, R, p, blocks_only)
        hit = on_table.copy()
        hit[k] = True
        return hit

    def tops_met_many(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> np.ndarray:
        """(N,) the highest top (z in W) of what `box` touches at each of the poses R (N, 3, 3),
        p (N, 3), -inf where it touches nothing: raised by less than that less its bottom, the
        box still touches it."""
        on_table, k, tops, _ = self._contacts_many(box, R, p, blocks_only)
        met = np.where(on_table, self._table_top_z_m, -np.inf)
        np.maximum.at(met, k, tops)
        return met

    def _contacts_many(
        self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(whether each pose's box touches the table (N,) (never, with `blocks_only`), and the
        pose index, top and owner of each column cell it touches: one entry per cell). Every pose's
        window of cells (one size, the largest) gathered at once, the footprint test on the
        cells its bottom reaches."""
        if not len(p):
            return np.zeros(0, bool), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
        if np.any(R[:, 2, :2] != 0.0):
            raise ValueError("the column raster answers only boxes with a vertical axis (a top-down tool)")
        a, b, c = box.half_m.tolist()
        extent = np.abs(R[:, :2, :2]) @ np.array([a, b])  # (N, 2): the bounding rectangles' half sides
        axes = np.concatenate([np.broadcast_to(np.eye(2), (len(p), 2, 2)), R[:, :2, :2].transpose(0, 2, 1)], axis=1)
        reach = np.concatenate([extent, np.broadcast_to([a, b], extent.shape)], axis=1) + CONTACT_EPS_M
        center, bottom = p[:, :2], p[:, 2] - c
        on_table = np.zeros(len(p), bool)
        if not blocks_only:
            table = np.broadcast_to(self._table_cell, (len(p), 4))
            on_table = (bottom <= self._table_top_z_m + CONTACT_EPS_M) & _overlaps_each(center, axes, reach, table)
        rows, cols = self._windows(center, extent)
        tops = self._tops[rows[:, :, None], cols[:, None, :]]
        k, i, j = np.nonzero(tops >= (bottom - CONTACT_EPS_M)[:, None, None])
        touched = _overlaps_each(center[k], axes[k], reach[k], self._cells[rows[k, i], cols[k, j]])
        k, i, j = k[touched], i[touched], j[touched]
        return on_table, k, tops[k, i, j], self._owners[rows[k, i], cols[k, j]]

    def _windows(self, center: np.ndarray, extent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows (N, h), cols (N, w)): each footprint's window of cells, all as large as the
        largest, clipped to the grid (a cell outside a footprint fails its test)."""
        ws, res = self.workspace, self.workspace.resolution_m
        lo = np.floor((center - extent - CONTACT_EPS_M - (ws.x_min_m, ws.y_min_m)) / res).astype(int)
        hi = np.floor((center + extent + CONTACT_EPS_M - (ws.x_min_m, ws.y_min_m)) / res).astype(int)
        size = (hi - lo).max(axis=0) + 1  # (x, y)
        n_rows, n_cols = self._tops.shape
        cols = np.clip(lo[:, :1] + np.arange(size[0]), 0, n_cols - 1)
        rows = np.clip(lo[:, 1:] + np.arange(size[1]), 0, n_rows - 1)
        return rows, cols

    def owners_met_many(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> list[set[int]]:
        """`owners_met` at each of the poses R (N, 3, 3), p (N, 3), in one pass."""
        on_table, k, _, owners = self._contacts_many(box, R, p, blocks_only)
        met: list[set[int]] = [set() for _ in range(len(p))]
        if len(k):  # each (pose, owner) pair once: one integer each, sorted (np.unique by rows is slow)
            low = int(owners.min())
            span = int(owners.max()) - low + 1
            pairs = np.unique(k * span + (owners - low))
            for pose, owner in zip((pairs // span).tolist(), (pairs % span + low).tolist()):
                met[pose].add(owner)
        for pose in np.flatnonzero(on_table).tolist():
            met[pose].add(TABLE)
        return met

    def owners_met(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> set[int]:
        """The owners of the columns `box` at (R, p) touches, and TABLE for the table unless
        `blocks_only`."""
        bottom, footprint = _footprint(box, R, p)
        cells, owners = self._columns_under(bottom, footprint)
        met = set(np.unique(owners[_overlaps(footprint, cells)]).tolist()) if len(cells) else set()
        if not blocks_only and self._touches_table(bottom, footprint):
            met.add(TABLE)
        return met

    def _touches_table(self, bottom_z_m: float, footprint: tuple) -> bool:
        return bottom_z_m <= self._table_top_z_m + CONTACT_EPS_M and bool(_overlaps(footprint, self._table_cell)[0])

    def _columns_under(self, bottom_z_m: float, footprint: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(cells (K, 4), owners (K,)) of the columns in the footprint's bounding window whose
        tops reach the box's bottom."""
        ws, res = self.workspace, self.workspace.resolution_m
        (cx, cy), (ex, ey), *_ = footprint
        n_rows, n_cols = self._tops.shape
        ex, ey = ex + CONTACT_EPS_M, ey + CONTACT_EPS_M
        c0, c1 = math.floor((cx - ex - ws.x_min_m) / res), math.floor((cx + ex - ws.x_min_m) / res)
        r0, r1 = math.floor((cy - ey - ws.y_min_m) / res), math.floor((cy + ey - ws.y_min_m) / res)
        # Clipped to the grid, a footprint beyond the map asks the edge cells (which may run on).
        window = (
            slice(min(max(r0, 0), n_rows - 1), max(min(r1, n_rows - 1), 0) + 1),
            slice(min(max(c0, 0), n_cols - 1), max(min(c1, n_cols - 1), 0) + 1),
        )
        reach = self._tops[window] >= bottom_z_m - CONTACT_EPS_M
        if not reach.any():
            return _NO_CELLS, _NO_OWNERS
        return self._cells[window][reach], self._owners[window][reach]


_NO_CELLS, _NO_OWNERS = np.zeros((0, 4)), np.zeros(0, np.int64)


def _footprint(box: SweptBox, R: np.ndarray, p: np.ndarray) -> tuple[float, tuple]:
    """(the box's bottom z, its footprint: (center (2,), half extents of its bounding rectangle,
    the separating axes (4, 2): x, y and its own two, and its half lengths along them (4,))).
    Scalar arithmetic: this runs for every single query, hundreds a decision. (`hits_many`'s
    batch path asked one pose at a time instead put the decision's p95 from 0.240 to 0.297 s:
    the single-pose path stays, its twin.)"""
    if R[2, 0] != 0.0 or R[2, 1] != 0.0:
        raise ValueError("the column raster answers only boxes with a vertical axis (a top-down tool)")
    a, b, c = box.half_m.tolist()
    (r00, r01), (r10, r11) = R[0, :2].tolist(), R[1, :2].tolist()
    ex, ey = abs(r00) * a + abs(r01) * b, abs(r10) * a + abs(r11) * b
    axes = np.array([[1.0, 0.0], [0.0, 1.0], [r00, r10], [r01, r11]])
    eps = CONTACT_EPS_M
    return float(p[2]) - c, (p[:2], (ex, ey), axes, np.array([ex + eps, ey + eps, a + eps, b + eps]))


def _overlaps_each(center: np.ndarray, axes: np.ndarray, reach: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(K,) bool: `_overlaps` of footprint k (center (K, 2), axes (K, 4, 2), reach (K, 4)) and
    cell k (K, 4)."""
    # Written out, not einsum: two terms an axis, and einsum's set-up cost more than its sums.
    d = cells[:, :2] - center
    gap = np.abs(d[:, :1] * axes[:, :, 0] + d[:, 1:] * axes[:, :, 1])
    half = cells[:, 2:3] * np.abs(axes[:, :, 0]) + cells[:, 3:] * np.abs(axes[:, :, 1])
    return (gap <= reach + half).all(axis=1)


def _overlaps(footprint: tuple, cells: np.ndarray) -> np.ndarray:
    """(K,) bool: whether the rotated rectangle `footprint` meets each closed axis-aligned
    rectangle `cells` (center x, center y, half x, half y): no separating axis among x, y and
    its own two (a rectangle's projection on an axis: its center's, plus or minus its half
    sides' projections)."""
    center, _, axes, reach = footprint
    gap = np.abs((cells[:, :2] - center) @ axes.T)  # (K, 4) center distances along each axis
    return (gap <= reach + cells[:, 2:] @ np.abs(axes).T).all(axis=1)
