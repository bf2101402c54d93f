"""Scenes the studies restart: from stored poses, settled and observed, and the execution
benchmark's actions on them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RollPitchYaw

from ge_drake.core.scene import ObjectSpec, SceneSpec
from ge_drake.perception.masks import mask_center
from ge_drake.perception.observation import Observation
from ge_drake.planning.baselines import push_towards_target, random_object_grasp
from ge_drake.planning.generators import SCTConfig, roi_pixels
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import observe
from ge_drake.sim.station import Station, StationCache


def spec_at_poses(spec: SceneSpec, poses) -> SceneSpec:
    """The same scene with every object placed at the given (settled) poses, not dropped."""
    return spec_with_pose_rows(spec, [[*X.translation(), *RollPitchYaw(X.rotation()).vector()] for X in poses])


def pose_rows(spec: SceneSpec) -> list[list[float]]:
    """Each object's pose as [x, y, z, roll, pitch, yaw]: a start state a result file can hold."""
    return [[*o.p_WO, *o.rpy_WO] for o in spec.objects]


def spec_with_pose_rows(spec: SceneSpec, rows) -> SceneSpec:
    """The same scene with its objects at the poses of `pose_rows`, not dropped."""
    if len(rows) != len(spec.objects):
        raise ValueError(f"{len(rows)} stored poses for a scene of {len(spec.objects)} objects")
    objects = tuple(
        ObjectSpec(
            o.shape, o.label, o.rgb, tuple(float(v) for v in row[:3]), tuple(float(v) for v in row[3:]), o.source
        )
        for o, row in zip(spec.objects, rows)
    )
    return SceneSpec(
        spec.kind, spec.name, objects, spec.target_index, seed=spec.seed, description=spec.description, drop=False
    )


@dataclass(frozen=True)
class SettledScene:
    """A scene settled in the station and observed, with its target's region of interest."""

    station: Station
    obs: Observation
    center: tuple[int, int]  # the target mask's center (row, col)
    roi: np.ndarray  # (N, 2) the region of interest's pixels, as roi_pixels gives them


def settled_scene(cache: StationCache, spec: SceneSpec, sct: SCTConfig = SCTConfig()) -> SettledScene | None:
    """Loads and settles `spec`, observes it; None when its target ended out of the camera's view."""
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    return observed_scene(station, spec, sct)


def observed_scene(station: Station, spec: SceneSpec, sct: SCTConfig = SCTConfig()) -> SettledScene | None:
    """The station's scene as it stands, observed; None when the camera does not see its target."""
    obs = observe(station, spec)
    center = mask_center(obs.target_mask)
    if center is None:
        return None
    return SettledScene(station, obs, center, roi_pixels(center, sct.roi_size_px, station.config.workspace.cells))


EXECUTION_BENCHMARK_ACTIONS = ("grasp", "push", "grasp", "push")


def execution_benchmark_actions(station, spec: SceneSpec, rng: np.random.Generator) -> list:
    """The execution benchmark's actions on a prepared scene, with the default fast settings:
    grasps of a random visible block and pushes towards the target, alternating; the
    ActionOutcome of each (an action with no candidate is left out)."""
    outcomes = []
    for kind in EXECUTION_BENCHMARK_ACTIONS:
        obs = observe(station, spec)
        decision = (
            random_object_grasp(obs, rng)
            if kind == "grasp"
            else push_towards_target(obs, rng, station.config.workspace)
        )
        if decision is not None:
            outcomes.append(execute(station, spec, decision, obs.depth_heightmap_m))
    return outcomes
