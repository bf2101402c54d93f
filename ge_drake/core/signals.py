"""What stops a long run (core.jobs) cleanly: SIGINT and SIGTERM as an `Interrupted` exception
in the driver, held while a record is written; a write that fails (a full disk, a folder made
read-only) as `WriteFailed`; workers that die with their parent; and one run per output folder
(`folder_lock`)."""

from __future__ import annotations

import ctypes
import fcntl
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


class RunStopped(Exception):
    """A run stopped before its end; what finished is in its log, and the same command resumes."""

    exit_code = 1
    done = total = 0
    policy = ""  # the benchmark's: which policy's trials were running

    def reason(self) -> str:
        return str(self)

    def line(self, what: str, where: Path | str, command: list[str], of_total: bool = True) -> str:
        """The one line a command prints: why, what is done (of how many, unless the run's length
        is open, as a collection's is), and the command that resumes."""
        done = f"{self.done} of {self.total} {what}" if of_total else f"{self.done} {what}"
        return f"{self.reason()}: stopped with {done} done in {where}; resume with: {command_line(command)}"


class Interrupted(RunStopped):
    """The run was stopped by SIGINT or SIGTERM."""

    def __init__(self, signum: int, done: int = 0, total: int = 0) -> None:
        self.signum, self.done, self.total = signum, done, total
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    def reason(self) -> str:
        return signal.Signals(self.signum).name


class WriteFailed(RunStopped):
    """A result could not be written (no space left, a folder made read-only): the run stops
    rather than compute what it cannot keep."""

    def __init__(self, error: OSError, done: int = 0, total: int = 0) -> None:
        self.error, self.done, self.total = error, done, total
        super().__init__(f"error: {error.filename or 'a result file'}: {error.strerror or error}")


def naming(error: OSError, path: Path | str) -> OSError:
    """`error` as an OSError that names `path`: a write on an open file fails (a full disk)
    with an error naming no file, and "No space left on device" alone does not say where."""
    return OSError(error.errno, error.strerror, str(path))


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


LOCK_FILE = ".ge_drake.lock"


class FolderBusy(ValueError):
    """Another run holds the output folder."""


@contextmanager
def folder_lock(folder: Path, where: str, command: list[str]) -> Iterator[None]:
    """Holds `folder` for this run (an exclusive `flock` on FOLDER/.ge_drake.lock, which the
    kernel releases however the process ends); raises `FolderBusy` naming the run that holds
    it. Two runs writing one log would each skip what the other had not finished yet, and
    interleave their records."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = path.read_text().strip() or "another process"
        os.close(fd)
        raise FolderBusy(
            f"{where}: {folder} is in use by another run ({holder}); expected one run per folder: "
            "wait for it to end, or use another folder"
        ) from None
    try:
        os.ftruncate(fd, 0)
        try:
            os.write(fd, f"pid {os.getpid()}: {command_line(command)}".encode())
        except OSError as error:
            raise naming(error, path) from None
        yield
    finally:
        os.close(fd)
