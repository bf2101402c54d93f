"""The task benchmark: trials run, resume, and their figures are counted the way the paper's
metrics say (method_notes.md, Metrics)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from ge_drake.benchmark import DEFAULT_GI_DIR as GI_DIR, Protocol, failure_of, figures, jittered, left_workspace
from ge_drake.config import Config
from ge_drake.episode import observe, prepare_scene
from ge_drake.perception import mask_centre
from ge_drake.station import StationCache
from ge_drake.study import visible_target
from ge_drake.scene import case_names, load_case
from test_recording import story_paths


def trial(success, motions, failure=None, actions=()):
    return {"success": success, "motions": motions, "failure": failure, "actions": list(actions)}


def grasp(lifted):
    return {"primitive": "grasp", "lifted_target": lifted, "outcome": "success" if lifted else "failed"}


def test_figures_count_both_motion_conventions_and_wilson_intervals():
    trials = [trial(True, 1, actions=[grasp(True)]), trial(True, 3, actions=[grasp(False), {"primitive": "push",
                                                                                         "lifted_target": False},
                                                                         grasp(True)]),
              trial(False, 5, "budget_spent", actions=[grasp(False)] * 5)]
    f = figures(trials, budget=5, crashed=1)
    assert f["trials"] == 4 and f["successes"] == 2 and f["sr"] == 0.5
    assert f["sr_low"] < 0.5 < f["sr_high"]
    assert f["motions_per_success"] == 2.0
    assert f["motions_all"] == (1 + 3 + 5 + 5) / 4  # the crashed trial counts at the budget too
    assert f["grasp_success"] == pytest.approx(2 / 8)  # 8 grasps, 2 lifted an object alone
    assert f["failures"] == {"budget_spent": 1, "crashed": 1}
    assert f["strikes_on_descent"] == 0
    trials[2]["actions"][0] = {**grasp(False), "struck_on_descent": True}
    assert figures(trials, budget=5)["strikes_on_descent"] == 1


def test_failures_are_named_from_the_episode_record():
    assert failure_of({"success": True}, [], 5) is None
    assert failure_of({"success": False, "stop_reason": "stopped: target_lifted_with_another: [2, 4]"}, [], 5) \
        == "target_lifted_with_another"
    assert failure_of({"success": False, "stop_reason": "no_action: the policy found no target in view"},
                      [{"target_left_workspace": True}], 5) == "target_out_of_workspace"
    assert failure_of({"success": False, "stop_reason": "no_action: the policy found no target in view"},
                      [{"target_left_workspace": False}], 5) == "no_target_in_view"
    assert failure_of({"success": False, "stop_reason": None}, [{"reason": ""}] * 5, 5) == "budget_spent"
    assert left_workspace("object_left_workspace: [3, 12]") == [3, 12] and left_workspace("") == []


def test_trial_zero_is_the_scene_as_given_and_later_trials_are_jittered_within_bounds():
    spec = load_case(case_names()[0])
    assert jittered(spec, 0, 0.002, 0.03) is spec
    moved = jittered(spec, 3, 0.002, 0.03)
    assert moved.target_index == spec.target_index and len(moved.objects) == len(spec.objects)
    for a, b in zip(spec.objects, moved.objects):
        assert max(abs(a.p_WO[0] - b.p_WO[0]), abs(a.p_WO[1] - b.p_WO[1])) <= 0.002 and a.p_WO[2] == b.p_WO[2]
        assert abs(a.rpy_WO[2] - b.rpy_WO[2]) <= 0.03
    assert jittered(spec, 3, 0.002, 0.03).objects == moved.objects  # seeded


def test_random_protocol_trials_are_the_same_scenes_for_every_policy():
    protocol = Protocol("random", ("objects10", "objects20"), trials=3)
    assert protocol.jobs() == [0, 1, 2, 10000, 10001, 10002]
    a, b = protocol.scene(10001, Config()), protocol.scene(10001, Config())
    assert len(a.objects) == 20 and a.objects == b.objects


def test_a_small_run_resumes_and_reports(tmp_path):
    """Two baseline trials of 4 objects, one motion each; rerun: nothing runs again."""
    command = [sys.executable, "-m", "ge_drake.benchmark", "run", "--protocol", "random", "--objects", "4",
               "--trials", "2", "--budget", "1", "--policy", "baseline", "--workers", "1", "--quiet",
               "--out", str(tmp_path)]
    first = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    block = summary["policies"]["baseline"]["all"]
    assert block["trials"] == 2 and 0 <= block["successes"] <= 2
    assert (tmp_path / "success_rates.png").stat().st_size > 1000
    lines = (tmp_path / "baseline" / "trials.jsonl").read_text().splitlines()
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and (tmp_path / "baseline" / "trials.jsonl").read_text().splitlines() == lines
    report = subprocess.run([sys.executable, "-m", "ge_drake.benchmark", "report", str(tmp_path)],
                            capture_output=True, text=True, timeout=120)
    assert report.returncode == 0 and "| baseline | all | 2 |" in report.stdout


@pytest.mark.parametrize("args, message", [
    (["--objects", "abc"], "--objects"), (["--trials", "0"], "--trials"),
    (["--protocol", "files"], "--files"), (["--protocol", "gi", "--cases-dir", "/nonexistent"], "--cases-dir"),
    (["--policy", "ge", "--weights", "/nonexistent"], "not found"),
])
def test_bad_input_is_refused_with_one_line(tmp_path, args, message):
    result = subprocess.run([sys.executable, "-m", "ge_drake.benchmark", "run", "--out", str(tmp_path / "o"), *args],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and message in result.stderr and len(result.stderr.strip().splitlines()) == 1, \
        result.stderr


def test_a_random_trial_whose_drawn_target_ends_buried_gets_one_in_view():
    """Seed 520007 (trial 7 of the 20-object protocol) buries its drawn target in the drop."""
    spec = Protocol("random", ("objects20",), trials=8).scene(7, Config())
    station = StationCache(Config()).for_scene(spec)
    prepare_scene(station, spec)
    assert mask_centre(observe(station, spec).target_mask) is None
    chosen = visible_target(station, spec, np.random.default_rng([7, 1]))
    assert chosen.target_index != spec.target_index
    assert mask_centre(observe(station, chosen).target_mask) is not None


def test_wilson_interval_against_hand_computed_values():
    """Wilson score interval, z = 1.96: values worked by hand (and method_notes' 240-trial figure)."""
    from ge_drake.stats import wilson_interval
    assert wilson_interval(2, 4) == pytest.approx((0.15004, 0.84996), abs=1e-4)
    assert wilson_interval(95, 100) == pytest.approx((0.88825, 0.97846), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-4)
    assert wilson_interval(228, 240) == pytest.approx((0.915, 0.971), abs=5e-4)  # "about [91.5, 97.1]"


def test_worker_memory_is_summarised_per_process_first_and_last_trial():
    from ge_drake.benchmark import memory_of, motions_histogram
    records = [{"worker": {"pid": 1, "rss_mb": 600.0}}, {"worker": {"pid": 2, "rss_mb": 610.0}},
               {"worker": {"pid": 1, "rss_mb": 630.0}}, {"ok": False}, {"worker": {"pid": 1, "rss_mb": 640.0}}]
    memory = memory_of(records)
    assert memory["max_growth_mb"] == 40.0 and memory["max_trials_per_worker"] == 3
    assert {w["pid"]: (w["rss_first_mb"], w["rss_last_mb"]) for w in memory["workers"]} == {1: (600.0, 640.0),
                                                                                            2: (610.0, 610.0)}
    trials = [trial(True, 1), trial(True, 3), trial(True, 1), trial(False, 5, "budget_spent")]
    assert motions_histogram(trials, 5) == {"1": 2, "2": 0, "3": 1, "4": 0, "5": 0, "failed": 1}


def recorded_command_types(html: str) -> list[bytes]:
    """The Meshcat commands embedded in a StaticHtml page (msgpack, base64): their type strings."""
    import base64
    import re
    payloads = re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)', html)
    return [re.search(rb"type.([a-z_]+)", base64.b64decode(p)[:40]).group(1) for p in payloads]


@pytest.mark.skipif(not GI_DIR.is_dir(), reason=f"the peer cases are not here ({GI_DIR})")
def test_a_failed_trial_keeps_a_meshcat_recording(tmp_path):
    """One baseline motion on a grasping-invisible case cannot lift the target: the trial fails
    and its recording (with the animation) is kept beside the log."""
    preset = sorted(GI_DIR.glob("*.txt"))[0]
    result = subprocess.run([sys.executable, "-m", "ge_drake.benchmark", "run", "--protocol", "files", "--files",
                             str(preset), "--trials", "1", "--budget", "1", "--policy", "baseline", "--workers", "1",
                             "--quiet", "--record-failures", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    (record,) = [json.loads(line) for line in (tmp_path / "baseline" / "trials.jsonl").read_text().splitlines()]
    assert not record["result"]["success"] and record["result"]["recording"] == f"{preset.stem}_trial000.html"
    html = (tmp_path / "baseline" / "failures" / record["result"]["recording"]).read_text()
    types = recorded_command_types(html)
    assert b"set_animation" in types and types.count(b"set_object") > 10
    assert {"/drake/story/target", "/drake/story/label_01"} <= story_paths(html), "the recording tells the story"
    summary = json.loads((tmp_path / "summary.json").read_text())["policies"]["baseline"]
    assert summary["memory"]["workers"][0]["rss_last_mb"] > 100 and summary["motions_histogram"]["failed"] == 1
    assert (tmp_path / "motions_histogram.png").stat().st_size > 1000


def test_a_run_refuses_trials_made_with_other_policy_settings(tmp_path):
    """A policy whose settings changed since its trials ran is refused, not mixed in."""
    from ge_drake.policy import policy_settings
    command = [sys.executable, "-m", "ge_drake.benchmark", "run", "--protocol", "random", "--objects", "4",
               "--trials", "1", "--budget", "1", "--policy", "baseline", "--workers", "1", "--quiet",
               "--out", str(tmp_path)]
    assert subprocess.run(command, capture_output=True, text=True, timeout=600).returncode == 0
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["policy_settings"]["baseline"] == policy_settings("baseline")
    run["policy_settings"]["baseline"]["clearance_m"] = 0.5
    (tmp_path / "run.json").write_text(json.dumps(run))
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "other policy settings" in again.stderr and "Traceback" not in again.stderr


def test_a_run_extends_to_more_trials_and_refuses_another_protocol(tmp_path):
    """--trials 1 then --trials 2 on the same folder: only the new trial runs; another budget is refused."""
    def command(trials, budget="1"):
        return [sys.executable, "-m", "ge_drake.benchmark", "run", "--protocol", "random", "--objects", "4",
                "--trials", trials, "--budget", budget, "--policy", "baseline", "--workers", "1", "--quiet",
                "--out", str(tmp_path)]
    assert subprocess.run(command("1"), capture_output=True, text=True, timeout=600).returncode == 0
    first = (tmp_path / "baseline" / "trials.jsonl").read_text().splitlines()
    assert subprocess.run(command("2"), capture_output=True, text=True, timeout=600).returncode == 0
    lines = (tmp_path / "baseline" / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 2 and lines[0] == first[0] and json.loads(lines[1])["result"]["trial"] == 1
    assert json.loads((tmp_path / "run.json").read_text())["protocol"]["trials"] == 2
    refused = subprocess.run(command("2", budget="3"), capture_output=True, text=True, timeout=600)
    assert refused.returncode == 2 and "another protocol" in refused.stderr


def test_the_novel_protocol_mixes_blocks_and_meshes_and_aims_at_a_mesh():
    from pathlib import Path
    from ge_drake.scene import mesh_folder
    meshes = mesh_folder(Path(__file__).parent / "data" / "meshes")
    protocol = Protocol("novel", ("objects10",), trials=4, meshes=meshes)
    for job in protocol.jobs():
        spec = protocol.scene(job, Config())
        assert len(spec.objects) == 10 and sum(o.shape.startswith("mesh:") for o in spec.objects) == 5
        assert spec.target.shape.startswith("mesh:") and spec.target.label != "block"
    assert protocol.scene(2, Config()).objects == protocol.scene(2, Config()).objects  # paired across policies


def test_a_run_written_before_a_protocol_field_existed_resumes(tmp_path):
    """Table I's run.json predates `Protocol.meshes`: its exact command resumes it, runs nothing."""
    command = [sys.executable, "-m", "ge_drake.benchmark", "run", "--protocol", "random", "--objects", "4",
               "--trials", "1", "--budget", "1", "--policy", "baseline", "--workers", "1", "--quiet",
               "--out", str(tmp_path)]
    assert subprocess.run(command, capture_output=True, text=True, timeout=600).returncode == 0
    run = json.loads((tmp_path / "run.json").read_text())
    del run["protocol"]["meshes"]
    (tmp_path / "run.json").write_text(json.dumps(run))
    lines = (tmp_path / "baseline" / "trials.jsonl").read_text()
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "baseline" / "trials.jsonl").read_text() == lines
