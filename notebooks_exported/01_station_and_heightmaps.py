# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     name: python3
# ---

# %% [markdown]
# # 01 The station and its heightmaps
#
# The Drake station (a UR5e with an RG2 over a 0.448 m table of toy blocks) drops a seeded random
# scene, lets it settle, and renders it with the top-down RGB-D camera. Perception turns the
# camera image into the policy's inputs: a 224 x 224 color heightmap, a depth heightmap (metres
# above the table, 2 mm cells) and the target's mask from the render's label image. The color
# segmenter, which a real camera would need, is drawn against that label mask.

# %%
import matplotlib.pyplot as plt
import numpy as np
from _common import QUICK, SHARED, figures_dir, save

from ge_drake.core.config import Config
from ge_drake.core.scene import random_scene
from ge_drake.core.scene_files import load_case, load_preset
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache, render

FIGURES = figures_dir("01_station_and_heightmaps")
cache = StationCache(Config())

# %% [markdown]
# A random scene of the paper's protocol (10 objects; 6 in the quick setting) and a
# grasping-invisible preset (the peer cases, when `../shared` is here; else a built-in case).

# %%
gi = SHARED / "peer_cases" / "gi_coordination" / "coordination-00.txt"
scenes = [random_scene(6 if QUICK else 10, seed=3), load_preset(gi) if gi.is_file() else load_case("under_slab")]


def show(spec):
    station = cache.for_scene(spec)
    settle, _ = prepare_scene(station, spec)
    images = render(station)
    obs = observe(station, spec)
    figure, axes = plt.subplots(1, 5, figsize=(17, 3.6))
    axes[0].imshow(images.rgb[:, :, :3])
    axes[0].set_title("camera (RGB)")
    axes[1].imshow(obs.color_heightmap, origin="lower")
    axes[1].set_title("color heightmap")
    depth = axes[2].imshow(obs.depth_heightmap_m * 1000, origin="lower", cmap="viridis")
    figure.colorbar(depth, ax=axes[2], fraction=0.046, label="mm above the table")
    axes[2].set_title("depth heightmap")
    axes[3].imshow(obs.target_mask, origin="lower", cmap="gray")
    axes[3].set_title(f"target mask ({spec.target.label})")
    segmented = obs.target_mask_segmented if obs.target_mask_segmented is not None else np.zeros_like(obs.target_mask)
    overlay = np.zeros((*obs.target_mask.shape, 3))
    overlay[..., 0] = obs.target_mask & ~segmented  # label only: red
    overlay[..., 1] = obs.target_mask & segmented  # both: green
    overlay[..., 2] = segmented & ~obs.target_mask  # color segmenter only: blue
    axes[4].imshow(overlay, origin="lower")
    iou = obs.segmentation_iou
    axes[4].set_title(f"label vs color segmenter (IoU {iou:.2f})" if iou is not None else "no target color")
    for axis in axes[1:]:
        axis.set_xlabel("col (x)")
    figure.suptitle(f"{spec.name}: {len(spec.objects)} objects, settled={settle['settled']}")
    save(figure, FIGURES, f"{spec.name.replace('/', '_').replace('.txt', '')}.png")
    return obs


observations = [show(spec) for spec in scenes]

# %% [markdown]
# The depth heightmap is what the generators read: a block's top is its height above the table
# (a 50 mm cube shows 50 mm). The label mask is exact; the color segmenter agrees with it where
# the target is unoccluded and in view (green), and misses shaded edges (red).

# %%
for spec, obs in zip(scenes, observations):
    print(
        f"{spec.name}: target {spec.target.label}, {int(obs.target_mask.sum())} mask cells, "
        f"top {1000 * obs.depth_heightmap_m.max():.1f} mm"
    )
