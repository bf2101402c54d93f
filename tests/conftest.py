"""Shared fixtures and helpers: the command-line entry points called in this process, one
station for the session, the test meshes' convex pieces from tests/data, and the rule that
nothing skips under CI=true."""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
PEER_CASES = TESTS.parents[1] / "shared" / "peer_cases"
# The CoACD pieces of tests/data/meshes, made once by `python tests/data/make_mesh_cache.py`:
# a fresh machine would decompose the five meshes again in every process that loads them.
MESH_CACHE = TESTS / "data" / "mesh_cache"
IN_CI = os.environ.get("CI", "").lower() == "true"

if os.environ.get("PYTEST_XDIST_WORKER"):
    # Two workers share two cores: torch's own thread pool in each would fight the other worker.
    import torch

    torch.set_num_threads(1)


def pytest_configure(config):
    """Point every process of the session (this one, pytest-xdist's workers and the CLIs the tests
    start) at one scratch copy of the test meshes' pieces, so that the tests neither decompose
    them again nor write to ~/.cache."""
    if os.environ.get("GE_DRAKE_TEST_CACHE"):  # a worker of a session that made it
        return
    folder = Path(tempfile.mkdtemp(prefix="ge_drake_test_cache_"))
    if MESH_CACHE.is_dir():
        shutil.copytree(MESH_CACHE, folder / "meshes")
    os.environ["GE_DRAKE_CACHE"] = os.environ["GE_DRAKE_TEST_CACHE"] = str(folder)
    config._ge_drake_cache = folder


def pytest_unconfigure(config):
    folder = getattr(config, "_ge_drake_cache", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """pytest-xdist (`--dist loadgroup`): the tests of a module that share a module-scoped
    fixture (a collection, a trained net, an exported episode) run on one worker, so that it is
    made once; every other test goes wherever a worker is free."""
    for item in items:
        definitions = getattr(item, "_fixtureinfo", None)
        scopes = {d.scope for defs in (definitions.name2fixturedefs.values() if definitions else ()) for d in defs}
        if "module" in scopes:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
    # The slow ones first (a stable sort: the same order on every worker), so that the short
    # tests fill both workers at the end rather than one long test running alone.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under CI=true a skip is a failure that says what was missing: CI must run every check."""
    outcome = yield
    report = outcome.get_result()
    if IN_CI and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"CI=true and this test would skip: {reason}"


@pytest.fixture(scope="session")
def peer_cases() -> Path:
    if not PEER_CASES.is_dir():
        pytest.skip(f"peer test scenes not found at {PEER_CASES} (they ship beside the repository, not in it)")
    return PEER_CASES


@pytest.fixture(scope="session")
def cache():
    """One station for the whole test session: building one takes seconds and VTK leaks a
    little per build."""
    from ge_drake.core.config import Config
    from ge_drake.sim.station import StationCache

    return StationCache(Config())


@pytest.fixture(scope="session")
def d415():
    """A station with the d415 camera for the session: its depth is whole millimetres, as a
    RealSense's."""
    from ge_drake.core.config import Config, with_camera
    from ge_drake.sim.station import StationCache

    return StationCache(with_camera(Config(), "d415"))


def seen_scene(cache, spec):
    """`spec` loaded in `cache`'s station, settled and seen: (the station, its observation, the
    truth's exact checker with no clearance, the camera-only planner's view of the frame)."""
    from ge_drake.perception.perceive import camera_view
    from ge_drake.planning.model_check import ExactChecker
    from ge_drake.sim.episode import prepare_scene
    from ge_drake.sim.observe import observe
    from ge_drake.sim.truth import scene_from_station

    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    ws = station.config.workspace
    truth = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws, clearance_m=0.0)
    return station, obs, truth, camera_view(obs)


# ------------------------------------------------------------------ command-line entry points
@dataclass(frozen=True)
class CliResult:
    returncode: int
    stdout: str
    stderr: str


def cli_module(command: str):
    """The module `python -m ge_drake.COMMAND` runs: the module itself, or a package's `__main__`."""
    module = importlib.import_module(f"ge_drake.{command}")
    return importlib.import_module(f"ge_drake.{command}.__main__") if hasattr(module, "__path__") else module


def run_cli(command: str, *args: str | Path) -> CliResult:
    """`python -m ge_drake.COMMAND ARGS` called in this process (`main(argv)`, its output
    captured, argparse's `SystemExit` taken as the exit code): the imports are paid once per
    session, not once per call. Any other exception propagates and fails the test, as a
    traceback would."""
    main = cli_module(command).main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 2)
    return CliResult(int(code or 0), out.getvalue(), err.getvalue())


def run_subprocess(command: str, *args: str | Path, timeout: float = 600, **kwargs) -> subprocess.CompletedProcess:
    """`python -m ge_drake.COMMAND ARGS` as a person runs it, in a fresh interpreter: for the few
    tests that prove the console entry itself works."""
    return subprocess.run(
        [sys.executable, "-m", f"ge_drake.{command}", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        **kwargs,
    )


# ------------------------------------------------------------------ made once per session
def made_once(tmp_path_factory, name: str, make) -> Path:
    """A folder `make(folder)` fills once per test session, shared by pytest-xdist's workers (the
    first to ask makes it under a lock; the others wait and read it)."""
    from filelock import FileLock

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the session's folder, above each worker's own
    folder, done = root / name, root / f"{name}.done"
    with FileLock(str(root / f"{name}.lock")):
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            make(folder)
            done.touch()
    return folder


def _two_default_runs(folder: Path) -> None:
    """One run in a fresh interpreter, as a person runs it; the other in this test process at the
    same time, after whatever the process ran before it."""
    runs = [folder / f"run_{k}" for k in range(2)]
    process = subprocess.Popen(
        [sys.executable, "-m", "ge_drake.run_episode", "--out", str(runs[0]), "--export", str(runs[0] / "export")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # An xdist worker runs torch on one thread (above); the fresh interpreter on torch's default,
    # and the evaluators' sums differ in their last bits between thread counts.
    import torch

    fresh = subprocess.run([sys.executable, "-c", "import torch; print(torch.get_num_threads())"], capture_output=True)
    threads = torch.get_num_threads()
    torch.set_num_threads(int(fresh.stdout))
    try:
        here = run_cli("run_episode", "--out", runs[1], "--export", runs[1] / "export")
    finally:
        torch.set_num_threads(threads)
    stdout, stderr = process.communicate(timeout=900)
    assert process.returncode == 0, stderr[-3000:]
    assert here.returncode == 0, here.stderr[-3000:]
    (runs[0] / "stdout.txt").write_text(stdout)
    (runs[1] / "stdout.txt").write_text(here.stdout)


@pytest.fixture(scope="session")
def default_runs(tmp_path_factory) -> tuple[Path, Path]:
    """The README's quick-start episode (`python -m ge_drake.run_episode` on its defaults, with
    --out and --export) run twice at once: in a fresh interpreter as a person runs it, and in a
    test process. The folders the tests of the quick start, of the export and of
    reproducibility across processes read (they must not write into them)."""
    folder = made_once(tmp_path_factory, "default_runs", _two_default_runs)
    return folder / "run_0", folder / "run_1"
