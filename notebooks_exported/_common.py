"""What every notebook here starts with: the quick setting, the figures folder, a headless
matplotlib outside Jupyter. Imported by the notebooks (they run from this folder or with it on
the path); not part of the ge_drake package."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")  # a plain `python 0N_....py` run (CI): files, no windows

QUICK = os.environ.get("GE_DRAKE_QUICK", "0") == "1"  # CI: the small version of each study
REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def figures_dir(notebook: str) -> Path:
    """$GE_DRAKE_FIGURES/<notebook> (default a fresh temporary folder): where figures go."""
    root = os.environ.get("GE_DRAKE_FIGURES")
    folder = Path(root) / notebook if root else Path(tempfile.mkdtemp(prefix=f"ge_drake_{notebook}_"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def save(figure, folder: Path, name: str) -> Path:
    path = folder / name
    figure.savefig(path, dpi=90, bbox_inches="tight")
    print(f"figure: {path}")
    return path
