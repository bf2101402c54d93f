"""Turns each notebook of notebooks_exported/ into an .ipynb with jupytext and runs it top to
bottom in a Jupyter kernel (nbclient), in the quick setting; prints each one's cells and time
and exits 1 on the first error. Needs `pip install -e .[notebooks] nbclient`.

    python scripts/check_notebooks_in_kernel.py [OUT_DIR]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks_exported"


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ge_drake_ipynb_"))
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("GE_DRAKE_QUICK", "1")
    os.environ.setdefault("GE_DRAKE_FIGURES", str(out / "figures"))
    for script in sorted(NOTEBOOKS.glob("0*.py")):
        notebook = out / f"{script.stem}.ipynb"
        subprocess.run(
            ["jupytext", "--to", "notebook", str(script), "-o", str(notebook)], check=True, capture_output=True
        )
        nb = nbformat.read(notebook, as_version=4)
        start = time.perf_counter()
        try:  # the kernel starts in notebooks_exported/, as Jupyter opened there would
            NotebookClient(
                nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}
            ).execute()
        except CellExecutionError as error:
            print(f"{script.name}: error: {str(error).splitlines()[0]}", file=sys.stderr)
            return 1
        nbformat.write(nb, notebook)
        print(
            f"{script.name}: {len(nb.cells)} cells ran in a kernel in {time.perf_counter() - start:.0f} s -> {notebook}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
