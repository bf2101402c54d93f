# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     name: python3
# ---

# %% [markdown]
# # 02 The generators and the model check
#
# The spatial correlation test (SCT) proposes grasps and pushes from the depth heightmap alone:
# a grasp where the center strip stands 25 mm above both finger zones, a push that starts low
# enough next to the target. The exact checker (python-fcl on the RG2's real geometry, against
# the blocks' true poses) then says which of them the gripper could really carry out. Here the
# same candidates are drawn twice: as the SCT proposes them, and colored by the checker's
# verdict: both accept (agree), the SCT accepts what strikes a block (unsafe), the SCT rejects
# what is free (missed).

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from _common import QUICK, REPO, figures_dir, save

from ge_drake.core.config import Config
from ge_drake.core.scene import random_scene
from ge_drake.perception.masks import mask_center
from ge_drake.planning.generators import SCTConfig, generate, grasp_sct, roi_pixels
from ge_drake.planning.model_check import ExactChecker
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache
from ge_drake.sim.truth import scene_from_station

FIGURES = figures_dir("02_generators_and_model_check")
cache = StationCache(Config())
spec = random_scene(8 if QUICK else 15, seed=5)
station = cache.for_scene(spec)
prepare_scene(station, spec)
obs = observe(station, spec)
center = mask_center(obs.target_mask)
ws = station.config.workspace

# %% [markdown]
# The generators' sample: up to 25 SCT-valid candidates per quadrant around the target.

# %%
generated = generate(obs.depth_heightmap_m, center, np.random.default_rng(0), SCTConfig(), workspace=ws)
figure, axis = plt.subplots(figsize=(6, 6))
axis.imshow(obs.color_heightmap, origin="lower")
axis.contour(obs.target_mask.astype(float), levels=[0.5], colors="white")
for (row, col), angle in zip(generated.grasps.pixels, generated.grasps.angles_rad):
    axis.plot(
        [col - 6 * np.cos(angle), col + 6 * np.cos(angle)],
        [row - 6 * np.sin(angle), row + 6 * np.sin(angle)],
        color="yellow",
        linewidth=1,
    )
for (row, col), angle in zip(generated.pushes.pixels, generated.pushes.angles_rad):
    axis.arrow(col, row, 8 * np.cos(angle), 8 * np.sin(angle), color="cyan", width=0.3, head_width=2)
axis.set_title(f"{len(generated.grasps)} grasps (yellow: jaw axis), {len(generated.pushes)} pushes (cyan)")
save(figure, FIGURES, "sct_candidates.png")

# %% [markdown]
# Every SCT verdict of the region of interest against the exact check (a subsample of pixels in
# the quick setting), drawn at each candidate's center.

# %%
roi = roi_pixels(center, SCTConfig().roi_size_px, ws.cells)
candidates = grasp_sct(obs.depth_heightmap_m, roi, SCTConfig(), workspace=ws)
stride = 37 if QUICK else 7
subset = candidates.subset(np.arange(0, len(candidates), stride))
checker = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws)
exact = checker.check_grasps(subset).valid
sct = subset.valid
kinds = {
    "agree (both accept)": sct & exact,
    "unsafe (SCT accepts, exact rejects)": sct & ~exact,
    "missed (SCT rejects, exact accepts)": ~sct & exact,
}
colors = {
    "agree (both accept)": "lime",
    "unsafe (SCT accepts, exact rejects)": "red",
    "missed (SCT rejects, exact accepts)": "orange",
}
figure, axis = plt.subplots(figsize=(6, 6))
axis.imshow(obs.color_heightmap, origin="lower")
for name, chosen in kinds.items():
    axis.scatter(
        subset.pixels[chosen, 1],
        subset.pixels[chosen, 0],
        s=4,
        color=colors[name],
        label=f"{name}: {int(chosen.sum())}",
    )
axis.legend(fontsize=7, loc="upper right")
axis.set_title(f"{len(subset)} grasp candidates, SCT vs the exact check")
save(figure, FIGURES, "sct_vs_exact.png")

# %% [markdown]
# The crosscheck's rates over 100 seeded scenes, from the committed report
# (`python -m ge_drake.crosscheck`, BENCHMARKS.md "SCT against exact collision checks").

# %%
report = json.loads((REPO / "benchmarks" / "results" / "crosscheck.json").read_text())
for kind in ("grasp", "push"):
    block = report["summary"][kind]["all"]
    print(
        f"{kind}: {block['n_candidates']} candidates over {block['scenes']} scenes; of the SCT's accepted, "
        f"{100 * block['unsafe_rate']:.1f}% strike a block (unsafe); of the exactly free, "
        f"{100 * block['missed_rate']:.1f}% the SCT rejects (missed)"
    )
print(
    f"this scene's sample: unsafe {int(kinds['unsafe (SCT accepts, exact rejects)'].sum())} of {int(sct.sum())} "
    f"accepted"
)
