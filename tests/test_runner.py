"""The long-job runner: durable results, resume, a failing job recorded, a dying worker survived,
a Ray run whose driver is killed."""

import json
import os
import signal
from pathlib import Path

import pytest

from ge_drake.core.jobs import ResultLog, run_jobs
from processes import started, wait_until, wait_until_gone


class Squares:
    """Job k: k squared; job 3 raises; job 5, with `die`, kills its worker process."""

    identity = "squares"

    def __init__(self, die: bool = False) -> None:
        self.die = die

    def setup(self) -> None:
        self.ready = True

    def run(self, job: int):
        assert self.ready
        if job == 3:
            raise ValueError("three is not allowed")
        if job == 5 and self.die:
            os._exit(7)
        return job * job


def test_results_are_durable_a_failing_job_is_recorded_and_a_rerun_skips_finished_jobs(tmp_path):
    log = ResultLog(tmp_path / "log.jsonl")
    records = run_jobs(Squares(), range(6), log, workers=2)
    assert {k: r.get("result") for k, r in records.items() if r["ok"]} == {0: 0, 1: 1, 2: 4, 4: 16, 5: 25}
    assert not records[3]["ok"] and records[3]["error"].startswith("ValueError: three is not allowed")
    seen = []
    run_jobs(Squares(), range(8), log, workers=1, on_record=seen.append)
    assert sorted(r["job"] for r in seen) == [6, 7]  # only the new ones ran


def test_a_line_cut_short_by_a_kill_is_ignored_and_its_job_runs_again(tmp_path):
    log = ResultLog(tmp_path / "log.jsonl")
    run_jobs(Squares(), range(3), log, workers=1)
    with open(log.path, "a") as f:
        f.write('{"job": 9, "ok": tr')  # the record a SIGKILL interrupted
    assert set(log.records()) == {0, 1, 2}
    run_jobs(Squares(), [9], log, workers=1)
    assert log.records()[9]["result"] == 81
    assert all(json.loads(line) for line in log.path.read_text().splitlines()[:3])


def test_a_worker_that_dies_takes_only_its_own_job_with_it(tmp_path):
    log = ResultLog(tmp_path / "log.jsonl")
    records = run_jobs(Squares(die=True), range(8), log, workers=2)
    assert not records[5]["ok"] and records[5]["error"].startswith("WorkerDied")
    assert all(records[k]["ok"] for k in (0, 1, 2, 4, 6, 7)) and records[7]["result"] == 49


def test_stop_ends_the_run_once_the_jobs_in_flight_finish(tmp_path):
    log = ResultLog(tmp_path / "log.jsonl")
    records = run_jobs(Squares(), range(100), log, workers=1, stop=lambda: len(log.records()) >= 4)
    assert len(records) == 4


def test_a_ray_driver_killed_mid_run_leaves_no_process_and_its_log_resumes(tmp_path):
    """Issue 31 on Ray: the driver of a local Ray cluster SIGKILLed with jobs in flight leaves no
    process of its session alive 5 s later (Ray's own agents outlived it before `core.reaper`);
    what Ray finished is in the log, a failing job recorded as failed, and the process pool
    resumes the rest to the same results."""
    pytest.importorskip("ray", reason="the cluster extra is not installed (pip install -e .[cluster])")
    log = tmp_path / "ray.jsonl"
    driver = started(Path(__file__).with_name("ray_driver.py"), log, 12)
    wait_until(lambda: len(ResultLog(log).records()) >= 4, driver, 120)
    assert driver.poll() is None, driver.stderr.read()
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait(timeout=30)
    assert wait_until_gone(driver.pid, 5) == [], "a process of the Ray run outlived its SIGKILLed driver"
    done_on_ray = ResultLog(log).records()
    assert 4 <= len(done_on_ray) < 12, "the kill came after the last job: nothing was left to resume"
    from ray_driver import SlowSquares

    records = run_jobs(SlowSquares(), range(12), ResultLog(log), workers=1)
    assert {k: r["result"] for k, r in records.items() if r["ok"]} == {k: k * k for k in range(12) if k != 3}
    assert records[3]["error"].startswith("ValueError: three is not allowed")


class Recycled(Squares):
    jobs_per_worker = 2  # a task that leaks per job asks for a fresh worker this often

    def run(self, job: int):
        return os.getpid()


def test_a_worker_is_replaced_after_the_jobs_its_task_allows(tmp_path):
    """`jobs_per_worker`: no worker runs more jobs than that (the benchmark's mesh protocols
    leak a station per trial in pydrake); the runs still finish every job."""
    records = run_jobs(Recycled(), range(5), ResultLog(tmp_path / "log.jsonl"), workers=1)
    pids = [records[k]["result"] for k in range(5)]
    assert max(pids.count(p) for p in pids) <= 2 and len(set(pids)) >= 3
