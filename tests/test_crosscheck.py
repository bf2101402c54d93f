"""A fixed seeded set of settled scenes: the SCT's unsafe and missed rates stay inside bounds.

Measured on 2026-12-12 (20 scenes of 10 blocks, seed 100, 600 candidates of each kind per scene,
12 000 of each in all): grasp unsafe 26.9% [23.2, 30.9], missed 73.6% [71.2, 75.8];
push unsafe 19.1% [18.2, 20.2], missed 37.7% [36.6, 38.7] (95% Wilson intervals). The bounds
below are those intervals widened by about 5 points: a change that moves a rate outside them
changed the SCT, the checker or the simulation, and must be looked at (and BENCHMARKS.md redone).
"""

import pytest

from ge_drake.crosscheck import scene_row, summarise

BOUNDS = {"grasp": {"unsafe_rate": (0.18, 0.36), "missed_rate": (0.66, 0.81)},
          "push": {"unsafe_rate": (0.13, 0.25), "missed_rate": (0.31, 0.44)}}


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
