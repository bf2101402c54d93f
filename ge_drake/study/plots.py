"""Pictures of a decision (`run_episode --plots`): the color heightmap with the target outlined,
the scored candidates drawn as small gripper marks colored by value (grasps: a bar along the
jaw axis; pushes: an arrow along the push), and the chosen one highlighted."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from ge_drake.core.files import atomic_save_figure

matplotlib.use("Agg")
from matplotlib import pyplot as plt  # noqa: E402  (after choosing the headless backend)
from matplotlib.collections import LineCollection  # noqa: E402

MARK_HALF_PX = 8  # a grasp mark's half length along the jaw axis; a push arrow's length is twice it


def decision_plotter(out_dir: Path, scene_name: str):
    """`run_episode`'s `on_decision`: OUT/step_KK.png of each decision, with the candidates a
    policy that keeps `last_scored` (GEPolicy) scored."""

    def plot(step: int, obs, decision, policy) -> None:
        value = f", value {decision.score:.2f}" if decision.score is not None else ""
        decision_figure(
            obs.color_heightmap,
            obs.target_mask,
            getattr(policy, "last_scored", {}),
            decision,
            out_dir / f"step_{step:02d}.png",
            f"{scene_name} step {step}: {decision.primitive}{value}",
        )

    return plot


def decision_figure(
    color_heightmap: np.ndarray, target_mask: np.ndarray, scored: dict, chosen, path: Path, title: str = ""
) -> None:
    """`scored`: {"grasp": (pixels (N, 2), angles (N,), values (N,)), "push": (...)}; `chosen`: a
    Decision (or None)."""
    figure, axis = plt.subplots(figsize=(6, 6))
    axis.imshow(color_heightmap, origin="lower")  # row grows with world y: up in the picture
    if target_mask.any():
        axis.contour(target_mask.astype(float), levels=[0.5], colors="white", linewidths=1.5, origin="lower")
    values = np.concatenate([v for _, _, v in scored.values()]) if scored else np.zeros(0)
    low, high = (float(values.min()), float(values.max())) if len(values) else (0.0, 1.0)
    cmap = plt.get_cmap("viridis")
    norm = plt.Normalize(low, high) if high > low else plt.Normalize(low - 1.0, low + 1.0)
    # One artist per kind (hundreds of lines and arrows each cost `plan` most of a second).
    for kind, (pixels, angles, vals) in scored.items():
        if not len(vals):
            continue
        rows, cols = np.asarray(pixels, float).T
        dx, dy = MARK_HALF_PX * np.cos(angles), MARK_HALF_PX * np.sin(angles)
        colors = cmap(norm(np.asarray(vals)))
        if kind == "grasp":
            ends = np.stack([np.stack([cols - dx, rows - dy], 1), np.stack([cols + dx, rows + dy], 1)], axis=1)
            axis.add_collection(LineCollection(ends, colors=colors, linewidths=1.2, alpha=0.8))
        else:
            axis.quiver(
                cols, rows, 2 * dx, 2 * dy, color=colors, angles="xy", scale_units="xy", scale=1, width=0.004, alpha=0.8
            )
    if chosen is not None:
        row, col = chosen.pixel
        dx, dy = 2 * MARK_HALF_PX * np.cos(chosen.angle_rad), 2 * MARK_HALF_PX * np.sin(chosen.angle_rad)
        if chosen.primitive == "grasp":
            axis.plot([col - dx, col + dx], [row - dy, row + dy], color="red", linewidth=3)
        else:
            axis.arrow(col, row, dx, dy, color="red", width=1.2, head_width=5)
    mappable = plt.cm.ScalarMappable(cmap=cmap, norm=norm)
    figure.colorbar(mappable, ax=axis, fraction=0.046, pad=0.04, label="value")
    axis.set_title(title, fontsize=9)
    axis.set_xlabel("col (x)")
    axis.set_ylabel("row (y)")
    # The least PNG compression: `plan` writes one per frame, and the default level took 70 ms.
    atomic_save_figure(path, figure, dpi=90, pil_kwargs={"compress_level": 1})
    plt.close(figure)


def plot_summary(summary: dict[str, Any], out: Path) -> None:
    """SR with its 95% Wilson interval per policy and case."""
    policies = list(summary["policies"])
    cases = list(summary["protocol"]["cases"]) + (["all"] if len(summary["protocol"]["cases"]) > 1 else [])
    figure, ax = plt.subplots(figsize=(min(14, max(6, 0.5 * len(cases) * len(policies))), 3.8))
    width = 0.8 / len(policies)
    for i, policy in enumerate(policies):
        block = summary["policies"][policy]
        rows = [block["cases"][c] if c != "all" else block["all"] for c in cases]
        x = np.arange(len(cases)) + i * width
        sr = np.array([r["sr"] for r in rows]) * 100
        err = np.array([[r["sr"] - r["sr_low"], r["sr_high"] - r["sr"]] for r in rows]).T * 100
        ax.bar(x, sr, width, yerr=err, capsize=3, label=policy)
    ax.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, [Path(c).stem for c in cases], rotation=30, ha="right")
    ax.set_ylabel("success rate % (95% Wilson)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8)
    figure.tight_layout()
    atomic_save_figure(out / "success_rates.png", figure, dpi=100)
    plt.close(figure)


def plot_motions(summary: dict[str, Any], out: Path) -> None:
    """How many motions each policy's trials took: successes by motions, then the failures."""
    policies = list(summary["policies"])
    bins = list(next(iter(summary["policies"].values()))["motions_histogram"]) if policies else []
    figure, ax = plt.subplots(figsize=(min(12, max(6, 0.3 * len(bins) * len(policies))), 3.6))
    width = 0.8 / max(1, len(policies))
    for i, policy in enumerate(policies):
        histogram = summary["policies"][policy]["motions_histogram"]
        total = max(1, sum(histogram.values()))
        ax.bar(np.arange(len(bins)) + i * width, [100 * histogram[b] / total for b in bins], width, label=policy)
    ax.set_xticks(
        np.arange(len(bins)) + 0.4 - width / 2,
        [f"{b} motion{'s' * (b != '1')}" if b != "failed" else "failed" for b in bins],
    )
    ax.set_ylabel("% of trials")
    ax.set_title("motions to lift the target")
    ax.legend(fontsize=8)
    figure.tight_layout()
    atomic_save_figure(out / "motions_histogram.png", figure, dpi=100)
    plt.close(figure)
