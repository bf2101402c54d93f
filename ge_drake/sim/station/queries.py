"""Questions asked of the station's scene: what overlaps at the start, has it settled, what
the camera sees, and whether the arm overlaps anything at a posture."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ge_drake.core.timing import Stopwatch
from ge_drake.sim.station.state import Station, copy_scene_positions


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


def penetrations(station: Station, min_depth_m: float = 1e-3) -> list[Penetration]:
    """Objects that overlap the table, each other or the robot by more than min_depth_m."""
    query = station.diagram.GetOutputPort("query_object").Eval(station.context)
    owner: dict = {}
    for k, obj in enumerate(station.blocks.active):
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
    clock = Stopwatch()
    station.set_arm_lock(True)
    start = station.context.get_time()
    in_scene = [k for k, o in enumerate(station.blocks.active) if o.in_scene]
    previous = station.object_poses()
    moving: list[int] = in_scene
    while station.context.get_time() - start < cap - 1e-9:
        station.simulator.AdvanceTo(station.context.get_time() + sim.settle_window_s)
        current = station.object_poses()
        moving = [
            k
            for k, (a, b) in enumerate(zip(previous, current))
            if k in in_scene
            and (
                np.linalg.norm(a.translation() - b.translation()) > sim.settle_translation_tol_m
                or a.rotation().InvertAndCompose(b.rotation()).ToAngleAxis().angle() > sim.settle_rotation_tol_rad
            )
        ]
        previous = current
        if not moving:
            break
    station.set_arm_lock(False)
    poses = station.object_poses()
    below = tuple(k for k, X in enumerate(poses) if k in in_scene and X.translation()[2] < ws.table_top_z_m - 0.01)
    outside = tuple(
        k for k, X in enumerate(poses) if k in in_scene and not ws.contains_xy(X.translation()[0], X.translation()[1])
    )
    return SettleReport(not moving, station.context.get_time() - start, clock.elapsed_s, tuple(moving), below, outside)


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
    return int(station.blocks.active[scene_index].body.index())


def arm_collisions_at(station, snapshot, q: np.ndarray) -> list[str]:
    """Names of table or block geometries that the arm's links or the gripper housing overlap
    with the arm at q, the scene as in `snapshot` (a root context holding a copy of the scene,
    see `geometry_context`)."""
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(snapshot)
    plant.SetPositions(plant_context, station.arm, q)
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    robot = set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName("body", station.gripper)))
    for index in plant.GetBodyIndices(station.arm):
        robot |= set(plant.GetCollisionGeometriesForBody(plant.get_body(index)))
    hits = []
    for pair in query.ComputePointPairPenetration():
        a, b = pair.id_A, pair.id_B
        if (a in robot) != (b in robot):
            other = b if a in robot else a
            hits.append(f"{inspector.GetName(inspector.GetFrameId(other))}:{inspector.GetName(other)}")
    return hits
