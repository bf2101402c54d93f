"""notebooks_exported/: each notebook runs top to bottom as a script in its quick setting
(GE_DRAKE_QUICK=1) on the project's real components, all six in this one interpreter (their
imports paid once), and its key figure shows what the notebook computed: the figures are
checked through the matplotlib objects each notebook saved, against the data in its namespace."""

from __future__ import annotations

import json
import os
import runpy
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

pytestmark = pytest.mark.slow  # six notebooks: scheduled first

matplotlib.use("Agg")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks_exported"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("0*.py"))
STEMS = [
    "01_station_and_heightmaps",
    "02_generators_and_model_check",
    "03_evaluators",
    "04_episode",
    "05_results",
    "06_real_arm_export",
]


def test_there_are_six_notebooks_in_jupytext_percent_format():
    assert [p.stem for p in NOTEBOOKS] == STEMS
    for path in NOTEBOOKS:
        text = path.read_text()
        assert "formats: py:percent" in text and text.count("# %%") >= 3, path.name


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Every notebook run once: its namespace, and the figures it saved through `_common.save`
    ({file name: matplotlib figure})."""
    figures_root = tmp_path_factory.mktemp("figures")
    saved_env = {k: os.environ.get(k) for k in ("GE_DRAKE_QUICK", "GE_DRAKE_FIGURES")}
    os.environ.update(GE_DRAKE_QUICK="1", GE_DRAKE_FIGURES=str(figures_root))
    sys.path.insert(0, str(NOTEBOOK_DIR))
    sys.modules.pop("_common", None)
    cwd = Path.cwd()
    try:
        import _common

        save = _common.save
        results = {}
        for path in NOTEBOOKS:
            figures = {}

            def recording_save(figure, folder, name, figures=figures):
                figures[name] = figure
                return save(figure, folder, name)

            _common.save = recording_save
            os.chdir(NOTEBOOK_DIR)
            try:
                namespace = runpy.run_path(str(path), run_name="__main__")
            finally:
                os.chdir(cwd)
            results[path.stem] = (namespace, figures, figures_root / path.stem)
        return results
    finally:
        sys.path.remove(str(NOTEBOOK_DIR))
        sys.modules.pop("_common", None)
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def image_data(axis) -> np.ndarray:
    return np.asarray(axis.get_images()[0].get_array())


def test_01_shows_each_scenes_depth_heightmap_and_target_mask(ran):
    namespace, figures, folder = ran["01_station_and_heightmaps"]
    assert len(figures) == len(namespace["scenes"]) == 2
    for (name, figure), obs in zip(figures.items(), namespace["observations"]):
        axes = figure.axes
        np.testing.assert_allclose(image_data(axes[2]), obs.depth_heightmap_m * 1000)
        assert np.array_equal(image_data(axes[3]).astype(bool), obs.target_mask) and obs.target_mask.any()
        assert (folder / name).stat().st_size > 5000


def test_02_draws_every_sct_verdict_where_the_exact_check_put_it(ran):
    namespace, figures, _ = ran["02_generators_and_model_check"]
    subset, kinds = namespace["subset"], namespace["kinds"]
    axis = figures["sct_vs_exact.png"].axes[0]
    drawn = {c.get_label().split(":")[0]: np.asarray(c.get_offsets()) for c in axis.collections if c.get_label()}
    assert sum(int(chosen.sum()) for chosen in kinds.values()) > 0
    for name, chosen in kinds.items():
        expected = subset.pixels[chosen][:, ::-1]
        assert np.array_equal(drawn[name].reshape(-1, 2), expected), name
    generated = namespace["generated"]
    title = figures["sct_candidates.png"].axes[0].get_title()
    assert title.startswith(f"{len(generated.grasps)} grasps") and len(generated.grasps) > 0


def test_03_shows_the_shipped_cards_learning_curves_and_the_scored_decision(ran):
    import matplotlib.image as mpimg

    namespace, figures, folder = ran["03_evaluators"]
    weights = namespace["DEFAULT_WEIGHTS"]
    for axis, primitive in zip(figures["learning_curves.png"].axes, ("grasp", "push")):
        assert np.array_equal(image_data(axis), mpimg.imread(weights / primitive / "learning_curves.png"))
    picture = mpimg.imread(folder / "decision_values.png")
    assert picture.shape[0] > 200 and picture.std() > 0.05
    scored = namespace["policy"].last_scored["grasp"]
    assert namespace["log"].grasp.scored == len(scored[2]) > 0


def test_04_shows_every_step_the_episode_saved(ran):
    namespace, figures, folder = ran["04_episode"]
    steps = namespace["steps"]
    axes = figures["steps.png"].axes
    assert len(steps) == len(axes) == namespace["record"].result["motions"] + 1
    for axis, path in zip(axes, steps):
        assert np.array_equal(image_data(axis), np.load(path)["color_heightmap"])
    assert (folder / "episode.html").stat().st_size > 100_000


def test_05_bars_are_the_committed_benchmarks_success_rates(ran):
    namespace, figures, _ = ran["05_results"]
    runs = namespace["runs"]
    assert len(runs) == 3
    for axis, run in zip(figures["success_rates_vs_paper.png"].axes, runs):
        summary = json.loads((run / "summary.json").read_text())
        rates = [100 * b["all"]["sr"] for b in summary["policies"].values() if b["all"]["trials"]]
        heights = [patch.get_height() for patch in axis.patches]
        np.testing.assert_allclose(heights, rates)


def test_06_plots_the_exported_csvs_joints(ran):
    from ge_drake.export.checks import read_csv

    namespace, figures, folder = ran["06_real_arm_export"]
    _, q, qd = read_csv(folder / "export" / "action_00.csv")
    axes = figures["joints_vs_limits.png"].axes
    lines = [line for line in axes[0].get_lines() if line.get_label().startswith(("shoulder", "elbow", "wrist"))]
    assert len(lines) == 6
    for j, line in enumerate(lines):
        np.testing.assert_allclose(line.get_ydata(), q[:, j])
        np.testing.assert_allclose(axes[1].get_lines()[j].get_ydata(), qd[:, j])
