"""Signals for long runs (core.jobs): SIGINT and SIGTERM as an `Interrupted` exception in the
driver, held while a record is written; workers that die with their parent."""

from __future__ import annotations

import ctypes
import os
import shlex
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _libc():
    try:
        return ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc (musl): no malloc_trim, and the parent watch falls back to a thread
        return None


LIBC = _libc() if sys.platform.startswith("linux") else None


class Interrupted(Exception):
    """The run was stopped by SIGINT or SIGTERM; what finished is in the log."""

    def __init__(self, signum: int, done: int = 0, total: int = 0) -> None:
        self.signum, self.done, self.total = signum, done, total
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    def line(self, what: str, where: Path | str, command: list[str], of_total: bool = True) -> str:
        """The one line a command prints: what is done (of how many, unless the run's length is
        open, as a collection's is), and the command that resumes."""
        done = f"{self.done} of {self.total} {what}" if of_total else f"{self.done} {what}"
        return (
            f"{signal.Signals(self.signum).name}: stopped with {done} done in {where}; "
            f"resume with: {command_line(command)}"
        )


def command_line(argv: list[str]) -> str:
    return shlex.join([os.path.basename(sys.executable), *argv])


_DEFERRING = threading.local()


@contextmanager
def signals_deferred() -> Iterator[None]:
    """While a record is written, an interrupt is held and raised once it is whole."""
    _DEFERRING.depth = getattr(_DEFERRING, "depth", 0) + 1
    try:
        yield
    finally:
        _DEFERRING.depth -= 1
        pending = getattr(_DEFERRING, "pending", None)
        if _DEFERRING.depth == 0 and pending is not None:
            _DEFERRING.pending = None
            raise Interrupted(pending)


def _raise_interrupted(signum: int, frame) -> None:
    if getattr(_DEFERRING, "depth", 0):
        _DEFERRING.pending = signum
        return
    raise Interrupted(signum)


@contextmanager
def interrupts_raised() -> Iterator[None]:
    """SIGINT and SIGTERM raise `Interrupted` in the driver while the jobs run (only the main
    thread can take signals; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """This process ends when `parent_pid` does: the kernel's parent-death signal on Linux, a
    watching thread elsewhere; and at once if the parent is already gone."""
    if LIBC is not None and hasattr(LIBC, "prctl"):
        LIBC.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    else:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the signal was asked for
        os._exit(1)


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os._exit(1)
