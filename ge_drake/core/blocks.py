"""The eight toy-block shapes, built from convex pieces at the sizes of the paper's block set.

Each shape's frame O is centered on its bounding box, with the axes of the peer meshes
(`shared/peer_cases/blocks/N.obj`), so that the peer preset files' poses, with the frame
correction of `shared/peer_cases/README.md`, apply to these shapes unchanged. Non-convex shapes
(the arch) are unions of convex pieces so that hydroelastic contact applies to every piece.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from ge_drake.core.meshes import is_mesh_shape, load_mesh_pieces, parse_mesh_shape_name


@dataclass(frozen=True)
class BoxPiece:
    size: tuple[float, float, float]
    p_OPo: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CylinderPiece:
    """A cylinder whose axis is z_O."""

    radius: float
    length: float
    p_OPo: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ConvexPiece:
    """A convex polyhedron: the hull of its vertices, in frame O (m)."""

    vertices: tuple[tuple[float, float, float], ...]


Piece = BoxPiece | CylinderPiece | ConvexPiece


@dataclass(frozen=True)
class BlockShape:
    name: str
    peer_mesh: str  # the peer mesh file this shape stands for, e.g. "4.obj"
    peer_prerotate_y90: bool  # the frame correction the peer preset files need
    pieces: tuple[Piece, ...]
    extent_m: tuple[float, float, float]  # bounding box in O
    visual_obj: str | None = None  # a mesh object's visual (an OBJ file in O, metres); None: the pieces

    @property
    def is_mesh(self) -> bool:
        return is_mesh_shape(self.name)

    @property
    def sdf_name(self) -> str:
        """The model's and link's name in its SDF (a mesh's name holds a path)."""
        if not self.is_mesh:
            return self.name
        return "mesh_" + hashlib.sha256(self.name.encode()).hexdigest()[:12]

    def vertices_O(self) -> np.ndarray:
        """Corner/sample points of every piece in O (N x 3), for resting heights and hulls."""
        points = []
        for piece in self.pieces:
            points.append(_piece_points(piece))
        return np.vstack(points)


def _piece_points(piece: Piece) -> np.ndarray:
    if isinstance(piece, ConvexPiece):
        return np.asarray(piece.vertices)
    if isinstance(piece, BoxPiece):
        half = np.asarray(piece.size) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return signs * half + piece.p_OPo
    angles = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    ring = np.stack([piece.radius * np.cos(angles), piece.radius * np.sin(angles)], axis=1)
    top = np.hstack([ring, np.full((32, 1), piece.length / 2)])
    bottom = np.hstack([ring, np.full((32, 1), -piece.length / 2)])
    return np.vstack([top, bottom]) + piece.p_OPo


def _extrude_xz(polygon_xz: list[tuple[float, float]], half_y: float) -> ConvexPiece:
    """A prism: a convex polygon in the x-z plane, extruded along y from -half_y to +half_y."""
    vertices = [(x, y, z) for (x, z) in polygon_xz for y in (-half_y, half_y)]
    return ConvexPiece(tuple(vertices))


def _extrude_yz(polygon_yz: list[tuple[float, float]], half_x: float) -> ConvexPiece:
    vertices = [(x, y, z) for (y, z) in polygon_yz for x in (-half_x, half_x)]
    return ConvexPiece(tuple(vertices))


def _arch() -> BlockShape:
    """10 x 5 x 5 cm arch, opening down: a semicircular cut-out of radius 2.5 cm centered on the
    bottom face, as four convex pieces, each bounded below by the chord of 45 degrees of arc
    (1.9 mm from the true circle at most, under one heightmap cell). The outer two include the
    pillars. Fewer pieces matter: with ten (eight 22.5-degree slices and two pillars) a resting
    arch cost 1.2-1.9 ms per 4 ms step, four times a box."""
    length, depth, height, radius = 0.10, 0.05, 0.05, 0.025
    bottom, top = -height / 2, height / 2
    angles = np.linspace(np.pi, 0.0, 5)
    pieces: list[Piece] = []
    for k, (a0, a1) in enumerate(zip(angles[:-1], angles[1:])):
        x0, z0 = radius * np.cos(a0), bottom + radius * np.sin(a0)
        x1, z1 = radius * np.cos(a1), bottom + radius * np.sin(a1)
        polygon = [(x0, z0), (x1, z1), (x1, top), (x0, top)]
        if k == 0:
            polygon = [(-length / 2, bottom), (x0, z0)] + polygon[1:] + [(-length / 2, top)]
        if k == len(angles) - 2:
            polygon = polygon[:2] + [(length / 2, bottom), (length / 2, top)] + polygon[2:]
        pieces.append(_extrude_xz(polygon, depth / 2))
    return BlockShape("arch", "1.obj", True, tuple(pieces), (length, depth, height))


def _tile() -> BlockShape:
    """Square tile 4.8 x 4.8 x 2.5 cm with 4 mm corner chamfers. The peer mesh lies in the y-z
    plane (thickness along x), its square turned 17.8 degrees about x: kept, so preset files
    that pack tiles edge to edge stay packed."""
    side, thickness, chamfer = 0.048, 0.025, 0.004
    h = side / 2
    octagon = [
        (h - chamfer, h),
        (-h + chamfer, h),
        (-h, h - chamfer),
        (-h, -h + chamfer),
        (-h + chamfer, -h),
        (h - chamfer, -h),
        (h, -h + chamfer),
        (h, h - chamfer),
    ]
    turn = np.deg2rad(17.8)
    c, s = np.cos(turn), np.sin(turn)
    turned = [(c * y - s * z, s * y + c * z) for (y, z) in octagon]
    piece = _extrude_yz(turned, thickness / 2)
    extent_yz = np.ptp(np.asarray(turned), axis=0)
    return BlockShape("tile", "2.obj", False, (piece,), (thickness, float(extent_yz[0]), float(extent_yz[1])))


def _half_cylinder() -> BlockShape:
    """Half-cylinder of radius 2.5 cm and length 5 cm, flat face down (-z), axis along y."""
    radius, length = 0.025, 0.05
    angles = np.linspace(0.0, np.pi, 17)
    polygon = [(radius * np.cos(a), -radius / 2 + radius * np.sin(a)) for a in angles]
    return BlockShape("half_cylinder", "7.obj", True, (_extrude_xz(polygon, length / 2),), (2 * radius, length, radius))


def _cylinder() -> BlockShape:
    """Cylinder 4.48 cm across, 5 cm long, axis along z, as a 24-sided prism like the peer mesh.
    The facets matter: a perfectly round cylinder on its side rolls forever (the contact model
    has no rolling resistance), a real wooden one stops."""
    radius, length, sides = 0.0224, 0.05, 24
    angles = np.arange(sides) * 2 * np.pi / sides
    vertices = [(radius * np.cos(a), radius * np.sin(a), z) for a in angles for z in (-length / 2, length / 2)]
    return BlockShape("cylinder", "8.obj", True, (ConvexPiece(tuple(vertices)),), (2 * radius, 2 * radius, length))


def _prism() -> BlockShape:
    """Triangular prism: 9.3 cm base, 4.9 cm tall, 5 cm deep; apex up (+z), extruded along y."""
    base, height, depth = 0.093, 0.049, 0.05
    triangle = [(-base / 2, -height / 2), (base / 2, -height / 2), (0.0, height / 2)]
    return BlockShape("prism", "0.obj", True, (_extrude_xz(triangle, depth / 2),), (base, depth, height))


def _make_shapes() -> dict[str, BlockShape]:
    shapes = [
        _arch(),
        _tile(),
        BlockShape("slab", "3.obj", True, (BoxPiece((0.10, 0.05, 0.025)),), (0.10, 0.05, 0.025)),
        BlockShape("cube", "4.obj", False, (BoxPiece((0.05, 0.05, 0.05)),), (0.05, 0.05, 0.05)),
        BlockShape("long_block", "6.obj", False, (BoxPiece((0.05, 0.05, 0.10)),), (0.05, 0.05, 0.10)),
        _cylinder(),
        _prism(),
        _half_cylinder(),
    ]
    return {shape.name: shape for shape in shapes}


def mesh_block_shape(name: str) -> BlockShape:
    """The shape of a mesh object (`meshes.mesh_shape_name`): its cached convex pieces."""
    path, scale = parse_mesh_shape_name(name)
    made = load_mesh_pieces(path, scale)
    pieces = tuple(ConvexPiece(tuple(tuple(float(c) for c in v) for v in p)) for p in made.pieces)
    return BlockShape(name, path.name, False, pieces, tuple(made.extent_m), str(made.visual_obj))


def shape_label(name: str) -> str:
    """A shape as a person reads it: a block's name, a mesh's file name and scale."""
    if not is_mesh_shape(name):
        return name
    path, scale = parse_mesh_shape_name(name)
    return f"{path.name}@{scale:g}"


class ShapeRegistry(dict):
    """The eight blocks by name, and any mesh object (`mesh:PATH@SCALE`), made on first use:
    a worker process that meets a mesh name in a scene builds its shape from the cache."""

    def __missing__(self, name):
        if is_mesh_shape(name):
            shape = mesh_block_shape(name)
            self[name] = shape
            return shape
        raise KeyError(name)

    def __contains__(self, name) -> bool:
        if dict.__contains__(self, name):
            return True
        if is_mesh_shape(name):
            self[name]  # a mesh that cannot be loaded raises its InputError here
            return True
        return False


BLOCK_SHAPES: dict[str, BlockShape] = _make_shapes()
SHAPES: ShapeRegistry = ShapeRegistry(BLOCK_SHAPES)
SHAPE_BY_PEER_MESH: dict[str, str] = {s.peer_mesh: s.name for s in BLOCK_SHAPES.values()}

# The paper's colors (0-255). Grey blocks are distractors; the seven others are targets.
GREY_RGB = (184, 179, 168)
TARGET_COLORS: dict[str, tuple[int, int, int]] = {
    "red": (255, 0, 0),
    "orange": (255, 127, 0),
    "yellow": (255, 255, 0),
    "green": (0, 255, 0),
    "blue": (0, 0, 255),
    "indigo": (38, 0, 51),
    "violet": (148, 0, 211),
}
LABEL_COLORS: dict[str, tuple[int, int, int]] = {"block": GREY_RGB, **TARGET_COLORS}


def outward_hull_triangles(vertices: np.ndarray) -> np.ndarray:
    """The convex hull of points (N, 3) as triangles (M, 3) of vertex indices, each wound
    counter-clockwise seen from outside: the faces both the SDF's OBJ pieces and the exact
    checker's FCL convex pieces are made of."""
    hull = ConvexHull(vertices)
    triangles = []
    for simplex, equation in zip(hull.simplices, hull.equations):
        a, b, c = vertices[simplex]
        if np.dot(np.cross(b - a, c - a), equation[:3]) < 0:  # wind outward
            simplex = simplex[[0, 2, 1]]
        triangles.append(simplex)
    return np.array(triangles, dtype=np.int64)
