"""Candidates proposed by the generators and model-checked: the one function the policy and
the data collector share, their differences explicit settings.
"""

from __future__ import annotations

import numpy as np

from ge_drake.planning.generators import Candidates, SCTConfig, roi_pixels

# Sideways clearance the model check demands of the fingers' descent: the simulated arm tracks
# its key poses within a few millimetres, so a zero-clearance pass can still graze a block.
MODEL_CHECK_CLEARANCE_M = 0.003


def uniform_candidates(centre: tuple[int, int], n_grasps: int, n_pushes: int, cells: int, sct: SCTConfig,
                       rng: np.random.Generator) -> tuple[Candidates, Candidates]:
    """The random-sampler ablation: grasps at uniform pixels of the region of interest and
    uniform angles, pushes at uniform pixels in a uniform direction, with no SCT at all."""
    roi = roi_pixels(centre, sct.roi_size_px, cells)
    g, p = roi[rng.integers(len(roi), size=n_grasps)], roi[rng.integers(len(roi), size=n_pushes)]
    return (Candidates("grasp", g, rng.uniform(0, np.pi, n_grasps), np.ones(n_grasps, bool)),
            Candidates("push", p, rng.uniform(-np.pi, np.pi, n_pushes), np.ones(n_pushes, bool)))
