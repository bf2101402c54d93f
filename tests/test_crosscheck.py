"""A fixed seeded set of settled scenes: the SCT's unsafe and missed rates stay inside bounds.
The scenes are placed at their pinned settled poses (tests/data/crosscheck_scenes.json); one
is settled again here and must land on its pin.

Measured on 2026-12-12 (20 scenes of 10 blocks, seed 100, 600 candidates of each kind per scene,
12 000 of each in all), with the four-piece arch: grasp unsafe 28.6% [24.9, 32.6], missed 72.0%
[69.6, 74.4]; push unsafe 18.4% [17.4, 19.3], missed 32.7% [31.6, 33.7] (95% Wilson intervals).
The bounds below are those intervals widened by about 5 points: a change that moves a rate
outside them changed the SCT, the checker or the simulation, and must be looked at (and
BENCHMARKS.md redone). With the ten-piece arch the same seeds settled differently and measured
grasp unsafe 26.9%, missed 73.6%, push unsafe 19.1%, missed 37.7%.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from ge_drake.core.scene import ObjectSpec, SceneSpec, random_scene
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.station import load_scene
from ge_drake.study.crosscheck import row_of_scene, summarise
from ge_drake.study.scenes import SettledScene, observed_scene

# The 20 scenes' settled poses (tests/data/make_crosscheck_scenes.py): the drops are simulated
# once there, not in every run; test_the_pinned_scenes_are_what_the_station_settles_today settles
# one again and compares.
PINS = json.loads((Path(__file__).parent / "data" / "crosscheck_scenes.json").read_text())


def pinned_spec(entry: dict) -> SceneSpec:
    objects = tuple(
        ObjectSpec(o["shape"], o["label"], tuple(o["rgb"]), tuple(o["xyz"]), tuple(o["rpy"])) for o in entry["objects"]
    )
    return SceneSpec("case", entry["name"], objects, entry["target_index"])


def pinned_scene(cache, entry: dict) -> SettledScene | None:
    """The scene as it settled, placed (not dropped) in the station and observed."""
    spec = pinned_spec(entry)
    station = cache.for_scene(spec)
    load_scene(station, spec)
    return observed_scene(station, spec)


def test_the_pinned_scenes_are_what_the_station_settles_today(cache):
    """Scene 7's drop, simulated now, settles where its pin says (to 1e-9 m; the simulation is
    deterministic). A change to the simulation fails here first: remake the pins."""
    entry = PINS["scenes"][7]
    spec = random_scene(PINS["objects"], PINS["seed"] + entry["k"])
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    for o, X in zip(entry["objects"], station.object_poses()):
        assert np.abs(X.translation() - o["xyz"]).max() < 1e-9, (o["shape"], X.translation(), o["xyz"])
        assert (
            np.abs(
                X.rotation().matrix()
                - ObjectSpec("", "", (0, 0, 0), (0, 0, 0), tuple(o["rpy"])).X_WO.rotation().matrix()
            ).max()
            < 1e-9
        ), o["shape"]


BOUNDS = {
    "grasp": {"unsafe_rate": (0.20, 0.38), "missed_rate": (0.65, 0.79)},
    "push": {"unsafe_rate": (0.12, 0.24), "missed_rate": (0.27, 0.39)},
}


@pytest.mark.slow
def test_seeded_scene_set_rates_stay_inside_their_bounds(cache):
    rows = []
    for entry in PINS["scenes"]:  # each row made while its scene is the station's
        scene = pinned_scene(cache, entry)
        if scene is not None:
            rows.append(
                row_of_scene(scene, entry["k"], PINS["objects"], PINS["seed"], cache.config, max_candidates=600)
            )
    assert len(rows) >= 20
    report = summarise(rows)
    for kind, bounds in BOUNDS.items():
        entry = report[kind]["all"]
        assert entry["n_candidates"] > 10_000
        for rate, (lo, hi) in bounds.items():
            assert lo <= entry[rate] <= hi, (kind, rate, entry[rate])
