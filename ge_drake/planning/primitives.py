"""Push and grasp primitives as the key poses of the grasp point T, and the one mapping between a
heightmap candidate (pixel, angle) and a world pose.

Frames: T is the RG2's grasp point (gripper.RG2.p_GT below the flange); top-down, z_T points
down (-z_W) and x_T, the jaw axis, lies in the table plane at `angle_rad` from +x_W.
Pixels are (row, col) with row along y_W and col along x_W (config.Workspace).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from ge_drake.core.config import Workspace
from ge_drake.core.decisions import Decision
from ge_drake.core.gripper import RG2, RG2Geometry


@dataclass(frozen=True)
class PrimitiveConfig:
    approach_height_m: float = 0.15  # pregrasp above the grasp, and the lift
    grasp_depth_below_surface_m: float = 0.04
    grasp_min_height_m: float = 0.02  # T never below this above the table
    # An adaptive grasp (GEConfig.adaptive_height) may stand T this much higher than the rule
    # puts it, in these steps, where that frees the descent: the rule's depth puts the tips of a
    # grasp on a 10 cm block level with the tops of 5 cm blocks, which a camera that reads
    # heights in whole millimetres cannot tell clear (BENCHMARKS.md, "An adaptive grasp height").
    grasp_raise_step_m: float = 0.002
    max_grasp_raise_m: float = 0.004
    push_length_m: float = 0.10
    push_fingertip_above_surface_m: float = 0.01  # fingertips this far above the start cell
    descend_speed_m_s: float = 0.5
    push_speed_m_s: float = 0.2
    lift_speed_m_s: float = 0.5
    settle_after_close_s: float = 0.05  # after the grip is detected (or the fingers closed)
    # The descent counts as free space while the fingertips stay this far above the highest
    # heightmap cell within the gripper's reach (the fast setting moves that stretch kinematically).
    free_space_clearance_m: float = 0.03
    # The edge rule's push (method_notes.md, Policy): from this far outside the workspace, with
    # the fingertips this far below the target's top (and never lower than the last).
    edge_push_outside_m: float = 0.10
    edge_push_below_top_m: float = 0.02
    edge_push_min_fingertip_m: float = 0.005

    @property
    def grasp_raises_m(self) -> tuple[float, ...]:
        """The adaptive grasp's raises above the rule's height, lowest (none) first."""
        n = int(np.floor(self.max_grasp_raise_m / self.grasp_raise_step_m + 1e-9))
        return tuple(round(k * self.grasp_raise_step_m, 6) for k in range(n + 1))


@dataclass(frozen=True)
class KeyPose:
    name: str  # pregrasp, grasp, lift, push_start, push_end, ...
    X_WT: RigidTransform
    t: float  # seconds from the action's start


@dataclass(frozen=True)
class GripperEvent:
    t: float
    command: GripperCommand
    opening_m: float = 0.0  # the pad opening commanded (0 for a close)


Primitive = Literal["grasp", "push", "edge_push"]
GripperCommand = Literal["open", "close"]
# Each primitive's key poses in order, by role: the approach above the start, the end of the
# descent, and the final lift's start and end.
KEY_POSE_NAMES: dict[str, dict[str, str]] = {
    "grasp": {"approach": "pregrasp", "descended": "grasp", "lift_start": "grasp_closed", "lift_end": "lift"},
    "push": {"approach": "push_pre", "descended": "push_start", "lift_start": "push_end", "lift_end": "push_lift"},
    "edge_push": {"approach": "push_pre", "descended": "push_start", "lift_start": "push_end", "lift_end": "push_lift"},
}


@dataclass(frozen=True)
class PrimitivePlan:
    primitive: Primitive
    pixel: tuple[int, int]
    angle_rad: float
    key_poses: tuple[KeyPose, ...]
    gripper_events: tuple[GripperEvent, ...]
    initial_opening_m: float
    duration_s: float
    free_descent_s: float = 0.0  # the descent is free space until then (seconds from the start)

    def key_pose(self, name: str) -> KeyPose:
        for pose in self.key_poses:
            if pose.name == name:
                return pose
        raise KeyError(f"{self.primitive} plan has no key pose {name!r}; it has {[k.name for k in self.key_poses]}")

    def key_pose_in_role(self, role: str) -> KeyPose:
        """The key pose playing `role` (approach, descended, lift_start, lift_end) in this primitive."""
        return self.key_pose(KEY_POSE_NAMES[self.primitive][role])


def R_WT_top_down_matrix(angle_rad: float) -> np.ndarray:
    """R_WT (3 x 3) of the tool pointing down (z_T = -z_W), the jaw axis x_T at angle_rad from
    +x_W in the table plane; as numpy for the exact checker's per-candidate loop."""
    c, s = float(np.cos(angle_rad)), float(np.sin(angle_rad))
    # y_T = z_T x x_T written out term by term as np.cross computes it, signed zeros and all
    # (np.cross here was a tenth of a camera-only decision).
    y = (0.0 * 0.0 - (-1.0) * s, (-1.0) * c - 0.0 * 0.0, 0.0 * s - 0.0 * c)
    return np.array([[c, y[0], 0.0], [s, y[1], 0.0], [0.0, y[2], -1.0]])


def R_WT_top_down(angle_rad: float) -> RotationMatrix:
    """Tool pointing down, jaw axis at angle_rad in the table plane."""
    return RotationMatrix(R_WT_top_down_matrix(angle_rad))


def pixel_to_world_xy(pixel: tuple[int, int], workspace: Workspace) -> np.ndarray:
    return workspace.xy_of_pixel(*pixel)


def surface_height_m(depth_heightmap_m: np.ndarray, pixel: tuple[int, int]) -> float:
    row, col = pixel
    return float(depth_heightmap_m[row, col])


def grasp_tool_height_m(surface_m: float, cfg: PrimitiveConfig, workspace: Workspace) -> float:
    """T's height for a grasp: 4 cm below the surface at the center, at least 2 cm above the table."""
    return workspace.table_top_z_m + max(surface_m - cfg.grasp_depth_below_surface_m, cfg.grasp_min_height_m)


def plan_grasp(
    pixel: tuple[int, int],
    angle_rad: float,
    depth_heightmap_m: np.ndarray,
    workspace: Workspace,
    cfg: PrimitiveConfig = PrimitiveConfig(),
    rg2: RG2Geometry = RG2,
    opening_m: float | None = None,
    raise_m: float = 0.0,
) -> PrimitivePlan:
    """Approach 15 cm above, open (to `opening_m`, the full stroke by default), descend (to
    `raise_m` above the rule's grasp height), close, lift back 15 cm. The times of
    `grasp_closed` and `lift` assume the fingers close all the way; execution moves them earlier
    when the RG2 detects a grip, as the real gripper's grip command returns (`retime_after_grip`)."""
    opening = rg2.opening_or_max(opening_m)
    if not 0.0 <= raise_m <= cfg.max_grasp_raise_m + 1e-9:
        raise ValueError(f"grasp raise {raise_m!r} m: expected a value in [0, {cfg.max_grasp_raise_m}]")
    xy = pixel_to_world_xy(pixel, workspace)
    z = grasp_tool_height_m(surface_height_m(depth_heightmap_m, pixel), cfg, workspace) + raise_m
    R = R_WT_top_down(angle_rad)
    up = cfg.approach_height_m
    t_down = up / cfg.descend_speed_m_s
    t_close = t_down
    t_closed = t_close + opening / rg2.finger_speed_m_s + cfg.settle_after_close_s
    t_lift = t_closed + up / cfg.lift_speed_m_s
    poses = (
        KeyPose("pregrasp", RigidTransform(R, [xy[0], xy[1], z + up]), 0.0),
        KeyPose("grasp", RigidTransform(R, [xy[0], xy[1], z]), t_down),
        KeyPose("grasp_closed", RigidTransform(R, [xy[0], xy[1], z]), t_closed),
        KeyPose("lift", RigidTransform(R, [xy[0], xy[1], z + up]), t_lift),
    )
    free = free_descent_s(xy, z + up, t_down, opening, depth_heightmap_m, workspace, cfg, rg2)
    return PrimitivePlan(
        "grasp",
        tuple(pixel),
        float(angle_rad),
        poses,
        (GripperEvent(0.0, "open", opening), GripperEvent(t_close, "close")),
        opening,
        t_lift,
        free,
    )


def retime_after_grip(plan: PrimitivePlan, t_grip: float, cfg: PrimitiveConfig = PrimitiveConfig()) -> PrimitivePlan:
    """The grasp plan with the lift starting `settle_after_close_s` after the grip (or the full
    closure) at t_grip, seconds from the action's start."""
    pregrasp, grasp, closed, lift = (plan.key_pose(name) for name in KEY_POSE_NAMES["grasp"].values())
    t_closed = min(closed.t, t_grip + cfg.settle_after_close_s)
    t_lift = t_closed + (lift.t - closed.t)
    poses = (pregrasp, grasp, KeyPose(closed.name, closed.X_WT, t_closed), KeyPose(lift.name, lift.X_WT, t_lift))
    return PrimitivePlan(
        plan.primitive,
        plan.pixel,
        plan.angle_rad,
        poses,
        plan.gripper_events,
        plan.initial_opening_m,
        t_lift,
        plan.free_descent_s,
    )


def push_end_xy(start_xy: np.ndarray, angle_rad: float, length_m: float, workspace: Workspace) -> np.ndarray:
    end = start_xy + length_m * np.array([np.cos(angle_rad), np.sin(angle_rad)])
    return np.clip(end, [workspace.x_min_m, workspace.y_min_m], [workspace.x_max_m, workspace.y_max_m])


def push_tool_height_m(surface_m: float, cfg: PrimitiveConfig, rg2: RG2Geometry, workspace: Workspace) -> float:
    return workspace.table_top_z_m + surface_m + cfg.push_fingertip_above_surface_m + rg2.tool_above_fingertip_m


def plan_push(
    pixel: tuple[int, int],
    angle_rad: float,
    depth_heightmap_m: np.ndarray,
    workspace: Workspace,
    cfg: PrimitiveConfig = PrimitiveConfig(),
    rg2: RG2Geometry = RG2,
) -> PrimitivePlan:
    """Closed gripper: descend at the start, straight 0.1 m at constant height (end clamped to
    the workspace), lift. The jaw axis lies across the push, so both fingers push side by side."""
    start = pixel_to_world_xy(pixel, workspace)
    end = push_end_xy(start, angle_rad, cfg.push_length_m, workspace)
    z = push_tool_height_m(surface_height_m(depth_heightmap_m, pixel), cfg, rg2, workspace)
    return _straight_push("push", pixel, angle_rad, start, end, z, depth_heightmap_m, workspace, cfg, rg2)


def edge_push_geometry(
    pixel: tuple[int, int],
    angle_rad: float,
    depth_heightmap_m: np.ndarray,
    workspace: Workspace,
    cfg: PrimitiveConfig = PrimitiveConfig(),
    rg2: RG2Geometry = RG2,
) -> tuple[np.ndarray, np.ndarray, float]:
    """The edge rule's push for a target centered at `pixel`, pushed along `angle_rad` (inward,
    across the nearest edge): (start xy, end xy, T's height). It starts `edge_push_outside_m`
    outside the workspace on the line through the target's center, ends `push_length_m` past the
    center, with the fingertips `edge_push_below_top_m` below the target's top (method_notes.md)."""
    center = pixel_to_world_xy(pixel, workspace)
    u = np.array([np.cos(angle_rad), np.sin(angle_rad)])
    # How far back along -u the line through the center leaves the workspace.
    lo = np.array([workspace.x_min_m, workspace.y_min_m])
    hi = np.array([workspace.x_max_m, workspace.y_max_m])
    with np.errstate(divide="ignore"):
        exits = np.where(u > 1e-9, (center - lo) / u, np.where(u < -1e-9, (center - hi) / u, np.inf))
    back = float(np.min(exits)) + cfg.edge_push_outside_m
    top = surface_height_m(depth_heightmap_m, pixel)
    fingertip = max(top - cfg.edge_push_below_top_m, cfg.edge_push_min_fingertip_m)
    z = workspace.table_top_z_m + fingertip + rg2.tool_above_fingertip_m
    return center - back * u, center + cfg.push_length_m * u, z


def plan_edge_push(
    pixel: tuple[int, int],
    angle_rad: float,
    depth_heightmap_m: np.ndarray,
    workspace: Workspace,
    cfg: PrimitiveConfig = PrimitiveConfig(),
    rg2: RG2Geometry = RG2,
) -> PrimitivePlan:
    """The edge rule's push (see `edge_push_geometry`), as a push's key poses."""
    start, end, z = edge_push_geometry(pixel, angle_rad, depth_heightmap_m, workspace, cfg, rg2)
    return _straight_push("edge_push", pixel, angle_rad, start, end, z, depth_heightmap_m, workspace, cfg, rg2)


def _straight_push(
    primitive: str,
    pixel,
    angle_rad: float,
    start: np.ndarray,
    end: np.ndarray,
    z: float,
    depth_heightmap_m: np.ndarray,
    workspace: Workspace,
    cfg: PrimitiveConfig,
    rg2: RG2Geometry,
) -> PrimitivePlan:
    R = R_WT_top_down(angle_rad + np.pi / 2)
    up = cfg.approach_height_m
    t_down = up / cfg.descend_speed_m_s
    t_end = t_down + float(np.linalg.norm(end - start)) / cfg.push_speed_m_s
    t_lift = t_end + up / cfg.lift_speed_m_s
    poses = (
        KeyPose("push_pre", RigidTransform(R, [start[0], start[1], z + up]), 0.0),
        KeyPose("push_start", RigidTransform(R, [start[0], start[1], z]), t_down),
        KeyPose("push_end", RigidTransform(R, [end[0], end[1], z]), t_end),
        KeyPose("push_lift", RigidTransform(R, [end[0], end[1], z + up]), t_lift),
    )
    free = free_descent_s(start, z + up, t_down, 0.0, depth_heightmap_m, workspace, cfg, rg2)
    return PrimitivePlan(
        primitive, tuple(pixel), float(angle_rad), poses, (GripperEvent(0.0, "close"),), 0.0, t_lift, free
    )


def free_descent_s(
    xy: np.ndarray,
    z_top_m: float,
    t_down: float,
    opening_m: float,
    depth_heightmap_m: np.ndarray,
    workspace: Workspace,
    cfg: PrimitiveConfig,
    rg2: RG2Geometry = RG2,
) -> float:
    """How long the vertical descent from T at z_top_m over xy (`approach_height_m` in t_down)
    keeps the fingertips `free_space_clearance_m` above every heightmap cell within the
    gripper's reach: a disc around its widest horizontal extent at this opening, plus a cell."""
    along = max(opening_m / 2 + rg2.finger_thickness_m, rg2.body_size_m[0] / 2, rg2.coupling_radius_m)
    across = max(rg2.finger_width_m / 2, rg2.body_size_m[1] / 2, rg2.coupling_radius_m)
    radius = float(np.hypot(along, across)) + workspace.resolution_m
    rows, cols = np.indices(depth_heightmap_m.shape)
    x, y = workspace.xy_of_pixel(rows, cols)
    near = np.hypot(x - xy[0], y - xy[1]) <= radius
    top = workspace.table_top_z_m + (float(depth_heightmap_m[near].max()) if near.any() else 0.0)
    clear_drop = (z_top_m - rg2.tool_above_fingertip_m) - (top + cfg.free_space_clearance_m)
    return float(np.clip(clear_drop / cfg.approach_height_m, 0.0, 1.0) * t_down)


PLANNERS = {"grasp": plan_grasp, "push": plan_push, "edge_push": plan_edge_push}


def planner_for(primitive: str):
    """The planning function of a primitive kind; an unknown kind is an error, not a default."""
    if primitive not in PLANNERS:
        raise ValueError(f"unknown primitive {primitive!r}; expected one of {sorted(PLANNERS)}")
    return PLANNERS[primitive]


def plan_decision(
    decision: Decision, depth_heightmap_m: np.ndarray, workspace: Workspace, cfg: PrimitiveConfig = PrimitiveConfig()
) -> PrimitivePlan:
    """The key poses and gripper events of what a policy decided: a grasp at its opening and
    height, a push or edge push as its primitive plans it."""
    grasp = {"opening_m": decision.opening_m, "raise_m": decision.raise_m} if decision.primitive == "grasp" else {}
    return planner_for(decision.primitive)(
        decision.pixel, decision.angle_rad, depth_heightmap_m, workspace, cfg, **grasp
    )
