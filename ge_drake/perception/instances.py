"""Object instances from the heightmaps alone: the camera-only planner's answer to "which block
is which" (the label image is the simulator's).

Two neighbouring occupied cells belong to one object when neither a depth edge (a height step
of `DEPTH_EDGE_M` or more) nor a color edge (CIELAB distance `COLOR_EDGE` or more) separates
them; the objects are the connected components of that graph. Blocks of one color standing side
by side at one height merge (no camera cue tells them apart); the quality against the label
image is measured by `benchmarks/bench_instances.py`. Components smaller than `MIN_CELLS` (a
few cells of an edge's mixed colors) join the neighbour they share most edges with.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

OCCUPIED_MIN_M = 0.005  # a cell this far above the table holds something (a d415 table cell reads +-2 mm)
DEPTH_EDGE_M = 0.004
COLOR_EDGE = 18.0
# Lightness counts a third: a face turned from the light is darker, not another color.
LAB_WEIGHTS = np.array([1.0 / 3.0, 1.0, 1.0])
MIN_CELLS = 12
MAX_SLOPE = 0.8  # height change per distance across a cell: steeper is a side
NO_INSTANCE = -1


def _edges(depth_hm: np.ndarray, lab: np.ndarray, joinable: np.ndarray, shift: tuple[int, int]):
    """Index pairs of neighbouring joinable cells (one step along `shift`) that no edge splits."""
    dr, dc = shift
    h, w = joinable.shape
    a = (slice(0, h - dr), slice(0, w - dc))
    b = (slice(dr, h), slice(dc, w))
    keep = joinable[a] & joinable[b]
    keep &= np.abs(depth_hm[a] - depth_hm[b]) < DEPTH_EDGE_M
    keep &= np.linalg.norm((lab[a] - lab[b]) * LAB_WEIGHTS, axis=-1) < COLOR_EDGE
    index = np.arange(h * w).reshape(h, w)
    return index[a][keep], index[b][keep]


def segment_instances(
    color_heightmap: np.ndarray,
    depth_heightmap_m: np.ndarray,
    seen: np.ndarray | None = None,
    resolution_m: float = 0.002,
) -> np.ndarray:
    """(H, W) int32 instance ids (0, 1, ...), NO_INSTANCE where nothing stands or nothing was seen."""
    h, w = depth_heightmap_m.shape
    occupied = depth_heightmap_m > OCCUPIED_MIN_M
    if seen is not None:
        occupied &= seen
    # A 3 x 3 median first, as a depth camera's pipeline smooths before it segments: a noisy
    # camera's speckle would otherwise cut every face into fragments (bench_instances.py: mean
    # IoU 0.55 without it on the d415 camera, 0.77 with it; 0.83 and 0.86 on the ideal one).
    depth_heightmap_m = cv2.medianBlur(np.ascontiguousarray(depth_heightmap_m, np.float32), 3)
    color_heightmap = cv2.medianBlur(np.ascontiguousarray(color_heightmap), 3)
    lab = cv2.cvtColor(color_heightmap, cv2.COLOR_RGB2LAB).astype(float)
    lab[..., 0] *= 100.0 / 255.0  # OpenCV's 8-bit L is scaled to 0-255
    # Steep cells (a block's side, a cylinder's flank) join nothing: where two objects touch,
    # their surfaces slope down into the crease between them.
    dy, dx = np.gradient(depth_heightmap_m.astype(float), resolution_m)
    joinable = occupied & (np.hypot(dx, dy) < MAX_SLOPE)
    pairs = [_edges(depth_heightmap_m, lab, joinable, s) for s in ((0, 1), (1, 0))]
    i = np.concatenate([p[0] for p in pairs])
    j = np.concatenate([p[1] for p in pairs])
    graph = coo_matrix((np.ones(len(i), bool), (i, j)), shape=(h * w, h * w))
    _, component = connected_components(graph, directed=False)
    labels = np.where(joinable.reshape(-1), component, NO_INSTANCE).reshape(h, w)
    return _renumbered(_nearest_large(labels, occupied))


def _nearest_large(labels: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """Every occupied cell not in a component of MIN_CELLS or more (steep cells, specks of an
    edge's mixed colors) takes the label of the nearest cell that is."""
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    large = np.isin(labels, ids[counts >= MIN_CELLS])
    if not large.any():
        return np.where(occupied, 0, NO_INSTANCE)
    _, (rows, cols) = distance_transform_edt(~large, return_indices=True)
    return np.where(occupied, labels[rows, cols], NO_INSTANCE)


def _renumbered(labels: np.ndarray) -> np.ndarray:
    """The labels renumbered 0, 1, ... in their order (NO_INSTANCE kept): each label's rank
    among those present, by counting (np.unique sorts the whole map)."""
    lowest = int(labels.min())
    shifted = labels - lowest
    rank = np.cumsum(np.bincount(shifted.ravel()) > 0) - 1
    out = rank[shifted].astype(np.int32) - int(lowest == NO_INSTANCE)
    return np.where(labels == NO_INSTANCE, NO_INSTANCE, out).astype(np.int32)


def matched_quality(instances: np.ndarray, truth: np.ndarray, min_cells: int = MIN_CELLS) -> dict[str, float]:
    """The segmentation against the label image (truth: -1 and table labels excluded by the
    caller): mean IoU of each true object with its best-matching instance; the fraction of true
    objects split (their best instance holds under half of them) and of instances that merge
    two or more true objects (the fraction of true objects whose best instance is another's too)."""
    objects = [t for t in np.unique(truth[truth >= 0]) if (truth == t).sum() >= min_cells]
    found = [k for k in np.unique(instances[instances >= 0])]
    ious, split, best_of = [], 0, {}
    for t in objects:
        mask = truth == t
        under = instances[mask]
        under = under[under >= 0]
        if not len(under):
            ious.append(0.0)
            split += 1
            continue
        best_of[t] = best = int(np.bincount(under).argmax())
        inst = instances == best
        ious.append(float((mask & inst).sum() / (mask | inst).sum()))
        split += int((mask & inst).sum() < 0.5 * mask.sum())
    shared = [t for t, k in best_of.items() if sum(1 for v in best_of.values() if v == k) > 1]
    return {
        "objects": len(objects),
        "instances": len(found),
        "mean_iou": float(np.mean(ious)) if ious else 1.0,
        "over_segmented": split / max(1, len(objects)),
        "under_segmented": len(shared) / max(1, len(objects)),
    }
