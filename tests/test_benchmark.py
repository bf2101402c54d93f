"""The task benchmark: trials run, resume, and their figures are counted the way the paper's
metrics say (method_notes.md, Metrics)."""

import json
import math
import shutil

import numpy as np
import pytest

from conftest import run_cli
from ge_drake.core.config import Config
from ge_drake.core.scene_files import case_names, load_case
from ge_drake.perception.masks import mask_center
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe, visible_target
from ge_drake.sim.outcomes import ActionOutcome, Failure
from ge_drake.study.benchmark import DEFAULT_GI_DIR as GI_DIR
from ge_drake.study.benchmark import FAILURES, Protocol, TrialFailure, failure_of, jittered
from ge_drake.study.summary import figures
from test_recording import story_paths


def trial(success, motions, failure=None, actions=()):
    return {"success": success, "motions": motions, "failure": failure, "actions": list(actions)}


def grasp(lifted):
    return {"primitive": "grasp", "lifted_target": lifted, "outcome": "success" if lifted else "failed"}


def test_figures_count_both_motion_conventions_and_wilson_intervals():
    trials = [
        trial(True, 1, actions=[grasp(True)]),
        trial(True, 3, actions=[grasp(False), {"primitive": "push", "lifted_target": False}, grasp(True)]),
        trial(False, 5, "budget_spent", actions=[grasp(False)] * 5),
    ]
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


def test_failures_are_named_from_the_episode_records_fields():
    assert failure_of({"success": True}, [], 5) is None
    stopped = {"success": False, "stop": "action_stopped"}
    assert failure_of({**stopped, "stop_failure": "target_lifted_with_another"}, [], 5) == "target_lifted_with_another"
    assert failure_of({**stopped, "stop_failure": "simulator_fault"}, [], 5) == "simulator_fault"
    assert failure_of({"success": False, "stop": None}, [{"failure": "ik_failed"}], 5) == "ik_failure"
    no_target = {"success": False, "stop": "no_target_in_view"}
    assert failure_of(no_target, [{"target_left_workspace": True}], 5) == "target_out_of_workspace"
    assert failure_of(no_target, [{"target_left_workspace": False}], 5) == "no_target_in_view"
    assert failure_of({"success": False, "stop": "no_action"}, [], 5) == "no_action_left"
    assert failure_of({"success": False, "stop": None}, [{"failure": None}] * 5, 5) == "budget_spent"
    # Message text is for people: a record whose only clue is its text is not parsed.
    text_only = {"success": False, "stop_reason": "stopped: target_lifted_with_another: [2, 4]"}
    assert failure_of(text_only, [], 5) == "budget_spent"
    assert set(FAILURES) == {f.value for f in TrialFailure}


def test_an_outcomes_failure_is_a_field_and_its_reason_the_same_text_as_before():
    outcome = ActionOutcome("grasp", (10, 20), 0.0, "failed")
    assert outcome.reason == "" and outcome.to_json()["failure"] is None
    outcome.fail(Failure.HELD_SEVERAL_OBJECTS, "[2, 4]")
    outcome.left_workspace = [3, 12]
    record = outcome.to_json()
    assert record["failure"] == "held_several_objects" and record["left_workspace"] == [3, 12]
    assert record["reason"] == outcome.reason == "held_several_objects: [2, 4]"
    assert json.loads(json.dumps(record))["failure"] == "held_several_objects"


def test_trial_zero_is_the_scene_as_given_and_later_trials_are_jittered_within_bounds():
    spec = load_case(case_names()[0])
    assert jittered(spec, 0, 0.002, 0.03) is spec
    moved = jittered(spec, 3, 0.002, 0.03)
    assert moved.target_index == spec.target_index and len(moved.objects) == len(spec.objects)
    for a, b in zip(spec.objects, moved.objects):
        assert max(abs(a.p_WO[0] - b.p_WO[0]), abs(a.p_WO[1] - b.p_WO[1])) <= 0.002 and a.p_WO[2] == b.p_WO[2]
        assert abs(a.rpy_WO[2] - b.rpy_WO[2]) <= 0.03
    assert jittered(spec, 3, 0.002, 0.03).objects == moved.objects  # seeded


def test_random_protocol_jobs_number_cases_and_trials():
    protocol = Protocol("random", ("objects10", "objects20"), trials=3)
    assert protocol.jobs() == [0, 1, 2, 10000, 10001, 10002]
    assert len(protocol.scene(10001, Config()).objects) == 20


SMALL = [
    "run",
    "--protocol",
    "random",
    "--objects",
    "4",
    "--trials",
    "2",
    "--budget",
    "1",
    "--policy",
    "baseline",
    "--quiet",
]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """Two baseline trials of 4 objects, one motion each, on one worker: the run the tests of
    resuming, extending and refusing copy."""
    out = tmp_path_factory.mktemp("small_run")
    result = run_cli("benchmark", *SMALL, "--workers", "1", "--out", out)
    assert result.returncode == 0, result.stderr
    return out


def copy_of(run, tmp_path):
    shutil.copytree(run, tmp_path / "run")
    return tmp_path / "run"


def hand_wilson(successes: int, n: int) -> tuple[float, float]:
    """The Wilson score interval from its formula (95%: z the normal's 97.5% quantile)."""
    from statistics import NormalDist

    z = NormalDist().inv_cdf(0.975)
    center = (successes + z * z / 2) / (n + z * z)
    half = z * math.sqrt(successes * (n - successes) / n + z * z / 4) / (n + z * z)
    return center - half, center + half


def test_a_small_run_reports_what_its_trial_log_holds_and_a_rerun_runs_nothing(small_run, tmp_path):
    """summary.json recomputed from trials.jsonl by hand (successes, motions per success, the
    Wilson interval); the same command again writes no line; `report` prints the same row."""
    records = [json.loads(line) for line in (small_run / "baseline" / "trials.jsonl").read_text().splitlines()]
    results = [r["result"] for r in records]
    assert sorted(r["trial"] for r in results) == [0, 1] and all(r["ok"] for r in records)
    wins = [r for r in results if r["success"]]
    block = json.loads((small_run / "summary.json").read_text())["policies"]["baseline"]["all"]
    assert block["trials"] == 2 and block["successes"] == len(wins)
    assert block["sr"] == pytest.approx(len(wins) / 2)
    assert (block["sr_low"], block["sr_high"]) == pytest.approx(hand_wilson(len(wins), 2), abs=1e-9)
    if wins:
        assert block["motions_per_success"] == pytest.approx(np.mean([r["motions"] for r in wins]))
    assert block["strikes_on_descent"] == sum(a["struck_on_descent"] for r in results for a in r["actions"])
    assert (small_run / "success_rates.png").stat().st_size > 1000
    run = copy_of(small_run, tmp_path)
    lines = (run / "baseline" / "trials.jsonl").read_text()
    assert run_cli("benchmark", *SMALL, "--workers", "1", "--out", run).returncode == 0
    assert (run / "baseline" / "trials.jsonl").read_text() == lines
    report = run_cli("benchmark", "report", run)
    low, high = hand_wilson(len(wins), 2)
    row = f"| baseline | all | 2 | {50 * len(wins):.1f} [{100 * low:.1f}, {100 * high:.1f}] |"
    assert report.returncode == 0 and row in report.stdout, report.stdout


def without_timings(record: dict) -> dict:
    """A trial's record less what depends on the machine and the process: wall times, the worker."""
    if isinstance(record, dict):
        return {k: without_timings(v) for k, v in record.items() if k not in ("wall_s", "worker")}
    if isinstance(record, list):
        return [without_timings(v) for v in record]
    return record


def test_a_trial_gives_the_same_record_in_another_process(small_run, tmp_path):
    """The same two trials again in another worker process: the same records, field for field,
    but for the timings."""
    result = run_cli("benchmark", *SMALL, "--workers", "1", "--out", tmp_path / "again")
    assert result.returncode == 0, result.stderr

    def records(run):
        rows = [json.loads(line) for line in (run / "baseline" / "trials.jsonl").read_text().splitlines()]
        return sorted((without_timings(r) for r in rows), key=lambda r: r["job"])

    first, again = records(small_run), records(tmp_path / "again")
    assert len(first) == 2 and first == again


def test_two_policies_logs_hold_the_same_scenes_trial_by_trial(small_run, tmp_path):
    """Paired trials: a second policy run into the same folder plays each job on the scene the
    first played (the same objects, initial and settled poses: `scene_sha256` in both logs)."""
    run_dir = copy_of(small_run, tmp_path)
    other = [a if a != "baseline" else "sct" for a in SMALL]
    assert run_cli("benchmark", *other, "--workers", "1", "--out", run_dir).returncode == 0

    def scenes(policy):
        rows = [json.loads(line)["result"] for line in (run_dir / policy / "trials.jsonl").read_text().splitlines()]
        return {r["trial"]: (r["scene"], r["target_index"], r["scene_sha256"]) for r in rows}

    baseline, sct = scenes("baseline"), scenes("sct")
    assert sorted(baseline) == [0, 1] and baseline == sct
    assert len({digest for _, _, digest in baseline.values()}) == 2, "two trials, two scenes"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--objects", "abc"], "--objects"),
        (["--trials", "0"], "--trials"),
        (["--protocol", "files"], "--files"),
        (["--protocol", "gi", "--cases-dir", "/nonexistent"], "--cases-dir"),
        (["--policy", "ge", "--weights", "/nonexistent"], "not found"),
    ],
)
def test_bad_input_is_refused_with_one_line(tmp_path, args, message):
    result = run_cli("benchmark", "run", "--out", tmp_path / "o", *args)
    assert result.returncode == 2 and message in result.stderr and len(result.stderr.strip().splitlines()) == 1, (
        result.stderr
    )


def test_a_random_trial_whose_drawn_target_ends_buried_gets_one_in_view(cache):
    """Seed 520007 (trial 7 of the 20-object protocol) buries its drawn target in the drop."""
    spec = Protocol("random", ("objects20",), trials=8).scene(7, Config())
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    assert mask_center(observe(station, spec).target_mask) is None
    chosen = visible_target(station, spec, np.random.default_rng([7, 1]))
    assert chosen.target_index != spec.target_index
    assert mask_center(observe(station, chosen).target_mask) is not None


def test_wilson_interval_against_hand_computed_values():
    """Wilson score interval, z = 1.96: values worked by hand (and method_notes' 240-trial figure)."""
    from ge_drake.study.stats import wilson_interval

    assert wilson_interval(2, 4) == pytest.approx((0.15004, 0.84996), abs=1e-4)
    assert wilson_interval(95, 100) == pytest.approx((0.88825, 0.97846), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-4)
    assert wilson_interval(228, 240) == pytest.approx((0.915, 0.971), abs=5e-4)  # "about [91.5, 97.1]"


def test_worker_memory_is_summarised_per_process_first_and_last_trial():
    from ge_drake.study.summary import memory_of, motions_histogram

    records = [
        {"worker": {"pid": 1, "rss_mb": 600.0}},
        {"worker": {"pid": 2, "rss_mb": 610.0}},
        {"worker": {"pid": 1, "rss_mb": 630.0}},
        {"ok": False},
        {"worker": {"pid": 1, "rss_mb": 640.0}},
    ]
    memory = memory_of(records)
    assert memory["max_growth_mb"] == 40.0 and memory["max_trials_per_worker"] == 3
    assert {w["pid"]: (w["rss_first_mb"], w["rss_last_mb"]) for w in memory["workers"]} == {
        1: (600.0, 640.0),
        2: (610.0, 610.0),
    }
    trials = [trial(True, 1), trial(True, 3), trial(True, 1), trial(False, 5, "budget_spent")]
    assert motions_histogram(trials, 5) == {"1": 2, "2": 0, "3": 1, "4": 0, "5": 0, "failed": 1}


def recorded_command_types(html: str) -> list[bytes]:
    """The Meshcat commands embedded in a StaticHtml page (msgpack, base64): their type strings."""
    import base64
    import re

    payloads = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [re.search(rb"type.([a-z_]+)", base64.b64decode(p)[:40]).group(1) for p in payloads]


@pytest.mark.skipif(not GI_DIR.is_dir(), reason=f"the peer cases are not here ({GI_DIR})")
def test_a_failed_trial_keeps_a_meshcat_recording(tmp_path):
    """One baseline motion on a grasping-invisible case cannot lift the target: the trial fails
    and its recording (with the animation) is kept beside the log."""
    preset = sorted(GI_DIR.glob("*.txt"))[0]
    result = run_cli(
        "benchmark",
        "run",
        "--protocol",
        "files",
        "--files",
        preset,
        "--trials",
        "1",
        "--budget",
        "1",
        "--policy",
        "baseline",
        "--workers",
        "1",
        "--quiet",
        "--record-failures",
        "--out",
        tmp_path,
    )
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


def test_a_run_refuses_trials_made_with_other_policy_settings(small_run, tmp_path):
    """A policy whose settings changed since its trials ran is refused, not mixed in."""
    from ge_drake.planning.policy import policy_settings

    run_dir = copy_of(small_run, tmp_path)
    run = json.loads((run_dir / "run.json").read_text())
    assert run["policy_settings"]["baseline"] == policy_settings("baseline")
    run["policy_settings"]["baseline"]["clearance_m"] = 0.5
    (run_dir / "run.json").write_text(json.dumps(run))
    again = run_cli("benchmark", *SMALL, "--workers", "1", "--out", run_dir)
    assert again.returncode == 2 and "other policy settings" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1


def test_a_run_extends_to_more_trials_and_refuses_another_protocol(small_run, tmp_path):
    """--trials 2 then --trials 3 on the same folder: only the new trial runs; another budget is refused."""
    run_dir = copy_of(small_run, tmp_path)
    first = (run_dir / "baseline" / "trials.jsonl").read_text().splitlines()
    more = [a if a != "2" else "3" for a in SMALL]
    assert run_cli("benchmark", *more, "--workers", "1", "--out", run_dir).returncode == 0
    lines = (run_dir / "baseline" / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 3 and lines[:2] == first and json.loads(lines[2])["result"]["trial"] == 2
    assert json.loads((run_dir / "run.json").read_text())["protocol"]["trials"] == 3
    budget = [a if a != "1" else "3" for a in more]
    refused = run_cli("benchmark", *budget, "--workers", "1", "--out", run_dir)
    assert refused.returncode == 2 and "another protocol" in refused.stderr


def test_the_novel_protocol_mixes_blocks_and_meshes_and_aims_at_a_mesh():
    from pathlib import Path

    from ge_drake.core.scene_files import mesh_folder

    meshes = mesh_folder(Path(__file__).parent / "data" / "meshes")
    protocol = Protocol("novel", ("objects10",), trials=4, meshes=meshes)
    for job in protocol.jobs():
        spec = protocol.scene(job, Config())
        assert len(spec.objects) == 10 and sum(o.shape.startswith("mesh:") for o in spec.objects) == 5
        assert spec.target.shape.startswith("mesh:") and spec.target.label != "block"


def test_a_run_written_before_a_protocol_field_existed_resumes(small_run, tmp_path):
    """Table I's run.json predates `Protocol.meshes`: its exact command resumes it, runs nothing."""
    run_dir = copy_of(small_run, tmp_path)
    run = json.loads((run_dir / "run.json").read_text())
    del run["protocol"]["meshes"]
    (run_dir / "run.json").write_text(json.dumps(run))
    lines = (run_dir / "baseline" / "trials.jsonl").read_text()
    again = run_cli("benchmark", *SMALL, "--workers", "1", "--out", run_dir)
    assert again.returncode == 0, again.stderr
    assert (run_dir / "baseline" / "trials.jsonl").read_text() == lines


def test_a_resume_after_the_weights_changed_on_disk_is_refused(small_run, tmp_path):
    """Issue 31: the run records its weights' digest; the same command after the weights file
    changed is refused with one line, and with the same bytes elsewhere it resumes. (The run's
    default weights follow its camera: the d415's.)"""
    from ge_drake.planning.policy import D415_WEIGHTS

    run_dir = copy_of(small_run, tmp_path)
    same, changed = tmp_path / "same", tmp_path / "changed"
    shutil.copytree(D415_WEIGHTS, same)
    shutil.copytree(D415_WEIGHTS, changed)
    weights = changed / "push" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-2] + b"\0\0")  # one tensor's last value changed
    before = (run_dir / "baseline" / "trials.jsonl").read_text()
    refused = run_cli("benchmark", *SMALL, "--workers", "1", "--weights", changed, "--out", run_dir)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert "another protocol, weights or configuration" in refused.stderr
    assert run_cli("benchmark", *SMALL, "--workers", "1", "--weights", same, "--out", run_dir).returncode == 0
    assert (run_dir / "baseline" / "trials.jsonl").read_text() == before


def test_the_benchmark_runs_the_d415_camera_and_its_weights_by_default(small_run):
    """Issue 28: a benchmark's planner sees what a real camera gives unless told otherwise, and
    its evaluators are the ones trained on that camera's frames."""
    run = json.loads((small_run / "run.json").read_text())
    assert run["config"]["camera"]["model"] == "d415"
    assert run["weights"].endswith("fast-d415")
