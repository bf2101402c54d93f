"""A user's camera frame from its files, checked: what `python -m ge_drake.plan` reads.

The files are what real cameras and ROS write (`frame_files` writes the same): an 8-bit color
PNG; depth as a 16-bit PNG in the camera's depth unit (`depth_scale` metres per count: 0.001
for a RealSense and ROS `16UC1`) or a float `.npy` in metres; the intrinsics as a ROS
`camera_info` YAML; the camera's pose in the UR base frame (`X_BC`, from a hand-eye
calibration) as a 4 x 4 matrix (`X_BC:` or `X_WC:`) or `xyz` + `quaternion_wxyz`. Every check
names the file and says what was expected: frames of one size, intrinsics that fit them, a depth
unit the table's distance allows, and a pose that puts the workspace in view.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from ge_drake.core.config import Workspace
from ge_drake.core.validation import InputError
from ge_drake.perception.frame import CameraFrame, CameraModel

DEPTH_UNIT_M = 0.001
# The median depth must be within this factor of the table's distance along the optical axis:
# a frame in millimetres read as metres is 1000x off, one of a wall 3 m away is not of a table.
DEPTH_RATIO_RANGE = (0.5, 1.5)
MIN_WORKSPACE_IN_VIEW = 0.9  # of the workspace's corners and center, as a share in the image


def read_color(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED) if path.is_file() else None
    if image is None or image.ndim != 3 or image.shape[2] not in (3, 4) or image.dtype != np.uint8:
        raise InputError(f"--rgb {path}", "not an 8-bit color image", "an 8-bit RGB PNG")
    return cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2RGB)


def read_depth(path: Path, depth_scale: float) -> np.ndarray:
    """(h, w) float32 metres, 0 where the camera has no depth."""
    if not path.is_file():
        raise InputError(f"--depth {path}", "not found", "a 16-bit depth PNG or a .npy of metres")
    if path.suffix == ".npy":
        try:
            depth = np.load(path, allow_pickle=False).astype(np.float64)
        except (ValueError, OSError) as error:
            raise InputError(f"--depth {path}", f"not a numpy array ({error})", "a .npy of float metres") from None
    else:
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None or raw.ndim != 2 or raw.dtype != np.uint16:
            raise InputError(f"--depth {path}", "not a 16-bit single-channel image", "a 16UC1 depth PNG")
        depth = raw.astype(np.float64)
    if depth.ndim != 2:
        raise InputError(f"--depth {path}", f"{depth.ndim} dimensions", "a (height, width) depth image")
    depth = np.where(np.isfinite(depth) & (depth > 0), depth * depth_scale, 0.0)
    return depth.astype(np.float32)


def read_intrinsics(path: Path) -> dict:
    where = f"--camera-info {path}"
    try:
        info = yaml.safe_load(path.read_text())
        k = [float(v) for v in info["camera_matrix"]["data"]]
        width, height = int(info["image_width"]), int(info["image_height"])
    except FileNotFoundError:
        raise InputError(where, "not found", "a ROS camera_info YAML") from None
    except (yaml.YAMLError, TypeError, KeyError, ValueError):
        raise InputError(
            where, "not a camera_info", "image_width, image_height and camera_matrix.data (9 numbers), as ROS writes"
        ) from None
    if len(k) != 9 or not all(np.isfinite(k)) or k[0] <= 0 or k[4] <= 0:
        raise InputError(where, f"camera_matrix {k}", "9 finite numbers with positive focal lengths fx, fy")
    return {"width": width, "height": height, "fx": k[0], "fy": k[4], "cx": k[2], "cy": k[5]}


def read_camera_pose(path: Path) -> RigidTransform:
    """X_BC from `X_BC:`/`X_WC:` (4 x 4, row-major, metres) or `xyz:` + `quaternion_wxyz:`."""
    where = f"--camera-pose {path}"
    try:
        pose = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise InputError(where, "not found", "a YAML of the camera's pose in the UR base frame") from None
    except yaml.YAMLError as error:
        raise InputError(where, f"not YAML ({error})") from None
    expected = "X_BC: a 4 x 4 matrix, or xyz: [x, y, z] with quaternion_wxyz: [w, x, y, z]"
    try:
        if isinstance(pose, dict) and ("X_BC" in pose or "X_WC" in pose):
            matrix = np.asarray(pose.get("X_BC", pose.get("X_WC")), float)
            if matrix.shape != (4, 4) or not np.allclose(matrix[3], [0, 0, 0, 1]):
                raise ValueError
            R = matrix[:3, :3]
            if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
                raise InputError(where, "its rotation is not a rotation", "an orthonormal 3 x 3 with determinant 1")
            return RigidTransform(RotationMatrix(_orthonormal(R)), matrix[:3, 3])
        xyz = np.asarray(pose["xyz"], float)
        q = np.asarray(pose["quaternion_wxyz"], float)
        if xyz.shape != (3,) or q.shape != (4,) or not np.isfinite(np.r_[xyz, q]).all() or np.linalg.norm(q) < 1e-6:
            raise ValueError
        return RigidTransform(Quaternion(q / np.linalg.norm(q)), xyz)
    except (TypeError, KeyError, ValueError):
        raise InputError(where, "no camera pose in it", expected) from None


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    return u @ vt


def load_user_frame(
    rgb: Path, depth: Path, camera_info: Path, camera_pose: Path, depth_scale: float, workspace: Workspace
) -> CameraFrame:
    """The frame of a user's files, checked against each other and against the workspace."""
    color = read_color(rgb)
    depth_m = read_depth(depth, depth_scale)
    if depth_m.shape != color.shape[:2]:
        raise InputError(
            f"--depth {depth}",
            f"{depth_m.shape[1]} x {depth_m.shape[0]} pixels but --rgb is {color.shape[1]} x {color.shape[0]}",
            "frames of the same size (depth aligned to color)",
        )
    k = read_intrinsics(camera_info)
    if (k["height"], k["width"]) != depth_m.shape:
        raise InputError(
            f"--camera-info {camera_info}",
            f"{k['width']} x {k['height']} pixels but the frames are {depth_m.shape[1]} x {depth_m.shape[0]}",
            "the intrinsics of these frames",
        )
    unit = 0.0 if depth.suffix == ".npy" else depth_scale  # a 16-bit image's depth steps by its scale
    camera = CameraModel(
        k["width"], k["height"], k["fx"], k["fy"], k["cx"], k["cy"], read_camera_pose(camera_pose), unit
    )
    check_view(camera, workspace, camera_pose)
    check_depth_unit(depth_m, camera, workspace, depth, depth_scale)
    return CameraFrame(color, depth_m, camera)


def table_distance_m(camera: CameraModel, workspace: Workspace) -> float:
    """How far the table plane is along the camera's optical axis (inf when it looks away)."""
    X = camera.X_WC
    axis_z = X.rotation().matrix()[2, 2]  # the optical axis's world z
    height = X.translation()[2] - workspace.table_top_z_m
    return height / -axis_z if axis_z < -1e-6 and height > 0 else float("inf")


def check_view(camera: CameraModel, workspace: Workspace, pose_file: Path) -> None:
    """The workspace (its corners and center on the table) must be in front of the camera and
    in its image."""
    x0, y0, size, z = workspace.x_min_m, workspace.y_min_m, workspace.size_m, workspace.table_top_z_m
    points_W = np.array([[x0 + a * size, y0 + b * size, z] for a, b in ((0, 0), (0, 1), (1, 0), (1, 1), (0.5, 0.5))])
    X_CW = camera.X_WC.inverse()
    p_C = (X_CW.rotation().matrix() @ points_W.T).T + X_CW.translation()
    ahead = p_C[:, 2] > 0
    u = camera.fx * p_C[:, 0] / np.where(ahead, p_C[:, 2], 1) + camera.cx
    v = camera.fy * p_C[:, 1] / np.where(ahead, p_C[:, 2], 1) + camera.cy
    inside = ahead & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    if inside.mean() < MIN_WORKSPACE_IN_VIEW:
        raise InputError(
            f"--camera-pose {pose_file}",
            f"puts {int((~inside).sum())} of the workspace's 4 corners and center outside the image",
            "the pose of a camera that sees the whole workspace (X_BC: the camera in the UR base frame)",
        )


def check_depth_unit(depth_m: np.ndarray, camera: CameraModel, workspace: Workspace, path: Path, scale: float) -> None:
    valid = depth_m[depth_m > 0]
    if valid.size < 0.2 * depth_m.size:
        raise InputError(f"--depth {path}", f"only {valid.size / depth_m.size:.0%} of pixels hold a depth")
    median, table = float(np.median(valid)), table_distance_m(camera, workspace)
    low, high = DEPTH_RATIO_RANGE
    if not low * table <= median <= high * table:
        raise InputError(
            f"--depth {path}",
            f"median depth {median:.3g} m with --depth-scale {scale:g}, but the table is {table:.2f} m from the camera",
            "depth in the unit --depth-scale gives (0.001: millimetres, RealSense and ROS 16UC1; a .npy in metres: 1)",
        )
