"""The validation layer at the edges: what a command reads from a person (arguments, scene
files, configuration, output paths) is checked here, where it enters, with the limits stated
once. Every refusal is an `InputError` whose one-line text reads

    <input>[:line]: <what was wrong>; expected <what>

and the commands print it as `error: ...` with exit code 2, before any simulation runs.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path
from typing import Any

# ------------------------------------------------------------------ the limits, stated once
OBJECT_COUNT_RANGE = (1, 40)  # objects in a random scene (the block pool and the table hold this many)
SCENE_Z_RANGE_M = (-0.02, 0.5)  # an object's center: not inside the table, not above the camera's range
ANGLE_LIMIT_RAD = 4 * math.pi  # preset angles are radians; beyond this they are degrees or garbage
ANGLE_LIMIT_DEG = 720.0  # YAML scene files give degrees
SEED_RANGE = (0, 2**63 - 1)
MAX_MOTIONS_RANGE = (0, 100)
MAX_TEXT_BYTES = 16 * 2**20  # a scene or configuration file larger than this is not one


class InputError(ValueError):
    """A bad input; the message names it and says what was expected."""

    def __init__(self, where: str, problem: str, expected: str | None = None):
        text = f"{where}: {problem}" + (f"; expected {expected}" if expected else "")
        super().__init__(" ".join(text.split()))  # one line, whatever the parts held
        self.where = where


def one_line(error: BaseException) -> str:
    """An error's text on one line (a message from a library may hold several)."""
    return " ".join(str(error).split()) or type(error).__name__


# ------------------------------------------------------------------ files read
def read_text(path: str | Path, what: str) -> str:
    """The UTF-8 text of a file a person named; refused when missing, a folder, unreadable,
    binary or too large."""
    path = Path(path)
    if not path.exists():
        raise InputError(str(path), "not found", what)
    if not path.is_file():
        raise InputError(str(path), "is not a regular file", what)
    try:
        if path.stat().st_size > MAX_TEXT_BYTES:
            raise InputError(str(path), f"is {path.stat().st_size} bytes", f"{what} (text, under 16 MB)")
        data = path.read_bytes()
    except OSError as error:
        raise InputError(str(path), f"cannot be read ({error.strerror or one_line(error)})", what) from None
    if b"\0" in data:
        raise InputError(str(path), "is a binary file", f"{what} (text)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise InputError(f"{path}:{line}", "is not UTF-8 text", f"{what} (text)") from None


# ------------------------------------------------------------------ numbers
def number(value: Any, where: str, what: str = "a number") -> float:
    """A finite float from a parsed value (YAML scalar, CLI string, file token)."""
    if isinstance(value, bool):
        raise InputError(where, f"{value!r} is a boolean", what)
    try:
        result = float(value)
    except (TypeError, ValueError):
        raise InputError(where, f"{value!r} is not a number", what) from None
    if not math.isfinite(result):
        raise InputError(where, f"{value!r} is not finite", what)
    return result


def in_range(value: float, low: float, high: float, where: str, unit: str = "") -> float:
    """`value` if low <= value <= high."""
    if not low <= value <= high:
        raise InputError(where, f"{value:g}{unit} is out of range", f"a value from {low:g} to {high:g}{unit}")
    return value


def integer_in_range(value: int, bounds: tuple[int, int], where: str) -> int:
    low, high = bounds
    if not low <= value <= high:
        raise InputError(where, f"{value} is out of range", f"an integer from {low} to {high}")
    return value


# ------------------------------------------------------------------ output paths
def _first_existing(path: Path) -> Path:
    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def _writable_folder(folder: Path, path: Path, flag: str, expected: str) -> None:
    """The part of `folder` (where `path` goes) that exists is a folder this process may write in."""
    existing = _first_existing(folder)
    if not existing.is_dir():
        raise InputError(flag, f"{path}: {existing} is a file, not a folder", expected)
    # A probe file, not os.access: root passes access() on read-only and pseudo file systems.
    try:
        handle, probe = tempfile.mkstemp(prefix=".ge_drake_probe_", dir=existing)
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        raise InputError(
            flag, f"{path}: {existing} is not writable ({error.strerror or one_line(error)})", expected
        ) from None


def output_folder(path: Path | None, flag: str) -> Path | None:
    """A folder a command will write into (made later): not an existing file, and creatable."""
    if path is None:
        return None
    path = Path(path)
    expected = "a folder that exists or can be made, writable"
    if path.exists() and not path.is_dir():
        raise InputError(flag, f"{path} is an existing file", expected)
    _writable_folder(path, path, flag, expected)
    return path


def output_file(path: Path | None, flag: str) -> Path | None:
    """A file a command will write (an existing file is replaced): not a folder, its folder
    creatable."""
    if path is None:
        return None
    path = Path(path)
    expected = "a file path in a writable folder"
    if path.is_dir():
        raise InputError(flag, f"{path} is a folder", expected)
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(flag, f"{path} is not writable", expected)
    _writable_folder(path.parent, path, flag, expected)
    return path


# ------------------------------------------------------------------ the commands' parser
class OneLineParser(argparse.ArgumentParser):
    """argparse with the project's refusal: one line on stderr, exit 2 (argparse's own prints
    the usage too, two lines or more); --help is unchanged."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"error: {one_line(message)}; see {self.prog} --help\n")
