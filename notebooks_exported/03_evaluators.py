# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     name: python3
# ---

# %% [markdown]
# # 03 The evaluators
#
# The shipped evaluators (`models/evaluators/fast/{grasp,push}`, trained here by
# `python -m ge_drake.train` on the project's own data) value every candidate that passed the
# model check: 2 for a grasp that lifts the target, 1 for an effective non-target grasp or push,
# 0 for one that achieves nothing (after calibration, the value is the expected label). Here:
# one decision's candidates colored by value, then the weights' validation figures and
# learning curves.

# %%
import json

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
from _common import QUICK, figures_dir, save

from ge_drake.core.config import Config
from ge_drake.core.scene import random_scene
from ge_drake.planning.policy import DEFAULT_WEIGHTS, make_policy
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache
from ge_drake.study.plots import decision_figure

FIGURES = figures_dir("03_evaluators")
cache = StationCache(Config())
spec = random_scene(8 if QUICK else 15, seed=11)
station = cache.for_scene(spec)
prepare_scene(station, spec)
obs = observe(station, spec)
policy = make_policy("ge", DEFAULT_WEIGHTS)
decision = policy(obs, station, spec)
log = policy.last_log
print(
    f"best grasp {log.best_grasp_value:.2f}, best push {log.best_push_value}, rule {log.rule}: "
    f"{decision.primitive} at {decision.pixel}, value {decision.score:.2f}"
)

# %%
decision_figure(
    obs.color_heightmap,
    obs.target_mask,
    policy.last_scored,
    decision,
    FIGURES / "decision_values.png",
    title=f"{spec.name}: candidates by value; chosen in red ({log.rule})",
)
print(f"figure: {FIGURES / 'decision_values.png'}")

# %% [markdown]
# What the weights' cards say about them (validation split, scenes never trained on).

# %%
figure, axes = plt.subplots(1, 2, figsize=(12, 4))
for axis, primitive in zip(axes, ("grasp", "push")):
    card = json.loads((DEFAULT_WEIGHTS / primitive / "card.json").read_text())
    v = card["validation"]
    print(
        f"{primitive}: {card['architecture']}, {card['train_samples']} training samples, best epoch "
        f"{card['best_epoch']} of {card['epochs']}: AUC {v['auc']:.3f}, MAE {v['mae']:.3f}"
    )
    curves = DEFAULT_WEIGHTS / primitive / "learning_curves.png"
    axis.imshow(mpimg.imread(curves))
    axis.set_title(f"{primitive}: learning curves")
    axis.axis("off")
save(figure, FIGURES, "learning_curves.png")
