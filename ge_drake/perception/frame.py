"""A camera frame: what the planner is given, as a real RGB-D camera gives it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform


@dataclass
class CameraModel:
    """Pinhole intrinsics (pixels), the pose of the camera frame C in W, and the step of its
    depth: a D4xx camera's depth unit, a 16-bit depth image's scale (0: continuous depth)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    X_WC: RigidTransform
    depth_unit_m: float = 0.0


@dataclass(frozen=True)
class CameraFrame:
    """One RGB-D frame: rgb (h, w, 3 or 4) uint8, depth_m (h, w) float32 z-depth in metres (0 or
    non-finite where the camera has none), and the camera that took it (intrinsics and X_WC)."""

    rgb: np.ndarray
    depth_m: np.ndarray
    camera: CameraModel
