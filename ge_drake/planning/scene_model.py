"""The model check's scene from the camera alone: what a real UR5e's planner can know.

From one observation (heightmaps, the cells the camera's rays reached, the camera's pose):
- geometry: a column per seen occupied cell, up to its height less the camera's noise on a
  flat top (`denoised_tops_m`), its sides drawn in to the points seen in the cell (a block's
  edge cells are partly empty);
- unseen space: a column per unseen cell up to the lowest ray that passes over it
  (`perception.visibility`), where something can be: a block fits under the ceiling there in
  one of its resting poses (`hiding_poses`: the pose's height under the ceiling, a disc as wide
  as its footprint's short side within the region, a necessary condition at any yaw), or a
  block seen beside the unseen region may run on into it (within `CONTINUATION_REACH_M` of
  where its visible part borders it, and only under rays passing above the height it shows
  there). Elsewhere the unseen sliver cannot hide a block and is
  free: behind every block lies its own shadow, and a finger beside the block descends into it,
  but for the band a block's round flank may bulge on beyond its last seen point (`hidden_flanks`);
- identities: instances segmented from color and depth (`perception.instances`), the target
  the color segmenter's mask (the target the user named) and the cells in its color of the
  instances mostly inside it (`perception.target_instance`); an unseen cell belongs to the
  object whose shadow it is, or to `UNSEEN` when no object casts it;
- the target beneath: where a higher object lies within the hull of the target's seen parts,
  the target may run on under it (`planning.beneath`), for the closing region's queries only.
Blocks, instances and the target are the planner's own: nothing here reads the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import binary_dilation, distance_transform_edt, find_objects, label

from ge_drake.core.blocks import BLOCK_SHAPES, SHAPES
from ge_drake.core.config import Workspace
from ge_drake.perception.heightmaps import BEYOND_MAP_M
from ge_drake.perception.instances import NO_INSTANCE, OCCUPIED_MIN_M, segment_instances
from ge_drake.perception.observation import Observation
from ge_drake.perception.target_instance import target_instances
from ge_drake.perception.visibility import hole_owners, shadow_casters, unseen_ceiling_m
from ge_drake.planning.beneath import target_beneath_m
from ge_drake.planning.column_raster import ColumnScene
from ge_drake.planning.flanks import hidden_flanks, round_flank_cells

UNSEEN = -2  # the owner of unseen space no seen object casts
BEYOND = -3  # the owner of an object seen beyond the workspace that runs on from none in it
# An object beyond the workspace stands at least this high: the ring is farther from the camera
# and its table reads up to 8 mm on the d415 (a few hundred cells over 6 mm, none over 9 mm in a
# scene), which the workspace's denoising and its columns' 5 mm start would not all take out.
BEYOND_MIN_M = 0.01
# What an unseen cell with no ray over it may hold: the tallest block standing on end.
UNSEEN_CAP_M = 0.1
# The size prior of the unseen space comes from the blocks (`hiding_poses`); a scene of other
# objects (user meshes) smaller than the blocks needs its own.
CONTINUATION_REACH_M = 0.05  # how far a block seen beside the unseen may run on, hidden
CONTINUATION_SLACK_M = 0.005  # a top sloping down into the unseen (a cylinder lying, a prism)
# How far above a flat top a D415-class camera's cells read (each keeps its highest point: the
# noise's upper tail, sigma near 2 mm at the table's distance, and its 1 mm step): fingers
# descending beside a neighbour level with their tips "struck" its noise (BENCHMARKS.md).
SURFACE_NOISE_M = 0.004


def denoised_tops_m(depth_m: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """The seen heights, each lowered to its 3 x 3 neighbourhood's median where that is at most
    `SURFACE_NOISE_M` below it: a flat top's noise goes; an edge keeps its height (most of its
    neighbourhood is the top) and so does a corner or a lone spike (the median is far below)."""
    median = cv2.medianBlur(np.ascontiguousarray(depth_m, np.float32), 3)
    drop = depth_m - median
    return np.where(seen & (drop > 0) & (drop <= SURFACE_NOISE_M), median, depth_m)


@dataclass
class PerceivedScene:
    scene: ColumnScene  # its `fcl` is the same scene as FCL objects
    instances: np.ndarray  # (H, W) int: the object each cell's column belongs to
    heights_m: np.ndarray  # (H, W): the columns' heights (seen surface or unseen ceiling)
    target: int  # the target's instance
    merged: frozenset[int] = frozenset()  # instances too large for one block (`merged_instances`)
    beneath: ColumnScene | None = None  # where the target may lie hidden under another (`target_beneath_m`)


def perceived_scene(
    obs: Observation, target_mask: np.ndarray, workspace: Workspace, label_instances: bool = False
) -> PerceivedScene:
    """The FCL scene of what the camera saw and could not see, with the planner's instances
    (with `label_instances`, the render's label image's: the oracle ablation
    `ge_label_instances`, what segmentation costs). Its geometry is the measured surface
    (`Observation.surface_m`: a sensor's flying pixels dropped); the segmentation reads every
    point, since a flying pixel marks the depth edge between two blocks packed side by side
    (without them the d415's 3 x 3 grid of cubes, coordination-04, merged into one instance)."""
    depth, seen = obs.surface_m, obs.seen
    if label_instances:
        instances = np.where((depth > OCCUPIED_MIN_M) & seen, obs.label_heightmap, NO_INSTANCE).astype(np.int32)
    else:
        instances = segment_instances(obs.color_heightmap, obs.depth_heightmap_m, seen, workspace.resolution_m)
    instances, target = target_instances(
        instances, target_mask, None if label_instances else obs.color_heightmap, depth
    )
    occupied = (depth > OCCUPIED_MIN_M) & seen
    heights = unseen_ceiling_m(depth, seen, obs.camera, workspace, UNSEEN_CAP_M)
    heights = np.where(seen, denoised_tops_m(depth, seen), heights)
    owners = hole_owners(shadow_casters(instances, seen, occupied, obs.camera, workspace), seen, occupied, heights)
    owners = np.where(owners == NO_INSTANCE, UNSEEN, owners)
    hidden = could_hide_a_block(seen, heights, owners, occupied, workspace)
    cast = ~seen & ~hidden & (owners >= 0)  # a cell that may hide a block stays whole
    flank = round_flank_cells(np.where(seen & occupied, heights, 0.0), np.where(seen & occupied, owners, -1))
    band, band_footprint = hidden_flanks(flank, cast, owners, obs.footprint_m, obs.camera, workspace)
    heights = np.where(seen | hidden | band, heights, 0.0)
    footprint = obs.footprint_m
    if footprint is not None:
        footprint = np.where(band[..., None], band_footprint, footprint)
    # Columns from the height at which a cell holds something (a d415 table cell reads +-2 mm:
    # a lower bound would raise thousands of phantom columns); nothing the primitives move goes
    # lower than that (fingertips at least 5 mm above the table).
    # The check's columns stand a depth step (`CameraModel.depth_unit_m`) lower than the cells
    # read: a cell keeps its highest point, in whole steps, so a flat top reads up to a step above
    # itself, and fingertips level with a neighbour's top "struck" it (the same cells stand, from
    # the same height). On the d415 camera, grasp by grasp (BENCHMARKS.md "A depth step lower"):
    # 799 -> 946 of 1467 target grasps the truth passes kept, none of 7349 striking ones passed.
    # Continuous depth (the ideal render) is not lowered: there 0.5 mm let 55 of 7322 strike.
    unit = obs.camera.depth_unit_m if obs.camera is not None else 0.0
    # The map grown by the ring the camera sees beyond it (Table I v11: a finger came down on a
    # block pushed out of the workspace), and beyond that a block on the map's edge may run on,
    # as one seen beside the unseen may (v10: beside a lying cylinder's end outside the map).
    grid = with_the_ring(heights, owners, footprint, obs.beyond_heightmap_m, workspace)
    scene = ColumnScene(
        grid.heights_m - unit,
        grid.owners,
        grid.workspace,
        OCCUPIED_MIN_M - unit,
        grid.footprint_m,
        CONTINUATION_REACH_M,
        table_workspace=workspace,
    )
    merged = merged_instances(instances, occupied, workspace) - {target}
    beneath = target_beneath_m(heights, owners, target, occupied, workspace.resolution_m)
    under = None
    if beneath.any():
        under = ColumnScene(beneath - unit, np.full(beneath.shape, target), workspace, OCCUPIED_MIN_M - unit)
    return PerceivedScene(scene, owners, heights, target, merged, under)


@dataclass
class CheckGrid:
    """The columns' map: the workspace's cells, and the ring beyond it where the camera saw it."""

    heights_m: np.ndarray
    owners: np.ndarray
    footprint_m: np.ndarray | None
    workspace: Workspace


def with_the_ring(
    heights_m: np.ndarray,
    owners: np.ndarray,
    footprint_m: np.ndarray | None,
    beyond_m: np.ndarray | None,
    workspace: Workspace,
) -> CheckGrid:
    """The workspace's columns set in the ring beyond it (`heightmaps.beyond_heightmap`): each
    object seen there owned by the instance it runs on from on the workspace's edge, else
    `BEYOND`. Unseen space in the ring is not modelled (a block pushed out of the workspace is
    the rare case the ring is for). Without a ring (`beyond_m` None), the workspace alone."""
    if beyond_m is None:
        return CheckGrid(heights_m, owners, footprint_m, workspace)
    grown = workspace.grown(BEYOND_MAP_M)
    ring = (grown.cells - workspace.cells) // 2
    inner = (slice(ring, ring + workspace.cells),) * 2
    beyond_m = np.where(beyond_m >= BEYOND_MIN_M, beyond_m, 0.0)
    heights = beyond_m.astype(heights_m.dtype)
    heights[inner] = heights_m
    out_owners = np.full(heights.shape, BEYOND, owners.dtype)
    out_owners[inner] = owners
    objects, _ = label(beyond_m > 0, np.ones((3, 3), bool))
    for k, window in enumerate(find_objects(objects), start=1):
        near = tuple(slice(max(0, side.start - 1), side.stop + 1) for side in window)
        edge = binary_dilation(objects[near] == k, np.ones((3, 3), bool)) & (objects[near] == 0)
        met = out_owners[near][edge]
        met = met[met >= 0]
        out_owners[near][objects[near] == k] = np.bincount(met).argmax() if len(met) else BEYOND
    footprint = None
    if footprint_m is not None:
        footprint = np.full((*heights.shape, 4), np.nan, np.float32)
        footprint[inner] = footprint_m
    return CheckGrid(heights, out_owners, footprint, grown)


# The most of the table one block can cover seen from above: its bounding box's largest
# silhouette, the root of its faces' squared areas (a leaning box shows three of its faces).
MOST_BLOCK_AREA_M2 = max(
    float(np.sqrt(sum((a * b) ** 2 for a, b in ((e[0], e[1]), (e[0], e[2]), (e[1], e[2])))))
    for e in (SHAPES[n].extent_m for n in BLOCK_SHAPES)
)


def merged_instances(instances: np.ndarray, occupied: np.ndarray, workspace: Workspace) -> frozenset[int]:
    """The instances whose seen cells cover more than one block can: several blocks the camera
    cannot tell apart (same color, same height, packed side by side, as coordination-04's grid of
    cubes). A grasp on one lifts whichever of its blocks the pads close on."""
    ids, counts = np.unique(instances[occupied & (instances >= 0)], return_counts=True)
    return frozenset(ids[counts * workspace.resolution_m**2 > MOST_BLOCK_AREA_M2].tolist())


def hiding_poses(shapes=BLOCK_SHAPES) -> list[tuple[float, float]]:
    """(height, footprint short side) of every block resting on each of its bounding box's
    faces, less those another pose undercuts in both (lower and narrower)."""
    poses = set()
    for name in shapes:
        a, b, c = np.sort(SHAPES[name].extent_m)
        poses |= {(float(a), float(b)), (float(b), float(a)), (float(c), float(a))}
    return sorted(p for p in poses if not any(q != p and q[0] <= p[0] and q[1] <= p[1] for q in poses))


HIDING_POSES = hiding_poses()


def _disc(diameter_cells: int) -> np.ndarray:
    r = (diameter_cells - 1) / 2
    y, x = np.mgrid[:diameter_cells, :diameter_cells]
    return np.hypot(x - r, y - r) <= r + 1e-9


def _disc_rectangles(diameter_cells: int) -> list[tuple[int, int, int, int]]:
    """The disc (`_disc`) as a union of rectangles (row0, row1, col0, col1), inclusive: for each
    row of its upper half, that row's span over every row down to its mirror (rows widen toward
    the middle, so each rectangle lies in the disc, and their union is it)."""
    disc = _disc(diameter_cells)
    out = set()
    for a in range((diameter_cells + 1) // 2):
        cols = np.flatnonzero(disc[a])
        if len(cols):  # a small disc's first rows can be empty
            out.add((a, diameter_cells - 1 - a, int(cols[0]), int(cols[-1])))
    return sorted(out)


def disc_opening(mask: np.ndarray, diameter_cells: int) -> np.ndarray:
    """`scipy.ndimage.binary_opening(mask, structure=_disc(diameter_cells))`, by rectangle
    counts on summed-area tables: erosion by a union of rectangles is the intersection of the
    erosions by each, dilation the union of the dilations, and a rectangle's count is four
    lookups. Ten times faster than scipy's, whose cost grows with the disc's area. (An opening
    does not depend on where the disc's origin is, so long as both steps use the same.)"""
    c = diameter_cells // 2
    offsets = [(r0 - c, r1 - c, c0 - c, c1 - c) for r0, r1, c0, c1 in _disc_rectangles(diameter_cells)]
    table = _summed_area(mask, diameter_cells)
    eroded = np.ones(mask.shape, bool)
    for r0, r1, c0, c1 in offsets:
        eroded &= _rectangle_counts(table, mask.shape, diameter_cells, (r0, r1, c0, c1)) == (r1 - r0 + 1) * (
            c1 - c0 + 1
        )
    table = _summed_area(eroded, diameter_cells)
    opened = np.zeros(mask.shape, bool)
    for r0, r1, c0, c1 in offsets:  # the dilation's structure: the erosion's, reflected
        opened |= _rectangle_counts(table, mask.shape, diameter_cells, (-r1, -r0, -c1, -c0)) > 0
    return opened


def _summed_area(mask: np.ndarray, pad: int) -> np.ndarray:
    """The summed-area table of `mask` zero-padded by `pad` cells (outside counts as empty)."""
    table = np.zeros((mask.shape[0] + 2 * pad + 1, mask.shape[1] + 2 * pad + 1), np.int32)
    table[1:, 1:] = np.pad(mask, pad).astype(np.int32).cumsum(0).cumsum(1)
    return table


def _rectangle_counts(table: np.ndarray, shape: tuple[int, int], pad: int, offsets) -> np.ndarray:
    """(H, W): how many mask cells lie in rows [i + row0, i + row1] and columns [j + col0,
    j + col1] (`offsets`, each within `pad`) of each cell (i, j)."""
    r0, r1, c0, c1 = offsets
    h, w = shape
    top, bottom, left, right = pad + r0, pad + r1 + 1, pad + c0, pad + c1 + 1
    return (
        table[bottom : bottom + h, right : right + w]
        - table[top : top + h, right : right + w]
        - table[bottom : bottom + h, left : left + w]
        + table[top : top + h, left : left + w]
    )


def could_hide_a_block(
    seen: np.ndarray, ceiling_m: np.ndarray, owners: np.ndarray, occupied: np.ndarray, workspace: Workspace
) -> np.ndarray:
    """(H, W) bool: the unseen cells where a block may stand: under a ceiling that one fits
    beneath, near a block seen beside the unseen region, or cast by nothing seen."""
    unseen = ~seen
    res = workspace.resolution_m
    out = unseen & (owners == UNSEEN)
    for height, width in HIDING_POSES:
        cells = max(1, int(np.floor(width / res)) - 1)  # a cell under the block's width: conservative
        out |= disc_opening(unseen & (ceiling_m >= height - res), cells)
    border = binary_dilation(unseen) & occupied  # seen block cells next to the unseen
    reach = int(np.ceil(CONTINUATION_REACH_M / res))
    # Each caster's shadow's bounding box, all in one pass (labels from 1).
    shadows = find_objects(np.where(unseen & (owners >= 0), owners + 1, 0))
    asked: dict[int, list[np.ndarray]] = {}  # per seen block, the hidden cells it may continue to
    for caster, box in enumerate(shadows):
        if box is None:
            continue
        # Only the window around this caster's shadow (and the reach beyond it) matters.
        window = tuple(slice(max(0, side.start - reach), side.stop + reach) for side in box)
        # Cells already open to a hidden block need no continuation to be.
        shadow = unseen[window] & (owners[window] == caster) & ~out[window]
        others = border[window] & (owners[window] != caster)
        if not shadow.any() or not others.any():
            continue
        distance, (rows, cols) = distance_transform_edt(~others, return_indices=True)
        # A block runs on hidden only under rays that pass above its top: where the ceiling is
        # below the height it shows at the border, its continuation would have been seen.
        ceiling = ceiling_m[window]
        runs_on = ceiling >= ceiling[rows, cols] - CONTINUATION_SLACK_M
        near = shadow & (distance * res <= CONTINUATION_REACH_M) & runs_on
        q_rows, q_cols = np.nonzero(near)
        block = owners[window][rows[near], cols[near]]  # the seen block each cell would continue
        flat = (q_rows + window[0].start) * unseen.shape[1] + q_cols + window[1].start
        for b in np.unique(block).tolist():
            asked.setdefault(b, []).append(flat[block == b])
    # Each block's cells asked once, whichever shadows they came from: a cell's verdict is its own.
    for b, flats in asked.items():
        q_rows, q_cols = np.divmod(np.unique(np.concatenate(flats)), unseen.shape[1])
        cells = (owners == b) & seen  # the block's seen cells: its shadow (owned by it too) is not
        keep = convex_continuation(q_rows, q_cols, cells, seen, occupied, res)
        out[q_rows[keep], q_cols[keep]] = True
    return out


# The longest a block's footprint can be (its bounding box's two longer sides' diagonal).
LONGEST_FOOTPRINT_M = max(float(np.hypot(*np.sort(SHAPES[n].extent_m)[1:])) for n in BLOCK_SHAPES)
SEGMENT_SAMPLES = 24
SEGMENT_END_CELLS = 2  # a segment's ends are at quantised cells: its first and last cells are not evidence


def extreme_cells(cells: np.ndarray) -> np.ndarray:
    """(8, 2) (row, col): the cells of `cells` farthest along the eight compass directions, the
    corners of its hull as far as the tests below need them."""
    r, c = np.nonzero(cells)
    keys = (r, -r, c, -c, r + c, -(r + c), r - c, c - r)
    return np.array([(r[np.argmax(k)], c[np.argmax(k)]) for k in keys])


def convex_continuation(
    q_rows: np.ndarray,
    q_cols: np.ndarray,
    block: np.ndarray,
    seen: np.ndarray,
    occupied: np.ndarray,
    res: float,
) -> np.ndarray:
    """(N,) bool: whether the seen block `block` (cells) can run on hidden to each cell q. A
    block is convex: with q, it holds every segment from q to its seen part, and the camera
    would have seen it wherever that segment crosses a seen cell showing the bare table; and it
    is no longer than the longest block (where its seen part is, it is not two blocks merged)."""
    ends = extreme_cells(block)
    q = np.stack([q_rows, q_cols], axis=1).astype(float)
    span = np.linalg.norm(ends[:, None] - ends[None], axis=-1).max() * res
    keep = np.ones(len(q), bool)
    if span <= LONGEST_FOOTPRINT_M:
        keep &= np.linalg.norm(q[:, None] - ends[None], axis=-1).max(axis=1) * res <= LONGEST_FOOTPRINT_M
    if not keep.any():
        return keep
    asked = np.flatnonzero(keep)  # the segments only where the length allows the cell at all
    q = q[asked]
    t = np.linspace(0.0, 1.0, SEGMENT_SAMPLES)
    length = np.linalg.norm(ends[None] - q[:, None], axis=-1)[..., None]  # (N, 8, 1) cells
    inner = (t * length >= SEGMENT_END_CELLS) & ((1 - t) * length >= SEGMENT_END_CELLS)
    # The segments' samples (N, 8, T), a row and a column array apart: half the time of one
    # (N, 8, T, 2) array on a crowded decision, the same arithmetic.
    start_rows, start_cols = q[:, 0, None, None], q[:, 1, None, None]  # the cells asked
    rows = np.rint(start_rows + t * (ends[None, :, 0, None] - start_rows)).astype(np.intp)
    cols = np.rint(start_cols + t * (ends[None, :, 1, None] - start_cols)).astype(np.intp)
    bare = (seen & ~occupied & ~block).ravel()[rows * seen.shape[1] + cols]
    keep[asked] = ~(bare & inner).any(axis=(1, 2))
    return keep
