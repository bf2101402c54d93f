"""Evaluators: one primitive's value for each candidate of one observation (method_notes.md,
Evaluators). For a grasp: lifts the target (2), clears the way (1) or does nothing (0); for a
push: how likely it makes the target easier to grasp.

`Evaluator(net, card)` (or `load_evaluator(DIR)`, from `model.safetensors` and `card.json`)
is called with an `Observation` and a `Candidates` batch of its primitive and returns one value
per candidate, in candidate order, computed in eval mode, batched, under `torch.inference_mode()`.
Architectures (`nets.py`): `fast` (a trunk per observation, an oriented window per candidate) and
`densenet` (the paper's DenseNet-121 network, one pass per candidate).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from ge_drake.planning.evaluators.calibration import apply_calibration, fit_calibration
from ge_drake.planning.evaluators.nets import ARCHITECTURES, DenseNetEvaluator, FastEvaluator
from ge_drake.planning.evaluators.weights import EvaluatorError, load_weights, save_weights
from ge_drake.planning.generators import Candidates, grasp_mask, push_mask

__all__ = [
    "ARCHITECTURES",
    "DenseNetEvaluator",
    "apply_calibration",
    "fit_calibration",
    "Evaluator",
    "EvaluatorError",
    "FastEvaluator",
    "load_evaluator",
    "save_weights",
]

# fp32 timings on these CPUs swung 5-20x until denormals were flushed.
torch.set_flush_denormal(True)
DENSENET_CHUNK = 16  # candidates per DenseNet forward pass


class Evaluator:
    def __init__(self, net: torch.nn.Module, card: dict[str, Any]) -> None:
        self.net = net.eval()
        self.card = card
        self.primitive = card["primitive"]

    def __call__(self, obs, candidates: Candidates) -> np.ndarray:
        """Values (N,) float32 of `candidates` (all of this evaluator's primitive) seen in `obs`:
        the network's, through the card's calibration map when it has one (calibration.py)."""
        if candidates.kind != self.primitive:
            raise ValueError(f"a {self.primitive} evaluator got {candidates.kind} candidates")
        if len(candidates) == 0:
            return np.zeros(0, np.float32)
        heightmap = torch.from_numpy(np.ascontiguousarray(obs.depth_heightmap_m, np.float32))[None, None]
        target = torch.from_numpy(obs.target_mask.astype(np.float32))[None, None]
        with torch.inference_mode():
            if isinstance(self.net, FastEvaluator):
                values = self.net(
                    heightmap,
                    target,
                    torch.from_numpy(candidates.pixels.astype(np.int64)),
                    torch.from_numpy(candidates.angles_rad.astype(np.float32)),
                )
            else:
                values = torch.cat(
                    [
                        self._densenet(heightmap, target, candidates, start)
                        for start in range(0, len(candidates), DENSENET_CHUNK)
                    ]
                )
        return apply_calibration(values.float().numpy(), self.card.get("calibration"))

    def _densenet(self, heightmap, target, candidates: Candidates, start: int) -> torch.Tensor:
        draw = grasp_mask if self.primitive == "grasp" else push_mask
        cells = heightmap.shape[-1]
        chunk = range(start, min(start + DENSENET_CHUNK, len(candidates)))
        masks = torch.from_numpy(
            np.stack([draw(tuple(candidates.pixels[k]), float(candidates.angles_rad[k]), cells) for k in chunk]).astype(
                np.float32
            )
        )[:, None]
        n = len(masks)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return self.net(heightmap.expand(n, -1, -1, -1), target.expand(n, -1, -1, -1), masks)


_LOADED: dict[tuple, Evaluator] = {}


def load_evaluator(directory: str | Path) -> Evaluator:
    """The evaluator in `directory`, loaded once per process and weights file (an Evaluator only
    reads its network): a benchmark worker that loaded the weights anew for every trial grew by
    about 0.4 MB a trial (allocator fragmentation), flat when it keeps one."""
    directory = Path(directory).resolve()
    files = [directory / name for name in ("model.safetensors", "card.json")]
    key = (str(directory), *((f.stat().st_mtime_ns, f.stat().st_size) if f.is_file() else None for f in files))
    if key not in _LOADED:
        net, card = load_weights(directory)
        _LOADED[key] = Evaluator(net, card)
    return _LOADED[key]
