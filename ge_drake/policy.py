"""Policies: map an observation to a decision.

`baseline_policy`: grasp the target at its mask centroid across its narrow axis. It stays a
comparison row once the generators and evaluators exist.
"""

from __future__ import annotations

import numpy as np

from .execution import Decision
from .perception import mask_centre


def narrow_axis_angle_rad(mask: np.ndarray) -> float:
    """World angle of the mask's narrow axis (the jaw axis that closes across the object).
    Pixel (row, col) maps to world (y, x), so a pixel direction (d_col, d_row) is a world (dx, dy)."""
    rows, cols = np.nonzero(mask)
    pts = np.column_stack([cols, rows]).astype(float)
    pts -= pts.mean(axis=0)
    if len(pts) < 3:
        return 0.0
    eigenvalues, eigenvectors = np.linalg.eigh(pts.T @ pts)
    minor = eigenvectors[:, 0]
    return float(np.arctan2(minor[1], minor[0]) % np.pi)


def baseline_policy(obs, station=None, spec=None, record=None) -> Decision | None:
    centre = mask_centre(obs.target_mask)
    if centre is None:
        return None
    return Decision("grasp", centre, narrow_axis_angle_rad(obs.target_mask), source="baseline")
