"""Wall-clock timing of a program's stages, for the records that report where time went."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def timed(times: dict[str, float], key: str) -> Iterator[None]:
    """Adds the block's wall-clock seconds to `times[key]` (a stage timed twice adds up), also
    when the block raises."""
    start = time.perf_counter()
    try:
        yield
    finally:
        times[key] = times.get(key, 0.0) + time.perf_counter() - start


class Stopwatch:
    """Seconds since it was made (or last restarted)."""

    def __init__(self) -> None:
        self.start = time.perf_counter()

    def restart(self) -> None:
        self.start = time.perf_counter()

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.start
