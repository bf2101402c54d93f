"""python -m ge_drake.collect: training data for the evaluators, as the paper collected it:
generator candidates executed in seeded random clutter and labelled 0, 1 or 2 (labels.py).

    python -m ge_drake.collect --out data/train --samples 8800 --workers 2 --seed 0
    python -m ge_drake.collect cache --data data/train        # re-render every sample's observation

Episode k (the job id) is a random scene of n objects (n drawn from --objects), seed
SEED * 1000000 + k, settled in the station; if its drawn target ended out of the camera's view,
another coloured object in view becomes the target. At each step the generators propose candidates
(the SCT's 100 sampled grasps in the target's region of interest and up to 100 push starts with
their directions), the exact checker removes every one whose gripper would strike the scene
(model-checked, as everywhere), and one of the rest is drawn:

- a push or a grasp with equal odds (the paper's dataset has as many of each), the other when
  one kind has no candidate left;
- of grasps, half are drawn from those centred on the target (when there are any) and half from
  all of them. The generators' ROI is mostly other blocks, so grasps drawn uniformly would lift
  the target rarely, and label 2, the value the policy's grasp rule turns on, would be too rare
  to learn; the target-centred half keeps it common while the uniform half keeps the 0s and 1s
  of non-target grasps.

The action is executed, the scene observed again once settled, and the action labelled. A
target's episode ends when it is lifted (or lifted with another block), leaves the camera's view,
or no candidate is left. When the target was lifted, the scene goes on as the next episode, with
another coloured object in view as the target (in a seeded order), until --steps actions in the
scene: the drop and settle, half of what a sample costs, then serve about twice the samples.
Each sample records its target; a job (an "episode" in the files) is one scene, and the
training/validation split is by scene.

Files in --out (the canonical dataset, small enough to commit; README "Training data"):
- manifest.json: format version, the configuration and options, seeds, code commit, counts per
  primitive, label and object count; the episodes that make up the dataset (0..E-1, the fewest
  holding --samples samples, at least half of them grasps and half pushes);
- episodes.jsonl: one line per finished episode (the runner's log), with its scene and its
  samples: the state before each action (every object in the scene: its index and its floating
  joint's 7 positions, base64 of float64, so that a re-render is exact), the action, the label
  and its evidence, and fingerprints of the observation it was chosen on.
"""

from __future__ import annotations

import base64
import json
import subprocess
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ge_drake.core.config import Config
from ge_drake.core.decisions import Decision
from ge_drake.core.files import PACKAGE_DIR, atomic_write_json
from ge_drake.core.jobs import ResultLog, run_jobs
from ge_drake.core.scene import SceneSpec, random_scene
from ge_drake.learning.dataset import RenderTask, config_of, observation_fingerprint, read_dataset
from ge_drake.learning.labels import label_action
from ge_drake.perception.masks import mask_centre
from ge_drake.perception.observation import Observation
from ge_drake.planning.candidates import MODEL_CHECK_CLEARANCE_M
from ge_drake.planning.generators import Candidates, SCTConfig, generate
from ge_drake.planning.model_check import ExactChecker
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import observe, visible_target
from ge_drake.sim.station import Station, StationCache, build_station, capacity_for
from ge_drake.sim.truth import scene_from_station

FORMAT = "ge_drake.dataset/1"


CAPACITY_EPISODES = 5000  # the pool is sized for the first this-many episodes' scenes (a dataset of 8800 samples takes about 2000)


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


def episode_scene(options: CollectOptions, job: int, config: Config) -> SceneSpec:
    rng = np.random.default_rng([options.seed, job])
    n_objects = int(options.objects[int(rng.integers(len(options.objects)))])
    return random_scene(n_objects, options.seed * 1_000_000 + job, workspace=config.workspace, scene=config.scene)


def pool_capacity_for(options: CollectOptions, config: Config) -> dict[str, int]:
    """Blocks per shape for every scene of the first CAPACITY_EPISODES episodes: one pool for the
    whole collection, so that a scene plays out the same in every worker, fresh or not."""
    return capacity_for(episode_scene(options, job, config) for job in range(CAPACITY_EPISODES))


def scene_state(station: Station) -> list[dict[str, Any]]:
    """Every object in the scene: its scene index and its floating joint's positions
    (qw qx qy qz x y z), exactly, as base64 of float64."""
    plant, context = station.plant, station.plant_context
    return [{"index": k, "q": base64.b64encode(plant.GetPositions(context, o.body.model_instance()).tobytes()).decode()}
            for k, o in enumerate(station.blocks.active) if o.in_scene]


def checked_candidates(obs: Observation, station: Station, rng: np.random.Generator) -> tuple[Candidates, Candidates, bool]:
    """The generators' sampled candidates less those the exact check rejects (grasps, pushes,
    whether the pushes are the fixed fallback)."""
    centre = mask_centre(obs.target_mask)
    ws = station.config.workspace
    generated = generate(obs.depth_heightmap_m, centre, rng, SCTConfig(), workspace=ws)
    checker = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws,
                           clearance_m=MODEL_CHECK_CLEARANCE_M)
    grasps, pushes = generated.grasps, generated.pushes
    grasps = grasps.subset(np.flatnonzero(checker.check(grasps))) if len(grasps) else grasps
    pushes = pushes.subset(np.flatnonzero(checker.check(pushes))) if len(pushes) else pushes
    return grasps, pushes, generated.used_fallback_push


def draw_action(grasps: Candidates, pushes: Candidates, fallback: bool, target_mask: np.ndarray,
                options: CollectOptions, rng: np.random.Generator) -> Decision | None:
    """One candidate, drawn as the module docstring says; None when none is left."""
    if not len(grasps) and not len(pushes):
        return None
    push = not len(grasps) or (len(pushes) > 0 and rng.random() < options.push_fraction)
    if push:
        k = int(rng.integers(len(pushes)))
        return Decision("push", tuple(int(v) for v in pushes.pixels[k]), float(pushes.angles_rad[k]),
                        source="fallback_push" if fallback else "push")
    on_target = np.flatnonzero(target_mask[grasps.pixels[:, 0], grasps.pixels[:, 1]])
    if len(on_target) and rng.random() < options.target_grasp_fraction:
        k, source = int(on_target[int(rng.integers(len(on_target)))]), "target_grasp"
    else:
        k, source = int(rng.integers(len(grasps))), "any_grasp"
    return Decision("grasp", tuple(int(v) for v in grasps.pixels[k]), float(grasps.angles_rad[k]), source=source)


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
        settle = prepare_scene(station, spec)[0]
        rng = np.random.default_rng([self.options.seed, job, 1])
        samples, stops, target_episode = [], [], 0
        spec = visible_target(station, spec, rng)
        obs = observe(station, spec)
        for step in range(self.options.steps):
            if mask_centre(obs.target_mask) is None:
                stops.append("target_out_of_view")
                break
            state = scene_state(station)
            decision = draw_action(*checked_candidates(obs, station, rng), obs.target_mask, self.options, rng)
            if decision is None:
                stops.append("no_candidate_left")
                break
            outcome = execute(station, spec, decision, obs.depth_heightmap_m)
            after = observe(station, spec)
            label = label_action(obs, after, outcome, self.config.labels)
            samples.append({"step": step, "target_index": spec.target_index, "target_episode": target_episode,
                            "state": state, "observed": observation_fingerprint(obs),
                            "action": {"primitive": decision.primitive, "pixel": list(decision.pixel),
                                       "angle_rad": decision.angle_rad, "sampler": decision.source},
                            "label": label.value, "evidence": label.to_json()["evidence"],
                            "outcome": {"outcome": outcome.outcome, "reason": outcome.reason,
                                        "held_objects": outcome.held_objects, "fell_back": outcome.fell_back}})
            if outcome.reason.startswith("simulator_fault"):
                stops.append("simulator_fault")
                break
            if outcome.lifted_target or outcome.stop_episode:
                # This target's episode is over; the scene goes on with the next coloured object
                # in view as the target (see the module docstring).
                stops.append("target_lifted" if outcome.lifted_target else outcome.reason.split(":")[0])
                spec = visible_target(station, spec, rng)
                target_episode += 1
                after = observe(station, spec)
            obs = after
        else:
            stops.append("step_budget")
        return {"episode": job, "code_commit": self.commit, "seed": self.options.seed * 1_000_000 + job,
                "n_objects": len(spec.objects),
                "objects": [{"shape": o.shape, "label": o.label, "rgb": list(o.rgb)} for o in spec.objects],
                "settled": settle["settled"], "stops": stops, "samples": samples}


# ------------------------------------------------------------------ the dataset on disk
def code_commit() -> str:
    here = PACKAGE_DIR
    try:
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--", "."], capture_output=True,
                               text=True, timeout=10).stdout.strip()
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


def write_manifest(out: Path, config: Config, options: CollectOptions, records: dict, samples: int,
                   wall_s: float) -> dict[str, Any]:
    episodes = dataset_episodes(records, samples)
    previous = load_manifest(out) or {}
    manifest = {"format": FORMAT, "configuration": configuration_of(config, options),
                "seeds": {"collection": options.seed, "scene_seed": "seed * 1000000 + episode",
                          "episode_rng": "[seed, episode] for the object count; [seed, episode, 1] for the actions"},
                "code_commit": code_commit(), "samples_requested": samples, "episodes": len(episodes),
                "episodes_finished": len(records), "complete": bool(episodes),
                "counts": counts(records, episodes or sorted(records)),
                "wall_s_total": previous.get("wall_s_total", 0.0) + wall_s}
    atomic_write_json(out / "manifest.json", manifest)
    return manifest


# ------------------------------------------------------------------ the observation cache
def build_cache(data_dir: Path, *, workers: int = 1, progress: bool = True) -> dict[str, Any]:
    """Re-renders every sample of the dataset whose episode is not yet in DIR/cache (the
    runner's log there: DIR/cache/rendered.jsonl); returns the counts and the mismatches."""
    manifest, episodes = read_dataset(data_dir)
    options = CollectOptions(**{k: tuple(v) if isinstance(v, list) else v
                                for k, v in manifest["configuration"]["options"].items()})
    config = config_of(manifest)
    task = RenderTask(str(data_dir), pool_capacity_for(options, config))
    log = ResultLog(Path(data_dir) / "cache" / "rendered.jsonl")
    bar = tqdm(total=len(episodes), desc="episodes rendered", disable=not progress)
    records = run_jobs(task, [e["episode"] for e in episodes], log, workers=workers,
                       on_record=lambda record: bar.update(1))
    bar.close()
    wanted = [records[e["episode"]] for e in episodes if e["episode"] in records]
    failed = [r for r in wanted if not r["ok"]]
    mismatched = {r["job"]: r["result"]["mismatched_steps"] for r in wanted if r["ok"] and r["result"]["mismatched_steps"]}
    return {"episodes": len(episodes), "rendered": len(wanted) - len(failed), "failed": len(failed),
            "samples": sum(r["result"]["samples"] for r in wanted if r["ok"]), "mismatched": mismatched}


# ------------------------------------------------------------------ the command
def collect(out: Path, *, samples: int, workers: int, options: CollectOptions, config: Config,
            ray_address: str | None = None, progress: bool = True) -> dict[str, Any]:
    """Runs (or continues) a collection into `out`; returns the manifest."""
    manifest = load_manifest(out)
    if manifest is not None and manifest["configuration"] != configuration_of(config, options):
        raise CollectError(f"{out}: holds a collection made with another configuration or options "
                           f"(see its manifest.json); expected the same, or another --out")
    out.mkdir(parents=True, exist_ok=True)
    log = ResultLog(out / "episodes.jsonl")
    records = log.records()
    started = time.perf_counter()
    # A folder always holds its manifest, so that a continuation is checked against it even
    # after a kill; it is rewritten every 20 scenes and at the end.
    write_manifest(out, config, options, records, samples, 0.0)
    last_written = [time.perf_counter(), len(records)]
    task = CollectTask(config, options, pool_capacity_for(options, config), code_commit())
    total = sum(len(r["result"]["samples"]) for r in records.values() if r["ok"])
    labels = Counter(s["label"] for r in records.values() if r["ok"] for s in r["result"]["samples"])
    initial = total
    bar = tqdm(total=samples, initial=min(total, samples), desc="samples", unit="sample", disable=not progress)

    def on_record(record: dict) -> None:
        nonlocal total
        records[record["job"]] = record
        new = record["result"]["samples"] if record["ok"] else []
        total += len(new)
        labels.update(s["label"] for s in new)
        minutes = (time.perf_counter() - started) / 60
        bar.update(max(0, min(total, samples) - min(total - len(new), samples)))
        bar.set_postfix_str(f"{(total - initial) / max(minutes, 1e-9):.1f}/min labels 0:{labels[0]} "
                            f"1:{labels[1]} 2:{labels[2]} crashed:{sum(not r['ok'] for r in records.values())}")
        if len(records) - last_written[1] >= 20:
            now = time.perf_counter()
            write_manifest(out, config, options, records, samples, now - last_written[0])
            last_written[:] = [now, len(records)]

    # Jobs in order; stop submitting once the finished prefix holds the samples asked for.
    jobs = range(10 * samples + 10)
    run_jobs(task, jobs, log, workers=workers, ray_address=ray_address, on_record=on_record,
             stop=lambda: bool(dataset_episodes(records, samples)))
    bar.close()
    return write_manifest(out, config, options, log.records(), samples, time.perf_counter() - last_written[0])
