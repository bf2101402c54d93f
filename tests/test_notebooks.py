"""notebooks_exported/: each notebook runs top to bottom as a plain script in its quick setting
(GE_DRAKE_QUICK=1) on the project's real components, and writes the figures it promises."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks_exported").glob("0*.py"))
FIGURES = {"01_station_and_heightmaps": 2, "02_generators_and_model_check": 2, "03_evaluators": 2,
           "04_episode": 1, "05_results": 1, "06_real_arm_export": 1}


def test_there_are_six_notebooks_in_jupytext_percent_format():
    assert [p.stem for p in NOTEBOOKS] == sorted(FIGURES)
    for path in NOTEBOOKS:
        text = path.read_text()
        assert "formats: py:percent" in text and text.count("# %%") >= 3, path.name


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_each_notebook_runs_as_a_script_in_its_quick_setting(path, tmp_path):
    env = {**os.environ, "GE_DRAKE_QUICK": "1", "GE_DRAKE_FIGURES": str(tmp_path)}
    result = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=300, env=env,
                            cwd=path.parent)
    assert result.returncode == 0, result.stderr[-3000:]
    figures = list((tmp_path / path.stem).glob("*.png"))
    assert len(figures) >= FIGURES[path.stem] and all(f.stat().st_size > 5000 for f in figures), figures
    if path.stem == "04_episode":
        assert (tmp_path / path.stem / "episode.html").stat().st_size > 100_000
