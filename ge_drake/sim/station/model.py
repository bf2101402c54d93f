"""The station's models and the pieces of its diagram: the UR5e with the RG2's grasp point T, the
table, the block pool's bodies, the camera, the joint gains, differential IK. Functions of a
plant or a builder; `build.build_station` wires them into the one diagram."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    AddRigidHydroelasticProperties,
    Box,
    ClippingRange,
    CollisionFilterDeclaration,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    ProximityProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsIntegrator,
    DifferentialInverseKinematicsParameters,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    JointActuatorIndex,
    ModelInstanceIndex,
    PdControllerGains,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from ge_drake.core.blocks import SHAPES
from ge_drake.core.config import Config
from ge_drake.core.gripper import RG2
from ge_drake.perception.frame import CameraModel
from ge_drake.sim.camera_noise import camera_noise
from ge_drake.sim.model_files import UR5E_URDF, pool_world_sdf

ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


# Arm folded up over its base: nothing of it inside the camera's view.
Q_HOME = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])


X_WB = RigidTransform()  # the UR5e base frame B is the world origin


ARM_KP, ARM_KD = 4.0e4, 4.0e2  # joint PD (N m / rad, N m s / rad); gravity is compensated


FINGER_KP, FINGER_KD = 4.0e3, 40.0


PARK_DEPTH_M = -0.5  # pooled blocks not in the scene wait here, under the table, locked


DIFF_IK_TIME_STEP_S = 0.01


def add_ur5e_with_tool(plant: MultibodyPlant) -> tuple[ModelInstanceIndex, FixedOffsetFrame]:
    """The UR5e welded at X_WB, with the RG2's grasp point T as a frame on its flange.
    Used for the simulated plant and for the diff-IK plant alike, so they cannot drift apart."""
    arm = Parser(plant, "ur5e").AddModels(str(UR5E_URDF))[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", arm), X_WB)
    flange = plant.GetFrameByName("flange", arm)
    tool = plant.AddFrame(FixedOffsetFrame("tool", flange, RigidTransform(RG2.p_GT), arm))
    return arm, tool


def make_control_plant() -> tuple[MultibodyPlant, FixedOffsetFrame]:
    """The arm alone (no gripper joints), for differential IK and kinematic queries."""
    plant = MultibodyPlant(0.0)
    _, tool = add_ur5e_with_tool(plant)
    plant.Finalize()
    return plant, tool


def perception_ids(plant: MultibodyPlant, scene_graph, body) -> list:
    inspector = scene_graph.model_inspector()
    frame_id = plant.GetBodyFrameIdOrThrow(body.index())
    return list(inspector.GetGeometries(frame_id, Role.kPerception))


def add_table(plant: MultibodyPlant, config: Config) -> None:
    ws = config.workspace
    size = (ws.table_size_m, ws.table_size_m, ws.table_thickness_m)
    cx, cy = ws.center_xy_m
    X_WTable = RigidTransform([cx, cy, ws.table_top_z_m - size[2] / 2])
    props = ProximityProperties()
    AddRigidHydroelasticProperties(props)
    props.AddProperty("material", "coulomb_friction", CoulombFriction(config.sim.friction, config.sim.friction))
    props.AddProperty("material", "hunt_crossley_dissipation", config.sim.object_dissipation_s_per_m)
    # A welded body, not geometry on the world body: with world-body geometry, hydroelastic
    # contact next to locked (parked) bodies crashed Drake 1.51.1 (segfault in
    # CalcGeometryContactData).
    table = plant.AddRigidBody("table", plant.AddModelInstance("table"), SpatialInertia.SolidBoxWithMass(20.0, *size))
    plant.WeldFrames(plant.world_frame(), table.body_frame(), X_WTable)
    plant.RegisterCollisionGeometry(table, RigidTransform(), Box(*size), "table", props)
    plant.RegisterVisualGeometry(table, RigidTransform(), Box(*size), "table", np.array([0.35, 0.33, 0.38, 1.0]))


def add_pool_bodies(plant: MultibodyPlant, capacity: dict[str, int]) -> dict[str, list[tuple]]:
    """`capacity[shape]` bodies of each shape, each with the place under the table where it waits:
    {shape: [(body, X_WO_parked)]}."""
    names = [name for name in capacity for _ in range(capacity[name])]  # the blocks, and any meshes
    models = Parser(plant).AddModelsFromString(pool_world_sdf(names), "sdf") if names else []
    pool: dict[str, list[tuple]] = {name: [] for name in capacity}
    for slot, (name, model) in enumerate(zip(names, models)):
        body = plant.GetBodyByName(SHAPES[name].sdf_name, model)
        row, col = divmod(slot, 20)
        X_WO_parked = RigidTransform([-3.0 + 0.3 * col, -3.0 + 0.3 * row, PARK_DEPTH_M])
        pool[name].append((body, X_WO_parked))
    return pool


def add_camera(builder: DiagramBuilder, scene_graph, config: Config) -> tuple[RgbdSensor, CameraModel]:
    cam = config.camera
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    info = CameraInfo(width=cam.width_px, height=cam.height_px, fov_y=cam.fov_y_rad)
    core = RenderCameraCore("vtk", info, ClippingRange(cam.near_m, cam.far_m), RigidTransform())
    cx, cy = config.workspace.center_xy_m
    # Camera frame C: z_C along the optical axis (straight down), x_C along +x_W.
    X_WC = RigidTransform(
        RollPitchYaw(np.pi, 0.0, 0.0), [cx, cy, config.workspace.table_top_z_m + cam.height_above_table_m]
    )
    sensor = builder.AddSystem(
        RgbdSensor(
            scene_graph.world_frame_id(),
            X_WC,
            ColorRenderCamera(core, False),
            DepthRenderCamera(core, DepthRange(cam.near_m + 1e-3, cam.far_m - 1e-3)),
        )
    )
    sensor.set_name("camera")
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    noise = camera_noise(cam.model)
    unit = noise.depth_unit_m if noise is not None else 0.0  # the ideal render's depth is continuous
    model = CameraModel(
        info.width(), info.height(), info.focal_x(), info.focal_y(), info.center_x(), info.center_y(), X_WC, unit
    )
    return sensor, model


def set_gains(plant: MultibodyPlant, model: ModelInstanceIndex, kp: float, kd: float) -> None:
    # GetJointActuatorIndices(model) is empty before Finalize(): walk all actuators instead.
    for i in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() == model:
            actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))


def add_diff_ik(
    builder: DiagramBuilder, control_plant: MultibodyPlant, tool
) -> DifferentialInverseKinematicsIntegrator:
    params = DifferentialInverseKinematicsParameters(control_plant.num_positions(), control_plant.num_velocities())
    params.set_joint_position_limits((control_plant.GetPositionLowerLimits(), control_plant.GetPositionUpperLimits()))
    v_max = control_plant.GetVelocityUpperLimits()
    params.set_joint_velocity_limits((-v_max, v_max))
    params.set_nominal_joint_position(Q_HOME)
    diff_ik = builder.AddSystem(
        DifferentialInverseKinematicsIntegrator(
            control_plant, control_plant.world_frame(), tool, DIFF_IK_TIME_STEP_S, params
        )
    )
    diff_ik.set_name("diff_ik")
    return diff_ik


def filter_robot_self_collisions(plant: MultibodyPlant, scene_graph, arm, gripper) -> None:
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(arm) + plant.GetBodyIndices(gripper)]
    geometry_set = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(geometry_set))
