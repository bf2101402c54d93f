"""The planned arm checked against the scene the planner perceives, sample by sample (`python -m
ge_drake.plan`): the model check already passed the primitive's own motion (the gripper's
descent, its closing, the push's sweep), so here
- during the free move from `--q-start` to the first key pose, the whole arm and the open gripper
  (its widest: what it holds before the first command is not known) must stay clear of every
  perceived object and the table;
- over the whole action, the arm's links (the UR5e model's collision cylinders, read from the
  same URDF the station simulates) must stay clear; the gripper then touches what it grasps or
  pushes, by design.
Each part is grown by `ARM_CLEARANCE_M`: the samples are 10 ms apart and the real arm tracks
them within millimetres.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import fcl
import numpy as np
from pydrake.geometry import Cylinder, Role, SceneGraph
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from ge_drake.core.gripper import RG2
from ge_drake.planning.fcl_scene import owners_touched, touches
from ge_drake.sim.station.model import add_ur5e_with_tool

ARM_CLEARANCE_M = 0.005


@dataclass(frozen=True)
class ArmPart:
    name: str
    body: str  # the link it moves with
    geometry: object  # fcl geometry, in the part's own frame
    X_BP: np.ndarray  # (4, 4): the part's frame in the link's
    gripper: bool


@dataclass(frozen=True)
class ArmContact:
    part: str
    owner: int  # the perceived object (planning.scene_model's instance), or the table (-1)
    t_s: float


@functools.cache
def _arm_model():
    """A plant of the arm with its collision geometry (the control plant has none), its parts."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    arm, tool = add_ur5e_with_tool(plant)
    plant.Finalize()
    inspector: SceneGraph = scene_graph.model_inspector()
    parts = []
    for body_index in plant.GetBodyIndices(arm):
        body = plant.get_body(body_index)
        for geometry_id in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body_index), Role.kProximity):
            shape = inspector.GetShape(geometry_id)
            if not isinstance(shape, Cylinder):
                raise TypeError(
                    f"{inspector.GetName(geometry_id)}: a {type(shape).__name__}; the check reads cylinders"
                )
            geometry = fcl.Cylinder(shape.radius() + ARM_CLEARANCE_M, shape.length() + 2 * ARM_CLEARANCE_M)
            X = inspector.GetPoseInFrame(geometry_id).GetAsMatrix4()
            parts.append(ArmPart(inspector.GetName(geometry_id), body.name(), geometry, X, False))
    flange = tool.body().name()  # the gripper's frame G is the flange's (the tool point T is p_GT in it)
    for box in RG2.parts(RG2.max_opening_m):
        X = np.eye(4)
        X[:3, 3] = box.p_GBo
        geometry = fcl.Box(*(np.asarray(box.size) + 2 * ARM_CLEARANCE_M))
        parts.append(ArmPart(f"rg2_{box.name}", flange, geometry, X, True))
    return plant, arm, parts


def arm_contact(joint_trajectory: np.ndarray, free_move_end_s: float, scene) -> ArmContact | None:
    """The first sample (t, then the UR joints) of `joint_trajectory` at which a part touches
    the perceived `scene` (an FclScene, or a ColumnScene: anything with `top_z_m` and
    `fcl_near`), as the module docstring says; None if none does. The scene's FCL objects are
    built only near the parts that reach down to it: a noisy camera's whole scene takes longer
    to build than the check takes."""
    plant, arm, parts = _arm_model()
    near = list(_poses_near_the_scene(joint_trajectory, free_move_end_s, scene.top_z_m, plant, arm, parts))
    if not near:
        return None
    around = np.array([[X[0, 3] - r, X[0, 3] + r, X[1, 3] - r, X[1, 3] + r] for *_, X, r in near])
    fcl_scene = scene.fcl_near(around)
    objects = [fcl.CollisionObject(part.geometry, fcl.Transform()) for part in parts]
    for t, k, X, _ in near:
        obj = objects[k]
        obj.setTransform(fcl.Transform(X[:3, :3], X[:3, 3]))
        if touches(fcl_scene.manager, obj):  # which object: asked only now
            owner = min(owners_touched(obj, zip(fcl_scene.objects, fcl_scene.owners)))
            return ArmContact(parts[k].name, int(owner), t)
    return None


def _poses_near_the_scene(joint_trajectory, free_move_end_s: float, top_z_m: float, plant, arm, parts):
    """(t, part index, X_WP, its bounding sphere's radius) of every sample's part that the check
    asks about (module docstring) and that reaches down to the scene's top, in time order."""
    context = plant.CreateDefaultContext()
    bodies = {part.body: plant.GetBodyByName(part.body, arm) for part in parts}
    reaches = [_reach(part) for part in parts]
    for row in joint_trajectory:
        t, q = float(row[0]), row[1:]
        plant.SetPositions(context, arm, q)
        X_W = {name: body.EvalPoseInWorld(context).GetAsMatrix4() for name, body in bodies.items()}
        for k, part in enumerate(parts):
            if part.gripper and t > free_move_end_s:
                continue
            X = X_W[part.body] @ part.X_BP
            if float(X[2, 3]) - reaches[k] <= top_z_m:  # else wholly above every perceived object
                yield t, k, X, reaches[k]


def _reach(part: ArmPart) -> float:
    """The radius of the part's bounding sphere about its frame's origin."""
    geometry = part.geometry
    if isinstance(geometry, fcl.Cylinder):
        return float(np.hypot(geometry.radius, geometry.lz / 2))
    return float(np.linalg.norm(geometry.side) / 2)
