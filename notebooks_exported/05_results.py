# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     name: python3
# ---

# %% [markdown]
# # 05 The task benchmark's results beside the paper's
#
# Read from the committed runs (`benchmarks/results/table1-v2`, `table2-v2`, `novel-v2`: per-trial
# logs and `summary.json`, written by `python -m ge_drake.benchmark`). Success rates carry their
# 95% Wilson intervals; the paper's figures (method_notes.md) are marked where the paper has
# the same row. Nothing here simulates.

# %%
import json

import matplotlib.pyplot as plt
import numpy as np
from _common import REPO, figures_dir, save

FIGURES = figures_dir("05_results")
PAPER = {
    ("random", "ge"): 98.8,
    ("random", "no_push"): 98.1,
    ("random", "no_nontarget_grasp"): 94.2,
    ("random", "random_sampler"): 85.0,
    ("random", "random_choice"): 81.2,
    ("gi", "ge"): 95.0,
    ("gi", "no_push"): 77.2,
}
runs = [REPO / "benchmarks" / "results" / name for name in ("table1-v2", "table2-v2", "novel-v2")]
runs = [run for run in runs if (run / "summary.json").is_file()]

# %%
figure, axes = plt.subplots(1, len(runs), figsize=(6 * len(runs), 4.2), squeeze=False)
for axis, run in zip(axes[0], runs):
    summary = json.loads((run / "summary.json").read_text())
    protocol = summary["protocol"]["name"]
    policies = [p for p, b in summary["policies"].items() if b["all"]["trials"]]
    sr = np.array([summary["policies"][p]["all"]["sr"] for p in policies]) * 100
    low = np.array([summary["policies"][p]["all"]["sr_low"] for p in policies]) * 100
    high = np.array([summary["policies"][p]["all"]["sr_high"] for p in policies]) * 100
    x = np.arange(len(policies))
    axis.bar(x, sr, yerr=[sr - low, high - sr], capsize=4, color="tab:blue", label="ge_drake (95% Wilson)")
    paper = [PAPER.get((protocol, p), np.nan) for p in policies]
    axis.scatter(x, paper, marker="D", color="black", zorder=3, label="paper")
    axis.set_xticks(x, policies, rotation=30, ha="right")
    axis.set_ylim(0, 105)
    axis.set_ylabel("success rate %")
    trials = {p: summary["policies"][p]["all"]["trials"] for p in policies}
    axis.set_title(f"{run.name}: protocol {protocol}, {min(trials.values())}-{max(trials.values())} trials")
    axis.legend(fontsize=8, loc="lower left")
    for policy in policies:
        f = summary["policies"][policy]["all"]
        print(
            f"{run.name} {policy}: SR {100 * f['sr']:.1f}% [{100 * f['sr_low']:.1f}, {100 * f['sr_high']:.1f}] "
            f"of {f['trials']}, {f['motions_per_success']:.2f} motions per success, {f['motions_all']:.2f} over all, "
            f"strikes {f.get('strikes_on_descent', 0)}"
        )
save(figure, FIGURES, "success_rates_vs_paper.png")
