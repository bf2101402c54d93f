"""The model check's scenes as python-fcl geometry: the blocks at their poses (the truth's
`scene_from_poses`), hand-built boxes, and the table, each FCL object owned by its scene object
so that a query can say which blocks it met; and the boxes of the gripper that queries move.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import fcl
import numpy as np
from pydrake.math import RigidTransform

from ge_drake.core.blocks import SHAPES, BoxPiece, ConvexPiece, CylinderPiece, outward_hull_triangles
from ge_drake.core.config import DEFAULT_CONFIG, Workspace

TOUCH_TOLERANCE_M = 1e-4  # resting contact (a block on the table) is not a collision


TABLE = -1  # the table's owner index in an FclScene


@dataclass
class FclScene:
    """A broadphase manager over the scene's geometry; `owners[i]` is the scene object that
    FCL object i belongs to (its index in the scene's object list; TABLE for the table), so that
    a query can say which blocks it met (`owners_met`)."""

    manager: fcl.DynamicAABBTreeCollisionManager
    objects: list
    owners: list[int]
    geometries: list  # kept alive beside the FCL objects built on them
    top_z_m: float  # the highest point of any block: parts swept above it cannot touch one

    def fcl_near(self, xy_boxes_m: np.ndarray) -> FclScene:
        """This scene as FCL objects (the arm's clearance check poses cylinders in it): all of it."""
        return self

    @cached_property
    def _blocks(self) -> list[tuple[fcl.CollisionObject, int]]:
        return [(o, owner) for o, owner in zip(self.objects, self.owners) if owner != TABLE]

    @cached_property
    def _block_manager(self) -> fcl.DynamicAABBTreeCollisionManager:
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects([o for o, _ in self._blocks])
        manager.setup()
        return manager

    def hits(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> bool:
        """Whether `box` at (R, p) touches the scene (with `blocks_only`, a block)."""
        box.obj.setTransform(fcl.Transform(R, p))
        return touches(self._block_manager if blocks_only else self.manager, box.obj)

    def hits_many(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> np.ndarray:
        """(N,) `hits` at each of the poses R (N, 3, 3), p (N, 3)."""
        return np.array([self.hits(box, R_k, p_k, blocks_only) for R_k, p_k in zip(R, p)], bool)

    def tops_met_many(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> None:
        """FCL's queries say whether a box touches, not how high what it touches stands: None
        (the checker asks each height it needs with `hits_many`)."""
        return None

    def owners_met_many(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> list[set[int]]:
        """`owners_met` at each of the poses R (N, 3, 3), p (N, 3)."""
        return [self.owners_met(box, R_k, p_k, blocks_only) for R_k, p_k in zip(R, p)]

    def owners_met(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> set[int]:
        """The scene objects (owners) that `box` at (R, p) touches (`owners_touched`)."""
        if not self.hits(box, R, p, blocks_only):
            return set()
        return owners_touched(box.obj, self._blocks if blocks_only else zip(self.objects, self.owners))


@dataclass
class SweptBox:
    """One box of the gripper's model, as FCL moves it (`obj`) and as a raster test reads it
    (`half_m`, its half extents in the gripper's frame)."""

    obj: fcl.CollisionObject
    half_m: np.ndarray

    @staticmethod
    def of_size(size_m) -> SweptBox:
        size = np.asarray(size_m, float)
        return SweptBox(fcl.CollisionObject(fcl.Box(*size), fcl.Transform()), size / 2)


class SceneQueries(Protocol):
    """What the exact checker asks of a scene: FCL's (`FclScene`) or a raster of columns
    (`planning.column_raster.ColumnScene`), which answer alike."""

    top_z_m: float

    def hits(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> bool: ...

    def hits_many(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> np.ndarray: ...

    def tops_met_many(
        self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False
    ) -> np.ndarray | None: ...

    def owners_met(self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False) -> set[int]: ...

    def owners_met_many(
        self, box: SweptBox, R: np.ndarray, p: np.ndarray, blocks_only: bool = False
    ) -> list[set[int]]: ...


def _fcl_transform(X: RigidTransform) -> fcl.Transform:
    return fcl.Transform(X.rotation().matrix(), X.translation())


def _convex(vertices: np.ndarray) -> fcl.Convex:
    triangles = outward_hull_triangles(vertices)
    faces = np.column_stack([np.full(len(triangles), 3), triangles]).reshape(-1)
    return fcl.Convex(vertices, len(triangles), faces.astype(np.int64))


def _block_geometries(shape_name: str) -> list[tuple[object, RigidTransform]]:
    out = []
    for piece in SHAPES[shape_name].pieces:
        if isinstance(piece, BoxPiece):
            out.append((fcl.Box(*piece.size), RigidTransform(np.asarray(piece.p_OPo, float))))
        elif isinstance(piece, CylinderPiece):
            out.append((fcl.Cylinder(piece.radius, piece.length), RigidTransform(np.asarray(piece.p_OPo, float))))
        else:
            assert isinstance(piece, ConvexPiece)
            out.append((_convex(np.asarray(piece.vertices, float)), RigidTransform()))
    return out


def table_part(workspace: Workspace) -> tuple[object, fcl.Transform, int]:
    size = workspace.table_size_m
    cx, cy = workspace.center_xy_m
    # Top face sunk by the touch tolerance: blocks resting on the table do not "collide" with it.
    z = workspace.table_top_z_m - workspace.table_thickness_m / 2 - TOUCH_TOLERANCE_M
    return fcl.Box(size, size, workspace.table_thickness_m), fcl.Transform(np.array([cx, cy, z])), TABLE


def make_scene(parts: list[tuple[object, fcl.Transform, int]], top_z_m: float) -> FclScene:
    """`parts`: (geometry, pose, owner) of each FCL object."""
    objects = [fcl.CollisionObject(geometry, X) for geometry, X, _ in parts]
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects(objects)
    manager.setup()
    return FclScene(manager, objects, [owner for *_, owner in parts], [g for g, *_ in parts], top_z_m)


def scene_from_poses(
    shapes: list[str],
    poses: list[RigidTransform],
    workspace: Workspace = DEFAULT_CONFIG.workspace,
    ids: list[int] | None = None,
) -> FclScene:
    """The blocks (shape names) at their true poses X_WO, and the table; `ids` names each
    block's scene object (default its position in `shapes`)."""
    ids = list(range(len(shapes))) if ids is None else ids
    parts = [table_part(workspace)]
    top = workspace.table_top_z_m
    for shape, X_WO, owner in zip(shapes, poses, ids):
        parts += [(geometry, _fcl_transform(X_WO @ X_OP), owner) for geometry, X_OP in _block_geometries(shape)]
        top = max(top, float((X_WO.multiply(SHAPES[shape].vertices_O().T))[2].max()))
    return make_scene(parts, top)


def scene_from_boxes(
    boxes: list[tuple[tuple[float, float, float], tuple[float, float, float]]],
    workspace: Workspace = DEFAULT_CONFIG.workspace,
) -> FclScene:
    """Hand-built scenes: axis-aligned boxes given as (size, center) in W (m), and the table."""
    parts = [table_part(workspace)]
    top = workspace.table_top_z_m
    for k, (size, center) in enumerate(boxes):
        parts.append((fcl.Box(*size), fcl.Transform(np.asarray(center, float)), k))
        top = max(top, center[2] + size[2] / 2)
    return make_scene(parts, top)


def touches(manager: fcl.DynamicAABBTreeCollisionManager, obj: fcl.CollisionObject) -> bool:
    """Whether `obj`, where it is, touches anything `manager` holds (one contact is enough)."""
    data = fcl.CollisionData(request=fcl.CollisionRequest(num_max_contacts=1))
    manager.collide(obj, data, fcl.defaultCollisionCallback)
    return data.result.is_collision


def owners_touched(obj: fcl.CollisionObject, objects_and_owners) -> set[int]:
    """The owners of the (object, owner) pairs that `obj` touches: one yes-or-no query each
    (listing every contact instead costs a Python object per contact: thousands against a
    heightmap's columns). Ask after `touches` says yes."""
    request = fcl.CollisionRequest()
    return {owner for other, owner in objects_and_owners if fcl.collide(obj, other, request, fcl.CollisionResult())}
