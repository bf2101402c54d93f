"""The GE-Grasp decision: the conditional-greedy rule with scripted values, the forced push, and
the model check before scoring, in the station."""

from dataclasses import asdict

import numpy as np
import pytest

from ge_drake.core.config import DEFAULT_CONFIG
from ge_drake.core.decisions import Decision
from ge_drake.core.scene import random_scene
from ge_drake.planning.blockers import BLOCKER_RULE, blocker_grasp, blocker_weights, target_probe_grasps
from ge_drake.planning.fcl_scene import scene_from_boxes
from ge_drake.planning.generators import Candidates, fallback_push
from ge_drake.planning.model_check import ExactChecker
from ge_drake.planning.policy import (
    ABLATIONS,
    POLICIES,
    GEConfig,
    GEPolicy,
    choose,
    failed_grasps_in_a_row,
    policy_settings,
)
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from independent_check import CLEARANCE_TIE_M, candidate_verdict, descent_strikes

PAPER, REFERENCE = GEConfig(), GEConfig(rule="reference")


@pytest.mark.parametrize("name", [n for n in ABLATIONS if n != "ge"])
def test_each_ablation_changes_what_it_names_and_nothing_else(name):
    """An ablation that set a field to its default would be GE-Grasp under another name. The
    check's clearance follows its scene model unless an ablation sets it."""
    ge, ablation = policy_settings("ge"), policy_settings(name)
    changed = {k for k in ge if k != "policy" and ablation[k] != ge[k]}
    follows = {"clearance_m"} if "scene_model" in ABLATIONS[name] else set()
    assert changed == set(ABLATIONS[name]) | follows and name in POLICIES


def test_the_best_grasp_at_or_above_one_is_taken():
    assert choose(np.array([0.2, 1.0, 0.7]), np.array([1.9]), PAPER, False) == (
        "grasp",
        1,
        "best_grasp_at_or_above_threshold",
    )


def test_below_one_the_best_candidate_of_either_kind_is_taken():
    assert choose(np.array([0.2, 0.9]), np.array([0.4, 0.95]), PAPER, False)[:2] == ("push", 1)
    assert choose(np.array([0.2, 0.9]), np.array([0.4, 0.5]), PAPER, False)[:2] == ("grasp", 1)
    assert choose(np.array([]), np.array([0.1]), PAPER, False)[:2] == ("push", 0)
    assert choose(np.array([0.3]), np.array([]), PAPER, False)[:2] == ("grasp", 0)
    assert choose(np.array([]), np.array([]), PAPER, False) is None


def test_the_reference_rule_pushes_whenever_the_best_grasp_is_below_one():
    assert choose(np.array([0.9]), np.array([0.1]), REFERENCE, False)[:2] == ("push", 0)
    assert choose(np.array([1.2]), np.array([0.1]), REFERENCE, False)[:2] == ("grasp", 0)


def test_a_push_is_forced_after_two_grasps_that_missed_the_target():
    missed = {"primitive": "grasp", "lifted_target": False}
    push = {"primitive": "push", "lifted_target": False}
    assert failed_grasps_in_a_row([missed, missed]) == 2
    assert failed_grasps_in_a_row([missed, push, missed]) == 1
    assert failed_grasps_in_a_row([]) == 0
    assert choose(np.array([1.8]), np.array([0.1, 0.3]), PAPER, True) == ("push", 1, "forced_push_after_failed_grasps")
    assert choose(np.array([1.8]), np.array([]), PAPER, True)[:2] == ("grasp", 0)  # no push to force


class Scripted:
    """An evaluator whose values the test sets: here, minus the distance to a point; it keeps
    every batch it was given."""

    def __init__(self, kind: str, point, scale: float = 0.01):
        self.kind, self.point, self.scale, self.seen = kind, np.asarray(point), scale, []

    def __call__(self, obs, candidates):
        assert candidates.kind == self.kind
        self.seen.append(candidates)
        return 2.0 - self.scale * np.linalg.norm(candidates.pixels - self.point, axis=1)


def spy_on_generate(monkeypatch) -> list:
    """What the generators proposed to each decision (`generate` as the candidate check calls it, recorded)."""
    import ge_drake.planning.candidates as policy_module

    proposed, generate = [], policy_module.generate

    def recording(*args, **kwargs):
        proposed.append(generate(*args, **kwargs))
        return proposed[-1]

    monkeypatch.setattr(policy_module, "generate", recording)
    return proposed


def keys_in_order(candidates) -> list[tuple[int, int, float]]:
    return [(int(p[0]), int(p[1]), round(float(a), 9)) for p, a in zip(candidates.pixels, candidates.angles_rad)]


def keys(candidates) -> set[tuple[int, int, float]]:
    return set(keys_in_order(candidates))


SAMPLE = 6  # candidates of each kind, scored and removed, asked of Drake (each a few dozen IK solves)


def drake_verdicts(station, obs, candidates, chosen, rng):
    """`candidate_verdict` on a seeded sample of `candidates` (indices `chosen`)."""
    verdicts = []
    for k in rng.permutation(np.asarray(chosen, int))[:SAMPLE]:
        decision = Decision(
            candidates.kind,
            tuple(int(v) for v in candidates.pixels[k]),
            float(candidates.angles_rad[k]),
            opening_m=candidates.opening_m(k),
            raise_m=candidates.raise_m(k),
        )
        verdicts.append((decision, candidate_verdict(station, decision, obs.depth_heightmap_m)))
    return verdicts


# Each policy on one scene (the four pairs cost the suite 58 s; a pair's scene differs only in
# what the candidates meet, and both scenes are checked).
# The oracle's check is exact against the true geometry both ways (what it keeps passes, what it
# removes fails); the camera-only check's own tests are in test_scene_model.py.
@pytest.mark.parametrize("policy_name, n_objects, seed", [("ge_oracle", 10, 7000), ("random_choice", 15, 7003)])
def test_model_checked_mode_scores_only_candidates_drakes_geometry_passes(
    cache, monkeypatch, policy_name, n_objects, seed
):
    """A sample of the candidates the policy scored pass an independent check (Drake's geometry
    of the RG2 posed by IK: the descent keeps the clearance sideways, the pads close on a block
    and not on the target beside another), and a sample of the ones the model check removed
    fail it. Ties (FCL and Drake agree to about 0.3 mm; the checker's boxes grow by 3 mm per
    axis where Drake measures Euclidean gaps) go the candidate's way on each side."""
    proposed = spy_on_generate(monkeypatch)
    spec = random_scene(n_objects, seed)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    cfg = GEConfig(**{**ABLATIONS[policy_name], "scene_model": "truth"})
    evaluators = (Scripted("grasp", (112, 112)), Scripted("push", (0, 0))) if cfg.choice != "random" else (None, None)
    policy = GEPolicy(*evaluators, cfg, seed=1)
    decision = policy(obs, station, spec, None)
    log = policy.last_log
    assert isinstance(decision, Decision) and log.rule
    assert log.grasp.removed_by_exact + log.push.removed_by_exact > 0, "a scene where the check removes some"
    clearance, rng = cfg.candidates.check_clearance_m(obs.camera.depth_unit_m), np.random.default_rng(seed)
    for kind in ("grasp", "push"):
        offered, kept = getattr(proposed[0], {"grasp": "grasps", "push": "pushes"}[kind]), policy.last_checked[kind]
        assert len(policy.last_scored[kind][2]) == len(kept)
        kept_keys = keys(kept)
        if evaluators[0] is not None:  # what the evaluators were given is what was kept
            (seen,) = evaluators[kind == "push"].seen
            assert keys(seen) == kept_keys
        removed = [k for k, key in enumerate(keys_in_order(offered)) if key not in kept_keys]
        for d, verdict in drake_verdicts(station, obs, kept, np.arange(len(kept)), rng):
            assert verdict.passes(spec.target_index, clearance, CLEARANCE_TIE_M), (kind, d, verdict)
        for d, verdict in drake_verdicts(station, obs, offered, removed, rng):
            assert verdict.fails(spec.target_index, clearance, CLEARANCE_TIE_M), (kind, d, verdict)
    assert descent_strikes(station, decision, obs.depth_heightmap_m) == []
    if evaluators[0] is not None:
        evaluator = evaluators[decision.primitive != "grasp"]
        if log.rule == BLOCKER_RULE:  # the grasp that lifts the heaviest blocker, not the best value
            assert decision.score >= GEConfig().blocker_min_value
        else:
            assert decision.score == pytest.approx(evaluator(obs, evaluator.seen[0]).max())


EDGES = {  # the target's center 6 cm inside each edge, and the inward direction the rule must push
    "x_min": ((-0.724 + 0.06, 0.0), (1.0, 0.0)),
    "x_max": ((-0.276 - 0.06, 0.0), (-1.0, 0.0)),
    "y_min": ((-0.5, -0.224 + 0.06), (0.0, 1.0)),
    "y_max": ((-0.5, 0.224 - 0.06), (0.0, -1.0)),
}


@pytest.mark.slow
@pytest.mark.parametrize("edge", sorted(EDGES))
def test_the_edge_rule_pushes_a_target_near_each_edge_back_in(cache, edge):
    from ge_drake.core.blocks import LABEL_COLORS
    from ge_drake.core.scene import ObjectSpec, SceneSpec
    from ge_drake.sim.execution import execute

    (x, y), inward = EDGES[edge]
    spec = SceneSpec(
        "case", f"edge-{edge}", (ObjectSpec("cube", "red", LABEL_COLORS["red"], (x, y, 0.0255), (0.0, 0.0, 0.0)),), 0
    )
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)

    def flat(kind, value):
        return type("Flat", (), {"__call__": lambda self, o, c: np.full(len(c), value)})()

    policy = GEPolicy(flat("grasp", 0.2), flat("push", 0.6), GEConfig(), seed=0)  # below 1.0: the push wins
    decision = policy(obs, station, spec, None)
    assert decision.primitive == "edge_push" and policy.last_log.rule.endswith("+edge_rule"), policy.last_log.rule
    assert np.allclose([np.cos(decision.angle_rad), np.sin(decision.angle_rad)], inward, atol=1e-9)
    before = station.object_poses()[0].translation()[:2]
    outcome = execute(station, spec, decision, obs.depth_heightmap_m)
    assert outcome.outcome == "done", outcome.reason
    moved = station.object_poses()[0].translation()[:2] - before
    assert moved @ np.asarray(inward) > 0.03, moved  # pushed back in, by several centimetres
    assert station.config.workspace.contains_xy(*station.object_poses()[0].translation()[:2])


def test_run_episode_refuses_missing_weights_with_one_line(tmp_path):
    from conftest import run_cli

    result = run_cli("run_episode", "--policy", "ge", "--weights", tmp_path / "none", "--max-motions", "1")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--weights" in lines[0] and "card.json: not found" in lines[0]


@pytest.mark.slow
def test_the_random_choice_ablation_runs_an_episode_and_records_its_decisions(cache, tmp_path):
    from ge_drake.planning.policy import make_policy
    from ge_drake.sim.episode import run_episode
    from ge_drake.sim.execution import execute

    policy = make_policy("random_choice", None, "paper", 0)
    from ge_drake.study.plots import decision_plotter

    record = run_episode(
        cache,
        random_scene(10, 0),
        max_motions=2,
        out_dir=tmp_path,
        policy=policy,
        executor=execute,
        on_decision=decision_plotter(tmp_path, "random-10"),
    )
    assert (tmp_path / "step_00.png").stat().st_size > 10_000  # the decision's picture
    assert record.actions and all("decision" in a for a in record.actions)
    for action in record.actions:
        d = action["decision"]
        assert d["chosen"]["primitive"] == action["primitive"]
        assert {"generate", "check", "evaluate"} <= set(d["wall_s"]) <= {"generate", "check", "evaluate", "blockers"}


class MapOnly:
    """An observation reduced to what the oracle's decision reads: the depth heightmap and the target mask."""

    def __init__(self, depth, target):
        self.depth_heightmap_m, self.target_mask = depth, target


def test_with_no_valid_push_start_the_fallback_push_is_scored_and_chosen(cache):
    """Everything as tall as the target: no SCT push start anywhere, so the one candidate push is
    the fixed fallback, 25 px towards the map's center; scripted values that make a push win."""
    depth = np.full((224, 224), 0.05, np.float32)
    target = np.zeros((224, 224), bool)
    target[106:119, 54:67] = True  # centered at (112, 60)
    station = cache.for_scene(random_scene(4, 0))
    policy = GEPolicy(
        Scripted("grasp", (0, 0), scale=1.0),
        Scripted("push", (112, 85)),
        GEConfig(model_checked=False, scene_model="truth"),
    )
    decision = policy(MapOnly(depth, target), station)
    assert policy.last_log.fallback_push and policy.last_log.push.scored == 1
    assert decision.primitive == "push" and decision.pixel == tuple(fallback_push((112, 60), 224).pixels[0])


# ------------------------------------------------------------------ the model check's object knowledge
def ringed_target(walls: tuple[int, ...]):
    """A 5 cm target (object 0) at the map's center, the chosen walls of a ring around it
    (1: +x, 2: -x, 3: +y, 4: -y; 2 cm thick, 15-35 mm from its faces) and a free block (5) 15 cm
    away: the checker (3 mm clearance, knowing the target), the heightmap and the target mask."""
    ws = DEFAULT_CONFIG.workspace
    cx, cy = ws.xy_of_pixel(112, 112)

    def box(sx, sy, x, y):
        return (sx, sy, 0.05), (cx + x, cy + y, 0.025)

    ring = [
        box(0.02, 0.10, 0.045, 0),
        box(0.02, 0.10, -0.045, 0),
        box(0.06, 0.02, 0, 0.045),
        box(0.06, 0.02, 0, -0.045),
    ]
    boxes = [box(0.05, 0.05, 0, 0), *[ring[k - 1] for k in walls], box(0.04, 0.04, 0.15, 0)]
    rows, cols = np.mgrid[0 : ws.cells, 0 : ws.cells]
    x, y = ws.x_min_m + (cols + 0.5) * ws.resolution_m, ws.y_min_m + (rows + 0.5) * ws.resolution_m
    hm = np.zeros((ws.cells, ws.cells))
    for (sx, sy, sz), (bx, by, bz) in boxes:
        hm = np.where((np.abs(x - bx) <= sx / 2) & (np.abs(y - by) <= sy / 2), np.maximum(hm, bz + sz / 2), hm)
    mask = (np.abs(x - cx) <= 0.025) & (np.abs(y - cy) <= 0.025)
    clearance = GEConfig().candidates.check_clearance_m(0.001)
    checker = ExactChecker(scene_from_boxes(boxes, ws), hm, workspace=ws, clearance_m=clearance, target=0)
    return checker, hm, mask


def test_the_target_probes_that_pass_close_on_the_target_alone_and_clear_the_walls():
    """Walls on +-x only: the jaw across x strikes them, the jaw across y passes. Every probe
    kept passes the model check at its opening and closes on the target alone."""
    checker, _, mask = ringed_target((1, 2))
    probes = target_probe_grasps(checker, mask, (112, 112), 0, GEConfig())
    assert len(probes) > 0
    for k, (pixel, angle) in enumerate(zip(probes.pixels, probes.angles_rad)):
        pixel = tuple(int(v) for v in pixel)
        assert checker.grasp(pixel, angle, probes.opening_m(k)) == (True, True)
        assert checker.closing_owners(pixel, angle, probes.opening_m(k)) == {0}
    assert not np.any(np.isclose(probes.angles_rad, 0.0)), "the jaw across x lands on a wall"


def test_a_ringed_target_has_no_free_grasp_and_the_grasp_chosen_lifts_a_wall():
    checker, _, mask = ringed_target((1, 2, 3, 4))
    cfg = GEConfig()
    assert len(target_probe_grasps(checker, mask, (112, 112), 0, cfg)) == 0
    weights = blocker_weights(checker, mask, (112, 112), 0, cfg)
    assert set(weights) <= {1, 2, 3, 4} and weights, "the walls block the target; the free block does not"
    ws = DEFAULT_CONFIG.workspace
    on_free_block, on_wall = (
        ws.pixel_of_xy(*(ws.xy_of_pixel(112, 112) + [0.15, 0])),
        ws.pixel_of_xy(*(ws.xy_of_pixel(112, 112) + [0.045, 0])),
    )
    grasps = Candidates(
        "grasp",
        np.array([on_free_block, on_wall]),
        np.array([0.0, np.pi / 2]),
        np.ones(2, bool),
        np.array([0.11, 0.11]),
    )
    assert blocker_grasp(checker, mask, (112, 112), 0, grasps, np.array([1.0, 0.4]), cfg) == 1
    # Below the value floor the wall's grasp is not taken; with a free target grasp, no blocker rule.
    assert blocker_grasp(checker, mask, (112, 112), 0, grasps, np.array([1.0, 0.2]), cfg) is None
    open_side, _, mask = ringed_target((1, 2))
    probes = target_probe_grasps(open_side, mask, (112, 112), 0, cfg)
    assert blocker_grasp(open_side, mask, (112, 112), 0, grasps.concat(probes), np.ones(2 + len(probes)), cfg) is None


def test_a_grasp_that_lifted_the_blocker_it_was_chosen_for_ends_the_run_of_failures():
    missed = {"primitive": "grasp", "lifted_target": False, "lifted_object": None}
    blocker = {"primitive": "grasp", "lifted_target": False, "lifted_object": 3, "decision": {"rule": BLOCKER_RULE}}
    other = {
        "primitive": "grasp",
        "lifted_target": False,
        "lifted_object": 3,
        "decision": {"rule": "best_candidate_is_a_grasp"},
    }
    assert failed_grasps_in_a_row([missed, blocker]) == 0
    assert failed_grasps_in_a_row([blocker, missed, other]) == 2
    assert failed_grasps_in_a_row([missed, {**blocker, "lifted_object": None}]) == 2


def test_the_policy_and_the_collector_share_one_candidate_check_differing_only_in_named_settings():
    """GEPolicy and the collector both call `candidates.checked_candidates`; what differs between
    them is four CandidateSettings fields, and the ablations are settings too."""
    import ge_drake.learning.collection as collection
    import ge_drake.planning.policy as policy
    from ge_drake.core.gripper import RG2
    from ge_drake.planning.candidates import COLLECTOR_SETTINGS, checked_candidates

    assert collection.checked_candidates is checked_candidates is policy.checked_candidates
    ge, collector = asdict(GEConfig().candidates), asdict(COLLECTOR_SETTINGS)
    # The collector labels its data with the simulator's truth (what labels are for); the
    # planner reads its camera.
    assert {k for k in ge if ge[k] != collector[k]} == {"openings_m", "raises_m", "exclusive_target", "scene_source"}
    assert GEConfig().candidates.scene_source == "camera" and COLLECTOR_SETTINGS.scene_source == "truth"
    assert GEConfig().candidates.openings_m == RG2.pregrasp_openings_m and COLLECTOR_SETTINGS.openings_m is None
    oracle_full_stroke = GEConfig(
        adaptive_opening=False, adaptive_height=False, exclusive_target_grasps=False, scene_model="truth"
    )
    assert oracle_full_stroke.candidates == COLLECTOR_SETTINGS
    assert GEConfig(**ABLATIONS["no_push"]).candidates.pushes is False
    assert GEConfig(**ABLATIONS["no_nontarget_grasp"]).candidates.target_grasps_only is True
    assert GEConfig(**ABLATIONS["random_sampler"]).candidates.sampler == "uniform"
    assert GEConfig(**ABLATIONS["ge_unchecked"]).candidates.model_checked is False
