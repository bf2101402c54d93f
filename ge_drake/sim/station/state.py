"""The station as data: its fixed wiring (the diagram and the systems in it, built once per
process) and the scene's state (`BlockPool`: which pooled blocks are in the scene), with the
three root contexts a station keeps.

The three root contexts, each a full context of the one diagram:
- *simulation* (`Station.context`, the simulator's): the plant steps here. It holds no
  perception geometry, because a render engine re-poses every geometry it holds on every
  plant step. So its camera ports are never evaluated: they would render an empty scene.
- *render* (`Station.render_context`): the camera renders here, after `copy_scene_positions`
  has given it the simulation's positions (`queries.render` does both).
- *scratch* (`Station.scratch_context`, made on first use by `geometry_context`): geometry
  queries on a snapshot of the scene (the arm's key poses checked against the scene as an
  action found it), never stepped."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, Role, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import DifferentialInverseKinematicsIntegrator
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, ModelInstanceIndex, RigidBody
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram
from pydrake.systems.primitives import StateInterpolatorWithDiscreteDerivative, VectorLogSink
from pydrake.systems.sensors import RgbdSensor

from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.core.config import Config
from ge_drake.perception.frame import CameraModel
from ge_drake.sim.controllers import ArmCommandSelector, PoseTrajectorySource, RG2Controller
from ge_drake.sim.rolling_resistance import RollingResistance


@dataclass
class PooledObject:
    """A block body of the pool; `in_scene` says whether it is part of the current scene."""

    shape: str
    body: RigidBody
    X_WO_parked: RigidTransform  # where it waits, locked, under the table
    perception_ids: list
    rgb: tuple[int, int, int] = LABEL_COLORS["block"]
    in_scene: bool = False


@dataclass
class BlockPool:
    """The scene's state: every pooled block by shape, and the current scene's blocks in scene
    order (`active[k]` is scene object k; one lifted out stays there with `in_scene` False)."""

    by_shape: dict[str, list[PooledObject]]
    active: list[PooledObject] = field(default_factory=list)


@dataclass(kw_only=True)  # built with keywords: twenty-odd fields, several of one type
class Station:
    """The fixed wiring of the one diagram, the scene's state (`blocks`), and the root contexts
    (see the module docstring)."""

    config: Config
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    camera: RgbdSensor
    camera_model: CameraModel
    arm: ModelInstanceIndex
    gripper: ModelInstanceIndex
    pose_source: PoseTrajectorySource
    gripper_controller: RG2Controller
    diff_ik: DifferentialInverseKinematicsIntegrator
    interpolator: StateInterpolatorWithDiscreteDerivative
    control_plant: MultibodyPlant
    control_tool: FixedOffsetFrame
    blocks: BlockPool
    simulator: Simulator
    rolling: RollingResistance
    arm_logger: VectorLogSink
    selector: ArmCommandSelector
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None
    scratch_context: Context | None = None
    render_context: Context | None = None

    @property
    def context(self) -> Context:
        """The simulation's root context."""
        return self.simulator.get_mutable_context()

    @property
    def plant_context(self) -> Context:
        return self.plant.GetMyMutableContextFromRoot(self.context)

    def arm_q(self) -> np.ndarray:
        return self.plant.GetPositions(self.plant_context, self.arm)

    def finger_q(self) -> np.ndarray:
        return self.plant.GetPositions(self.plant_context, self.gripper)

    def object_poses(self) -> list[RigidTransform]:
        """X_WO of each object of the scene, in scene order."""
        return [self.plant.EvalBodyPoseInWorld(self.plant_context, o.body) for o in self.blocks.active]

    def set_arm_lock(self, locked: bool) -> None:
        for joint_index in self.plant.GetJointIndices(self.arm) + self.plant.GetJointIndices(self.gripper):
            joint = self.plant.get_joint(joint_index)
            if joint.num_velocities() == 0:
                continue
            (joint.Lock if locked else joint.Unlock)(self.plant_context)


def drop_perception_geometry(station: Station, context: Context) -> None:
    """Removes the perception role of every geometry in `context` (the render engine no longer
    follows their poses); for contexts that simulate or query geometry but never render."""
    scene_graph = station.scene_graph
    sg_context = scene_graph.GetMyMutableContextFromRoot(context)
    inspector = scene_graph.model_inspector()
    source = station.plant.get_source_id()
    for geometry_id in inspector.GetAllGeometryIds(Role.kPerception):
        scene_graph.RemoveRole(sg_context, source, geometry_id, Role.kPerception)


def copy_scene_positions(station: Station, context: Context) -> Context:
    """Gives the plant in root context `context` the simulation's positions now; returns it."""
    station.plant.SetPositions(
        station.plant.GetMyMutableContextFromRoot(context), station.plant.GetPositions(station.plant_context)
    )
    return context


def geometry_context(station: Station) -> Context:
    """A new root context for geometry queries on a copy of the scene (no perception geometry)."""
    context = station.diagram.CreateDefaultContext()
    drop_perception_geometry(station, context)
    return context
