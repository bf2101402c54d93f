"""The GE-Grasp decision: the conditional-greedy rule with scripted values, the forced push, and
the model check before scoring, in the station."""

import numpy as np
import pytest

from ge_drake.collision import ExactChecker, scene_from_station
from ge_drake.decisions import Decision
from ge_drake.generators import fallback_push
from ge_drake.episode import observe, prepare_scene
from ge_drake.policy import GEConfig, GEPolicy, choose, failed_grasps_in_a_row
from ge_drake.scene import random_scene
from independent_check import descent_strikes

PAPER, REFERENCE = GEConfig(), GEConfig(rule="reference")


def test_the_best_grasp_at_or_above_one_is_taken():
    assert choose(np.array([0.2, 1.0, 0.7]), np.array([1.9]), PAPER, False) == ("grasp", 1, "best_grasp_at_or_above_threshold")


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


@pytest.mark.parametrize("n_objects, seed", [(10, 7000), (15, 7003)])
def test_model_checked_mode_scores_no_candidate_the_exact_check_rejects(cache, n_objects, seed):
    spec = random_scene(n_objects, seed)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    grasps, pushes = Scripted("grasp", (112, 112)), Scripted("push", (0, 0))
    policy = GEPolicy(grasps, pushes, GEConfig(), seed=1)
    decision = policy(obs, station, spec, None)
    log = policy.last_log
    assert isinstance(decision, Decision) and log.rule
    assert log.grasp.removed_by_exact + log.push.removed_by_exact > 0, "a scene where the check removes some"
    checker = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, clearance_m=GEConfig().clearance_m)
    for seen in grasps.seen + pushes.seen:
        assert checker.check(seen).all()
    assert log.grasp.scored == log.grasp.proposed - log.grasp.removed_by_exact
    assert descent_strikes(station, decision, obs.depth_heightmap_m) == []
    evaluator = grasps if decision.primitive == "grasp" else pushes
    assert decision.score == pytest.approx(evaluator(obs, evaluator.seen[0]).max())


EDGES = {  # the target's centre 6 cm inside each edge, and the inward direction the rule must push
    "x_min": ((-0.724 + 0.06, 0.0), (1.0, 0.0)),
    "x_max": ((-0.276 - 0.06, 0.0), (-1.0, 0.0)),
    "y_min": ((-0.5, -0.224 + 0.06), (0.0, 1.0)),
    "y_max": ((-0.5, 0.224 - 0.06), (0.0, -1.0)),
}


@pytest.mark.slow
@pytest.mark.parametrize("edge", sorted(EDGES))
def test_the_edge_rule_pushes_a_target_near_each_edge_back_in(cache, edge):
    from ge_drake.blocks import LABEL_COLORS
    from ge_drake.execution import execute
    from ge_drake.scene import ObjectSpec, SceneSpec
    (x, y), inward = EDGES[edge]
    spec = SceneSpec("case", f"edge-{edge}", (ObjectSpec("cube", "red", LABEL_COLORS["red"], (x, y, 0.0255),
                                                         (0.0, 0.0, 0.0)),), 0)
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    flat = lambda kind, value: type("Flat", (), {"__call__": lambda self, o, c: np.full(len(c), value)})()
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
    import subprocess
    import sys
    result = subprocess.run([sys.executable, "-m", "ge_drake.run_episode", "--policy", "ge", "--weights",
                             str(tmp_path / "none"), "--max-motions", "1"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--weights" in lines[0] and "card.json: not found" in lines[0]


@pytest.mark.slow
def test_the_random_choice_ablation_runs_an_episode_and_records_its_decisions(cache, tmp_path):
    from ge_drake.episode import run_episode
    from ge_drake.execution import execute
    from ge_drake.run_episode import make_policy
    policy = make_policy("random_choice", None, "paper", 0)
    record = run_episode(cache, random_scene(10, 0), max_motions=2, out_dir=tmp_path, policy=policy, executor=execute,
                         plots=True)
    assert (tmp_path / "step_00.png").stat().st_size > 10_000  # the decision's picture
    assert record.actions and all("decision" in a for a in record.actions)
    for action in record.actions:
        d = action["decision"]
        assert d["grasp"]["scored"] == d["grasp"]["proposed"] - d["grasp"]["removed_by_exact"]
        assert d["chosen"]["primitive"] == action["primitive"] and set(d["wall_s"]) == {"generate", "check", "evaluate"}


class MapOnly:
    """An observation reduced to what the decision reads: the depth heightmap and target mask."""

    def __init__(self, depth, target):
        self.depth_heightmap_m, self.target_mask = depth, target


def test_with_no_valid_push_start_the_fallback_push_is_scored_and_chosen(cache):
    """Everything as tall as the target: no SCT push start anywhere, so the one candidate push is
    the fixed fallback, 25 px towards the map's centre; scripted values that make a push win."""
    depth = np.full((224, 224), 0.05, np.float32)
    target = np.zeros((224, 224), bool)
    target[106:119, 54:67] = True  # centred at (112, 60)
    station = cache.for_scene(random_scene(4, 0))
    policy = GEPolicy(Scripted("grasp", (0, 0), scale=1.0), Scripted("push", (112, 85)),
                      GEConfig(model_checked=False))
    decision = policy(MapOnly(depth, target), station)
    assert policy.last_log.fallback_push and policy.last_log.push.scored == 1
    assert decision.primitive == "push" and decision.pixel == tuple(fallback_push((112, 60), 224).pixels[0])
