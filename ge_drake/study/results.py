"""Result files of the studies: resumable rows, shards merged, reports read back."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ge_drake.core.files import atomic_write_json
from ge_drake.core.validation import InputError, read_text


def read_report(path: Path, must_exist: bool = False) -> dict[str, Any]:
    """A study's results file ({"rows": [...], "skipped": [...], ...}); {} when there is none
    yet (unless `must_exist`). Anything else is refused, naming the file: resuming onto it
    would overwrite it."""
    path = Path(path)
    if not path.exists() and not must_exist:
        return {}
    expected = 'a results file this command wrote (JSON: {"rows": [...]})'
    text = read_text(path, expected)
    try:
        report = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"{path}:{error.lineno}", f"not valid JSON ({error.msg})", expected) from None
    if (
        not isinstance(report, dict)
        or not isinstance(report.get("rows", []), list)
        or not all(isinstance(r, dict) for r in report.get("rows", []))
        or not all(isinstance(k, int) for k in report.get("skipped", []))
    ):
        raise InputError(str(path), "is not a results file", expected)
    return report


def load_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of an interrupted run, so that it resumes where it stopped."""
    return read_report(path).get("rows", [])


def load_skipped(path: Path) -> list[int]:
    """The keys an interrupted run skipped (and recorded), so that it does not retry them."""
    return sorted(read_report(path).get("skipped", []))


def save_rows(path: Path, rows: list[dict[str, Any]], **extra: Any) -> None:
    atomic_write_json(path, {"rows": rows, **extra})


def save_and_print_summary(path: Path, rows: list[dict[str, Any]], summary: dict[str, Any], **extra: Any) -> None:
    """The finished run: rows and summary written together, the summary printed."""
    save_rows(path, rows, **extra, summary=summary)
    print(json.dumps(summary, indent=2))


def parse_shard(text: str) -> tuple[int, int]:
    """'i/n' -> (i, n): the shard that runs keys k with k % n == i."""
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise InputError("--shard", f"{text!r} is not i/n", "two integers such as 0/2") from None
    if n < 1 or not 0 <= i < n:
        raise InputError("--shard", f"{text!r} is out of range", "0 <= i < n")
    return i, n


def run_resumable(
    out: Path, keys: Iterable[int], key: str, run: Callable[[int], dict | None], *, desc: str
) -> tuple[list[dict[str, Any]], list[int]]:
    """Runs `run(k)` for each key not already in `out` (a row with row[key] == k, or a skipped k),
    writing every row as it comes (atomically), so that an interrupted run resumes where it
    stopped; `run` returns None to skip a key (recorded, not retried). Returns (rows, skipped)."""
    rows, skipped = load_rows(out), load_skipped(out)
    done = {r[key] for r in rows} | set(skipped)
    for k in tqdm([k for k in keys if k not in done], desc=desc):
        row = run(k)
        if row is None:
            skipped.append(k)
        else:
            rows.append(row)
        save_rows(out, rows, skipped=skipped)
    return rows, skipped


def merge_skipped(paths) -> list[int]:
    """The keys any of several shard files skipped."""
    return sorted({k for path in paths for k in read_report(path, must_exist=True).get("skipped", [])})


def merge_rows(paths, key: str) -> list[dict[str, Any]]:
    """The rows of several shard files, one per `key` (shards may overlap), sorted by it; a
    missing or foreign file is refused."""
    by_key = {}
    for path in paths:
        for row in read_report(path, must_exist=True).get("rows", []):
            if key not in row:
                raise InputError(str(path), f"a row has no {key!r}", "rows of this command's results")
            by_key[row[key]] = row
    return [by_key[k] for k in sorted(by_key)]
