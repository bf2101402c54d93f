"""Meshcat recordings that tell an episode's story.

The visualizer draws what the plant holds, and the blocks wear their scene colors there too
(`sim.station.pool.set_color` recolors their illustration with their perception). `EpisodeStory`
adds what a viewer needs to follow the episode:
- the camera framed on the workspace, from the side opposite the arm;
- a cone over the target, in the target's color, following it from step to step;
- each step's chosen action: a grasp's descent and its two fingers at the grasp pose, open to
  the grasp's opening; a push's path at its height with a cone at its end;
- a label naming the scene, then each step (primitive, value, rule, outcome), then the result,
  each shown while its part of the recording plays.

Drake's MeshcatAnimation keys properties by frame, so each step's drawings become visible at
the step's start and hidden at the next one's. Labels are text rendered by OpenCV onto a
textured quad (Meshcat has no text of its own), so they travel inside the static HTML.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from pydrake.geometry import Box, Cylinder, Mesh, Meshcat, MeshcatCone, MeshcatParams, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from ge_drake.core.config import Workspace
from ge_drake.core.gripper import RG2
from ge_drake.core.scene import SceneSpec
from ge_drake.sim.station import Station

# Drake's Meshcat listens on every interface unless told otherwise, and serves the scene to
# anyone who connects: ours listen on the loopback interface only, unless asked.
LOOPBACK = "localhost"
EVERY_INTERFACE = "*"


def start_meshcat(remote: bool = False) -> Meshcat:
    """A Meshcat server on a free port (Drake's search from 7000) of the loopback interface;
    with `remote`, on every interface, reachable by anyone on the network (no authentication)."""
    params = MeshcatParams()
    params.host = EVERY_INTERFACE if remote else LOOPBACK
    return Meshcat(params)


STORY = "story"  # the Meshcat folder (under /drake) of everything the story adds
GRASP_RGBA = Rgba(0.1, 0.75, 0.25, 0.85)
PUSH_RGBA = Rgba(1.0, 0.5, 0.0, 0.9)
LABEL_PX = (1400, 120)  # width, height of a label's texture
LABEL_WIDTH_M = 0.30


@dataclass(frozen=True)
class CameraFraming:
    """Where the viewer's camera starts, relative to the workspace's center on the table (m):
    behind the table's far side from the arm (the arm's base is at +x), raised, looking at
    the center."""

    offset_m: tuple[float, float, float] = (-0.50, -0.30, 0.45)
    label_offset_m: tuple[float, float, float] = (-0.27, -0.10, 0.10)  # the labels' center, over the near edge

    def camera_in_world(self, ws: Workspace) -> np.ndarray:
        return self.center(ws) + np.asarray(self.offset_m)

    def center(self, ws: Workspace) -> np.ndarray:
        return np.array([*ws.center_xy_m, ws.table_top_z_m])


def facing(p_WL: np.ndarray, p_Wcamera: np.ndarray) -> RigidTransform:
    """A pose at p_WL whose +z points at the camera and whose +x stays level: a label there
    reads upright from the camera."""
    z = p_Wcamera - p_WL
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), p_WL)


def write_label_mesh(text: str, folder: Path, name: str) -> Path:
    """An OBJ quad (LABEL_WIDTH_M wide, in its x-y plane, facing +z) textured with `text`."""
    width_px, height_px = LABEL_PX
    image = np.full((height_px, width_px, 3), 255, np.uint8)
    (w1, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 1.0, 3)
    scale = min(2.4, 0.94 * width_px / max(w1, 1))  # as large as the label holds
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 3)
    cv2.putText(
        image,
        text,
        ((width_px - w) // 2, (height_px + h) // 2),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        (20, 20, 20),
        3,
        cv2.LINE_AA,
    )
    cv2.rectangle(image, (2, 2), (width_px - 3, height_px - 3), (60, 60, 60), 3)
    cv2.imwrite(str(folder / f"{name}.png"), image)
    half_w, half_h = LABEL_WIDTH_M / 2, LABEL_WIDTH_M * height_px / width_px / 2
    (folder / f"{name}.mtl").write_text(f"newmtl label\nKa 1 1 1\nKd 1 1 1\nmap_Kd {name}.png\n")
    (folder / f"{name}.obj").write_text(
        f"mtllib {name}.mtl\nusemtl label\n"
        f"v {-half_w} {-half_h} 0\nv {half_w} {-half_h} 0\nv {half_w} {half_h} 0\nv {-half_w} {half_h} 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
    )
    return folder / f"{name}.obj"


def describe_step(step: int, budget: int, action: dict[str, Any]) -> str:
    """The label of one step, from its episode.json action record."""
    decision = action.get("decision") or {}
    chosen = decision.get("chosen") or {}
    value = chosen.get("value")
    what = {
        "success": "lifted the target"
        if action.get("lifted_target")
        else f"lifted object {action.get('lifted_object')}",
        "failed": "missed",
        "done": "done",
    }.get(action.get("outcome"), action.get("outcome", ""))
    parts = [f"step {step + 1}/{budget}: {action['primitive'].replace('_', ' ')}"]
    if value is not None:
        parts.append(f"value {value:.2f}")
    if decision.get("rule"):
        parts.append(decision["rule"].replace("_", " "))
    return ", ".join(parts) + f" -> {what}"


class EpisodeStory:
    """What one episode's recording adds to the visualizer's (see the module docstring). Made
    once the scene has settled, it records from there until `end`; call `begin`, then `step`
    after each action with its sim-time span, and `end` when the episode is over. The caller
    publishes the recording (`visualizer.PublishRecording()`) afterwards."""

    def __init__(
        self, station: Station, spec: SceneSpec, budget: int, framing: CameraFraming = CameraFraming()
    ) -> None:
        if station.meshcat is None or station.visualizer is None:
            raise ValueError("EpisodeStory needs a station built with a Meshcat")
        self.station, self.spec, self.budget, self.framing = station, spec, budget, framing
        self.meshcat: Meshcat = station.meshcat
        # The story records from the settled scene its first label names: whatever was recorded
        # before (the pool's parked blocks, the drop, an earlier trial) is deleted, so the
        # animation's first frame shows the scene at rest. Fetched after: deleting replaces it.
        station.visualizer.DeleteRecording()
        station.visualizer.StartRecording()
        self.animation = station.visualizer.get_mutable_recording()
        self.ws = station.config.workspace
        self._folder = tempfile.TemporaryDirectory(prefix="ge_drake_story_")
        self._shown: list[str] = []  # the paths visible now (hidden at the next change)
        self._labels = 0
        self.meshcat.Delete(STORY)
        # The visualizer sent the pool's geometry before this scene recolored it: sending it
        # again at the next publish shows the scene's colors.
        station.visualizer.Delete()

    # -------------------------------------------------------------- the parts of the story
    def begin(self) -> None:
        # The settled scene as the first frame (the arm where it rests). The first step may set
        # the arm straight to its pre-grasp before the simulation publishes again.
        visualizer = self.station.visualizer
        visualizer.ForcedPublish(visualizer.GetMyContextFromRoot(self.station.context))
        camera = self.framing.camera_in_world(self.ws)
        self.meshcat.SetCameraPose(camera, self.framing.center(self.ws))
        target = self.spec.target
        rgb = [c / 255 for c in target.rgb]
        # A cone pointing down at the target (MeshcatCone's apex is at its origin, opening up +z).
        self.meshcat.SetObject(f"{STORY}/target", MeshcatCone(0.06, 0.02, 0.02), Rgba(*rgb, 1.0))
        self._mark_target(0.0)
        self._show(0.0, [self._label(f"{self.spec.name}: target = {target.label} (under the cone)")])

    def step(self, index: int, action: dict[str, Any], t_start: float, t_end: float) -> None:
        """Draws step `index`'s action (its episode.json record: key poses, opening) from t_start."""
        path = f"{STORY}/step_{index:02d}"
        poses = [np.asarray(k["X_WT"]["xyz"], float) for k in action.get("key_poses", [])]
        if action["primitive"] == "grasp" and len(poses) >= 2:
            self._draw_grasp(path, action, poses)
        elif len(poses) >= 2:
            self._draw_push(path, action, poses)
        self._mark_target(t_start)
        self._show(t_start, [path, self._label(describe_step(index, self.budget, action))])
        self._mark_target(t_end)

    def end(self, result: dict[str, Any], t_end: float) -> None:
        motions = result.get("motions", 0)
        text = (
            f"success: target lifted in {motions} motion{'s' if motions != 1 else ''}"
            if result.get("success")
            else f"failed after {motions} motions"
            + (f" ({result['stop_reason']})" if result.get("stop_reason") else "")
        )
        self._show(t_end, [self._label(text)])
        self.station.visualizer.StopRecording()
        self._folder.cleanup()

    # -------------------------------------------------------------- drawing
    def _draw_grasp(self, path: str, action: dict[str, Any], poses: list[np.ndarray]) -> None:
        """The descent (a line from the pre-grasp to the grasp) and the two open fingers there."""
        pregrasp, grasp = poses[0], poses[1]
        self._segment(f"{path}/descent", pregrasp, grasp, GRASP_RGBA)
        opening = next(
            (e["opening_m"] for e in action.get("gripper_events", []) if e.get("opening_m")), RG2.max_opening_m
        )
        R = RotationMatrix.MakeZRotation(action["angle_rad"])
        for side in (-1, 1):
            p = grasp + R.multiply([side * (opening / 2 + 0.005), 0.0, 0.0]) + [0, 0, 0.02]
            self.meshcat.SetObject(f"{path}/finger_{'ab'[side > 0]}", Box(0.01, RG2.finger_width_m, 0.04), GRASP_RGBA)
            self.meshcat.SetTransform(f"{path}/finger_{'ab'[side > 0]}", RigidTransform(R, p))

    def _draw_push(self, path: str, action: dict[str, Any], poses: list[np.ndarray]) -> None:
        """The path through the key poses at the push's height, a cone at its end."""
        for k, (a, b) in enumerate(zip(poses[:-1], poses[1:])):
            self._segment(f"{path}/path_{k}", a, b, PUSH_RGBA)
        low = [p for p in poses if p[2] <= min(q[2] for q in poses) + 1e-6]
        start, end = low[0], low[-1]
        direction = end - start
        if np.linalg.norm(direction) > 1e-6:
            # The cone's axis (+z) along the push: its apex at the end, opening back towards the start.
            z = -direction / np.linalg.norm(direction)
            x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
            x /= np.linalg.norm(x)
            R = RotationMatrix(np.column_stack([x, np.cross(z, x), z]))
            self.meshcat.SetObject(f"{path}/head", MeshcatCone(0.03, 0.012, 0.012), PUSH_RGBA)
            self.meshcat.SetTransform(f"{path}/head", RigidTransform(R, end))

    def _segment(self, path: str, a: np.ndarray, b: np.ndarray, rgba: Rgba, radius_m: float = 0.003) -> None:
        """A thin cylinder from a to b (browsers draw Meshcat's lines one pixel wide)."""
        length = float(np.linalg.norm(b - a))
        if length < 1e-6:
            return
        z = (b - a) / length
        x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        self.meshcat.SetObject(path, Cylinder(radius_m, length), rgba)
        self.meshcat.SetTransform(
            path, RigidTransform(RotationMatrix(np.column_stack([x, np.cross(z, x), z])), (a + b) / 2)
        )

    def _label(self, text: str) -> str:
        path = f"{STORY}/label_{self._labels:02d}"
        mesh = write_label_mesh(text, Path(self._folder.name), f"label_{self._labels:02d}")
        self._labels += 1
        self.meshcat.SetObject(path, Mesh(str(mesh)), Rgba(1, 1, 1, 1))
        p_WL = self.framing.center(self.ws) + np.asarray(self.framing.label_offset_m)
        self.meshcat.SetTransform(path, facing(p_WL, self.framing.camera_in_world(self.ws)))
        return path

    def _mark_target(self, t: float) -> None:
        if not self.station.blocks.active[self.spec.target_index].in_scene:
            return  # lifted out: the cone stays where the target was
        X_WO = self.station.object_poses()[self.spec.target_index]
        p = X_WO.translation() + [0.0, 0.0, 0.09]
        X = RigidTransform(RotationMatrix.MakeXRotation(np.pi), p + [0.0, 0.0, 0.06])  # apex down at p
        self.meshcat.SetTransform(f"{STORY}/target", X)
        self.animation.SetTransform(self.animation.frame(t), f"{STORY}/target", X)

    def _show(self, t: float, paths: list[str]) -> None:
        """From sim time t, `paths` are visible and what was shown before is hidden."""
        frame = self.animation.frame(t)
        for path in self._shown:
            self.animation.SetProperty(frame, path, "visible", False)
        for path in paths:
            if frame > 0:
                self.animation.SetProperty(max(frame - 1, 0), path, "visible", False)
            self.animation.SetProperty(frame, path, "visible", True)
        self._shown = list(paths)
