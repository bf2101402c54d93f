"""Pictures of a decision (`run_episode --plots`): the colour heightmap with the target outlined,
the scored candidates drawn as small gripper marks coloured by value (grasps: a bar along the
jaw axis; pushes: an arrow along the push), and the chosen one highlighted."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

from .io import atomic_save_figure

matplotlib.use("Agg")
from matplotlib import pyplot as plt  # noqa: E402  (after choosing the headless backend)

MARK_HALF_PX = 8  # a grasp mark's half length along the jaw axis; a push arrow's length is twice it


def decision_figure(color_heightmap: np.ndarray, target_mask: np.ndarray, scored: dict, chosen,
                    path: Path, title: str = "") -> None:
    """`scored`: {"grasp": (pixels (N, 2), angles (N,), values (N,)), "push": (...)}; `chosen`: a
    Decision (or None)."""
    figure, axis = plt.subplots(figsize=(6, 6))
    axis.imshow(color_heightmap, origin="lower")  # row grows with world y: up in the picture
    if target_mask.any():
        axis.contour(target_mask.astype(float), levels=[0.5], colors="white", linewidths=1.5, origin="lower")
    values = np.concatenate([v for _, _, v in scored.values()]) if scored else np.zeros(0)
    low, high = (float(values.min()), float(values.max())) if len(values) else (0.0, 1.0)
    cmap = plt.get_cmap("viridis")
    for kind, (pixels, angles, vals) in scored.items():
        for (row, col), angle, value in zip(pixels, angles, vals):
            colour = cmap((value - low) / (high - low) if high > low else 0.5)
            dx, dy = MARK_HALF_PX * np.cos(angle), MARK_HALF_PX * np.sin(angle)
            if kind == "grasp":
                axis.plot([col - dx, col + dx], [row - dy, row + dy], color=colour, linewidth=1.2, alpha=0.8)
            else:
                axis.arrow(col, row, 2 * dx, 2 * dy, color=colour, width=0.4, head_width=2.5, alpha=0.8)
    if chosen is not None:
        row, col = chosen.pixel
        dx, dy = 2 * MARK_HALF_PX * np.cos(chosen.angle_rad), 2 * MARK_HALF_PX * np.sin(chosen.angle_rad)
        if chosen.primitive == "grasp":
            axis.plot([col - dx, col + dx], [row - dy, row + dy], color="red", linewidth=3)
        else:
            axis.arrow(col, row, dx, dy, color="red", width=1.2, head_width=5)
    mappable = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(low, high))
    figure.colorbar(mappable, ax=axis, fraction=0.046, pad=0.04, label="value")
    axis.set_title(title, fontsize=9)
    axis.set_xlabel("col (x)")
    axis.set_ylabel("row (y)")
    atomic_save_figure(path, figure, dpi=90)
    plt.close(figure)
