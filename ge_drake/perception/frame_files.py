"""Camera frames on disk, in the formats real cameras and ROS write: `color.png` (8-bit RGB),
`depth.png` (16-bit, millimetres: a RealSense's and ROS `16UC1`'s unit), `camera_info.yaml` (the
ROS `sensor_msgs/CameraInfo` fields: image size, `camera_matrix`, no distortion) and
`camera_pose.yaml` (`X_WC`, the camera's pose in the world frame W, which here is the UR base
frame B, as a 4 x 4 row-major matrix in metres). A depth of 0 is no depth.

Depth in whole millimetres is what a D415 reports (`--camera d415`), so its frames round-trip
exactly; the ideal camera's float depth is rounded to the millimetre.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from pydrake.math import RigidTransform

from ge_drake.core.files import atomic_write_bytes, atomic_write_text
from ge_drake.perception.frame import CameraFrame, CameraModel

DEPTH_UNIT_M = 0.001


def save_frame(folder: Path, frame: CameraFrame) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    rgb = np.ascontiguousarray(frame.rgb[..., :3])
    atomic_write_bytes(folder / "color.png", cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes())
    depth = np.where(np.isfinite(frame.depth_m) & (frame.depth_m > 0), frame.depth_m, 0.0)
    depth_mm = np.clip(np.round(depth / DEPTH_UNIT_M), 0, 65535).astype(np.uint16)
    atomic_write_bytes(folder / "depth.png", cv2.imencode(".png", depth_mm)[1].tobytes())
    camera = frame.camera
    info = {
        "image_width": int(camera.width),
        "image_height": int(camera.height),
        "camera_name": "ge_drake",
        "camera_matrix": {
            "rows": 3,
            "cols": 3,
            "data": [camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0],
        },
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0.0] * 5},
    }
    atomic_write_text(folder / "camera_info.yaml", yaml.safe_dump(info, sort_keys=False))
    pose = {"X_WC": [[float(v) for v in row] for row in camera.X_WC.GetAsMatrix4()]}
    atomic_write_text(folder / "camera_pose.yaml", yaml.safe_dump(pose, sort_keys=False))
    return folder


def load_frame(folder: Path) -> CameraFrame:
    bgr = cv2.imread(str(folder / "color.png"), cv2.IMREAD_COLOR)
    depth_mm = cv2.imread(str(folder / "depth.png"), cv2.IMREAD_UNCHANGED)
    info = yaml.safe_load((folder / "camera_info.yaml").read_text())
    pose = yaml.safe_load((folder / "camera_pose.yaml").read_text())
    k = info["camera_matrix"]["data"]
    camera = CameraModel(
        int(info["image_width"]),
        int(info["image_height"]),
        float(k[0]),
        float(k[4]),
        float(k[2]),
        float(k[5]),
        RigidTransform(np.asarray(pose["X_WC"], float)),
        DEPTH_UNIT_M,
    )
    # As the D415 model makes it: whole millimetres in float64, then float32 (the same values).
    depth = (depth_mm.astype(np.float64) * DEPTH_UNIT_M).astype(np.float32)
    return CameraFrame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth, camera)
