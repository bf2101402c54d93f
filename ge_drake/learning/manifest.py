"""A collection on disk: the options it was made with, its manifest, and the episodes that make
the dataset (the finished prefix that holds the samples asked for)."""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ge_drake.core.config import Config
from ge_drake.core.files import PACKAGE_DIR, atomic_write_json

FORMAT = "ge_drake.dataset/1"


@dataclass(frozen=True)
class CollectOptions:
    """What a collection is, beside the station's configuration: any change makes other data."""

    seed: int = 0
    objects: tuple[int, ...] = (10, 15, 20)
    steps: int = 12  # actions per scene at most
    push_fraction: float = 0.5
    target_grasp_fraction: float = 0.5


class CollectError(ValueError):
    """A bad collection input; the message names it."""


# ------------------------------------------------------------------ the dataset on disk
def code_commit() -> str:
    here = PACKAGE_DIR
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--", "."], capture_output=True, text=True, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (commit or "unknown") + ("+uncommitted" if dirty else "")


def configuration_of(config: Config, options: CollectOptions) -> dict[str, Any]:
    """As the manifest stores it (JSON: tuples are lists), so that it compares equal to itself."""
    return json.loads(json.dumps({"config": config.to_dict(), "options": asdict(options)}))


def dataset_episodes(records: dict[int, dict], samples: int) -> list[int]:
    """The dataset: episodes 0..E-1 for the smallest E whose finished episodes hold `samples`
    samples, at least half of them grasps and half pushes (crashed episodes count as empty); []
    if not there yet. A prefix, not whatever finished first, so that the dataset does not depend
    on the number of workers; both halves, because each evaluator learns from its own primitive."""
    each = (samples + 1) // 2
    by_primitive, episodes = Counter(), []
    for job in range(len(records) + 1):
        if job not in records:
            return []
        episodes.append(job)
        if records[job]["ok"]:
            by_primitive.update(s["action"]["primitive"] for s in records[job]["result"]["samples"])
        if by_primitive["grasp"] >= each and by_primitive["push"] >= each:
            return episodes
    return []


def counts(records: dict[int, dict], episodes: list[int]) -> dict[str, Any]:
    by = Counter()
    for job in episodes:
        record = records[job]
        if not record["ok"]:
            by["crashed_episodes"] += 1
            continue
        result = record["result"]
        for sample in result["samples"]:
            primitive = sample["action"]["primitive"]
            by[f"{primitive}/label{sample['label']}"] += 1
            by[f"{primitive}/objects{result['n_objects']}"] += 1
            by[f"{primitive}/{sample['action']['sampler']}"] += 1
            by[primitive] += 1
            by["samples"] += 1
    return dict(sorted(by.items()))


def load_manifest(out: Path) -> dict[str, Any] | None:
    path = out / "manifest.json"
    if not path.exists():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise CollectError(f"{path}: not a JSON manifest; expected one written by ge_drake.collect") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise CollectError(f"{path}: not a {FORMAT} manifest")
    return manifest


def write_manifest(
    out: Path, config: Config, options: CollectOptions, records: dict, samples: int, wall_s: float
) -> dict[str, Any]:
    episodes = dataset_episodes(records, samples)
    previous = load_manifest(out) or {}
    manifest = {
        "format": FORMAT,
        "configuration": configuration_of(config, options),
        "seeds": {
            "collection": options.seed,
            "scene_seed": "seed * 1000000 + episode",
            "episode_rng": "[seed, episode] for the object count; [seed, episode, 1] for the actions",
        },
        "code_commit": code_commit(),
        "samples_requested": samples,
        "episodes": len(episodes),
        "episodes_finished": len(records),
        "complete": bool(episodes),
        "counts": counts(records, episodes or sorted(records)),
        "wall_s_total": previous.get("wall_s_total", 0.0) + wall_s,
    }
    atomic_write_json(out / "manifest.json", manifest)
    return manifest
