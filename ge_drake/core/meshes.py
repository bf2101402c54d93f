"""Any OBJ mesh as a scene object: read, scaled, centered on its bounding box, and split into
convex pieces for contact and for the exact checker, made once and cached.

A mesh object is named `mesh:<absolute path>@<scale>` (`mesh_shape_name`); `blocks.SHAPES`
makes its `BlockShape` on first use from `load_mesh_pieces`. Its frame O is the mesh's own
frame moved to the center of its (scaled) bounding box, as for the blocks.

Collision pieces: the convex hull when the mesh is convex (its volume within
`CONVEX_VOLUME_TOLERANCE` of the hull's), else a CoACD decomposition (`coacd`, threshold
`COACD_THRESHOLD`). Each piece is then made one Drake can always use (`usable_piece`): CoACD's
hulls carry hundreds of vertices micrometres apart, whose faces' normals (a cross product of
micrometre edges, ~1e-10) Drake's hydroelastic contact refuses mid-simulation ("Cannot
instantiate plane from normal"); the vertices are welded to a `WELD_M` grid and re-hulled, and a
piece thinner than `MIN_PIECE_THICKNESS_M` after that is dropped (a mesh left with no piece is
refused). The visual is the mesh itself (scaled and centered, `visual.obj` in the
cache). The cache folder is `$GE_DRAKE_CACHE/meshes` (default `~/.cache/ge_drake/meshes`), one
sub-folder per (file content, scale, decomposition settings).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import coacd
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ge_drake.core.files import atomic_write_text
from ge_drake.core.timing import Stopwatch
from ge_drake.core.validation import InputError, read_text

MESH_PREFIX = "mesh:"
COACD_THRESHOLD = 0.1  # CoACD's concavity threshold (its default 0.05 took minutes per mesh here)
COACD_MAX_PIECES = 12  # a bound on the pieces per object: each costs a hydroelastic contact query
CONVEX_VOLUME_TOLERANCE = 0.02
MESH_SIZE_RANGE_M = (0.005, 0.3)  # a scaled object's largest extent: graspable, and on the table
# A lighter search than CoACD's defaults (resolution 2000, 150 MCTS iterations): seconds, not
# minutes, per mesh, for pieces that still follow a mug's handle and a bunny's ears.
COACD_SEARCH = {"preprocess_resolution": 30, "resolution": 1000, "mcts_iterations": 60, "mcts_nodes": 15}
DECOMPOSITION_VERSION = 3  # bump when the pieces' recipe changes: older cache entries are not used
WELD_M = 0.0005  # vertices of a piece closer than this become one: a face's edges are this long at least
MIN_PIECE_THICKNESS_M = 0.001  # a piece thinner than this (its hull's least width) has no volume to contact


@dataclass(frozen=True)
class MeshPieces:
    """What a scene needs of a mesh: convex pieces (vertex arrays in O, metres), the visual mesh
    file (in O, metres), the bounding-box extent, and how the pieces were made."""

    pieces: tuple[np.ndarray, ...]
    visual_obj: Path
    extent_m: tuple[float, float, float]
    method: str  # "convex_hull" or "coacd"
    cache_dir: Path
    seconds: float  # what making (or reading) them took


def mesh_shape_name(path: str | Path, scale: float = 1.0) -> str:
    """The shape name of an OBJ file at a scale (the file's units times `scale` are metres)."""
    return f"{MESH_PREFIX}{Path(path).resolve()}@{float(scale):g}"


def is_mesh_shape(name: object) -> bool:
    """Whether a shape name names a mesh object (else one of the blocks)."""
    return isinstance(name, str) and name.startswith(MESH_PREFIX)


def parse_mesh_shape_name(name: str) -> tuple[Path, float]:
    body = name[len(MESH_PREFIX) :]
    path, _, scale = body.rpartition("@")
    return Path(path), float(scale)


def cache_root() -> Path:
    return Path(os.environ.get("GE_DRAKE_CACHE", Path.home() / ".cache" / "ge_drake")) / "meshes"


# ------------------------------------------------------------------ reading OBJ
def read_obj(path: Path, text: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3), triangles (M, 3)) of an OBJ file (its `text` if already read); polygons
    are fanned into triangles, texture and normal indices dropped, negative (relative) indices
    resolved."""
    text = read_text(path, "an OBJ mesh file") if text is None else text
    vertices, triangles = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        try:
            if fields[0] == "v":
                vertices.append([float(v) for v in fields[1:4]])
                if len(vertices[-1]) != 3:
                    raise ValueError
            elif fields[0] == "f":
                corners = [int(f.split("/")[0]) for f in fields[1:]]
                corners = [c - 1 if c > 0 else len(vertices) + c for c in corners]
                if len(corners) < 3 or any(not 0 <= c < len(vertices) for c in corners):
                    raise ValueError
                triangles += [[corners[0], corners[k], corners[k + 1]] for k in range(1, len(corners) - 1)]
        except ValueError:
            raise InputError(
                f"{path}:{number}",
                f"malformed {fields[0]!r} line",
                "an OBJ vertex (v x y z) or face (f i j k, 1-based indices of vertices above)",
            ) from None
    v = np.array(vertices, float)
    if len(v) < 4 or not triangles:
        raise InputError(str(path), f"{len(v)} vertices and {len(triangles)} faces", "a mesh with faces")
    if not np.all(np.isfinite(v)):
        raise InputError(str(path), "a vertex is not finite", "finite coordinates")
    return v, np.array(triangles, np.int64)


def mesh_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """The enclosed volume (divergence theorem; exact for a closed, consistently wound mesh)."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    return abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0)


# ------------------------------------------------------------------ pieces, cached
def load_mesh_pieces(path: str | Path, scale: float = 1.0) -> MeshPieces:
    """The convex pieces of an OBJ file at a scale: from the cache when they were made before,
    else made now and cached (atomically: a killed run leaves no half entry)."""
    clock = Stopwatch()
    path = Path(path).resolve()
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(f"{path}@{scale}", "the scale is not a positive number", "a scale such as 0.001 (mm to m)")
    text = read_text(path, "an OBJ mesh file")
    data = text.encode()
    recipe = f"|{scale!r}|{COACD_THRESHOLD}|{COACD_MAX_PIECES}|{sorted(COACD_SEARCH.items())}|{DECOMPOSITION_VERSION}"
    key = hashlib.sha256(data + recipe.encode())
    folder = cache_root() / f"{path.stem}-{key.hexdigest()[:16]}"
    if not (folder / "pieces.npz").is_file():
        _make_pieces(path, text, scale, folder)
    stored = np.load(folder / "pieces.npz")
    meta = json.loads((folder / "meta.json").read_text())
    pieces = tuple(stored[f"piece_{k}"] for k in range(meta["pieces"]))
    return MeshPieces(pieces, folder / "visual.obj", tuple(meta["extent_m"]), meta["method"], folder, clock.elapsed_s)


def _make_pieces(path: Path, text: str, scale: float, folder: Path) -> None:
    vertices, triangles = read_obj(path, text)
    vertices = vertices * scale
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    vertices = vertices - (low + high) / 2  # O: the bounding box's center
    extent = high - low
    if not MESH_SIZE_RANGE_M[0] <= extent.max() <= MESH_SIZE_RANGE_M[1]:
        raise InputError(
            f"{path}@{scale:g}",
            f"the scaled mesh is {1000 * extent.max():.1f} mm across",
            f"{1000 * MESH_SIZE_RANGE_M[0]:g} to {1000 * MESH_SIZE_RANGE_M[1]:g} mm: give a scale "
            "that makes the file's units metres",
        )
    try:
        hull = ConvexHull(vertices)
    except QhullError:
        raise InputError(str(path), "its vertices are flat or degenerate", "a solid mesh") from None
    volume = mesh_volume(vertices, triangles)
    if abs(hull.volume - volume) <= CONVEX_VOLUME_TOLERANCE * hull.volume:
        pieces, method = [vertices[hull.vertices]], "convex_hull"
    else:
        pieces, method = _coacd_pieces(vertices, triangles), "coacd"
    pieces = [q for q in (usable_piece(piece) for piece in pieces) if q is not None]
    if not pieces:
        raise InputError(
            f"{path}@{scale:g}",
            f"no part of the mesh is {1000 * MIN_PIECE_THICKNESS_M:g} mm thick",
            "a solid object (not a sheet or a shell thinner than that)",
        )
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = folder.parent / f".{folder.name}.{os.getpid()}"
    staging.mkdir(exist_ok=True)
    np.savez(staging / "pieces.npz", **{f"piece_{k}": p for k, p in enumerate(pieces)})
    atomic_write_text(
        staging / "visual.obj", _obj_text(vertices, triangles, f"{path.name} x {scale:g}, centred")
    )  # the cached header, as written
    atomic_write_text(
        staging / "meta.json",
        json.dumps(
            {
                "source": str(path),
                "scale": scale,
                "pieces": len(pieces),
                "method": method,
                "extent_m": extent.tolist(),
                "mesh_volume_m3": volume,
                "hull_volume_m3": float(hull.volume),
            },
            indent=1,
        ),
    )
    try:
        staging.rename(folder)
    except OSError:  # another process made it first: theirs is the same
        for child in staging.iterdir():
            child.unlink()
        staging.rmdir()


def _coacd_pieces(vertices: np.ndarray, triangles: np.ndarray) -> list[np.ndarray]:
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(vertices, triangles),
        threshold=COACD_THRESHOLD,
        max_convex_hull=COACD_MAX_PIECES,
        seed=0,
        **COACD_SEARCH,
    )
    pieces = []
    for part_vertices, _ in parts:
        part = np.asarray(part_vertices, float)
        try:
            pieces.append(part[ConvexHull(part).vertices])
        except QhullError:
            continue  # a flat sliver: no volume to collide with
    return pieces


def usable_piece(vertices: np.ndarray) -> np.ndarray | None:
    """The piece's hull vertices after welding to the `WELD_M` grid, or None when what is left is
    thinner than `MIN_PIECE_THICKNESS_M` (or flat)."""
    welded = np.unique(np.round(vertices / WELD_M) * WELD_M, axis=0)
    if len(welded) < 4:
        return None
    try:
        hull = ConvexHull(welded)
    except QhullError:
        return None
    if least_width(welded[hull.vertices], hull) < MIN_PIECE_THICKNESS_M:
        return None
    return welded[hull.vertices]


def least_width(points: np.ndarray, hull: ConvexHull) -> float:
    """The hull's least width: over its faces' planes, the largest distance of a point behind
    the plane, at its smallest (for a convex hull the least width is attained at a face)."""
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    depth = -(points @ normals.T + offsets)  # (N, F): how far behind each face's plane
    return float(depth.max(axis=0).min())


def _obj_text(vertices: np.ndarray, triangles: np.ndarray, note: str) -> str:
    """The visual mesh with one normal per face (the renderer needs normals; flat shading)."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.maximum(length, 1e-300), [0.0, 0.0, 1.0])
    lines = [f"# generated by ge_drake.meshes: {note} (metres)"]
    lines += [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in vertices]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in normals]
    lines += [f"f {i + 1}//{k + 1} {j + 1}//{k + 1} {m + 1}//{k + 1}" for k, (i, j, m) in enumerate(triangles)]
    return "\n".join(lines) + "\n"
