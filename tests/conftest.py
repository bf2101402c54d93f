from pathlib import Path

import pytest

PEER_CASES = Path(__file__).resolve().parents[2] / "shared" / "peer_cases"


@pytest.fixture(scope="session")
def peer_cases() -> Path:
    if not PEER_CASES.is_dir():
        pytest.skip(f"peer test scenes not found at {PEER_CASES} (they ship beside the repository, "
                    "not in it)")
    return PEER_CASES


@pytest.fixture(scope="session")
def cache():
    """One station for the whole test session: building one takes seconds and VTK leaks a
    little per build."""
    from ge_drake.config import Config
    from ge_drake.episode import StationCache
    return StationCache(Config())
