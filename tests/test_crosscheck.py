"""A fixed seeded set of settled scenes: the SCT's unsafe and missed rates stay inside bounds.

Measured on 2026-12-12 (20 scenes of 10 blocks, seed 100, 600 candidates of each kind per scene,
12 000 of each in all), with the four-piece arch: grasp unsafe 28.6% [24.9, 32.6], missed 72.0%
[69.6, 74.4]; push unsafe 18.4% [17.4, 19.3], missed 32.7% [31.6, 33.7] (95% Wilson intervals).
The bounds below are those intervals widened by about 5 points: a change that moves a rate
outside them changed the SCT, the checker or the simulation, and must be looked at (and
BENCHMARKS.md redone). With the ten-piece arch the same seeds settled differently and measured
grasp unsafe 26.9%, missed 73.6%, push unsafe 19.1%, missed 37.7%.
"""

import pytest

from ge_drake.crosscheck import scene_row, summarise

BOUNDS = {"grasp": {"unsafe_rate": (0.20, 0.38), "missed_rate": (0.65, 0.79)},
          "push": {"unsafe_rate": (0.12, 0.24), "missed_rate": (0.27, 0.39)}}


@pytest.mark.slow
def test_seeded_scene_set_rates_stay_inside_their_bounds(cache):
    rows = [scene_row(cache, k, 10, 100, cache.config, max_candidates=600) for k in range(20)]
    rows = [r for r in rows if r is not None]
    assert len(rows) >= 20
    report = summarise(rows)
    for kind, bounds in BOUNDS.items():
        entry = report[kind]["all"]
        assert entry["n_candidates"] > 10_000
        for rate, (lo, hi) in bounds.items():
            assert lo <= entry[rate] <= hi, (kind, rate, entry[rate])
