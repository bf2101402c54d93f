"""The station: one Drake diagram, built once per process and reused across episodes.

MultibodyPlant + SceneGraph with the UR5e (base frame B at the world origin), the RG2 welded at
its flange, the table, a pool of blocks (unused ones parked and locked under the table), a
top-down RgbdSensor rendered with VTK (headless through EGL), and the arm's command path:
PoseTrajectorySource -> DifferentialInverseKinematicsIntegrator -> StateInterpolator -> the
plant's joint PD; and the RG2Controller -> the finger PD.

Named ports of the diagram: `ur5e.state`, `camera.rgb_image`, `camera.depth_image`,
`camera.label_image`, `query_object`, `contact_results`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (Box, ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera,
                              MakeRenderEngineVtk, Meshcat, MeshcatVisualizer, PerceptionProperties,
                              ProximityProperties, RenderCameraCore, RenderEngineVtkParams, Rgba,
                              Role, AddRigidHydroelasticProperties, CollisionFilterDeclaration)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.inverse_kinematics import (DifferentialInverseKinematicsIntegrator,
                                                  DifferentialInverseKinematicsParameters)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (AddMultibodyPlant, CoulombFriction, MultibodyPlant,
                                     MultibodyPlantConfig)
from pydrake.multibody.tree import SpatialInertia, FixedOffsetFrame, JointActuatorIndex, ModelInstanceIndex, PdControllerGains
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, StateInterpolatorWithDiscreteDerivative
from pydrake.systems.sensors import CameraInfo, RgbdSensor
from pydrake.trajectories import PiecewisePolynomial, PiecewisePose

from .blocks import SHAPES
from .config import DEFAULT_CONFIG, Config
from .control import (ArmCommandSelector, GripperSchedule, PoseTrajectorySource, RG2Controller,
                      RollingBody, RollingResistance)
from .gripper import RG2
from .models import RG2_SDF, UR5E_URDF, block_sdf_path

ARM_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
              "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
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


@dataclass
class PooledObject:
    """A block body of the pool; `in_scene` says whether it is part of the current scene."""

    shape: str
    model: ModelInstanceIndex
    body: object
    X_W_parked: RigidTransform
    perception_ids: list
    rgb: tuple[int, int, int] = (184, 179, 168)
    in_scene: bool = False


@dataclass
class CameraModel:
    """Pinhole intrinsics (pixels) and the pose of the camera frame C in W."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    X_WC: RigidTransform


@dataclass
class Station:
    config: Config
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: object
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
    pool: dict[str, list[PooledObject]]
    simulator: Simulator
    rolling: RollingResistance
    arm_logger: object
    selector: ArmCommandSelector
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None
    active: list[PooledObject] = field(default_factory=list)
    scratch_context: Context | None = None  # for geometry queries on a copy of the scene
    # The camera renders here, from a copy of the plant's positions: the simulation context
    # holds no perception geometry, since the render engine would otherwise re-pose every
    # geometry it holds on every plant step (about 0.4 ms of a 1 ms step with every block
    # asleep).
    render_context: Context | None = None

    # ---------------------------------------------------------------- contexts
    @property
    def context(self) -> Context:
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
        return [self.plant.EvalBodyPoseInWorld(self.plant_context, o.body) for o in self.active]

    def set_arm_lock(self, locked: bool) -> None:
        for joint_index in self.plant.GetJointIndices(self.arm) + self.plant.GetJointIndices(self.gripper):
            joint = self.plant.get_joint(joint_index)
            if joint.num_velocities() == 0:
                continue
            (joint.Lock if locked else joint.Unlock)(self.plant_context)


def _perception_ids(plant: MultibodyPlant, scene_graph, body) -> list:
    inspector = scene_graph.model_inspector()
    frame_id = plant.GetBodyFrameIdOrThrow(body.index())
    return list(inspector.GetGeometries(frame_id, Role.kPerception))


def _add_table(plant: MultibodyPlant, config: Config) -> None:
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
    table = plant.AddRigidBody("table", plant.AddModelInstance("table"),
                               SpatialInertia.SolidBoxWithMass(20.0, *size))
    plant.WeldFrames(plant.world_frame(), table.body_frame(), X_WTable)
    plant.RegisterCollisionGeometry(table, RigidTransform(), Box(*size), "table", props)
    plant.RegisterVisualGeometry(table, RigidTransform(), Box(*size), "table", np.array([0.35, 0.33, 0.38, 1.0]))


def _add_pool(plant: MultibodyPlant, capacity: dict[str, int]) -> dict[str, list[tuple]]:
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    pool: dict[str, list[tuple]] = {}
    slot = 0
    for name in SHAPES:
        pool[name] = []
        for _ in range(capacity[name]):
            model = parser.AddModels(str(block_sdf_path(name)))[0]
            body = plant.GetBodyByName(name, model)
            row, col = divmod(slot, 20)
            X_W_parked = RigidTransform([-3.0 + 0.3 * col, -3.0 + 0.3 * row, PARK_DEPTH_M])
            pool[name].append((model, body, X_W_parked))
            slot += 1
    return pool


def _camera(builder: DiagramBuilder, scene_graph, config: Config) -> tuple[RgbdSensor, CameraModel]:
    cam = config.camera
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    info = CameraInfo(width=cam.width_px, height=cam.height_px, fov_y=cam.fov_y_rad)
    core = RenderCameraCore("vtk", info, ClippingRange(cam.near_m, cam.far_m), RigidTransform())
    cx, cy = config.workspace.center_xy_m
    # Camera frame C: z_C along the optical axis (straight down), x_C along +x_W.
    X_WC = RigidTransform(RollPitchYaw(np.pi, 0.0, 0.0),
                          [cx, cy, config.workspace.table_top_z_m + cam.height_above_table_m])
    sensor = builder.AddSystem(RgbdSensor(
        scene_graph.world_frame_id(), X_WC, ColorRenderCamera(core, False),
        DepthRenderCamera(core, DepthRange(cam.near_m + 1e-3, cam.far_m - 1e-3))))
    sensor.set_name("camera")
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    model = CameraModel(info.width(), info.height(), info.focal_x(), info.focal_y(),
                        info.center_x(), info.center_y(), X_WC)
    return sensor, model


def _set_gains(plant: MultibodyPlant, model: ModelInstanceIndex, kp: float, kd: float) -> None:
    # GetJointActuatorIndices(model) is empty before Finalize(): walk all actuators instead.
    for i in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() == model:
            actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))


def _diff_ik(builder: DiagramBuilder, control_plant: MultibodyPlant, tool) -> DifferentialInverseKinematicsIntegrator:
    params = DifferentialInverseKinematicsParameters(control_plant.num_positions(),
                                                     control_plant.num_velocities())
    params.set_joint_position_limits((control_plant.GetPositionLowerLimits(),
                                      control_plant.GetPositionUpperLimits()))
    v_max = control_plant.GetVelocityUpperLimits()
    params.set_joint_velocity_limits((-v_max, v_max))
    params.set_nominal_joint_position(Q_HOME)
    diff_ik = builder.AddSystem(DifferentialInverseKinematicsIntegrator(
        control_plant, control_plant.world_frame(), tool, DIFF_IK_TIME_STEP_S, params))
    diff_ik.set_name("diff_ik")
    return diff_ik


def build_station(config: Config = DEFAULT_CONFIG, *, meshcat: Meshcat | None = None,
                  capacity: dict[str, int] | None = None) -> Station:
    """Builds the one diagram. Costly (and VTK leaks a little per build): build once per process.
    `capacity`: pooled blocks per shape (default `config.sim.pool_per_shape` of each shape random
    scenes use, one of the others: a parked block still costs about 0.01 ms per step)."""
    capacity = {name: max(config.sim.pool_per_shape if name in config.scene.random_shapes else 1,
                          (capacity or {}).get(name, 0)) for name in SHAPES}
    builder = DiagramBuilder()
    plant_config = MultibodyPlantConfig(
        time_step=config.sim.time_step_s,
        contact_model=config.sim.contact_model,
        discrete_contact_approximation=config.sim.discrete_contact_approximation)
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    arm, _ = add_ur5e_with_tool(plant)
    gripper = Parser(plant).AddModels(str(RG2_SDF))[0]
    plant.WeldFrames(plant.GetFrameByName("flange", arm), plant.GetFrameByName("body", gripper),
                     RigidTransform())
    _add_table(plant, config)
    raw_pool = _add_pool(plant, capacity)
    # The real UR5e and RG2 controllers compensate their own weight.
    plant.set_gravity_enabled(arm, False)
    plant.set_gravity_enabled(gripper, False)
    _set_gains(plant, arm, ARM_KP, ARM_KD)
    _set_gains(plant, gripper, FINGER_KP, FINGER_KD)
    plant.Finalize()
    _filter_robot_self_collisions(plant, scene_graph, arm, gripper)

    control_plant, control_tool = make_control_plant()
    pose_source = builder.AddSystem(PoseTrajectorySource())
    pose_source.set_name("pose_source")
    diff_ik = _diff_ik(builder, control_plant, control_tool)
    interpolator = builder.AddSystem(StateInterpolatorWithDiscreteDerivative(
        len(ARM_JOINTS), DIFF_IK_TIME_STEP_S, suppress_initial_transient=True))
    selector = builder.AddSystem(ArmCommandSelector(len(ARM_JOINTS)))
    selector.set_name("arm_command_selector")
    builder.Connect(pose_source.get_output_port(), diff_ik.GetInputPort("X_AE_desired"))
    builder.Connect(diff_ik.get_output_port(), selector.get_input_port())
    builder.Connect(selector.get_output_port(), interpolator.get_input_port())
    builder.Connect(interpolator.get_output_port(), plant.get_desired_state_input_port(arm))
    gripper_controller = builder.AddSystem(RG2Controller(RG2))
    gripper_controller.set_name("rg2_controller")
    builder.Connect(gripper_controller.get_output_port(), plant.get_desired_state_input_port(gripper))

    rolling = builder.AddSystem(RollingResistance(plant.num_multibody_states()))
    rolling.set_name("rolling_resistance")
    builder.Connect(plant.get_state_output_port(), rolling.GetInputPort("state"))
    builder.Connect(rolling.get_output_port(), plant.get_applied_spatial_force_input_port())
    camera, camera_model = _camera(builder, scene_graph, config)
    builder.ExportOutput(plant.get_state_output_port(arm), "ur5e.state")
    # The executed joint trajectory, one sample per plant step (export resamples it to 500 Hz).
    arm_logger = LogVectorOutput(plant.get_state_output_port(arm), builder, config.sim.time_step_s)
    arm_logger.set_name("ur5e_logger")
    builder.ExportOutput(camera.color_image_output_port(), "camera.rgb_image")
    builder.ExportOutput(camera.depth_image_32F_output_port(), "camera.depth_image")
    builder.ExportOutput(camera.label_image_output_port(), "camera.label_image")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name("ge_drake_station")

    simulator = Simulator(diagram)
    pool = {name: [PooledObject(name, model, body, X_W_parked,
                                _perception_ids(plant, scene_graph, body))
                   for model, body, X_W_parked in entries]
            for name, entries in raw_pool.items()}
    station = Station(config, diagram, plant, scene_graph, camera, camera_model, arm, gripper,
                      pose_source, gripper_controller, diff_ik, interpolator, control_plant,
                      control_tool, pool, simulator, rolling, arm_logger, selector, meshcat,
                      visualizer)
    _park_all(station)
    hold_arm(station, Q_HOME)
    station.render_context = diagram.CreateDefaultContext()
    drop_perception_geometry(station, station.context)
    simulator.Initialize()
    return station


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
    station.plant.SetPositions(station.plant.GetMyMutableContextFromRoot(context),
                               station.plant.GetPositions(station.plant_context))
    return context


def geometry_context(station: Station) -> Context:
    """A new root context for geometry queries on a copy of the scene (no perception geometry)."""
    context = station.diagram.CreateDefaultContext()
    drop_perception_geometry(station, context)
    return context


def _filter_robot_self_collisions(plant: MultibodyPlant, scene_graph, arm, gripper) -> None:
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(arm) + plant.GetBodyIndices(gripper)]
    geometry_set = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometry_set))


def _park_all(station: Station) -> None:
    context = station.plant_context
    for entries in station.pool.values():
        for obj in entries:
            station.plant.SetFreeBodyPose(context, obj.body, obj.X_W_parked)
            station.plant.SetFreeBodySpatialVelocity(context, obj.body, SpatialVelocity.Zero())
            obj.body.Lock(context)
            obj.in_scene = False
    station.active = []


def tool_pose(station: Station, q_arm: np.ndarray) -> RigidTransform:
    """X_WT of the grasp point for arm joint angles q (forward kinematics, control plant)."""
    context = station.control_plant.CreateDefaultContext()
    station.control_plant.SetPositions(context, q_arm)
    return station.control_tool.CalcPoseInWorld(context)


def hold_arm(station: Station, q_arm: np.ndarray, opening_m: float | None = None, *,
             teleport: bool = True) -> None:
    """Makes every controller hold the arm at q; with `teleport`, first puts it there (zero
    velocity): a kinematic move through free space."""
    context = station.context
    plant_context = station.plant_context
    if teleport:
        station.plant.SetPositions(plant_context, station.arm, q_arm)
        station.plant.SetVelocities(plant_context, station.arm, np.zeros(len(q_arm)))
    X_WT = tool_pose(station, q_arm)
    t = context.get_time()
    station.pose_source.set_trajectory(
        station.pose_source.GetMyMutableContextFromRoot(context),
        PiecewisePose.MakeLinear([t, t + 1.0], [X_WT, X_WT]))
    station.diff_ik.SetPositions(station.diff_ik.GetMyMutableContextFromRoot(context), q_arm)
    station.selector.use_diff_ik(station.selector.GetMyMutableContextFromRoot(context))
    station.interpolator.set_initial_position(
        station.interpolator.GetMyMutableContextFromRoot(context), q_arm)
    if opening_m is not None:
        if teleport:
            station.plant.SetPositions(plant_context, station.gripper, np.full(2, opening_m / 2))
            station.plant.SetVelocities(plant_context, station.gripper, np.zeros(2))
        opening_now = opening_m if teleport else float(2 * np.mean(station.finger_q()))
        station.gripper_controller.set_schedule(
            station.gripper_controller.GetMyMutableContextFromRoot(context),
            GripperSchedule((t,), (opening_m,)), opening_now)


FREE_SPACE_JOINT_SPEED_RAD_S = 0.5 * np.pi


def move_arm_simulated(station: Station, q_goal: np.ndarray, opening_m: float) -> None:
    """Simulates a joint-space move (cubic, at rest at both ends, at most half the UR5e's joint
    speed) to q_goal while the gripper goes to opening_m; then holds q_goal."""
    q_now = station.arm_q()
    duration = max(1.0, float(np.abs(q_goal - q_now).max()) / FREE_SPACE_JOINT_SPEED_RAD_S * 1.5)
    t = station.context.get_time()
    trajectory = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [t, t + duration], np.column_stack([q_now, q_goal]), np.zeros(6), np.zeros(6))
    hold_arm(station, q_now, opening_m, teleport=False)
    station.selector.use_joint_trajectory(station.selector.GetMyMutableContextFromRoot(station.context),
                                          trajectory)
    station.simulator.AdvanceTo(t + duration + 0.1)
    hold_arm(station, q_goal, teleport=False)


# -------------------------------------------------------------------- scenes in the station
class PoolTooSmall(Exception):
    """The scene needs more blocks of a shape than the station's pool holds."""

    def __init__(self, needed: dict[str, int]):
        super().__init__(f"scene needs {needed}")
        self.needed = needed


@dataclass(frozen=True)
class SettleReport:
    settled: bool
    sim_time_s: float
    wall_time_s: float
    moving: tuple[int, ...]  # scene indices still moving at the time cap
    below_table: tuple[int, ...]
    outside_workspace: tuple[int, ...]


@dataclass(frozen=True)
class Penetration:
    object_index: int
    other: str  # "table" or "object K" or "robot"
    depth_m: float


def pool_capacity(station: Station) -> dict[str, int]:
    return {name: len(entries) for name, entries in station.pool.items()}


def shape_counts(spec) -> dict[str, int]:
    counts: dict[str, int] = {}
    for obj in spec.objects:
        counts[obj.shape] = counts.get(obj.shape, 0) + 1
    return counts


def park(station: Station, obj: PooledObject) -> None:
    context = station.plant_context
    obj.body.Unlock(context)
    station.plant.SetFreeBodyPose(context, obj.body, obj.X_W_parked)
    station.plant.SetFreeBodySpatialVelocity(context, obj.body, SpatialVelocity.Zero())
    obj.body.Lock(context)
    obj.in_scene = False


def set_colour(station: Station, obj: PooledObject, rgb: tuple[int, int, int]) -> None:
    """Recolours a pooled block in the render context's engine (perception role only)."""
    if tuple(rgb) == tuple(obj.rgb):
        return
    sg_context = station.scene_graph.GetMyMutableContextFromRoot(station.render_context)
    inspector = station.scene_graph.model_inspector()
    source = station.plant.get_source_id()
    diffuse = Rgba(*(c / 255.0 for c in rgb), 1.0)
    for geometry_id in obj.perception_ids:
        props = PerceptionProperties(inspector.GetPerceptionProperties(geometry_id))
        props.UpdateProperty("phong", "diffuse", diffuse)
        # kReplace does not apply to perception properties: remove, then assign anew.
        station.scene_graph.RemoveRole(sg_context, source, geometry_id, Role.kPerception)
        station.scene_graph.AssignRole(sg_context, source, geometry_id, props)
    obj.rgb = tuple(rgb)


def load_scene(station: Station, spec) -> None:
    """Puts the scene's blocks at their poses (at rest), parks the rest, homes the arm, and
    restarts the clock at zero."""
    capacity = pool_capacity(station)
    needed = shape_counts(spec)
    if any(n > capacity.get(shape, 0) for shape, n in needed.items()):
        raise PoolTooSmall(needed)
    # A discrete plant steps on a grid from t = 0, and when an action starts on that grid
    # changes its outcome (contact is chaotic). Restarting the clock makes a scene's result
    # independent of what the process simulated before it.
    station.context.SetTime(0.0)
    station.simulator.Initialize()
    for obj in station.active:
        park(station, obj)
    station.active = []
    taken: dict[str, int] = {}
    for obj_spec in spec.objects:
        k = taken.get(obj_spec.shape, 0)
        taken[obj_spec.shape] = k + 1
        pooled = station.pool[obj_spec.shape][k]
        set_colour(station, pooled, obj_spec.rgb)
        pooled.in_scene = True
        station.active.append(pooled)
    hold_arm(station, Q_HOME, opening_m=RG2.max_opening_m)
    _set_rolling_resistance(station)
    if spec.drop:
        _drop_in_waves(station, spec)
    else:
        for pooled, obj_spec in zip(station.active, spec.objects):
            _place(station, pooled, obj_spec.X_WO)


def _set_rolling_resistance(station: Station) -> None:
    entries = []
    nq = station.plant.num_positions()
    for pooled in station.active:
        body = pooled.body
        inertia = body.default_rotational_inertia().CalcPrincipalMomentsOfInertia()
        # A quaternion floating joint: q = [qw qx qy qz x y z], v = [w_WB, v_WB] (in W).
        entries.append(RollingBody(int(body.index()), body.floating_positions_start() + 6,
                                   nq + body.floating_velocities_start_in_v(),
                                   station.rolling.coefficient(float(max(inertia)))))
    station.rolling.set_bodies(station.rolling.GetMyMutableContextFromRoot(station.context), entries)


def _place(station: Station, pooled: PooledObject, X_WO: RigidTransform) -> None:
    context = station.plant_context
    pooled.body.Unlock(context)
    station.plant.SetFreeBodyPose(context, pooled.body, X_WO)
    station.plant.SetFreeBodySpatialVelocity(context, pooled.body, SpatialVelocity.Zero())


DROP_WAVE_S = 0.3


def _drop_in_waves(station: Station, spec) -> None:
    """Drops the blocks a wave at a time: a wave holds blocks whose bounding discs do not
    overlap, each released `drop_height_m` above whatever already lies under it."""
    from .scene import bounding_radius_m
    radii = [bounding_radius_m(o.shape) for o in spec.objects]
    xy = [np.asarray(o.p_WO[:2]) for o in spec.objects]
    waiting = list(range(len(spec.objects)))
    dropped: list[int] = []
    station.set_arm_lock(True)
    while waiting:
        wave: list[int] = []
        for i in waiting:
            if all(np.linalg.norm(xy[i] - xy[j]) >= radii[i] + radii[j] for j in wave):
                wave.append(i)
        poses = {j: station.plant.EvalBodyPoseInWorld(station.plant_context, station.active[j].body)
                 for j in dropped}
        for i in wave:
            z = spec.objects[i].p_WO[2]
            for j, X_WOj in poses.items():
                if np.linalg.norm(xy[i] - X_WOj.translation()[:2]) < radii[i] + radii[j]:
                    z = max(z, X_WOj.translation()[2] + radii[j] + radii[i] + 0.01)
            X_WO = RigidTransform(spec.objects[i].X_WO.rotation(), [xy[i][0], xy[i][1], z])
            _place(station, station.active[i], X_WO)
        station.simulator.AdvanceTo(station.context.get_time() + DROP_WAVE_S)
        dropped += wave
        waiting = [i for i in waiting if i not in wave]
    station.set_arm_lock(False)


def penetrations(station: Station, min_depth_m: float = 1e-3) -> list[Penetration]:
    """Objects that overlap the table, each other or the robot by more than min_depth_m."""
    query = station.diagram.GetOutputPort("query_object").Eval(station.context)
    owner: dict = {}
    for k, obj in enumerate(station.active):
        for geometry_id in station.plant.GetCollisionGeometriesForBody(obj.body):
            owner[geometry_id] = k
    table = set(station.plant.GetCollisionGeometriesForBody(station.plant.GetBodyByName("table")))
    found = []
    for pair in query.ComputePointPairPenetration():
        a, b = owner.get(pair.id_A), owner.get(pair.id_B)
        if pair.depth < min_depth_m or (a is None and b is None):
            continue
        if a is None:
            a, b, other_id = b, a, pair.id_A
        else:
            other_id = pair.id_B
        if b is not None:
            other = f"object {b}"
        else:
            other = "table" if other_id in table else "robot"
        found.append(Penetration(a, other, float(pair.depth)))
    return found


def settle(station: Station, time_cap_s: float | None = None) -> SettleReport:
    """Simulates until no object in the scene moves more than the tolerances over one window,
    or the time cap (default the configuration's). Indices are scene indices."""
    sim = station.config.sim
    cap = sim.settle_time_cap_s if time_cap_s is None else time_cap_s
    ws = station.config.workspace
    start_wall = time.perf_counter()
    station.set_arm_lock(True)
    start = station.context.get_time()
    in_scene = [k for k, o in enumerate(station.active) if o.in_scene]
    previous = station.object_poses()
    moving: list[int] = in_scene
    while station.context.get_time() - start < cap - 1e-9:
        station.simulator.AdvanceTo(station.context.get_time() + sim.settle_window_s)
        current = station.object_poses()
        moving = [k for k, (a, b) in enumerate(zip(previous, current))
                  if k in in_scene and (
                      np.linalg.norm(a.translation() - b.translation()) > sim.settle_translation_tol_m
                      or a.rotation().InvertAndCompose(b.rotation()).ToAngleAxis().angle()
                      > sim.settle_rotation_tol_rad)]
        previous = current
        if not moving:
            break
    station.set_arm_lock(False)
    poses = station.object_poses()
    below = tuple(k for k, X in enumerate(poses)
                  if k in in_scene and X.translation()[2] < ws.table_top_z_m - 0.01)
    outside = tuple(k for k, X in enumerate(poses)
                    if k in in_scene and not ws.contains_xy(X.translation()[0], X.translation()[1]))
    return SettleReport(not moving, station.context.get_time() - start,
                        time.perf_counter() - start_wall, tuple(moving), below, outside)


@dataclass(frozen=True)
class CameraImages:
    rgb: np.ndarray  # (h, w, 4) uint8
    depth_m: np.ndarray  # (h, w) float32 z-depth
    label: np.ndarray  # (h, w) int16 render labels


def render(station: Station) -> CameraImages:
    """The camera's images of the scene as it is now in the simulation."""
    context = copy_scene_positions(station, station.render_context)
    rgb = station.diagram.GetOutputPort("camera.rgb_image").Eval(context).data
    depth = station.diagram.GetOutputPort("camera.depth_image").Eval(context).data[:, :, 0]
    label = station.diagram.GetOutputPort("camera.label_image").Eval(context).data[:, :, 0]
    return CameraImages(np.array(rgb), np.array(depth), np.array(label))


def render_label_of(station: Station, scene_index: int) -> int:
    """The render label the camera gives the scene's object `scene_index` (its body index)."""
    return int(station.active[scene_index].body.index())
