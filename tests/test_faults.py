"""A fault the simulator raises while loading or settling a scene ends that episode with
`simulator_fault`, and nothing that runs episodes ends with a traceback (issue 30, part 3)."""

import json

import pytest
from pydrake.systems.analysis import Simulator

from ge_drake.core.scene import random_scene
from ge_drake.sim.episode import run_episode


def failing_advance(self, t):
    raise RuntimeError("Cannot instantiate plane from normal n_F = [0 1.26e-11 0]; its magnitude is too small")


@pytest.fixture
def faulty_physics(monkeypatch):
    """Every simulation step raises as Drake does on a degenerate contact surface."""
    monkeypatch.setattr(Simulator, "AdvanceTo", failing_advance)


def test_an_episode_whose_scene_faults_is_recorded_with_the_fault(cache, faulty_physics, tmp_path):
    record = run_episode(cache, random_scene(10, 1), max_motions=3, out_dir=tmp_path)
    assert record.result["stop"] == "simulator_fault" and record.result["stop_failure"] == "simulator_fault"
    assert "magnitude is too small" in record.result["stop_reason"] and not record.actions
    written = json.loads((tmp_path / "episode.json").read_text())
    assert written["result"]["stop"] == "simulator_fault" and written["settle"]["settled"] is False


def test_run_episode_prints_one_line_and_exits_1(faulty_physics, tmp_path):
    from conftest import run_cli

    result = run_cli("run_episode", "--objects", "10", "--seed", "1", "--out", tmp_path)
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "simulator failed" in lines[0] and "magnitude is too small" in lines[0]


def test_the_benchmarks_trial_records_the_fault_as_its_failure(cache, faulty_physics):
    """The trial task as the benchmark's workers run it (in this process, so that the fault
    reaches it): the trial is a record with its failure, not a crash."""
    from ge_drake.core.config import Config
    from ge_drake.planning.policy import DEFAULT_WEIGHTS
    from ge_drake.study.benchmark import Protocol, TrialTask

    task = TrialTask(Config(), Protocol("random", ("objects10",), trials=1), "baseline", str(DEFAULT_WEIGHTS))
    task.cache = cache
    trial = task.run(0)
    assert trial["failure"] == "simulator_fault" and trial["motions"] == 0 and not trial["success"]
    assert "magnitude is too small" in trial["stop_reason"]


def test_the_collectors_episode_records_the_fault_and_no_sample(cache, faulty_physics):
    from ge_drake.core.config import Config
    from ge_drake.learning.collection import CollectTask
    from ge_drake.learning.manifest import CollectOptions

    task = CollectTask(Config(), CollectOptions(), {})
    task.cache = cache
    episode = task.run(0)
    assert episode["stops"] == ["simulator_fault"] and episode["samples"] == [] and episode["settled"] is False
