"""Statistics with honest intervals, for benchmarks and reports."""

from __future__ import annotations

import numpy as np
from scipy.stats import binomtest


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a success rate (no continuity correction); (0, 1) for no
    trials."""
    if trials == 0:
        return (0.0, 1.0)
    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def summary(values) -> dict[str, float]:
    """n, mean, sample standard deviation, median, p95 and max of a sample."""
    v = np.asarray(list(values), float)
    if len(v) == 0:
        return {"n": 0}
    return {"n": int(len(v)), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
            "p50": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v.max())}
