"""An independent check of a decision's descent for the tests: the station's own Drake geometry
(the RG2's body and finger pads as the SDF models them, posed by IK on the arm) queried for
penetration against the blocks, every few millimetres from the approach pose down to the grasp
or push height. It shares nothing with `collision.ExactChecker` (FCL, boxes built from
`gripper.RG2`) except the plan it checks."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from ge_drake.execution import ExecutionConfig, make_plan, solve_ik
from ge_drake.station import copy_scene_positions, geometry_context

PENETRATION_TOLERANCE_M = 1e-4


def descent_strikes(station, decision, depth_heightmap_m: np.ndarray, samples: int = 16) -> list[str]:
    """Names of the blocks the descending gripper would penetrate (empty: a free descent)."""
    plan = make_plan(decision, depth_heightmap_m, station, ExecutionConfig())
    start = plan.key_pose_in_role("approach").X_WT
    end = plan.key_pose_in_role("descended").X_WT
    context = copy_scene_positions(station, geometry_context(station))
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    gripper = set()
    for body_index in plant.GetBodyIndices(station.gripper):
        gripper |= set(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))
    blocks = {g: k for k, o in enumerate(station.blocks.active) if o.in_scene
              for g in plant.GetCollisionGeometriesForBody(o.body)}
    hits, q = set(), None
    for s in np.linspace(0.0, 1.0, samples):
        X_WT = RigidTransform(start.rotation(), (1 - s) * start.translation() + s * end.translation())
        q = solve_ik(station, X_WT, q_near=q)
        assert q is not None, f"IK failed at {X_WT.translation()}"
        plant.SetPositions(plant_context, station.arm, q)
        plant.SetPositions(plant_context, station.gripper, np.full(2, plan.initial_opening_m / 2))
        query = plant.get_geometry_query_input_port().Eval(plant_context)
        for pair in query.ComputePointPairPenetration():
            if pair.depth <= PENETRATION_TOLERANCE_M:
                continue
            for a, b in ((pair.id_A, pair.id_B), (pair.id_B, pair.id_A)):
                if a in gripper and b in blocks:
                    hits.add(f"object {blocks[b]}")
    return sorted(hits)
