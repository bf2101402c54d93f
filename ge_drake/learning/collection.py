"""Training data for the evaluators: the collector's task (one seeded scene, its candidates
model-checked and drawn, each action labelled) and the collection on disk, resumable.

The protocol, the sampling rule and the files are described where the command is:
`ge_drake/collect.py` (`python -m ge_drake.collect --help`).
"""

from __future__ import annotations

import base64
import functools
import json
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ge_drake.core.config import Config, plain_config
from ge_drake.core.decisions import Decision
from ge_drake.core.jobs import ResultLog, run_jobs
from ge_drake.core.scene import SceneSpec, random_scene
from ge_drake.core.timing import Stopwatch
from ge_drake.learning.dataset import RenderTask, cache_dir, config_of, observation_fingerprint, read_dataset
from ge_drake.learning.labels import label_action
from ge_drake.learning.manifest import (
    CollectError,
    CollectOptions,
    code_commit,
    configuration_of,
    dataset_episodes,
    load_manifest,
    write_manifest,
)
from ge_drake.perception.masks import mask_center
from ge_drake.perception.observation import Observation
from ge_drake.planning.candidates import COLLECTOR_SETTINGS, checked_candidates
from ge_drake.planning.generators import Candidates
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import observe, visible_target
from ge_drake.sim.outcomes import Failure, SimulatorFault
from ge_drake.sim.station import Station, StationCache, build_station, capacity_for

CAPACITY_EPISODES = (
    5000  # the pool is sized for the first this-many episodes' scenes (a dataset of 8800 samples takes about 2000)
)


def episode_scene(options: CollectOptions, job: int, config: Config) -> SceneSpec:
    rng = np.random.default_rng([options.seed, job])
    n_objects = int(options.objects[int(rng.integers(len(options.objects)))])
    return random_scene(n_objects, options.seed * 1_000_000 + job, workspace=config.workspace, scene=config.scene)


def pool_capacity_for(options: CollectOptions, config: Config) -> dict[str, int]:
    """Blocks per shape for every scene of the first CAPACITY_EPISODES episodes: one pool for the
    whole collection, so that a scene plays out the same in every worker, fresh or not."""
    return dict(_pool_capacity(options, config))


@functools.cache  # 5000 scene draws (about 2 s): once per process for a collection and its cache
def _pool_capacity(options: CollectOptions, config: Config) -> tuple[tuple[str, int], ...]:
    return tuple(capacity_for(episode_scene(options, job, config) for job in range(CAPACITY_EPISODES)).items())


def scene_state(station: Station) -> list[dict[str, Any]]:
    """Every object in the scene: its scene index and its floating joint's positions
    (qw qx qy qz x y z), exactly, as base64 of float64."""
    plant, context = station.plant, station.plant_context
    return [
        {"index": k, "q": base64.b64encode(plant.GetPositions(context, o.body.model_instance()).tobytes()).decode()}
        for k, o in enumerate(station.blocks.active)
        if o.in_scene
    ]


def draw_action(
    grasps: Candidates,
    pushes: Candidates,
    fallback: bool,
    target_mask: np.ndarray,
    options: CollectOptions,
    rng: np.random.Generator,
) -> Decision | None:
    """One candidate, drawn as the module docstring says; None when none is left."""
    if not len(grasps) and not len(pushes):
        return None
    push = not len(grasps) or (len(pushes) > 0 and rng.random() < options.push_fraction)
    if push:
        k = int(rng.integers(len(pushes)))
        return Decision(
            "push",
            tuple(int(v) for v in pushes.pixels[k]),
            float(pushes.angles_rad[k]),
            source="fallback_push" if fallback else "push",
        )
    on_target = np.flatnonzero(target_mask[grasps.pixels[:, 0], grasps.pixels[:, 1]])
    if len(on_target) and rng.random() < options.target_grasp_fraction:
        k, source = int(on_target[int(rng.integers(len(on_target)))]), "target_grasp"
    else:
        k, source = int(rng.integers(len(grasps))), "any_grasp"
    return Decision("grasp", tuple(int(v) for v in grasps.pixels[k]), float(grasps.angles_rad[k]), source=source)


def sample_record(
    step: int, spec: SceneSpec, target_episode: int, state, obs: Observation, decision: Decision, label, outcome
) -> dict[str, Any]:
    """One labelled sample as episodes.jsonl keeps it: the scene's state before the action (the
    observation is re-rendered from it), the action, its label and what it did."""
    return {
        "step": step,
        "target_index": spec.target_index,
        "target_episode": target_episode,
        "state": state,
        "observed": observation_fingerprint(obs),
        "action": {
            "primitive": decision.primitive,
            "pixel": list(decision.pixel),
            "angle_rad": decision.angle_rad,
            "sampler": decision.source,
        },
        "label": label.value,
        "evidence": label.to_json()["evidence"],
        "outcome": {
            "outcome": outcome.outcome,
            "reason": outcome.reason,
            "held_objects": outcome.held_objects,
            "fell_back": outcome.fell_back,
        },
    }


@dataclass
class CollectTask:
    """The runner's task: episode `job` of a collection (see the module docstring)."""

    config: Config
    options: CollectOptions
    capacity: dict[str, int]
    commit: str = "unknown"  # the code that collected an episode, recorded in it

    @property
    def identity(self) -> str:
        return json.dumps({"config": self.config.to_dict(), "options": asdict(self.options)}, sort_keys=True)

    def setup(self) -> None:
        self.cache = StationCache(self.config)
        self.cache.station = build_station(self.config, capacity=self.capacity)

    def run(self, job: int) -> dict[str, Any]:
        spec = episode_scene(self.options, job, self.config)
        station = self.cache.for_scene(spec)
        try:
            settle = prepare_scene(station, spec)[0]
        except SimulatorFault:  # recorded, and the collection goes on with the next scene
            return self._episode(job, spec, {"settled": False}, ["simulator_fault"], [])
        rng = np.random.default_rng([self.options.seed, job, 1])
        samples, stops, target_episode = [], [], 0
        spec = visible_target(station, spec, rng)
        obs = observe(station, spec)
        for step in range(self.options.steps):
            if mask_center(obs.target_mask) is None:
                stops.append("target_out_of_view")
                break
            state = scene_state(station)
            checked = checked_candidates(obs, station, rng, COLLECTOR_SETTINGS)
            decision = draw_action(
                checked.grasps, checked.pushes, checked.generated.used_fallback_push, obs.target_mask, self.options, rng
            )
            if decision is None:
                stops.append("no_candidate_left")
                break
            outcome = execute(station, spec, decision, obs.depth_heightmap_m)
            after = observe(station, spec)
            label = label_action(obs, after, outcome, self.config.labels)
            samples.append(sample_record(step, spec, target_episode, state, obs, decision, label, outcome))
            if outcome.failure is Failure.SIMULATOR_FAULT:
                stops.append("simulator_fault")
                break
            if outcome.lifted_target or outcome.stop_episode:
                # This target's episode is over; the scene goes on with the next colored object
                # in view as the target (see the module docstring).
                stops.append("target_lifted" if outcome.lifted_target else outcome.failure.value)
                spec = visible_target(station, spec, rng)
                target_episode += 1
                after = observe(station, spec)
            obs = after
        else:
            stops.append("step_budget")
        return self._episode(job, spec, settle, stops, samples)

    def _episode(self, job: int, spec: SceneSpec, settle: dict, stops: list, samples: list) -> dict[str, Any]:
        return {
            "episode": job,
            "code_commit": self.commit,
            "seed": self.options.seed * 1_000_000 + job,
            "n_objects": len(spec.objects),
            "objects": [{"shape": o.shape, "label": o.label, "rgb": list(o.rgb)} for o in spec.objects],
            "settled": settle["settled"],
            "stops": stops,
            "samples": samples,
        }


# ------------------------------------------------------------------ the observation cache
def build_cache(data_dir: Path, *, workers: int = 1, progress: bool = True, camera: str = "ideal") -> dict[str, Any]:
    """Re-renders every sample of the dataset through `camera` whose episode is not yet in its
    cache folder (the runner's log there: rendered.jsonl; dataset.cache_dir); returns the counts
    and the mismatches (the ideal camera's only: the fingerprints are of the collection's)."""
    manifest, episodes = read_dataset(data_dir)
    options = CollectOptions(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in manifest["configuration"]["options"].items()}
    )
    config = config_of(manifest)
    task = RenderTask(str(data_dir), pool_capacity_for(options, config), camera)
    log = ResultLog(cache_dir(data_dir, camera) / "rendered.jsonl")
    bar = tqdm(total=len(episodes), desc="episodes rendered", disable=not progress)
    records = run_jobs(
        task, [e["episode"] for e in episodes], log, workers=workers, on_record=lambda record: bar.update(1)
    )
    bar.close()
    wanted = [records[e["episode"]] for e in episodes if e["episode"] in records]
    failed = [r for r in wanted if not r["ok"]]
    mismatched = {
        r["job"]: r["result"]["mismatched_steps"] for r in wanted if r["ok"] and r["result"]["mismatched_steps"]
    }
    return {
        "episodes": len(episodes),
        "rendered": len(wanted) - len(failed),
        "failed": len(failed),
        "samples": sum(r["result"]["samples"] for r in wanted if r["ok"]),
        "mismatched": mismatched,
    }


# ------------------------------------------------------------------ the command
def collect(
    out: Path,
    *,
    samples: int,
    workers: int,
    options: CollectOptions,
    config: Config,
    ray_address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Runs (or continues) a collection into `out`; returns the manifest."""
    manifest = load_manifest(out)
    stored = manifest and {**manifest["configuration"], "config": plain_config(manifest["configuration"]["config"])}
    if manifest is not None and stored != configuration_of(config, options):
        raise CollectError(
            f"{out}: holds a collection made with another configuration or options "
            f"(see its manifest.json); expected the same, or another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    log = ResultLog(out / "episodes.jsonl")
    records = log.records()
    # A folder always holds its manifest, so that a continuation is checked against it even
    # after a kill; it is rewritten every 20 scenes and at the end.
    write_manifest(out, config, options, records, samples, 0.0)
    task = CollectTask(config, options, pool_capacity_for(options, config), code_commit())
    on_record = _CollectionProgress(out, config, options, records, samples, progress)
    # Jobs in order; stop submitting once the finished prefix holds the samples asked for.
    jobs = range(10 * samples + 10)
    run_jobs(
        task,
        jobs,
        log,
        workers=workers,
        ray_address=ray_address,
        on_record=on_record,
        stop=lambda: bool(dataset_episodes(records, samples)),
    )
    on_record.bar.close()
    return write_manifest(out, config, options, log.records(), samples, on_record.since_written.elapsed_s)


class _CollectionProgress:
    """`collect`'s on_record: the progress bar (samples, rate, labels, crashes), and the manifest
    rewritten every 20 scenes."""

    def __init__(
        self, out: Path, config: Config, options: CollectOptions, records: dict, samples: int, progress: bool
    ) -> None:
        self.out, self.config, self.options, self.records, self.samples = out, config, options, records, samples
        self.clock, self.since_written, self.written = Stopwatch(), Stopwatch(), len(records)
        self.total = sum(len(r["result"]["samples"]) for r in records.values() if r["ok"])
        self.labels = Counter(s["label"] for r in records.values() if r["ok"] for s in r["result"]["samples"])
        self.initial = self.total
        self.bar = tqdm(
            total=samples, initial=min(self.total, samples), desc="samples", unit="sample", disable=not progress
        )

    def __call__(self, record: dict) -> None:
        self.records[record["job"]] = record
        new = record["result"]["samples"] if record["ok"] else []
        self.total += len(new)
        self.labels.update(s["label"] for s in new)
        minutes = self.clock.elapsed_s / 60
        self.bar.update(max(0, min(self.total, self.samples) - min(self.total - len(new), self.samples)))
        crashed = sum(not r["ok"] for r in self.records.values())
        self.bar.set_postfix_str(
            f"{(self.total - self.initial) / max(minutes, 1e-9):.1f}/min labels 0:{self.labels[0]} "
            f"1:{self.labels[1]} 2:{self.labels[2]} crashed:{crashed}"
        )
        if len(self.records) - self.written >= 20:
            write_manifest(
                self.out, self.config, self.options, self.records, self.samples, self.since_written.elapsed_s
            )
            self.since_written.restart()
            self.written = len(self.records)
