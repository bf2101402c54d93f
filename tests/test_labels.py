"""Labels with known answers, executed in the station (the paper's rule)."""

import numpy as np
import pytest

from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.core.config import LabelConfig, Workspace
from ge_drake.core.decisions import Decision
from ge_drake.core.scene import ObjectSpec, SceneSpec
from ge_drake.learning.labels import aimed_at_target, label_action, ring_occupancy
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import observe
from test_execution import slab_across_target

WS = Workspace()


def cube(x: float, y: float, label: str = "block") -> ObjectSpec:
    return ObjectSpec("cube", label, LABEL_COLORS[label], (x, y, 0.0255), (0.0, 0.0, 0.0))


def act(cache, spec: SceneSpec, primitive: str, xy: tuple[float, float], angle_rad: float):
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    before = observe(station, spec)
    decision = Decision(primitive, WS.pixel_of_xy(*xy), angle_rad)
    outcome = execute(station, spec, decision, before.depth_heightmap_m)
    after = observe(station, spec)
    return label_action(before, after, outcome), outcome


def test_a_grasp_that_lifts_the_target_is_a_2(cache):
    label, _ = act(cache, SceneSpec("case", "lone", (cube(-0.5, 0.0, "red"),), 0), "grasp", (-0.5, 0.0), 0.0)
    assert label.value == 2 and label.evidence.decided_by == "lifted_target"


def test_lifting_a_slab_off_a_half_hidden_target_is_a_1_for_occlusion(cache):
    label, outcome = act(cache, slab_across_target(), "grasp", (-0.50, 0.01), 0.0)  # the slab, by its ends
    assert outcome.lifted_object == 1
    e = label.evidence
    assert label.value == 1 and e.decided_by == "occlusion", e
    assert e.target_pixels_after > 1.2 * e.target_pixels_before


def test_pushing_a_neighbour_away_is_a_1_for_crowdedness(cache):
    spec = SceneSpec("case", "neighbour", (cube(-0.5, 0.0, "red"), cube(-0.5 + 0.052, 0.0)), 0)
    start = (-0.5 + 0.052, 0.0 - 0.025 - 0.03 - 0.012)  # below the neighbour, pushing it along +y
    label, outcome = act(cache, spec, "push", start, np.pi / 2)
    e = label.evidence
    assert label.value == 1 and e.decided_by == "crowdedness", e
    assert e.ring_occupied_before - e.ring_occupied_after > 0.1


def test_a_grasp_over_empty_table_is_a_0(cache):
    label, outcome = act(cache, SceneSpec("case", "lone", (cube(-0.5, 0.0, "red"),), 0), "grasp", (-0.62, 0.15), 0.0)
    assert outcome.reason == "fingers_closed_fully"
    assert label.value == 0 and label.evidence.decided_by == "non_target_grasp_lifted_nothing"


def test_a_successful_non_target_grasp_far_from_the_target_is_a_0(cache):
    spec = SceneSpec("case", "far", (cube(-0.6, -0.1, "red"), cube(-0.4, 0.12)), 0)
    label, outcome = act(cache, spec, "grasp", (-0.4, 0.12), 0.0)
    assert outcome.lifted_object == 1 and not outcome.lifted_target
    assert label.value == 0 and label.evidence.decided_by == "none"


def test_the_reference_rule_credits_any_grasp_aimed_at_the_target(cache):
    spec = SceneSpec("case", "lone", (cube(-0.5, 0.0, "red"),), 0)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    before = observe(station, spec)
    # A grasp at the target's center whose fingers closed on nothing (as if it slipped): the
    # paper's rule says 0, the reference's 1.
    from ge_drake.sim.outcomes import ActionOutcome, Failure

    outcome = ActionOutcome("grasp", WS.pixel_of_xy(-0.5, 0.0), 0.0, "failed", Failure.FINGERS_CLOSED_FULLY)
    assert label_action(before, before, outcome).value == 0
    reference = LabelConfig(rule="reference", occlusion_growth=0.25)
    assert label_action(before, before, outcome, reference).value == 1
    assert aimed_at_target(WS.pixel_of_xy(-0.5, 0.0), before.target_mask)
    assert not aimed_at_target(WS.pixel_of_xy(-0.6, 0.1), before.target_mask)
    assert ring_occupancy(before, LabelConfig()) == pytest.approx(0.0)
