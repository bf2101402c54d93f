"""The package's structure: imports only go down the pipeline's layers (the import-linter
contracts in pyproject.toml), and no import hides inside a function, where a cycle would show
only at run time."""

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ge_drake"
# Imports allowed inside functions: optional extras only (Ray: pip install -e .[cluster]).
OPTIONAL_EXTRAS: set[str] = {"ray"}


def test_imports_only_go_down_the_pipeline_layers():
    lint = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(lint).exists():
        pytest.skip("import-linter is not installed (pip install -e .[test])")
    result = subprocess.run([lint, "--config", str(PACKAGE.parent / "pyproject.toml")], cwd=PACKAGE.parent,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    assert "2 kept, 0 broken" in result.stdout


def test_the_only_exception_to_the_layers_is_the_named_one():
    """The contract may ignore an import only into `sim.truth` (the simulator's truth the model
    check still reads, issue 28): no other upward import hides in its ignore lists."""
    import tomllib
    contracts = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    ignored = {line for contract in contracts for line in contract.get("ignore_imports", [])}
    assert ignored and all(line.split(" -> ")[1] == "ge_drake.sim.truth" for line in ignored), ignored
    assert all(line.split(" -> ")[0].startswith("ge_drake.planning.") for line in ignored), ignored


def test_no_function_level_imports_in_the_package():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for inner in ast.walk(node):
                    if isinstance(inner, (ast.Import, ast.ImportFrom)):
                        names = [inner.module] if isinstance(inner, ast.ImportFrom) else [a.name for a in inner.names]
                        if not set(names) <= OPTIONAL_EXTRAS:
                            found.append(f"{path.relative_to(PACKAGE.parent)}:{inner.lineno}: {names}")
    assert not found, found
