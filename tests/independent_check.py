"""An independent check of a decision's descent for the tests: the station's own Drake geometry
(the RG2's body and finger pads as the SDF models them, posed by IK on the arm) queried against
the blocks, every few millimetres from the approach pose down to the grasp or push height. It
shares nothing with `collision.ExactChecker` (FCL, boxes built from `gripper.RG2`) except the
plan it checks.

- `descent_strikes`: the blocks the descending gripper penetrates;
- `candidate_verdict`: the model check's question asked of Drake: does the descent keep
  `clearance_m` sideways from every block (the checker grows the gripper's parts sideways by
  it), and what would the pads close on (the blocks they meet as they close from the opening to
  nothing at the grasp pose)?
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from ge_drake.sim.execution import ExecutionConfig, make_plan, solve_ik
from ge_drake.sim.station import copy_scene_positions, geometry_context

PENETRATION_TOLERANCE_M = 1e-4
# Drake's IK puts the tool within microns of its target, FCL and Drake's queries agree within
# that: a margin of 0.3 mm either side of the clearance keeps the two from disagreeing on a tie.
CLEARANCE_TIE_M = 3e-4


class _Posed:
    """The station's plant posed by IK along a plan, with the gripper's and the blocks' geometry."""

    def __init__(self, station) -> None:
        self.station = station
        self.context = copy_scene_positions(station, geometry_context(station))
        plant = station.plant
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.gripper = set()
        for body_index in plant.GetBodyIndices(station.gripper):
            self.gripper |= set(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))
        self.pads = set()
        for name in ("finger_left", "finger_right"):  # the SDF's fingers, not the housing
            self.pads |= set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, station.gripper)))
        self.blocks = {
            g: k
            for k, o in enumerate(station.blocks.active)
            if o.in_scene
            for g in plant.GetCollisionGeometriesForBody(o.body)
        }
        self.q = None

    def pose(self, X_WT: RigidTransform, half_opening_m: float):
        self.q = solve_ik(self.station, X_WT, q_near=self.q)
        assert self.q is not None, f"IK failed at {X_WT.translation()}"
        self.station.plant.SetPositions(self.plant_context, self.station.arm, self.q)
        return self.opened(half_opening_m)

    def opened(self, half_opening_m: float):
        """The query with the fingers moved, the arm where it is."""
        plant = self.station.plant
        plant.SetPositions(self.plant_context, self.station.gripper, np.full(2, half_opening_m))
        return plant.get_geometry_query_input_port().Eval(self.plant_context)

    def penetrated(self, query, parts: set) -> set[int]:
        hits = set()
        for pair in query.ComputePointPairPenetration():
            if pair.depth <= PENETRATION_TOLERANCE_M:
                continue
            for a, b in ((pair.id_A, pair.id_B), (pair.id_B, pair.id_A)):
                if a in parts and b in self.blocks:
                    hits.add(self.blocks[b])
        return hits

    def distances(self, query, parts: set, max_distance_m: float) -> list[tuple[int, float, float]]:
        """(block, signed distance, horizontal share of the gap) of every part-block pair within
        `max_distance_m`; penetration counts as a negative distance."""
        found = [
            (self.blocks[b], -pair.depth, 1.0)
            for pair in query.ComputePointPairPenetration()
            for a, b in ((pair.id_A, pair.id_B), (pair.id_B, pair.id_A))
            if a in parts and b in self.blocks
        ]
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(max_distance=max_distance_m):
            for a, b, p_aC, p_bC in (
                (pair.id_A, pair.id_B, pair.p_ACa, pair.p_BCb),
                (pair.id_B, pair.id_A, pair.p_BCb, pair.p_ACa),
            ):
                if a in parts and b in self.blocks and pair.distance > 0:
                    gap = query.GetPoseInWorld(b) @ p_bC - query.GetPoseInWorld(a) @ p_aC
                    found.append((self.blocks[b], pair.distance, float(np.linalg.norm(gap[:2]) / pair.distance)))
        return found

    def descent(self, plan, samples: int):
        start = plan.key_pose_in_role("approach").X_WT
        end = plan.key_pose_in_role("descended").X_WT
        for s in np.linspace(0.0, 1.0, samples):
            X_WT = RigidTransform(start.rotation(), (1 - s) * start.translation() + s * end.translation())
            yield self.pose(X_WT, plan.initial_opening_m / 2)


def descent_strikes(station, decision, depth_heightmap_m: np.ndarray, samples: int = 16) -> list[str]:
    """Names of the blocks the descending gripper would penetrate (empty: a free descent)."""
    plan = make_plan(decision, depth_heightmap_m, station, ExecutionConfig())
    posed = _Posed(station)
    hits = set()
    for query in posed.descent(plan, samples):
        hits |= posed.penetrated(query, posed.gripper)
    return [f"object {k}" for k in sorted(hits)]


@dataclass(frozen=True)
class Verdict:
    """Drake's measurements of one candidate: for each block, the least signed distance of the
    gripper over the descent, and of it measured sideways (the gap between the closest points
    horizontal); for a grasp, the least signed distance of the pads to each block as they close
    from the opening to nothing at the grasp pose. Negative: penetration."""

    descent_m: dict
    descent_sideways_m: dict
    closing_m: dict | None

    def passes(self, target: int | None, clearance_m: float, tie_m: float) -> bool:
        """The model check's question with every tie resolved towards passing: no block within
        `clearance_m - tie_m` sideways or penetrated on the descent; and for a grasp, a block
        within `tie_m` of the closing pads, the target not penetrated beside another block."""
        if any(d < -tie_m for d in self.descent_m.values()):
            return False
        if any(d < clearance_m - tie_m for d in self.descent_sideways_m.values()):
            return False
        return self.closing_m is None or _closes(self.closing_m, target, touch_m=tie_m, deep_m=-tie_m)

    def fails(self, target: int | None, clearance_m: float, tie_m: float) -> bool:
        """The same question with every tie resolved towards failing: a block within `tie_m` of
        the descent, or within `clearance_m` x sqrt(2) + `tie_m` sideways (the checker's boxes
        grow by the clearance along each axis, so a corner gap reaches sqrt(2) times it); for a
        grasp, no block
        penetrated by the closing pads, or the target within `tie_m` beside another block."""
        if any(d <= tie_m for d in self.descent_m.values()):
            return True
        if any(d <= clearance_m * np.sqrt(2) + tie_m for d in self.descent_sideways_m.values()):
            return True
        return self.closing_m is not None and not _closes(self.closing_m, target, touch_m=-tie_m, deep_m=tie_m)


def _closes(closing_m: dict, target: int | None, *, touch_m: float, deep_m: float) -> bool:
    """Something within `touch_m` of the closing pads, and not the target with another block
    within `deep_m`."""
    met = {b for b, d in closing_m.items() if d <= touch_m}
    lifted = {b for b, d in closing_m.items() if d <= deep_m}
    return bool(met) and not (target in lifted and len(lifted) > 1)


def _least(found, into: dict, sideways: dict | None = None) -> None:
    for block, distance, horizontal in found:
        into[block] = min(into.get(block, np.inf), distance)
        if sideways is not None and (distance <= 0 or horizontal > 0.98):
            sideways[block] = min(sideways.get(block, np.inf), distance)


def candidate_verdict(
    station, decision, depth_heightmap_m: np.ndarray, reach_m: float = 0.006, samples: int = 31
) -> Verdict:
    """Drake's measurements of one grasp or push (`decision`, with its opening), blocks within
    `reach_m` of the gripper."""
    plan = make_plan(decision, depth_heightmap_m, station, ExecutionConfig())
    posed = _Posed(station)
    descent, sideways = {}, {}
    for query in posed.descent(plan, samples):
        _least(posed.distances(query, posed.gripper, reach_m), descent, sideways)
    closing = None
    if decision.primitive == "grasp":
        closing = {}
        posed.pose(plan.key_pose_in_role("descended").X_WT, plan.initial_opening_m / 2)  # IK once
        for half in np.arange(plan.initial_opening_m / 2, -1e-9, -0.001):
            _least(posed.distances(posed.opened(max(half, 0.0)), posed.pads, reach_m), closing)
    return Verdict(descent, sideways, closing)
