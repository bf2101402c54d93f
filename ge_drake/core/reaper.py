"""A watcher that takes a process's descendants with it when it dies (Linux, through /proc).

Why: a local Ray cluster started by `ray.init()` outlives a SIGKILLed driver in part. Its raylet
and workers go, but Ray 2.61's dashboard and runtime-env agents log "Raylet is dead! Exiting" and
then hang, about 170 MB each, until killed by hand (measured; ray-project/ray#59162 reports the
same hang on SIGTERM). A kernel parent-death signal cannot be asked for on processes Ray starts,
so this watcher, started before them, notes the driver's descendants twice a second and, once
the driver is gone, kills those that are still the processes it noted (same start time).

    python -m ge_drake.core.reaper PID
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

PERIOD_S = 0.5


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks) of a live process, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # after "pid (comm) "
    if fields[0] == "Z":
        return None
    return int(fields[1]), int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """{pid: start time} of every live descendant of `root`."""
    return _below(_children(), [root])


def _children() -> dict[int, list[tuple[int, int]]]:
    """{parent pid: [(pid, start time)]} of every live process."""
    children: dict[int, list[tuple[int, int]]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := _stat(int(entry.name))) is not None:
            children.setdefault(stat[0], []).append((int(entry.name), stat[1]))
    return children


def _below(children: dict[int, list[tuple[int, int]]], roots: list[int]) -> dict[int, int]:
    found, todo = {}, list(roots)
    while todo:
        for pid, started in children.get(todo.pop(), []):
            if pid not in found:
                found[pid] = started
                todo.append(pid)
    return found


def watch(root: int) -> None:
    """Until `root` dies, note its descendants; then kill each still the process noted, and
    what those started since the last look (Ray starts workers and agents on demand: one started
    in the last half second would otherwise outlive the driver)."""
    me = os.getpid()
    noted: dict[int, int] = {}
    while _stat(root) is not None and os.getppid() == root:
        noted = {pid: t for pid, t in descendants(root).items() if pid != me}
        time.sleep(PERIOD_S)
    alive = [pid for pid, started in noted.items() if (stat := _stat(pid)) is not None and stat[1] == started]
    # Before any kill: a killed parent's children are handed to init, and the link is lost.
    doomed = {pid: noted[pid] for pid in alive} | _below(_children(), alive)
    for pid, started in doomed.items():
        stat = _stat(pid)
        if stat is not None and stat[1] == started and pid != me:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass  # gone meanwhile, or not ours to kill


def start_reaper() -> subprocess.Popen | None:
    """A watcher of this process (Linux only: elsewhere None, and nothing is watched). It ends
    on its own once this process has gone and it has killed what was left."""
    if not Path("/proc/self/stat").exists():
        return None
    return subprocess.Popen(
        [sys.executable, "-m", "ge_drake.core.reaper", str(os.getpid())],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


if __name__ == "__main__":
    watch(int(sys.argv[1]))
