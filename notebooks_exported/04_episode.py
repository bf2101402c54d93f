# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     name: python3
# ---

# %% [markdown]
# # 04 One GE-Grasp episode, step by step
#
# GE-Grasp (generators, model check, evaluators, conditional-greedy rule) in a seeded clutter
# until it lifts the target or spends its budget. Each step: the heightmap it saw, the action it
# chose, the value and the rule that chose it. The whole episode is also kept as a Meshcat
# recording (HTML, opens offline in a browser) that tells the same story: the blocks in their
# scene colors, a cone over the target, each step's action drawn and labelled
# (`ge_drake.sim.recording.EpisodeStory`).

# %%
import functools
import json

import matplotlib.pyplot as plt
import numpy as np
from _common import QUICK, figures_dir, save
from pydrake.geometry import Meshcat

from ge_drake.core.config import Config
from ge_drake.core.scene import random_scene
from ge_drake.planning.policy import DEFAULT_WEIGHTS, make_policy
from ge_drake.sim.episode import run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.recording import EpisodeStory
from ge_drake.sim.station import StationCache

FIGURES = figures_dir("04_episode")
meshcat = Meshcat()
cache = StationCache(Config(), meshcat=meshcat)
spec = random_scene(10 if QUICK else 15, seed=2)
policy = make_policy("ge", DEFAULT_WEIGHTS)
budget = 2 if QUICK else 5
record = run_episode(
    cache,
    spec,
    max_motions=budget,
    out_dir=FIGURES / "episode",
    policy=policy,
    executor=execute,
    story=functools.partial(EpisodeStory, budget=budget),
)
cache.station.visualizer.PublishRecording()  # the story recorded the episode
(FIGURES / "episode.html").write_text(meshcat.StaticHtml())
print(
    f"recording: {FIGURES / 'episode.html'}; success {record.result['success']} in {record.result['motions']} motions"
)

# %% [markdown]
# Each step's heightmap (`step_KK.npz`, what the decision saw) with the action taken.

# %%
episode = json.loads((FIGURES / "episode" / "episode.json").read_text())
steps = sorted((FIGURES / "episode").glob("step_*.npz"))
figure, axes = plt.subplots(1, max(1, len(steps)), figsize=(4.5 * max(1, len(steps)), 4.6), squeeze=False)
for axis, path, action in zip(axes[0], steps, episode["actions"] + [None] * len(steps)):
    step = np.load(path)
    axis.imshow(step["color_heightmap"], origin="lower")
    axis.contour(step["target_mask"].astype(float), levels=[0.5], colors="white")
    if action is not None:
        row, col = action["pixel"]
        angle = action["angle_rad"]
        if action["primitive"] == "grasp":
            axis.plot(
                [col - 14 * np.cos(angle), col + 14 * np.cos(angle)],
                [row - 14 * np.sin(angle), row + 14 * np.sin(angle)],
                color="red",
                linewidth=3,
            )
        else:
            axis.arrow(col, row, 25 * np.cos(angle), 25 * np.sin(angle), color="red", width=1.2, head_width=5)
        chosen = (action.get("decision") or {}).get("chosen") or {}
        value = chosen.get("value")
        axis.set_title(
            f"{path.stem}: {action['primitive']} -> {action['outcome']}\n"
            f"value {value:.2f}, {(action.get('decision') or {}).get('rule', '')}"
            if value is not None
            else f"{path.stem}: {action['primitive']} -> {action['outcome']}",
            fontsize=8,
        )
    else:
        axis.set_title(
            f"{path.stem}: after the episode ({'target lifted' if record.result['success'] else 'budget spent'})",
            fontsize=8,
        )
    axis.set_xticks([])
    axis.set_yticks([])
save(figure, FIGURES, "steps.png")
