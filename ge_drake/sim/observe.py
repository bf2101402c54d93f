"""The station's camera rendered into the `Observation` a policy reads; the target's mask
from the render's label image (the simulator's truth).
"""

from __future__ import annotations

import zlib
from dataclasses import replace

import numpy as np

from ge_drake.core.blocks import TARGET_COLORS
from ge_drake.core.meshes import is_mesh_shape
from ge_drake.core.scene import SceneSpec
from ge_drake.perception.frame import CameraFrame
from ge_drake.perception.heightmaps import Heightmaps, make_heightmaps
from ge_drake.perception.masks import label_mask, mask_center
from ge_drake.perception.observation import Observation
from ge_drake.perception.segmentation import TargetColor, segment_target
from ge_drake.sim.camera_noise import camera_noise, noisy_color, noisy_depth
from ge_drake.sim.station import CameraImages, Station, render, render_label_of


def camera_images(station: Station, spec: SceneSpec) -> CameraImages:
    """The camera's frame of the scene as it stands: the ideal render, or with the `d415`
    camera's faults, seeded by the config's noise seed, the scene and the simulation time (the
    same frame for the same scene at the same moment)."""
    images = render(station)
    camera = station.config.camera
    noise = camera_noise(camera.model)
    if noise is None:
        return images
    key = zlib.crc32(spec.name.encode())
    rng = np.random.default_rng([camera.noise_seed, key, int(round(station.context.get_time() * 1000))])
    depth = noisy_depth(images.depth_m, station.camera_model.fx, noise, rng)
    return CameraImages(noisy_color(images.rgb, noise, rng), depth, images.label)


def camera_frame(station: Station, spec: SceneSpec) -> CameraFrame:
    """The camera's frame as a real camera gives it: color, depth, the camera (no label image)."""
    images = camera_images(station, spec)
    return CameraFrame(images.rgb, images.depth_m, station.camera_model)


def observe(station: Station, spec: SceneSpec, target_index: int | None = None) -> Observation:
    return observed_frame(station, spec, target_index)[0]


def observed_frame(
    station: Station, spec: SceneSpec, target_index: int | None = None
) -> tuple[Observation, CameraFrame]:
    """The `Observation` of the scene as it stands (with the simulator's label mask for judging),
    and the camera frame it was made from, rendered once."""
    target_index = spec.target_index if target_index is None else target_index
    images = camera_images(station, spec)
    hm: Heightmaps = make_heightmaps(
        images.rgb, images.depth_m, images.label, station.camera_model, station.config.workspace
    )
    target = spec.objects[target_index]
    mask = label_mask(hm, render_label_of(station, target_index), station.config.perception)
    # What the camera-only planner is told: the target's color, by name or by its RGB (a
    # peer scene's target is a color of its own; a grey block is no target to name).
    segmented = (
        segment_target(
            hm.color_heightmap, hm.depth_heightmap_m, TargetColor(target.label, target.rgb), station.config.perception
        )
        if target.label != "block"
        else None
    )
    obs = Observation(
        hm.color_heightmap,
        hm.depth_heightmap_m,
        mask,
        segmented,
        hm.label_heightmap,
        hm.seen,
        station.camera_model,
        hm.footprint_m,
        hm.surface_heightmap_m,
        hm.beyond_heightmap_m,
    )
    return obs, CameraFrame(images.rgb, images.depth_m, station.camera_model)


def object_heightmap(station: Station, label_heightmap: np.ndarray, n_objects: int) -> np.ndarray:
    """(H, W) int: the scene object whose top point each cell holds (-1: the table or none), from
    the render's labels: the simulator's truth, for judging a segmentation."""
    out = np.full(label_heightmap.shape, -1, np.int32)
    for k in range(n_objects):
        out[label_heightmap == render_label_of(station, k)] = k
    return out


def visible_target(station: Station, spec: SceneSpec, rng: np.random.Generator) -> SceneSpec:
    """The scene with its target in view: the drawn one if the camera sees it once settled, else
    another colored object that it sees (in a seeded random order), so that a buried target
    does not waste the scene's drop and settle; unchanged if none is in view."""
    if mask_center(observe(station, spec).target_mask) is not None:
        return spec
    # Of the same kind as the drawn one: a mesh target (the novel protocol) stays a mesh.
    kind = is_mesh_shape(spec.target.shape)
    colored = [
        k
        for k, o in enumerate(spec.objects)
        if o.label in TARGET_COLORS and k != spec.target_index and is_mesh_shape(o.shape) == kind
    ]
    for k in rng.permutation(colored):
        candidate = replace(spec, target_index=int(k))
        if mask_center(observe(station, candidate).target_mask) is not None:
            return candidate
    return spec
