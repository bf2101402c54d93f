"""A test's process trees: a command started as a person starts it, waiting on what it has
written, and what the kernel says of it: the processes of a session, and the TCP sockets a
process listens on (from /proc, Linux only)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

LOOPBACK_V4 = "0100007F"  # 127.0.0.1 as /proc/net/tcp writes it (little-endian hex)
LOOPBACK_V6 = "00000000000000000000000001000000"  # ::1


def started(*argv: str) -> subprocess.Popen:
    """`python ARGV` in a session of its own (a kill of the session takes its workers), its
    stderr kept for the one line a command stops with."""
    return subprocess.Popen(
        [sys.executable, *map(str, argv)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def wait_until(done: Callable[[], bool], process: subprocess.Popen, seconds: float = 300) -> None:
    """Polls until `done()`, `process` ends, or `seconds` pass (the caller asserts which)."""
    deadline = time.time() + seconds
    while time.time() < deadline and not done() and process.poll() is None:
        time.sleep(0.2)


def finished_lines(log: Path) -> int:
    return log.read_text().count("\n") if log.exists() else 0


def wait_for_lines(log: Path, n: int, process: subprocess.Popen, seconds: float = 300) -> None:
    wait_until(lambda: finished_lines(log) >= n, process, seconds)


def session_processes(session_id: int) -> list[int]:
    """The live processes whose session is `session_id` (a command started with
    start_new_session=True leads its own: its workers and helpers are in it)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "
        state, session = fields[0], int(fields[3])
        if session == session_id and state != "Z":
            found.append(int(entry.name))
    return found


def wait_until_gone(session_id: int, seconds: float) -> list[int]:
    """The session's processes still alive after `seconds` (polling; [] as soon as none is)."""
    deadline = time.time() + seconds
    while time.time() < deadline:
        alive = session_processes(session_id)
        if not alive:
            return []
        time.sleep(0.1)
    return session_processes(session_id)


def listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(local address as /proc writes it, port) of each TCP socket `pid` listens on."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            parts = line.split()
            if parts[3] == "0A" and parts[9] in inodes:  # 0A: LISTEN
                address, port = parts[1].split(":")
                found.append((address, int(port, 16)))
    return found


def is_loopback(address: str) -> bool:
    return address in (LOOPBACK_V4, LOOPBACK_V6) or address.endswith("0100007F") and address.startswith("0000")
