"""The training data as torch reads it: one primitive's samples of a dataset, from its cache.

Apart from `learning.dataset` (the dataset's files, the cache, the render task), so that the
collector and the cache rebuild, which need no network, start without importing torch (2.3 s
a process: each command and each of its workers).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from ge_drake.learning.dataset import (
    VALIDATION_FRACTION,
    cache_dir,
    cache_path,
    config_of,
    is_validation_episode,
    read_dataset,
)
from ge_drake.planning.generators import grasp_mask, push_mask


def _load_episode(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


class EvaluatorSamples(torch.utils.data.Dataset):
    """One primitive's samples of a dataset, from its cache, as the evaluators read them. The
    maps are read into memory once (float16 heights, boolean masks: about 150 kB a sample), so
    that an epoch's shuffled reads do not decompress an episode file per sample."""

    def __init__(
        self,
        data_dir: Path,
        primitive: str,
        split: str = "train",
        validation_fraction: float = VALIDATION_FRACTION,
        camera: str = "ideal",
    ) -> None:
        if primitive not in ("grasp", "push"):
            raise ValueError(f"primitive: {primitive!r}; expected 'grasp' or 'push'")
        if split not in ("train", "val", "all"):
            raise ValueError(f"split: {split!r}; expected 'train', 'val' or 'all'")
        self.data_dir = Path(data_dir)
        manifest, episodes = read_dataset(self.data_dir)
        self.config = config_of(manifest)
        self.primitive = primitive
        self.camera = camera
        self.items: list[tuple[int, int, dict[str, Any]]] = []  # (episode, position in its cache, sample)
        for episode in episodes:
            validation = is_validation_episode(episode["episode"], validation_fraction)
            if split != "all" and validation != (split == "val"):
                continue
            for position, sample in enumerate(episode["samples"]):
                if sample["action"]["primitive"] == primitive:
                    self.items.append((episode["episode"], position, sample))
        missing = sorted({e for e, _, _ in self.items if not cache_path(self.data_dir, e, camera).exists()})
        if missing:
            raise ValueError(
                f"{cache_dir(self.data_dir, camera)}: {len(missing)} episode(s) not rendered (first "
                f"{missing[0]}); expected python -m ge_drake.collect cache --data {self.data_dir} --camera {camera}"
            )
        self.heightmaps, self.target_masks = self._read_maps()

    def _read_maps(self) -> tuple[np.ndarray, np.ndarray]:
        cells = self.config.workspace.cells
        heights = np.zeros((len(self.items), cells, cells), np.float16)
        targets = np.zeros((len(self.items), cells, cells), bool)
        by_episode: dict[int, list[int]] = {}
        for i, (episode, _, _) in enumerate(self.items):
            by_episode.setdefault(episode, []).append(i)
        for episode, indices in by_episode.items():
            arrays = _load_episode(cache_path(self.data_dir, episode, self.camera))
            positions = [self.items[i][1] for i in indices]
            heights[indices] = arrays["depth_heightmap_m"][positions]
            targets[indices] = arrays["target_mask"][positions]
        return heights, targets

    def __len__(self) -> int:
        return len(self.items)

    def labels(self) -> np.ndarray:
        return np.array([s["label"] for _, _, s in self.items], dtype=np.int64)

    def episodes(self) -> np.ndarray:
        return np.array([e for e, _, _ in self.items], dtype=np.int64)

    def __getitem__(self, i: int) -> dict[str, Any]:
        episode, _, sample = self.items[i]
        cells = self.config.workspace.cells
        action = sample["action"]
        draw = grasp_mask if action["primitive"] == "grasp" else push_mask
        mask = draw(tuple(action["pixel"]), action["angle_rad"], cells, workspace=self.config.workspace)
        return {
            "heightmap": torch.from_numpy(self.heightmaps[i].astype(np.float32))[None],
            "target_mask": torch.from_numpy(self.target_masks[i].astype(np.float32))[None],
            "action_mask": torch.from_numpy(mask.astype(np.float32))[None],
            "label": torch.tensor(float(sample["label"])),
            "pixel": torch.tensor(action["pixel"]),
            "angle_rad": torch.tensor(action["angle_rad"]),
            "episode": episode,
            "step": sample["step"],
        }
