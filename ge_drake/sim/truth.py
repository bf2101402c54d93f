"""The simulator's truth as the model check's scene: the blocks' true poses and shapes.
The planner reads it through a named exception in the import contract until it builds its
scene from the camera alone (issue 28).
"""

from __future__ import annotations

from ge_drake.planning.fcl_scene import FclScene, scene_from_poses


def scene_from_station(station) -> FclScene:
    """The blocks now in the scene, each owned by its scene object index (`blocks.active[k]`)."""
    ids = [k for k, o in enumerate(station.blocks.active) if o.in_scene]
    poses = station.object_poses()
    return scene_from_poses(
        [station.blocks.active[k].shape for k in ids], [poses[k] for k in ids], station.config.workspace, ids
    )
