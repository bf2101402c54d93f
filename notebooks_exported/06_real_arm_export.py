# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     name: python3
# ---

# %% [markdown]
# # 06 From the simulation to the real UR5e
#
# An episode's executed actions exported as the files a UR5e controller takes: per action a CSV
# (t, q0..q5, qd0..qd5 at 500 Hz), a URScript (`servoj` every sample, the RG2 through a hook) and
# a ROS 2 JointTrajectory, with `index.json`. The joint positions and velocities are drawn
# against the UR5e's limits, the URScript's first lines are shown, and `export check` (which
# parses all three files and compares them sample by sample) is run on them.

# %%
import subprocess
import sys

import matplotlib.pyplot as plt
from _common import QUICK, figures_dir, save

from ge_drake.core.config import Config
from ge_drake.core.scene import random_scene
from ge_drake.export.checks import check_dir, read_csv
from ge_drake.export.limits import VELOCITY_LIMIT_RAD_S, ur5e_limits
from ge_drake.export.writers import export_episode
from ge_drake.planning.policy import DEFAULT_WEIGHTS, make_policy
from ge_drake.sim.episode import run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.station import ARM_JOINTS, StationCache

FIGURES = figures_dir("06_real_arm_export")
cache = StationCache(Config())
spec = random_scene(10, seed=0)  # the default episode: its export passes the check
record = run_episode(
    cache,
    spec,
    max_motions=1 if QUICK else 2,
    out_dir=None,
    policy=make_policy("ge", DEFAULT_WEIGHTS),
    executor=execute,
)
export = FIGURES / "export"
index = export_episode(cache.station, record, export)
print(f"exported {len(record.executed)} action(s): {index}")

# %%
limits = ur5e_limits()
t, q, qd = read_csv(export / "action_00.csv")
figure, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
for j, name in enumerate(ARM_JOINTS):
    axes[0].plot(t, q[:, j], label=name.replace("_joint", ""))
    axes[1].plot(t, qd[:, j])
axes[0].axhline(limits.upper.min(), color="gray", linestyle=":", label="nearest joint limit")
axes[0].axhline(limits.lower.max(), color="gray", linestyle=":")
axes[1].axhline(VELOCITY_LIMIT_RAD_S, color="red", linestyle="--", label="velocity limit")
axes[1].axhline(-VELOCITY_LIMIT_RAD_S, color="red", linestyle="--")
axes[0].set_ylabel("q (rad)")
axes[1].set_ylabel("qd (rad/s)")
axes[1].set_xlabel("t (s)")
axes[0].legend(fontsize=7, ncol=4)
axes[1].legend(fontsize=7)
axes[0].set_title("action_00: joint positions and velocities against the UR5e's limits")
save(figure, FIGURES, "joints_vs_limits.png")

# %%
print("".join((export / "action_00.script").read_text().splitlines(keepends=True)[:8]))
for line in check_dir(export):
    print(line)
result = subprocess.run([sys.executable, "-m", "ge_drake.export", "check", str(export)], capture_output=True, text=True)
print(result.stdout, result.stderr, f"exit {result.returncode}")
assert result.returncode == 0
