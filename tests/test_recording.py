"""Meshcat recordings that tell the episode's story (recording.EpisodeStory): the labels, the
framing, the commands in the HTML, and the page rendered in headless Chromium, where the
target's color and the other scene colors must be on screen (grey blocks fail)."""

from __future__ import annotations

import base64
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import run_cli
from ge_drake.core.blocks import GREY_RGB
from ge_drake.core.config import DEFAULT_CONFIG
from ge_drake.core.scene import random_scene
from ge_drake.sim.recording import CameraFraming, describe_step, facing, write_label_mesh

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SCENE = ["--scene", "random", "--objects", "8", "--seed", "4"]


def test_a_label_faces_the_camera_and_reads_level():
    camera = CameraFraming().camera_in_world(DEFAULT_CONFIG.workspace)
    X = facing(np.array([-0.5, 0.0, 0.1]), camera)
    R = X.rotation().matrix()
    towards = (camera - X.translation()) / np.linalg.norm(camera - X.translation())
    assert R[:, 2] == pytest.approx(towards) and abs(R[2, 0]) < 1e-12 and R[2, 1] > 0  # up is up


def test_a_label_mesh_is_a_textured_quad(tmp_path):
    obj = write_label_mesh("step 1/5: grasp -> lifted the target", tmp_path, "label_00")
    text = obj.read_text()
    assert "mtllib label_00.mtl" in text and text.count("\nv ") == 4 and text.count("\nf ") == 2
    assert "map_Kd label_00.png" in (tmp_path / "label_00.mtl").read_text()
    image = cv2.imread(str(tmp_path / "label_00.png"))
    assert image is not None and (image < 100).any(), "the text is drawn"


def test_a_step_label_says_what_was_chosen_and_what_came_of_it():
    action = {
        "primitive": "grasp",
        "outcome": "success",
        "lifted_target": False,
        "lifted_object": 3,
        "decision": {"rule": "grasp_lifts_blocker", "chosen": {"value": 0.734}},
    }
    assert describe_step(1, 5, action) == "step 2/5: grasp, value 0.73, grasp lifts blocker -> lifted object 3"
    push = {"primitive": "edge_push", "outcome": "done"}
    assert describe_step(0, 5, push) == "step 1/5: edge push -> done"


def story_paths(html: str) -> set[str]:
    """The /drake/story/... paths named in a StaticHtml page's embedded Meshcat commands."""
    paths: set[str] = set()
    for payload in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html):
        paths |= {m.decode() for m in re.findall(rb"/drake/story/[a-z_0-9/]+", base64.b64decode(payload))}
    return paths


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """One baseline motion on an 8-block random scene, recorded by the command."""
    out = tmp_path_factory.mktemp("recording") / "episode.html"
    result = run_cli("run_episode", *SCENE, "--max-motions", "1", "--policy", "baseline", "--html", out)
    assert result.returncode == 0, result.stderr
    return out


def test_the_recording_holds_the_target_marker_the_action_and_the_labels(recording):
    paths = story_paths(recording.read_text())
    assert "/drake/story/target" in paths
    assert {"/drake/story/label_00", "/drake/story/label_01", "/drake/story/label_02"} <= paths  # scene, step, end
    assert any(p.startswith("/drake/story/step_00/") for p in paths), "the step's action is drawn"


def hue_pixels(image_bgr: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 10) -> int:
    """Pixels of the screenshot with the hue of `rgb` (OpenCV scale, within `tolerance`: the
    lighting shifts it), saturated and lit."""
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    hue = int(cv2.cvtColor(np.uint8([[rgb[::-1]]]), cv2.COLOR_BGR2HSV)[0, 0, 0])
    distance = np.abs(hsv[..., 0].astype(int) - hue)
    distance = np.minimum(distance, 180 - distance)
    return int(((distance <= tolerance) & (hsv[..., 1] > 90) & (hsv[..., 2] > 60)).sum())


# Appended to a copy of the page: once the recording's animation has loaded, it stops playing at
# SEEK_TIME (seconds, JavaScript), and only then is the page shown. Headless Chromium plays the
# animation at the speed it renders (swiftshader, a loaded CI machine), so an unseeked screenshot
# is of any frame; a copy whose animation never loads shows a blank page and fails below.
SEEK = """<script>
document.body.style.visibility = "hidden";
var seekTimer = setInterval(function () {
  var animator = viewer.animator;
  if (animator && animator.duration > 0) {
    animator.pause();
    animator.seek(SEEK_TIME);
    document.body.style.visibility = "visible";
    clearInterval(seekTimer);
  }
}, 10);
</script>
</body>"""
FRAMES = {"first": "0", "last": "animator.duration"}


def at_frame(recording: Path, folder: Path, frame: str) -> Path:
    html = recording.read_text()
    cut = html.rindex("</body>")
    copy = folder / f"{frame}_frame.html"
    copy.write_text(html[:cut] + SEEK.replace("SEEK_TIME", FRAMES[frame]) + html[cut + len("</body>") :])
    return copy


@pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed (scripts/install.sh installs Debian's chromium where apt-get can)",
)
# The last frame only: a second Chromium run for the first frame (the settled scene, the cone
# over the target) cost the suite 20 s; `pytest tests/test_recording.py` with FRAMES as the
# parameter list checks both.
@pytest.mark.parametrize("frame", ["last"])
def test_chromium_shows_the_target_in_its_color_among_the_scene_colors(recording, tmp_path, frame):
    """In Chromium's WebGL, the recording's last frame (the target lifted between the fingers):
    the target's color and the other blocks' colors are on screen. Grey blocks fail."""
    shot = tmp_path / "shot.png"
    result = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--window-size=1280,800",
            "--timeout=20000",
            f"--screenshot={shot}",
            at_frame(recording, tmp_path, frame).as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert shot.is_file(), result.stderr[-2000:]
    image = cv2.imread(str(shot))
    assert image.std() > 5, "the recording's animation loaded within the timeout (the page stays blank until then)"
    spec = random_scene(8, 4)
    target = spec.target.rgb
    assert hue_pixels(image, target) > 300, f"the target's color {target} is on screen"
    others = {o.rgb for k, o in enumerate(spec.objects) if k != spec.target_index and o.rgb != GREY_RGB}
    shown = [rgb for rgb in others if hue_pixels(image, rgb) > 300]
    assert len(shown) >= len(others) - 1, f"other scene colors on screen: {shown} of {sorted(others)}"
