"""The generated hard cases of issue 30's corpus: meshes made to break a loader or a contact
model (thin plates, a sheet, an open cup, duplicated and nearly coincident vertices, a sliver,
inverted normals, a 5 mm and a 0.3 m object, 200k faces). Written as OBJ files in metres (scale
1) into a folder; `bench_mesh_corpus.py` tries each alone and in clutter like any other mesh.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ge_drake.core.files import atomic_write_text


def box(size_m: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A closed box, outward-wound: 8 vertices, 12 triangles."""
    half = np.asarray(size_m) / 2
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return corners, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def split_faces(vertices: np.ndarray, triangles: np.ndarray, jitter_m: float, seed: int = 0):
    """Every triangle with vertices of its own (the duplicates an exporter writes), each moved by
    up to `jitter_m`: nearly coincident vertices, and the mesh no longer closed."""
    rng = np.random.default_rng(seed)
    own = vertices[triangles.reshape(-1)] + rng.uniform(-jitter_m, jitter_m, (triangles.size, 3))
    return own, np.arange(triangles.size).reshape(-1, 3)


def open_cup(radius_m: float, height_m: float, segments: int = 48):
    """A cup as a bare surface: wall and bottom, no thickness, open at the top (not watertight)."""
    angles = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius_m * np.cos(angles), radius_m * np.sin(angles)], axis=1)
    bottom = np.hstack([ring, np.zeros((segments, 1))])
    top = np.hstack([ring, np.full((segments, 1), height_m)])
    vertices = np.vstack([bottom, top, [[0.0, 0.0, 0.0]]])
    centre = 2 * segments
    triangles = []
    for k in range(segments):
        j = (k + 1) % segments
        triangles += [(k, j, segments + j), (k, segments + j, segments + k), (centre, j, k)]
    return vertices, np.array(triangles)


def bumpy_sphere(radius_m: float, faces: int, bumps: int = 7, depth: float = 0.25):
    """A sphere with a grid of dents (not convex, so it is decomposed): about `faces` triangles."""
    rings = int(np.ceil(np.sqrt(faces / 4))) + 1
    around = 2 * rings
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, around, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    r = radius_m * (1 - depth * np.clip(np.sin(bumps * t) * np.sin(bumps * p), 0, None))
    ring_points = np.stack([r * np.sin(t) * np.cos(p), r * np.sin(t) * np.sin(p), r * np.cos(t)], axis=-1)
    vertices = np.vstack([[[0, 0, radius_m]], ring_points.reshape(-1, 3), [[0, 0, -radius_m]]])
    index = np.arange(1, 1 + ring_points.shape[0] * around).reshape(ring_points.shape[:2])
    south = len(vertices) - 1
    triangles = [(0, index[0, k], index[0, (k + 1) % around]) for k in range(around)]
    for i in range(rings - 2):
        for k in range(around):
            a, b = index[i, k], index[i, (k + 1) % around]
            c, d = index[i + 1, k], index[i + 1, (k + 1) % around]
            triangles += [(a, c, d), (a, d, b)]
    triangles += [(south, index[-1, (k + 1) % around], index[-1, k]) for k in range(around)]
    return vertices, np.array(triangles)


def hard_cases() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """name -> (vertices in metres, triangles)."""
    cube_v, cube_t = box((0.04, 0.04, 0.04))
    sliver_v = np.vstack([cube_v, [[0.0, 0.0, 0.02 + 1e-7]]])  # a vertex a tenth of a micron over the top
    sliver_t = np.vstack([cube_t[:10], [[1, 5, 8], [5, 7, 8], [7, 3, 8], [3, 1, 8]]])  # the top, a flat pyramid
    return {
        "plate_2mm": box((0.06, 0.06, 0.002)),
        "plate_0.5mm": box((0.06, 0.06, 0.0005)),
        "sheet_zero_thickness": (
            np.array([[-0.03, -0.03, 0], [0.03, -0.03, 0], [0.03, 0.03, 0], [-0.03, 0.03, 0]]),
            np.array([[0, 1, 2], [0, 2, 3]]),
        ),
        "open_cup": open_cup(0.03, 0.06),
        "duplicated_vertices": split_faces(cube_v, cube_t, 0.0),
        "nearly_coincident_vertices": split_faces(cube_v, cube_t, 1e-7),
        "sliver_vertex": (sliver_v, sliver_t),
        "inverted_normals": (cube_v, cube_t[:, ::-1]),
        "cube_5mm": box((0.005, 0.005, 0.005)),
        "bar_300mm": box((0.3, 0.04, 0.04)),
        "faces_200k": bumpy_sphere(0.03, 200_000),
    }


def write_hard_cases(folder: Path) -> list[Path]:
    """The hard cases as OBJ files under `folder` (rewritten each time: they are generated)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (vertices, triangles) in hard_cases().items():
        lines = [f"# ge_drake issue 30 hard case: {name} (metres)"]
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
        atomic_write_text(folder / f"{name}.obj", "\n".join(lines) + "\n")
        paths.append(folder / f"{name}.obj")
    return paths
