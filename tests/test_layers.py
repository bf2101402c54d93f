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
    result = subprocess.run(
        [lint, "--config", str(PACKAGE.parent / "pyproject.toml")],
        cwd=PACKAGE.parent,
        capture_output=True,
        text=True,
        timeout=120,
    )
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


# The house's limits (issue 27): a module a reader takes in at once, functions that fit a screen.
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
PARSER_BUILDERS = {"build_parser"}  # argparse declarations: long, flat and read as a table


def test_no_module_is_longer_than_the_limit():
    long = {
        str(p.relative_to(PACKAGE.parent)): n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert not long, long


def test_no_function_outside_the_parsers_is_longer_than_the_limit():
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name not in PARSER_BUILDERS:
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}: {length} lines")
    assert not long, long


def _ruff() -> str:
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed (pip install -e .[test])")
    return ruff


def test_ruff_check_passes():
    result = subprocess.run([_ruff(), "check", "."], cwd=PACKAGE.parent, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]


def test_ruff_format_leaves_the_code_as_it_is():
    result = subprocess.run(
        [_ruff(), "format", "--check", "."], cwd=PACKAGE.parent, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
