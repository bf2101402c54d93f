"""`build_station`: the one diagram, built once per process and reused across episodes.

MultibodyPlant + SceneGraph with the UR5e (base frame B at the world origin), the RG2 welded at
its flange, the table, a pool of blocks (unused ones parked and locked under the table), a
top-down RgbdSensor rendered with VTK (headless through EGL), and the arm's command path:
PoseTrajectorySource -> DifferentialInverseKinematicsIntegrator -> StateInterpolator -> the
plant's joint PD; and the RG2Controller -> the finger PD.

Named ports of the diagram: `ur5e.state`, `camera.rgb_image`, `camera.depth_image`,
`camera.label_image`, `query_object`, `contact_results`."""

from __future__ import annotations

from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, StateInterpolatorWithDiscreteDerivative

from ge_drake.core.blocks import BLOCK_SHAPES
from ge_drake.core.config import DEFAULT_CONFIG, Config
from ge_drake.core.gripper import RG2
from ge_drake.core.scene import SceneSpec
from ge_drake.sim.controllers import ArmCommandSelector, PoseTrajectorySource, RG2Controller
from ge_drake.sim.model_files import RG2_SDF
from ge_drake.sim.rolling_resistance import RollingResistance
from ge_drake.sim.station.arm import hold_arm
from ge_drake.sim.station.model import (
    ARM_JOINTS,
    ARM_KD,
    ARM_KP,
    DIFF_IK_TIME_STEP_S,
    FINGER_KD,
    FINGER_KP,
    Q_HOME,
    add_camera,
    add_diff_ik,
    add_pool_bodies,
    add_table,
    add_ur5e_with_tool,
    filter_robot_self_collisions,
    make_control_plant,
    perception_ids,
    set_gains,
)
from ge_drake.sim.station.pool import park_all, pool_capacity, shape_counts
from ge_drake.sim.station.state import BlockPool, PooledObject, Station, drop_perception_geometry


def build_station(
    config: Config = DEFAULT_CONFIG, *, meshcat: Meshcat | None = None, capacity: dict[str, int] | None = None
) -> Station:
    """Builds the one diagram. Costly (and VTK leaks a little per build): build once per process.
    `capacity`: pooled blocks per shape (default `config.sim.pool_per_shape` of each shape random
    scenes use, one of the others: a parked block still costs about 0.01 ms per step)."""
    builder = DiagramBuilder()
    plant, scene_graph, arm, gripper, raw_pool = _add_plant(builder, config, _pool_sizes(config, capacity))
    control_plant, control_tool = make_control_plant()
    systems = _add_arm_and_gripper_control(builder, plant, arm, gripper, control_plant, control_tool)
    rolling = builder.AddSystem(RollingResistance(plant.num_multibody_states()))
    rolling.set_name("rolling_resistance")
    builder.Connect(plant.get_state_output_port(), rolling.GetInputPort("state"))
    builder.Connect(rolling.get_output_port(), plant.get_applied_spatial_force_input_port())
    camera, camera_model = add_camera(builder, scene_graph, config)
    arm_logger = _export_ports(builder, config, plant, scene_graph, camera, arm)
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat) if meshcat is not None else None
    diagram = builder.Build()
    diagram.set_name("ge_drake_station")
    blocks = BlockPool(
        {
            name: [
                PooledObject(name, body, X_WO_parked, perception_ids(plant, scene_graph, body))
                for body, X_WO_parked in entries
            ]
            for name, entries in raw_pool.items()
        }
    )
    station = Station(
        config=config,
        diagram=diagram,
        plant=plant,
        scene_graph=scene_graph,
        camera=camera,
        camera_model=camera_model,
        arm=arm,
        gripper=gripper,
        control_plant=control_plant,
        control_tool=control_tool,
        blocks=blocks,
        simulator=Simulator(diagram),
        rolling=rolling,
        arm_logger=arm_logger,
        meshcat=meshcat,
        visualizer=visualizer,
        **systems,
    )
    park_all(station)
    hold_arm(station, Q_HOME)
    station.render_context = diagram.CreateDefaultContext()
    drop_perception_geometry(station, station.context)
    station.simulator.Initialize()
    return station


def _pool_sizes(config: Config, capacity: dict[str, int] | None) -> dict[str, int]:
    """Pooled bodies per shape: blocks first, then meshes; at least `pool_per_shape` of each
    shape random scenes use and one of the other blocks."""
    names = [*BLOCK_SHAPES, *(n for n in (capacity or {}) if n not in BLOCK_SHAPES)]
    return {
        name: max(
            (config.sim.pool_per_shape if name in config.scene.random_shapes else 1) if name in BLOCK_SHAPES else 0,
            (capacity or {}).get(name, 0),
        )
        for name in names
    }


def _add_plant(builder: DiagramBuilder, config: Config, capacity: dict[str, int]):
    """The plant: the UR5e with the RG2 welded to its flange, the table, the pool's bodies."""
    plant_config = MultibodyPlantConfig(
        time_step=config.sim.time_step_s,
        contact_model=config.sim.contact_model,
        discrete_contact_approximation=config.sim.discrete_contact_approximation,
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    arm, _ = add_ur5e_with_tool(plant)
    gripper = Parser(plant).AddModels(str(RG2_SDF))[0]
    plant.WeldFrames(plant.GetFrameByName("flange", arm), plant.GetFrameByName("body", gripper), RigidTransform())
    add_table(plant, config)
    raw_pool = add_pool_bodies(plant, capacity)
    # The real UR5e and RG2 controllers compensate their own weight.
    plant.set_gravity_enabled(arm, False)
    plant.set_gravity_enabled(gripper, False)
    set_gains(plant, arm, ARM_KP, ARM_KD)
    set_gains(plant, gripper, FINGER_KP, FINGER_KD)
    plant.Finalize()
    filter_robot_self_collisions(plant, scene_graph, arm, gripper)
    return plant, scene_graph, arm, gripper, raw_pool


def _add_arm_and_gripper_control(builder: DiagramBuilder, plant, arm, gripper, control_plant, control_tool) -> dict:
    """Key poses -> differential IK -> the arm's desired state; the RG2's schedule -> its
    fingers' desired state. The Station's fields of these systems, by name."""
    pose_source = builder.AddSystem(PoseTrajectorySource())
    pose_source.set_name("pose_source")
    diff_ik = add_diff_ik(builder, control_plant, control_tool)
    interpolator = builder.AddSystem(
        StateInterpolatorWithDiscreteDerivative(len(ARM_JOINTS), DIFF_IK_TIME_STEP_S, suppress_initial_transient=True)
    )
    selector = builder.AddSystem(ArmCommandSelector(len(ARM_JOINTS)))
    selector.set_name("arm_command_selector")
    builder.Connect(pose_source.get_output_port(), diff_ik.GetInputPort("X_AE_desired"))
    builder.Connect(diff_ik.get_output_port(), selector.get_input_port())
    builder.Connect(selector.get_output_port(), interpolator.get_input_port())
    builder.Connect(interpolator.get_output_port(), plant.get_desired_state_input_port(arm))
    gripper_controller = builder.AddSystem(RG2Controller(RG2))
    gripper_controller.set_name("rg2_controller")
    builder.Connect(gripper_controller.get_output_port(), plant.get_desired_state_input_port(gripper))
    return {
        "pose_source": pose_source,
        "diff_ik": diff_ik,
        "interpolator": interpolator,
        "selector": selector,
        "gripper_controller": gripper_controller,
    }


def _export_ports(builder: DiagramBuilder, config: Config, plant, scene_graph, camera, arm):
    """The diagram's outputs (arm state, camera images, queries, contact results) and the logger
    of the executed joint trajectory, which it returns."""
    builder.ExportOutput(plant.get_state_output_port(arm), "ur5e.state")
    # The executed joint trajectory, one sample per plant step (export resamples it to 500 Hz).
    arm_logger = LogVectorOutput(plant.get_state_output_port(arm), builder, config.sim.time_step_s)
    arm_logger.set_name("ur5e_logger")
    builder.ExportOutput(camera.color_image_output_port(), "camera.rgb_image")
    builder.ExportOutput(camera.depth_image_32F_output_port(), "camera.depth_image")
    builder.ExportOutput(camera.label_image_output_port(), "camera.label_image")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    return arm_logger


class StationCache:
    """One station per process, reused; rebuilt (rarely) when a scene outgrows its block pool."""

    def __init__(self, config: Config, *, meshcat=None) -> None:
        self.config = config
        self.meshcat = meshcat
        self.station: Station | None = None
        self.rebuilds = 0

    def for_scene(self, spec: SceneSpec) -> Station:
        needed = shape_counts(spec)
        if self.station is not None:
            capacity = pool_capacity(self.station)
            if all(n <= capacity.get(s, 0) for s, n in needed.items()):
                return self.station
            needed = {s: max(n, capacity.get(s, 0)) for s, n in {**capacity, **needed}.items()}
            self.rebuilds += 1
        self.station = build_station(self.config, meshcat=self.meshcat, capacity=needed)
        return self.station

    def with_pool(self, capacity: dict[str, int]) -> Station:
        """The station whose pool is exactly `capacity` (after `_pool_sizes`' minimums): the one
        held when it is, else a new one. A trial then plays out the same whatever ran before it
        in this process, and a pool never grows past one trial's meshes."""
        if self.station is None or pool_capacity(self.station) != _pool_sizes(self.config, capacity):
            self.station = build_station(self.config, meshcat=self.meshcat, capacity=capacity)
            self.rebuilds += 1
        return self.station
