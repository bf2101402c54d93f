"""Reading the training data: the dataset's files and its observation cache (no torch here).

The canonical dataset (learning.collection) stores scene states, not images.
`python -m ge_drake.collect cache --data DIR` (collection.build_cache, with `RenderTask`)
re-renders every sample's observation in the station from its exact stored state and writes
DIR/cache/episode_KKKKKK.npz (heightmaps as float16 metres, target masks);
each re-rendered depth heightmap and target mask is compared with the fingerprint taken at
collection, and a mismatch is reported (the cache command exits 1).

`--camera d415` renders the same states through the noisy camera instead, into DIR/cache-d415,
with the target mask the camera-only planner reads (the color segmenter's,
perception.perceive.camera_view).
The labels stay valid: an action is a pose in the world, and its outcome was judged in the
simulator whatever the camera saw. There is no fingerprint to compare (the collection saw the
ideal camera); each frame's noise is seeded by the config's noise seed and the sample.

`learning.samples.EvaluatorSamples(data_dir, primitive, split)` serves one primitive's samples
as tensors:
heightmap (1, 224, 224) metres, target mask and action mask (1, 224, 224) (the action mask
drawn from the gripper model, generators.grasp_mask / push_mask), and the label. The split into
training and validation is by scene (episode), never by sample, and deterministic: an episode is
a validation episode when the SHA-256 of its id falls in the validation fraction.
"""

from __future__ import annotations

import base64
import hashlib
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ge_drake.core.config import Config, config_from_dict
from ge_drake.core.files import atomic_save_npz
from ge_drake.core.jobs import ResultLog
from ge_drake.core.scene import ObjectSpec, SceneSpec
from ge_drake.perception.observation import Observation
from ge_drake.perception.perceive import camera_view
from ge_drake.sim.observe import observe
from ge_drake.sim.station import Station, StationCache, build_station, load_scene

VALIDATION_FRACTION = 0.1


def is_validation_episode(episode: int, fraction: float = VALIDATION_FRACTION) -> bool:
    digest = int(hashlib.sha256(f"ge_drake.episode/{episode}".encode()).hexdigest()[:8], 16)
    return digest / 0xFFFFFFFF < fraction


def read_dataset(data_dir: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(manifest, the dataset's episodes in order: each the collector's episode result)."""
    data_dir = Path(data_dir)
    manifest_path = data_dir / "manifest.json"
    if not manifest_path.is_file():
        raise ValueError(f"{manifest_path}: not found; expected a dataset made by python -m ge_drake.collect")
    manifest = json.loads(manifest_path.read_text())
    records = ResultLog(data_dir / "episodes.jsonl").records()
    episodes = [records[k]["result"] for k in range(manifest["episodes"]) if k in records and records[k]["ok"]]
    return manifest, episodes


def config_of(manifest: dict[str, Any]) -> Config:
    """The configuration a dataset was collected with, through the typed loader."""
    return config_from_dict(manifest["configuration"]["config"], "manifest.json: configuration.config")


# ------------------------------------------------------------------ re-rendering
def scene_of_sample(episode: dict[str, Any], sample: dict[str, Any]) -> SceneSpec:
    """The scene as the sample found it: the objects then in the scene, in scene order, the
    target among them (their poses are set exactly afterwards, by `restore_state`)."""
    indices = [entry["index"] for entry in sample["state"]]
    objects = tuple(
        ObjectSpec(o["shape"], o["label"], tuple(o["rgb"]), (0.0, 0.0, 0.1), (0.0, 0.0, 0.0))
        for o in (episode["objects"][k] for k in indices)
    )
    return SceneSpec(
        "case", f"episode-{episode['episode']}-step-{sample['step']}", objects, indices.index(sample["target_index"])
    )


def restore_state(station: Station, sample: dict[str, Any]) -> None:
    plant, context = station.plant, station.plant_context
    for pooled, entry in zip(station.blocks.active, sample["state"]):
        q = np.frombuffer(base64.b64decode(entry["q"]), dtype=np.float64)
        plant.SetPositions(context, pooled.body.model_instance(), q)


def render_sample(station_cache: StationCache, episode: dict[str, Any], sample: dict[str, Any]) -> Observation:
    spec = scene_of_sample(episode, sample)
    station = station_cache.for_scene(spec)
    load_scene(station, spec)
    restore_state(station, sample)
    return observe(station, spec)


def _digest(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()[:16]


def observation_fingerprint(obs: Observation) -> dict[str, str]:
    """What a sample records of the observation it was chosen on, and its re-render must match."""
    return {"depth": _digest(obs.depth_heightmap_m), "target_mask": _digest(obs.target_mask)}


def cache_dir(data_dir: Path, camera: str = "ideal") -> Path:
    """Where a dataset's observations through `camera` are cached: DIR/cache for the camera the
    collection saw (ideal), DIR/cache-CAMERA for a re-render through another."""
    return Path(data_dir) / ("cache" if camera == "ideal" else f"cache-{camera}")


def cache_path(data_dir: Path, episode: int, camera: str = "ideal") -> Path:
    return cache_dir(data_dir, camera) / f"episode_{episode:06d}.npz"


@dataclass
class RenderTask:
    """The runner's task for the cache: render every sample of one episode (job = its id)."""

    data_dir: str
    capacity: dict[str, int]
    camera: str = "ideal"

    @property
    def identity(self) -> str:
        return json.dumps({"render": self.data_dir, "capacity": self.capacity, "camera": self.camera}, sort_keys=True)

    def setup(self) -> None:
        manifest, episodes = read_dataset(Path(self.data_dir))
        self.episodes = {e["episode"]: e for e in episodes}
        config = config_of(manifest)
        config = replace(config, camera=replace(config.camera, model=self.camera))
        self.cache = StationCache(config)
        self.cache.station = build_station(config, capacity=self.capacity)

    def run(self, job: int) -> dict[str, Any]:
        episode = self.episodes[job]
        depth, masks, mismatches = [], [], []
        for sample in episode["samples"]:
            obs = render_sample(self.cache, episode, sample)
            if self.camera == "ideal" and observation_fingerprint(obs) != sample["observed"]:
                mismatches.append(sample["step"])
            if self.camera != "ideal":
                obs = camera_view(obs)
            depth.append(obs.depth_heightmap_m.astype(np.float16))
            masks.append(obs.target_mask)
        atomic_save_npz(
            cache_path(Path(self.data_dir), job, self.camera),
            depth_heightmap_m=np.array(depth),
            target_mask=np.array(masks),
            steps=np.array([s["step"] for s in episode["samples"]]),
        )
        return {"samples": len(episode["samples"]), "mismatched_steps": mismatches}
