"""Calibration: a network's raw value mapped to the expected label on the training data's own
label frequencies, so that grasp and push values share one scale.

The conditional-greedy rule compares a grasp's value with a push's. Trained with L1 on the
natural frequencies, the push network learns the median label, 0 (a push is effective in a
quarter of the samples); trained on label-balanced draws it ranks well but its values are those
of a world where half the pushes work. Neither is comparable with a grasp's value. The map
fitted here, from the training split after training, is monotone (pool-adjacent-violators over
quantile bins of the raw value, then linear between the bins' mean raw values), so it keeps the
network's ranking and turns its value into E[label | raw value] under the training set's own
frequencies: for a push, the chance that it is effective; for a grasp, P(1) + 2 P(2).
"""

from __future__ import annotations

import numpy as np

BINS = 20


def fit_calibration(raw: np.ndarray, labels: np.ndarray, bins: int = BINS) -> dict[str, list[float]]:
    """{"raw": increasing knots, "value": non-decreasing expected labels}: the monotone map."""
    raw, labels = np.asarray(raw, float), np.asarray(labels, float)
    order = np.argsort(raw, kind="stable")
    groups = [g for g in np.array_split(order, min(bins, len(raw))) if len(g)]
    # Pool adjacent violators on the bins' mean labels (weights: bin sizes).
    blocks = [[raw[g].sum(), labels[g].sum(), float(len(g))] for g in groups]
    merged: list[list[float]] = []
    for block in blocks:
        merged.append(block)
        while len(merged) > 1 and merged[-2][1] / merged[-2][2] > merged[-1][1] / merged[-1][2]:
            last = merged.pop()
            merged[-1] = [a + b for a, b in zip(merged[-1], last)]
    knots = [b[0] / b[2] for b in merged]
    values = [b[1] / b[2] for b in merged]
    return {"raw": knots, "value": values}


def apply_calibration(raw: np.ndarray, calibration: dict[str, list[float]] | None) -> np.ndarray:
    """The calibrated values (raw values when there is no map); beyond the knots, the end values."""
    if not calibration:
        return np.asarray(raw, np.float32)
    return np.interp(raw, calibration["raw"], calibration["value"]).astype(np.float32)
