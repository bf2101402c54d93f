"""The station: one Drake diagram (UR5e + RG2 over the table of blocks, a top-down RGB-D camera),
built once per process and reused across episodes. By job:

- `build`: `build_station`, the diagram's wiring, and `StationCache`, one station per process;
- `model`: the models and diagram pieces it wires (arm, gripper, table, pool bodies, camera,
  gains, differential IK) and the arm's constants;
- `state`: `Station` (the fixed wiring, the scene's `BlockPool`, and the three root contexts:
  simulation, render and scratch, explained there);
- `arm`: holding and moving the arm;
- `pool`: loading a scene into the pool's blocks;
- `queries`: start penetrations, settling, rendering, arm overlap at a posture.

Everything a caller needs is importable from `ge_drake.station`.
"""

from ge_drake.perception.frame import CameraModel
from ge_drake.sim.station.arm import FREE_SPACE_JOINT_SPEED_RAD_S, hold_arm, move_arm_simulated, tool_pose
from ge_drake.sim.station.build import StationCache, build_station
from ge_drake.sim.station.model import (
    ARM_JOINTS,
    ARM_KD,
    ARM_KP,
    DIFF_IK_TIME_STEP_S,
    FINGER_KD,
    FINGER_KP,
    PARK_DEPTH_M,
    Q_HOME,
    X_WB,
    add_ur5e_with_tool,
    make_control_plant,
)
from ge_drake.sim.station.pool import (
    PoolTooSmall,
    capacity_for,
    load_scene,
    park,
    park_all,
    pool_capacity,
    set_color,
    shape_counts,
)
from ge_drake.sim.station.queries import (
    CameraImages,
    Penetration,
    SettleReport,
    arm_collisions_at,
    penetrations,
    render,
    render_label_of,
    settle,
)
from ge_drake.sim.station.state import (
    BlockPool,
    PooledObject,
    Station,
    copy_scene_positions,
    drop_perception_geometry,
    geometry_context,
)

__all__ = [
    "ARM_JOINTS",
    "ARM_KD",
    "ARM_KP",
    "BlockPool",
    "CameraImages",
    "CameraModel",
    "DIFF_IK_TIME_STEP_S",
    "FINGER_KD",
    "FINGER_KP",
    "FREE_SPACE_JOINT_SPEED_RAD_S",
    "PARK_DEPTH_M",
    "Penetration",
    "PoolTooSmall",
    "PooledObject",
    "Q_HOME",
    "SettleReport",
    "Station",
    "StationCache",
    "X_WB",
    "add_ur5e_with_tool",
    "arm_collisions_at",
    "build_station",
    "capacity_for",
    "copy_scene_positions",
    "drop_perception_geometry",
    "geometry_context",
    "hold_arm",
    "load_scene",
    "make_control_plant",
    "move_arm_simulated",
    "park",
    "park_all",
    "penetrations",
    "pool_capacity",
    "render",
    "render_label_of",
    "set_color",
    "settle",
    "shape_counts",
    "tool_pose",
]
