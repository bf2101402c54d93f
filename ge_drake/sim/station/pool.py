"""Scenes in the station: the block pool's parking, colors and placing, loading a scene (placed
or dropped in waves) with the clock restarted at zero."""

from __future__ import annotations

import logging

import numpy as np
from pydrake.geometry import IllustrationProperties, PerceptionProperties, Rgba, Role, RoleAssign
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from ge_drake.core.gripper import RG2
from ge_drake.core.scene import SceneSpec, bounding_radius_m
from ge_drake.sim.rolling_resistance import RollingBody
from ge_drake.sim.station.arm import hold_arm
from ge_drake.sim.station.model import Q_HOME
from ge_drake.sim.station.state import PooledObject, Station


# -------------------------------------------------------------------- scenes in the station
class PoolTooSmall(Exception):
    """The scene needs more blocks of a shape than the station's pool holds."""

    def __init__(self, needed: dict[str, int]):
        super().__init__(f"scene needs {needed}")
        self.needed = needed


def pool_capacity(station: Station) -> dict[str, int]:
    return {name: len(entries) for name, entries in station.blocks.by_shape.items()}


def shape_counts(spec: SceneSpec) -> dict[str, int]:
    counts: dict[str, int] = {}
    for obj in spec.objects:
        counts[obj.shape] = counts.get(obj.shape, 0) + 1
    return counts


def capacity_for(specs) -> dict[str, int]:
    """Blocks per shape that hold every scene of `specs` (an iterable of SceneSpec)."""
    capacity: dict[str, int] = {}
    for spec in specs:
        for shape, n in shape_counts(spec).items():
            capacity[shape] = max(capacity.get(shape, 0), n)
    return capacity


def park(station: Station, obj: PooledObject) -> None:
    """Takes a block out of the scene: under the table, at rest, locked."""
    context = station.plant_context
    obj.body.Unlock(context)
    station.plant.SetFreeBodyPose(context, obj.body, obj.X_WO_parked)
    station.plant.SetFreeBodySpatialVelocity(context, obj.body, SpatialVelocity.Zero())
    obj.body.Lock(context)
    obj.in_scene = False


def park_all(station: Station) -> None:
    for entries in station.blocks.by_shape.values():
        for obj in entries:
            park(station, obj)
    station.blocks.active = []


def set_color(station: Station, obj: PooledObject, rgb: tuple[int, int, int]) -> None:
    """Recolors a pooled block in the render context's engine (perception role), and with a
    Meshcat in the diagram its illustration in the simulation's context as well, so that
    recordings show the scene's colors (the visualizer resends geometry whose version changed)."""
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
    if station.visualizer is not None:
        _set_illustration_color(station, obj, diffuse)
    obj.rgb = tuple(rgb)


class _ResentIllustrationFilter(logging.Filter):
    """Drops Drake's warning that illustration changes after the visualizer initialised have no
    effect: the recording (recording.EpisodeStory) deletes the visualizer's geometry after the
    recolor, so it is sent again in the scene's colors. Every other Drake message passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "Updating illustration role properties must be done before" not in record.getMessage()


logging.getLogger("drake").addFilter(_ResentIllustrationFilter())


def _set_illustration_color(station: Station, obj: PooledObject, diffuse: Rgba) -> None:
    sg_context = station.scene_graph.GetMyMutableContextFromRoot(station.context)
    inspector = station.scene_graph.model_inspector()
    source = station.plant.get_source_id()
    frame_id = station.plant.GetBodyFrameIdOrThrow(obj.body.index())
    for geometry_id in inspector.GetGeometries(frame_id, Role.kIllustration):
        props = IllustrationProperties(inspector.GetIllustrationProperties(geometry_id))
        props.UpdateProperty("phong", "diffuse", diffuse)
        station.scene_graph.AssignRole(sg_context, source, geometry_id, props, RoleAssign.kReplace)


def load_scene(station: Station, spec: SceneSpec) -> None:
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
    for obj in station.blocks.active:
        park(station, obj)
    station.blocks.active = []
    taken: dict[str, int] = {}
    for obj_spec in spec.objects:
        k = taken.get(obj_spec.shape, 0)
        taken[obj_spec.shape] = k + 1
        pooled = station.blocks.by_shape[obj_spec.shape][k]
        set_color(station, pooled, obj_spec.rgb)
        pooled.in_scene = True
        station.blocks.active.append(pooled)
    hold_arm(station, Q_HOME, opening_m=RG2.max_opening_m)
    _set_rolling_resistance(station)
    if spec.drop:
        _drop_in_waves(station, spec)
    else:
        for pooled, obj_spec in zip(station.blocks.active, spec.objects):
            _place(station, pooled, obj_spec.X_WO)


def _set_rolling_resistance(station: Station) -> None:
    entries = []
    nq = station.plant.num_positions()
    for pooled in station.blocks.active:
        body = pooled.body
        inertia = body.default_rotational_inertia().CalcPrincipalMomentsOfInertia()
        # A quaternion floating joint: q = [qw qx qy qz x y z], v = [w_WB, v_WB] (in W).
        entries.append(
            RollingBody(
                int(body.index()),
                body.floating_positions_start() + 6,
                nq + body.floating_velocities_start_in_v(),
                station.rolling.coefficient(float(max(inertia))),
            )
        )
    station.rolling.set_bodies(station.rolling.GetMyMutableContextFromRoot(station.context), entries)


def _place(station: Station, pooled: PooledObject, X_WO: RigidTransform) -> None:
    context = station.plant_context
    pooled.body.Unlock(context)
    station.plant.SetFreeBodyPose(context, pooled.body, X_WO)
    station.plant.SetFreeBodySpatialVelocity(context, pooled.body, SpatialVelocity.Zero())


DROP_WAVE_S = 0.3


def _drop_in_waves(station: Station, spec: SceneSpec) -> None:
    """Drops the blocks a wave at a time: a wave holds blocks whose bounding discs do not
    overlap, each released `drop_height_m` above whatever already lies under it."""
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
        poses = {
            j: station.plant.EvalBodyPoseInWorld(station.plant_context, station.blocks.active[j].body) for j in dropped
        }
        for i in wave:
            z = spec.objects[i].p_WO[2]
            for j, X_WOj in poses.items():
                if np.linalg.norm(xy[i] - X_WOj.translation()[:2]) < radii[i] + radii[j]:
                    z = max(z, X_WOj.translation()[2] + radii[j] + radii[i] + 0.01)
            X_WO = RigidTransform(spec.objects[i].X_WO.rotation(), [xy[i][0], xy[i][1], z])
            _place(station, station.blocks.active[i], X_WO)
        station.simulator.AdvanceTo(station.context.get_time() + DROP_WAVE_S)
        dropped += wave
        waiting = [i for i in waiting if i not in wave]
    station.set_arm_lock(False)
