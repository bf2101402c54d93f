"""Shared pieces of the benchmarks: resumable result files, scenes restarted from stored poses,
and the execution benchmark's actions. Statistics are in `stats`, action choices in `policy`."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.math import RollPitchYaw
from tqdm import tqdm

from .blocks import TARGET_COLORS
from .episode import prepare_scene
from .execution import execute
from .generators import SCTConfig, roi_pixels
from .inputs import InputError, read_text
from .meshes import is_mesh_shape
from .io import atomic_write_json
from .perception import Observation, mask_centre, observe
from .policy import push_towards_target, random_object_grasp
from .scene import ObjectSpec, SceneSpec
from .station import Station, StationCache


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
    if not isinstance(report, dict) or not isinstance(report.get("rows", []), list) \
            or not all(isinstance(r, dict) for r in report.get("rows", [])) \
            or not all(isinstance(k, int) for k in report.get("skipped", [])):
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


def run_resumable(out: Path, keys: Iterable[int], key: str, run: Callable[[int], dict | None], *,
                  desc: str) -> tuple[list[dict[str, Any]], list[int]]:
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


def spec_at_poses(spec: SceneSpec, poses) -> SceneSpec:
    """The same scene with every object placed at the given (settled) poses, not dropped."""
    return spec_with_pose_rows(spec, [[*X.translation(), *RollPitchYaw(X.rotation()).vector()] for X in poses])


def pose_rows(spec: SceneSpec) -> list[list[float]]:
    """Each object's pose as [x, y, z, roll, pitch, yaw]: a start state a result file can hold."""
    return [[*o.p_WO, *o.rpy_WO] for o in spec.objects]


def spec_with_pose_rows(spec: SceneSpec, rows) -> SceneSpec:
    """The same scene with its objects at the poses of `pose_rows`, not dropped."""
    if len(rows) != len(spec.objects):
        raise ValueError(f"{len(rows)} stored poses for a scene of {len(spec.objects)} objects")
    objects = tuple(ObjectSpec(o.shape, o.label, o.rgb, tuple(float(v) for v in row[:3]),
                               tuple(float(v) for v in row[3:]), o.source)
                    for o, row in zip(spec.objects, rows))
    return SceneSpec(spec.kind, spec.name, objects, spec.target_index, seed=spec.seed,
                     description=spec.description, drop=False)


@dataclass(frozen=True)
class SettledScene:
    """A scene settled in the station and observed, with its target's region of interest."""

    station: Station
    obs: Observation
    centre: tuple[int, int]  # the target mask's centre (row, col)
    roi: np.ndarray  # (N, 2) the region of interest's pixels, as roi_pixels gives them


def settled_scene(cache: StationCache, spec: SceneSpec, sct: SCTConfig = SCTConfig()) -> SettledScene | None:
    """Loads and settles `spec`, observes it; None when its target ended out of the camera's view."""
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    return observed_scene(station, spec, sct)


def observed_scene(station: Station, spec: SceneSpec, sct: SCTConfig = SCTConfig()) -> SettledScene | None:
    """The station's scene as it stands, observed; None when the camera does not see its target."""
    obs = observe(station, spec)
    centre = mask_centre(obs.target_mask)
    if centre is None:
        return None
    return SettledScene(station, obs, centre, roi_pixels(centre, sct.roi_size_px, station.config.workspace.cells))


EXECUTION_BENCHMARK_ACTIONS = ("grasp", "push", "grasp", "push")


def execution_benchmark_actions(station, spec: SceneSpec, rng: np.random.Generator) -> list:
    """The execution benchmark's actions on a prepared scene, with the default fast settings:
    grasps of a random visible block and pushes towards the target, alternating; the
    ActionOutcome of each (an action with no candidate is left out)."""
    outcomes = []
    for kind in EXECUTION_BENCHMARK_ACTIONS:
        obs = observe(station, spec)
        decision = (random_object_grasp(obs, rng) if kind == "grasp"
                    else push_towards_target(obs, rng, station.config.workspace))
        if decision is not None:
            outcomes.append(execute(station, spec, decision, obs.depth_heightmap_m))
    return outcomes


def visible_target(station: Station, spec: SceneSpec, rng: np.random.Generator) -> SceneSpec:
    """The scene with its target in view: the drawn one if the camera sees it once settled, else
    another coloured object that it sees (in a seeded random order), so that a buried target
    does not waste the scene's drop and settle; unchanged if none is in view."""
    if mask_centre(observe(station, spec).target_mask) is not None:
        return spec
    # Of the same kind as the drawn one: a mesh target (the novel protocol) stays a mesh.
    kind = is_mesh_shape(spec.target.shape)
    coloured = [k for k, o in enumerate(spec.objects)
                if o.label in TARGET_COLORS and k != spec.target_index and is_mesh_shape(o.shape) == kind]
    for k in rng.permutation(coloured):
        candidate = replace(spec, target_index=int(k))
        if mask_centre(observe(station, candidate).target_mask) is not None:
            return candidate
    return spec
