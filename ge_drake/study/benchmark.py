"""The task benchmark's trials: the protocols, the scenes each trial runs, how a trial failed,
and the runner's task (`TrialTask`). The command is `python -m ge_drake.benchmark`.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from ge_drake.core.config import Config
from ge_drake.core.files import REPOSITORY_DIR, atomic_write_text
from ge_drake.core.meshes import is_mesh_shape
from ge_drake.core.scene import SceneSpec, random_scene
from ge_drake.core.scene_files import load_case, load_preset
from ge_drake.planning.policy import make_policy
from ge_drake.sim.episode import prepare_scene, run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import visible_target
from ge_drake.sim.outcomes import Failure, SimulatorFault, Stop
from ge_drake.sim.recording import EpisodeStory, start_meshcat
from ge_drake.sim.station import StationCache, capacity_for, shape_counts

matplotlib.use("Agg")


DEFAULT_GI_DIR = REPOSITORY_DIR.parent / "shared" / "peer_cases" / "gi_coordination"


RANDOM_SEED_BASE = 500_000  # far from the training data's scene seeds (collection seed * 1e6 + episode)


NOVEL_SEED_BASE = 600_000


DEFAULT_OBJECTS = {"random": "10,15,20", "novel": "10"}  # --objects when not given


TRIAL_STRIDE = 10_000  # job id = case index * TRIAL_STRIDE + trial


class TrialFailure(StrEnum):
    """Why a trial failed (a trial's `failure`; summary.json counts them)."""

    BUDGET_SPENT = "budget_spent"
    TARGET_LIFTED_WITH_ANOTHER = "target_lifted_with_another"
    TARGET_OUT_OF_WORKSPACE = "target_out_of_workspace"
    NO_TARGET_IN_VIEW = "no_target_in_view"
    SIMULATOR_FAULT = "simulator_fault"
    IK_FAILURE = "ik_failure"
    NO_ACTION_LEFT = "no_action_left"
    CRASHED = "crashed"  # the trial raised; the runner recorded its traceback


FAILURES = tuple(f.value for f in TrialFailure)


class BenchmarkError(ValueError):
    """A bad benchmark input; the message names it."""


# ------------------------------------------------------------------ what the trials are
@dataclass(frozen=True)
class Protocol:
    name: str
    cases: tuple[str, ...]  # "objects10", or a preset file / case name
    trials: int
    budget: int = 5
    jitter_mm: float = 2.0
    jitter_deg: float = 2.0
    target_index: int | None = None
    meshes: tuple[str, ...] = ()  # the novel protocol's mesh objects

    def jobs(self) -> list[int]:
        return [c * TRIAL_STRIDE + t for c in range(len(self.cases)) for t in range(self.trials)]

    def scene(self, job: int, config: Config) -> SceneSpec:
        case, trial = divmod(job, TRIAL_STRIDE)
        name = self.cases[case]
        if self.name in ("random", "novel"):
            n = int(name.removeprefix("objects"))
            novel = self.name == "novel"
            return random_scene(
                n,
                (NOVEL_SEED_BASE if novel else RANDOM_SEED_BASE) + 1000 * n + trial,
                workspace=config.workspace,
                scene=config.scene,
                meshes=self.meshes,
                target_is_mesh=novel,
            )
        spec = (
            load_case(name, workspace=config.workspace)
            if self.name == "cases"
            else load_preset(name, target_index=self.target_index, workspace=config.workspace)
        )
        return jittered(spec, trial, self.jitter_mm * 1e-3, math.radians(self.jitter_deg))


def jittered(spec: SceneSpec, trial: int, shift_m: float, yaw_rad: float) -> SceneSpec:
    """The scene with each object moved by a seeded uniform +-shift_m in x and y and turned by
    +-yaw_rad about z; trial 0 is the scene as given."""
    if trial == 0 or (shift_m == 0 and yaw_rad == 0):
        return spec
    rng = np.random.default_rng([trial, int(hashlib.sha256(spec.name.encode()).hexdigest()[:8], 16)])
    objects = []
    for o in spec.objects:
        dx, dy = rng.uniform(-shift_m, shift_m, 2)
        roll, pitch, yaw = o.rpy_WO
        objects.append(
            type(o)(
                o.shape,
                o.label,
                o.rgb,
                (o.p_WO[0] + dx, o.p_WO[1] + dy, o.p_WO[2]),
                (roll, pitch, yaw + rng.uniform(-yaw_rad, yaw_rad)),
                o.source,
            )
        )
    return SceneSpec(
        spec.kind,
        f"{spec.name}/trial{trial}",
        tuple(objects),
        spec.target_index,
        seed=spec.seed,
        description=spec.description,
        drop=spec.drop,
    )


def failure_of(result: dict[str, Any], actions: list[dict[str, Any]], budget: int) -> TrialFailure | None:
    """Why a trial failed, None for a success: read from the episode's `stop` and
    `stop_failure` and the last action's `failure`, never from message text."""
    if result["success"]:
        return None
    stop, stopped_by = result.get("stop"), result.get("stop_failure")
    if stopped_by == Failure.TARGET_LIFTED_WITH_ANOTHER:
        return TrialFailure.TARGET_LIFTED_WITH_ANOTHER
    if stopped_by == Failure.SIMULATOR_FAULT:
        return TrialFailure.SIMULATOR_FAULT
    if actions and actions[-1].get("failure") == Failure.IK_FAILED and len(actions) < budget:
        return TrialFailure.IK_FAILURE
    if stop == Stop.NO_TARGET_IN_VIEW:
        target_left = any(a.get("target_left_workspace") for a in actions)
        return TrialFailure.TARGET_OUT_OF_WORKSPACE if target_left else TrialFailure.NO_TARGET_IN_VIEW
    if stop == Stop.NO_ACTION:
        return TrialFailure.NO_ACTION_LEFT
    return TrialFailure.BUDGET_SPENT


TRIAL_ACTION_KEYS = ("primitive", "outcome", "failure", "reason", "lifted_target", "lifted_object", "struck_on_descent")


def trial_action(action: dict[str, Any], target_index: int) -> dict[str, Any]:
    """What a trial's record keeps of one episode.json action."""
    decision = action.get("decision") or {}
    return {k: action.get(k) for k in TRIAL_ACTION_KEYS} | {
        "rule": decision.get("rule"),
        "value": (decision.get("chosen") or {}).get("value"),
        "target_left_workspace": target_index in action["left_workspace"],
    }


def scene_digest(scene: dict[str, Any]) -> str:
    """A digest of an episode's scene record (every object's shape, color, initial and settled
    pose): two policies' trials of one job were run on the same scene when their digests agree."""
    return hashlib.sha256(json.dumps(scene["objects"], sort_keys=True).encode()).hexdigest()[:16]


# ------------------------------------------------------------------ the runner's task
MESH_TRIALS_PER_WORKER = 10


@dataclass
class TrialTask:
    """One policy's trials of one protocol (job = case index * TRIAL_STRIDE + trial)."""

    config: Config
    protocol: Protocol
    policy: str
    weights: str
    rule: str = "paper"
    weights_digest: str = ""
    capacity: dict[str, int] = field(default_factory=dict)
    record_failures: str | None = None  # a folder: a Meshcat HTML recording of each failed trial goes there

    @property
    def identity(self) -> str:
        return json.dumps(
            {
                "config": self.config.to_dict(),
                "protocol": asdict(self.protocol),
                "policy": self.policy,
                "rule": self.rule,
                "weights": self.weights_digest,
            },
            sort_keys=True,
        )

    @property
    def jobs_per_worker(self) -> int | None:
        """A protocol with meshes builds a station per trial (`trial_pool`), and pydrake keeps
        some 30 MB of each one built (measured: 695 to 1716 MB over 30 trials); such a worker is
        replaced after MESH_TRIALS_PER_WORKER trials. A fresh worker plays a trial the same."""
        return MESH_TRIALS_PER_WORKER if self.protocol.meshes else None

    def setup(self) -> None:
        # Recording needs a Meshcat in the diagram; it only publishes, so the physics is the same.
        meshcat = start_meshcat() if self.record_failures else None
        self.cache = StationCache(self.config, meshcat=meshcat)  # each trial's pool is built in `run`

    def run(self, job: int) -> dict[str, Any]:
        spec = self.protocol.scene(job, self.config)
        case, trial = divmod(job, TRIAL_STRIDE)
        drawn = spec.target_index
        self.cache.with_pool(trial_pool(self.capacity, spec))
        if self.protocol.name in ("random", "novel"):
            # A random scene's drawn target can end buried after the drop: the trial's target is
            # then another colored block the camera sees (seeded), as in data collection. The
            # episode drops and settles the scene again, to the same state (same drop, same pool).
            station = self.cache.for_scene(spec)
            try:
                prepare_scene(station, spec)
                spec = visible_target(station, spec, np.random.default_rng([trial, 1]))
            except SimulatorFault:
                pass  # the episode meets the same fault and records it (failure simulator_fault)
        policy = make_policy(self.policy, Path(self.weights), self.rule, seed=trial)
        visualizer = self.cache.station.visualizer if self.record_failures else None
        story = functools.partial(EpisodeStory, budget=self.protocol.budget) if visualizer is not None else None
        record = run_episode(
            self.cache,
            spec,
            max_motions=self.protocol.budget,
            out_dir=None,
            policy=policy,
            executor=execute,
            story=story,
        )
        recording = None
        if visualizer is not None:  # the story recorded the episode
            if not record.result["success"]:
                recording = self._save_recording(Path(self.protocol.cases[case]).stem, trial)
            visualizer.DeleteRecording()
        actions = [trial_action(a, spec.target_index) for a in record.actions]
        result = record.result
        return {
            "case": self.protocol.cases[case],
            "trial": trial,
            "scene": spec.name,
            "scene_sha256": scene_digest(record.scene),
            "target_index": spec.target_index,
            "target_redrawn": spec.target_index != drawn,
            "success": result["success"],
            "motions": result["motions"],
            "stop_reason": result.get("stop_reason"),
            "failure": failure_of(result, actions, self.protocol.budget),
            "actions": actions,
            "settled": record.settle["settled"],
            "wall_s": result["wall_time_s"],
            "recording": recording,
        }

    def _save_recording(self, case: str, trial: int) -> str:
        """The trial's Meshcat recording as one HTML file a browser opens offline; its name."""
        self.cache.station.visualizer.PublishRecording()
        name = f"{case}_trial{trial:03d}.html"
        folder = Path(self.record_failures)
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / name, self.cache.station.meshcat.StaticHtml())
        return name


def pool_capacity(protocol: Protocol, config: Config) -> dict[str, int]:
    """Blocks per shape for every trial's scene: one pool, so that a trial plays out the same in
    any worker, fresh or not. Meshes are pooled per trial (`trial_pool`): a novel protocol over
    a corpus draws hundreds, and a pool holding them all does not fit in memory."""
    every = capacity_for(protocol.scene(job, config) for job in protocol.jobs())
    return {shape: n for shape, n in every.items() if not is_mesh_shape(shape)}


def trial_pool(blocks: dict[str, int], spec: SceneSpec) -> dict[str, int]:
    """The pool a trial runs in: every trial's blocks (`pool_capacity`) and this scene's meshes."""
    return {**blocks, **{shape: n for shape, n in shape_counts(spec).items() if is_mesh_shape(shape)}}


def weights_digest(weights: Path) -> str:
    digest = hashlib.sha256()
    for primitive in ("grasp", "push"):
        path = Path(weights) / primitive / "model.safetensors"
        digest.update(path.read_bytes() if path.is_file() else b"none")
    return digest.hexdigest()[:16]
