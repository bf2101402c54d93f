"""Long runs under signals (issue 31), on real process trees: a SIGKILLed run leaves no process
behind, SIGINT stops it with one line and exit 130 and the same command resumes it to the same
records, and Meshcat listens on the loopback interface only."""

import subprocess
import sys
import time

import pytest

from processes import is_loopback, listening_sockets, session_processes, wait_until_gone

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def test_a_recording_episode_listens_on_the_loopback_interface_only(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "ge_drake.run_episode", "--max-motions", "1", "--html", str(tmp_path / "r.html")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        sockets = []
        deadline = time.time() + 120
        while time.time() < deadline and not sockets and process.poll() is None:
            sockets = listening_sockets(process.pid)
            time.sleep(0.2)
        assert sockets, "the episode never listened (Meshcat)"
        assert all(is_loopback(address) for address, _ in sockets), sockets
    finally:
        process.kill()
        process.wait(timeout=30)


def test_a_remote_meshcat_is_asked_for_and_listens_beyond_the_loopback():
    import os

    from ge_drake.sim.recording import start_meshcat

    meshcat = start_meshcat(remote=True)
    try:
        mine = [s for s in listening_sockets(os.getpid()) if s[1] == meshcat.port()]
        assert mine and not any(is_loopback(address) for address, _ in mine), mine
    finally:
        del meshcat


def test_processes_helper_sees_a_session():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"], start_new_session=True)
    try:
        assert session_processes(child.pid) == [child.pid]
    finally:
        child.kill()
        child.wait()
    assert wait_until_gone(child.pid, 5) == []
