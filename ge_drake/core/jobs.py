"""One runner for long jobs (data collection, the task benchmark): jobs keyed by an integer id,
each result appended durably to a JSON-lines log as it finishes, so that a rerun of the same
command skips what is done, and a job that raises is recorded with its reason without stopping
the run.

A job is `task.run(job_id)` on a `Task`: a picklable object whose `setup()` runs once per worker
process (a worker builds its one station there) and whose `run` depends on nothing but the job
id, so that the results are the same on one worker, on two, or on a Ray cluster. Locally, jobs
run in a pool of spawned processes (`workers`); with `ray_address` ("auto", an address, or
"local" for a Ray instance started here) they run as Ray tasks. A worker process that dies
(a segfault in a simulator, say) takes its in-flight jobs with it: they are retried once in a
fresh pool, and recorded as crashed if they kill it again.

Log lines: {"job": id, "ok": true, "result": ..., "wall_s": s} or {"job": id, "ok": false,
"error": "ExceptionType: message", "wall_s": s}. A line cut short by a kill is ignored (and its
job run again).

Signals: a worker never outlives the run that started it (Linux: the parent-death signal,
`prctl(PR_SET_PDEATHSIG)`; elsewhere a thread watching the parent's pid), so a SIGKILLed run
leaves no process behind. Workers ignore SIGINT (a terminal's Ctrl-C reaches the whole process
group): the driver decides. On SIGINT or SIGTERM the driver abandons the jobs in flight (their
workers are killed; they run again on resume), leaves every finished record on disk (a record
being written is finished first) and raises `Interrupted`, which the commands turn into one line
and exit code 128 + the signal's number (130, 143).
"""

from __future__ import annotations

import functools
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Protocol

from ge_drake.core.reaper import start_reaper
from ge_drake.core.signals import (
    LIBC,
    RunStopped,
    WriteFailed,
    die_with_parent,
    interrupts_raised,
    naming,
    signals_deferred,
)
from ge_drake.core.timing import Stopwatch


class Task(Protocol):
    identity: str  # a description of what the task computes (its configuration): equal tasks, equal results
    # Optional attribute `jobs_per_worker` (int): a local pool's worker is replaced by a fresh
    # one after that many jobs (a task that leaks per job; None or absent: never).

    def setup(self) -> None: ...

    def run(self, job_id: int) -> Any: ...


class ResultLog:
    """The append-only results file: one JSON line per finished job, flushed and fsynced."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def records(self) -> dict[int, dict[str, Any]]:
        """The finished jobs' records by id (the last record of a job wins)."""
        if not self.path.exists():
            return {}
        found: dict[int, dict[str, Any]] = {}
        with open(self.path, "rb") as f:
            for line in f:
                try:
                    record = json.loads(line)
                except (json.JSONDecodeError, UnicodeDecodeError):
                    continue  # a line cut short by a kill: its job runs again
                if isinstance(record, dict) and isinstance(record.get("job"), int):
                    found[record["job"]] = record
        return found

    def append(self, record: dict[str, Any]) -> None:
        """One record, whole or not at all: a write that fails (no space left) is cut back to
        the last whole line before the error goes on, naming the log (a write on an open file
        fails naming no file)."""
        with signals_deferred():  # an interrupt waits for the line to be whole on disk
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._end_with_newline()
            size = self.path.stat().st_size if self.path.exists() else 0
            try:
                with open(self.path, "a") as f:
                    f.write(json.dumps(record, separators=(",", ":")) + "\n")
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as error:
                self._cut_back_to(size)
                raise naming(error, self.path) from error

    def _cut_back_to(self, size: int) -> None:
        try:
            os.truncate(self.path, size)
        except OSError:
            pass  # the partial line, if any, is skipped by `records` and ended by the next append

    def _end_with_newline(self) -> None:
        """After a kill mid-line, start the next record on a line of its own."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return
        with open(self.path, "rb+") as f:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")


# ------------------------------------------------------------------ the worker side
_WORKER_TASK: Task | None = None


def _init_worker(task: Task, parent_pid: int) -> None:
    global _WORKER_TASK
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver decides what an interrupt does
    _WORKER_TASK = task
    task.setup()


def _run_in_worker(job_id: int) -> dict[str, Any]:
    return _execute(_WORKER_TASK, job_id)


def _execute(task: Task, job_id: int) -> dict[str, Any]:
    clock = Stopwatch()
    try:
        result = task.run(job_id)
    except Exception as error:  # one job's failure is its record, not the run's end
        last = traceback.extract_tb(error.__traceback__)[-1]
        return {
            "job": job_id,
            "ok": False,
            "wall_s": clock.elapsed_s,
            "error": f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''} "
            f"(at {Path(last.filename).name}:{last.lineno})",
        }
    release_free_memory()
    return {
        "job": job_id,
        "ok": True,
        "result": result,
        "wall_s": clock.elapsed_s,
        "worker": {"pid": os.getpid(), "rss_mb": resident_mb()},
    }


def release_free_memory() -> None:
    """Hands the allocator's free pages back to the system after each job: torch's varying
    candidate batches left a GE-Grasp worker's heap fragmented, growing by tens of MB over tens
    of trials though nothing stayed alive (glibc's malloc_trim; a no-op elsewhere)."""
    if LIBC is not None and hasattr(LIBC, "malloc_trim"):
        LIBC.malloc_trim(0)


def resident_mb() -> float | None:
    """The process's resident set size now (MB), None where /proc is not there: each record
    carries it, so that a run shows whether a worker's memory stays flat."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


# ------------------------------------------------------------------ the driver side
def run_jobs(
    task: Task,
    jobs: Iterable[int],
    log: ResultLog,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> dict[int, dict[str, Any]]:
    """Runs the jobs not yet in `log`, appending each record as it finishes, and calls
    `on_record` with it; `stop()` (checked after each record) ends the run early, once the jobs
    in flight have finished. Returns every record in the log."""
    jobs = list(jobs)
    done = log.records()
    todo = [j for j in jobs if j not in done]
    if todo and not (stop is not None and stop()):
        try:
            with interrupts_raised():
                if ray_address is not None:
                    _run_ray(task, todo, log, ray_address, workers, on_record, stop)
                else:
                    _run_local(task, todo, log, workers, on_record, stop)
        except RunStopped as stopped:  # interrupted, or the log cannot be written: say how far it got
            finished = log.records()
            stopped.done, stopped.total = sum(j in finished for j in jobs), len(jobs)
            raise
    return log.records()


def _record(log: ResultLog, record: dict[str, Any], on_record) -> None:
    try:
        log.append(record)
    except OSError as error:  # no space left, a folder made read-only: stop, keep what is done
        raise WriteFailed(error) from None
    if on_record is not None:
        on_record(record)


def _run_local(task: Task, todo: list[int], log: ResultLog, workers: int, on_record, stop) -> None:
    pending = deque(todo)
    while pending:
        suspects = _run_pool(task, pending, log, workers, on_record, stop)
        # The jobs in flight when a worker died: each alone in a fresh worker, so that only the
        # one that kills it again is recorded as crashed.
        for job in suspects:
            if _run_pool(task, deque([job]), log, 1, on_record, None):
                _record(
                    log,
                    {
                        "job": job,
                        "ok": False,
                        "wall_s": 0.0,
                        "error": "WorkerDied: the worker process running it died (twice)",
                    },
                    on_record,
                )
        if stop is not None and stop():
            return


def _run_pool(task: Task, pending: deque, log: ResultLog, workers: int, on_record, stop) -> list[int]:
    """Runs jobs from `pending` (taken off as they are submitted) until it is empty or `stop()`;
    returns the jobs in flight if a worker process died (their records are not written)."""
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no forked Drake state
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_init_worker,
        initargs=(task, os.getpid()),
        max_tasks_per_child=getattr(task, "jobs_per_worker", None),
    )
    in_flight: dict = {}
    try:
        while True:
            while pending and len(in_flight) < workers and not (stop is not None and stop()):
                job = pending.popleft()
                try:
                    in_flight[pool.submit(_run_in_worker, job)] = job
                except BrokenProcessPool:  # the pool broke since the last wait: not this job's doing
                    pending.appendleft(job)
                    raise
            if not in_flight:
                return []
            finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
            for future in finished:
                record = future.result()  # raises BrokenProcessPool if a worker died
                del in_flight[future]
                _record(log, record, on_record)
    except BrokenProcessPool:
        return sorted(in_flight.values())
    except BaseException:  # interrupted, or the log cannot be written
        _kill_workers(pool)  # the jobs in flight are abandoned: they run again on resume
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    # The executor has no public way to stop a running job; its worker processes are known.
    for process in list((pool._processes or {}).values()):
        if process.is_alive():
            process.kill()


def _run_ray(task: Task, todo: list[int], log: ResultLog, address: str, workers: int, on_record, stop) -> None:
    import ray  # the optional `cluster` extra

    if not ray.is_initialized():
        if address == "local":
            _reap_local_ray()
            # Workers started here import what this process can (the tests' own modules too).
            path = os.pathsep.join(p for p in sys.path if p)
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                log_to_driver=False,
                runtime_env={"env_vars": {"PYTHONPATH": path}},
            )
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(num_cpus=1, max_retries=1)(_ray_job)
    task_ref = ray.put(task)
    pending = list(todo)
    in_flight: dict = {}
    limit = max(workers, int(ray.cluster_resources().get("CPU", workers)))
    try:
        _drain_ray(ray, remote, task_ref, pending, in_flight, limit, log, on_record, stop)
    except BaseException:  # interrupted, or the log cannot be written
        for ref in in_flight:
            ray.cancel(ref, force=True)
        raise


@functools.cache  # one watcher for the process, however many runs start Ray here
def _reap_local_ray() -> subprocess.Popen | None:
    """A local Ray cluster is this process's: a watcher kills what is left of it if this
    process dies unannounced (`core.reaper`: two of Ray's agents outlive a SIGKILLed driver)."""
    return start_reaper()


def _drain_ray(ray, remote, task_ref, pending: list, in_flight: dict, limit: int, log, on_record, stop) -> None:
    while pending or in_flight:
        while pending and len(in_flight) < limit and not (stop is not None and stop()):
            job = pending.pop(0)
            in_flight[remote.remote(task_ref, job)] = job
        if not in_flight:
            return
        ready, _ = ray.wait(list(in_flight), num_returns=1)
        for ref in ready:
            job = in_flight.pop(ref)
            try:
                record = ray.get(ref)
            except Exception as error:  # the Ray worker died: recorded, the run goes on
                record = {
                    "job": job,
                    "ok": False,
                    "wall_s": 0.0,
                    "error": f"WorkerDied: {type(error).__name__}: {str(error).splitlines()[0][:200]}",
                }
            _record(log, record, on_record)


_RAY_TASKS: dict[str, Task] = {}


def _ray_job(task: Task, job_id: int) -> dict[str, Any]:
    """A Ray task: its worker process sets up each task (by its `identity`) once and keeps it."""
    if task.identity not in _RAY_TASKS:
        task.setup()
        _RAY_TASKS[task.identity] = task
    return _execute(_RAY_TASKS[task.identity], job_id)
