"""What an action did: which blocks the gripper holds, whether the target was lifted alone,
which blocks left the workspace, and what the arm struck at its key poses.
"""

from __future__ import annotations

import numpy as np

from ge_drake.planning.primitives import (
    KEY_POSE_NAMES,
    PrimitivePlan,
)
from ge_drake.sim.outcomes import ActionOutcome, Failure
from ge_drake.sim.station import (
    Station,
    arm_collisions_at,
    copy_scene_positions,
    geometry_context,
    park,
)

GRASPED_MIN_PAD_M = 0.003  # a pad stopped this far from the center line: something is held


LIFTED_MIN_RISE_M = 0.05


def _outside_workspace(station: Station) -> set[int]:
    ws = station.config.workspace
    return {
        k
        for k, (obj, X) in enumerate(zip(station.blocks.active, station.object_poses()))
        if obj.in_scene and not ws.contains_xy(X.translation()[0], X.translation()[1])
    }


def _scene_snapshot(station: Station):
    """A scratch root context holding the plant's positions now (cheaper than cloning the
    whole context, which carries the camera's and the logger's state)."""
    if station.scratch_context is None:
        station.scratch_context = geometry_context(station)
    return copy_scene_positions(station, station.scratch_context)


AFTER_CONTACT_ROLES = ("lift_start", "lift_end")  # key poses met after the fingers have moved blocks


def _key_pose_collisions(station: Station, snapshot, outcome: ActionOutcome, held: list[int]) -> list[str]:
    """Arm and housing overlaps at each key pose of the executed joints: the poses before
    contact against the scene as the action found it; the poses after contact (a push's end, a
    grasp's close and lift) against the scene as the action left it, less what the gripper
    holds (it moves with the hand), since the fingers moved what was there (a push's end pose
    lies where the pushed block stood). Call with the station at the end of the plan, `held`
    the scene indices between the pads; `snapshot` is overwritten."""
    t, q = outcome.joint_trajectory[:, 0], outcome.joint_trajectory[:, 1:]
    after_names = {KEY_POSE_NAMES[outcome.primitive][role] for role in AFTER_CONTACT_ROLES}

    def hits_at(poses, scene) -> list[str]:
        found = []
        for pose in poses:
            qk = np.array([np.interp(pose["t"], t, q[:, j]) for j in range(6)])
            found += [f"{pose['name']}: {name}" for name in arm_collisions_at(station, scene, qk)]
        return found

    in_hand = tuple(station.blocks.active[k].body.scoped_name().get_full() + ":" for k in held)
    hits = hits_at([p for p in outcome.key_poses if p["name"] not in after_names], snapshot)
    after = hits_at([p for p in outcome.key_poses if p["name"] in after_names], _scene_snapshot(station))
    return hits + [h for h in after if not h.split(": ", 1)[1].startswith(in_hand)]


def _pad_bodies(station: Station) -> tuple[int, int]:
    return tuple(
        int(station.plant.GetBodyByName(name, station.gripper).index()) for name in ("finger_left", "finger_right")
    )


def held_objects(station: Station) -> list[int]:
    """Scene indices of what the RG2 holds now: the object in contact with both pads, or, when
    no one object touches both, the shortest chain of touching objects from one pad to the other
    (two blocks side by side between the pads are held together); [] when nothing bridges them."""
    scene_of_body = {int(o.body.index()): k for k, o in enumerate(station.blocks.active) if o.in_scene}
    left, right = _pad_bodies(station)
    touching = _touching_pairs(station)
    on_left = {scene_of_body[b] for a, b in touching if a == left and b in scene_of_body}
    on_right = {scene_of_body[b] for a, b in touching if a == right and b in scene_of_body}
    both = sorted(on_left & on_right)
    if both:
        return both
    neighbours: dict[int, set[int]] = {}
    for a, b in touching:
        if a in scene_of_body and b in scene_of_body and a != b:
            neighbours.setdefault(scene_of_body[a], set()).add(scene_of_body[b])
    # Breadth-first from the left pad's objects; the first right-pad object reached ends the chain.
    came_from: dict[int, int | None] = {k: None for k in sorted(on_left)}
    frontier = sorted(on_left)
    while frontier:
        reached = [k for k in frontier if k in on_right]
        if reached:
            chain, k = [], reached[0]
            while k is not None:
                chain.append(k)
                k = came_from[k]
            return sorted(chain)
        step = []
        for k in frontier:
            for n in sorted(neighbours.get(k, ())):
                if n not in came_from:
                    came_from[n] = k
                    step.append(n)
        frontier = step
    return []


def _judge(
    station: Station, plan: PrimitivePlan, outcome: ActionOutcome, heights_before, target_index: int, held: list[int]
) -> None:
    """Grasps: what the pads held at the top of the lift (`held`, from the contact results
    there) leaves the scene, as in the peer simulators (dropped in a bin); whatever else rose
    with it (resting on it, wedged beside it) is left to fall back and stays in play. Success
    is the target alone between the pads."""
    if plan.primitive != "grasp":  # a push (or the edge rule's push) is done when it ran
        outcome.outcome, outcome.failure, outcome.detail = "done", None, ""
        return
    closed_on_something = outcome.finger_pad_m is not None and outcome.finger_pad_m > GRASPED_MIN_PAD_M
    risen = [
        k
        for k, (obj, z0) in enumerate(zip(station.blocks.active, heights_before))
        if obj.in_scene
        and station.plant.EvalBodyPoseInWorld(station.plant_context, obj.body).translation()[2] - z0 > LIFTED_MIN_RISE_M
    ]
    held = [k for k in held if k in risen] if closed_on_something else []
    outcome.held_objects = held
    outcome.fell_back = [k for k in risen if k not in held]
    for k in held:
        park(station, station.blocks.active[k])
    if len(held) == 1:
        outcome.outcome, outcome.failure, outcome.detail = "success", None, ""
        outcome.lifted_object = held[0]
        outcome.lifted_target = held[0] == target_index
    elif held:
        outcome.fail(Failure.HELD_SEVERAL_OBJECTS, str(held))
        if target_index in held:  # the target is gone, but not grasped alone
            outcome.fail(Failure.TARGET_LIFTED_WITH_ANOTHER, str(held))
            outcome.stop_episode = True
    elif risen:
        outcome.fail(Failure.NOTHING_BETWEEN_THE_PADS)
    elif closed_on_something:
        outcome.fail(Failure.NOTHING_ROSE)
    else:
        outcome.fail(Failure.FINGERS_CLOSED_FULLY)


def _touching_pairs(station: Station) -> set[tuple[int, int]]:
    """Body index pairs in contact now (point pairs and hydroelastic surfaces)."""
    results = station.plant.get_contact_results_output_port().Eval(station.plant_context)
    inspector = station.scene_graph.model_inspector()

    def body_of(geometry_id) -> int:
        return int(station.plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id)).index())

    pairs = {
        (int(info.bodyA_index()), int(info.bodyB_index()))
        for info in (results.point_pair_contact_info(i) for i in range(results.num_point_pair_contacts()))
    }
    pairs |= {
        (body_of(info.contact_surface().id_M()), body_of(info.contact_surface().id_N()))
        for info in (results.hydroelastic_contact_info(i) for i in range(results.num_hydroelastic_contacts()))
    }
    return pairs | {(b, a) for a, b in pairs}
