"""Data collection: resumable after SIGINT and SIGKILL with the same samples, a folder of another
configuration refused, and a cache that re-renders exactly what was seen. That a collection on
Ray gives the process pool's samples is checked by `benchmarks/bench_collect.py --ray` (38 s of
two cores); tests/test_runner.py runs the job runner itself on Ray."""

import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import run_cli
from ge_drake.core.config import Config
from ge_drake.core.signals import LOCK_FILE
from ge_drake.learning.collection import build_cache
from ge_drake.learning.dataset import cache_dir, is_validation_episode, read_dataset
from ge_drake.learning.manifest import CollectOptions
from ge_drake.learning.samples import EvaluatorSamples
from processes import finished_lines, started, wait_for_lines, wait_until, wait_until_gone

pytestmark = pytest.mark.slow  # real collections with worker processes: scheduled first

PYTHON = Path(sys.executable).name  # the resume line names the interpreter the command ran on
ARGS = ["--samples", "8", "--seed", "5", "--objects", "4,5", "--steps", "3", "--quiet"]
OPTIONS = CollectOptions(seed=5, objects=(4, 5), steps=3)


def run_collect(out: Path) -> subprocess.Popen:
    """The collector as a person starts it, in a session of its own (a kill takes its workers)."""
    return started("-m", "ge_drake.collect", "--out", out, "--workers", "1", *ARGS)


def dataset_samples(out: Path) -> list:
    """The dataset's episodes without their timings: what must not depend on how it was run."""
    manifest, episodes = read_dataset(out)
    return [json.dumps(e, sort_keys=True) for e in episodes]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    result = run_cli("collect", "--out", out, "--workers", "2", *ARGS)
    assert result.returncode == 0, result.stderr
    return out


def test_the_manifest_counts_the_dataset(uninterrupted):
    manifest, episodes = read_dataset(uninterrupted)
    c = manifest["counts"]
    assert manifest["complete"] and c["samples"] >= 8 and c["samples"] == sum(len(e["samples"]) for e in episodes)
    assert c["samples"] == c.get("grasp", 0) + c.get("push", 0)
    assert c.get("grasp", 0) >= 4 and c.get("push", 0) >= 4, "half the samples asked for are grasps, half pushes"
    assert sum(c.get(f"grasp/label{k}", 0) for k in range(3)) == c.get("grasp", 0)
    assert manifest["configuration"]["options"]["objects"] == [4, 5] and manifest["code_commit"]


def test_a_collector_interrupted_then_killed_leaves_nothing_and_resumes_to_the_same_samples(uninterrupted, tmp_path):
    """Issue 31, on the real process tree: SIGINT stops the run with one line naming what is done
    and the command that resumes, exit 130; SIGKILL of the parent alone (an out-of-memory kill)
    takes its workers with it within 5 s; the same command then finishes with the samples of an
    uninterrupted run."""
    out = tmp_path / "killed"
    log = out / "episodes.jsonl"
    process = run_collect(out)
    wait_for_lines(log, 1, process)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert lines[-1].startswith("SIGINT: stopped with ") and "Traceback" not in stderr, stderr
    assert lines[-1].endswith(f"resume with: {PYTHON} -m ge_drake.collect --out {out} --workers 1 " + " ".join(ARGS))
    assert wait_until_gone(process.pid, 5) == [], "a worker outlived the interrupted run"
    after_interrupt = finished_lines(log)
    assert after_interrupt >= 1

    process = run_collect(out)  # resumed, and killed: the parent only
    wait_for_lines(log, after_interrupt + 1, process)
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    assert wait_until_gone(process.pid, 5) == [], "a worker outlived its SIGKILLed parent"
    episodes_in_all = read_dataset(uninterrupted)[0]["episodes"]
    assert finished_lines(log) < episodes_in_all, "the kill came after the last episode: nothing was left to resume"
    restarted = run_cli("collect", "--out", out, "--workers", "1", *ARGS)  # the same command, resumed
    assert restarted.returncode == 0, restarted.stderr
    assert dataset_samples(out) == dataset_samples(uninterrupted)


def is_data(path: Path) -> bool:
    return path.is_file() and path.name != LOCK_FILE


def test_continuing_a_folder_of_another_configuration_is_refused_and_changes_nothing(uninterrupted):
    def contents() -> dict:  # the data, not the folder's lock (it names the last run that held it)
        return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in uninterrupted.iterdir() if is_data(p)}

    before = contents()
    result = run_cli("collect", "--out", uninterrupted, "--workers", "1", *ARGS[:-1], "--steps", "4")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(uninterrupted) in lines[0] and "another configuration" in lines[0]
    assert contents() == before


def test_the_cache_re_renders_exactly_what_was_seen_resumes_after_sigint_and_reads_back(uninterrupted):
    """`collect cache` sent SIGINT after its first rendered episode stops with exit 130 and one
    line naming the command that resumes, leaving no process (issue 31); the same build then
    renders only the rest, every sample matching its fingerprint, and the dataset reads it."""
    import shutil

    shutil.rmtree(cache_dir(uninterrupted), ignore_errors=True)  # another test may have built it
    log = cache_dir(uninterrupted) / "rendered.jsonl"
    argv = ["cache", "--data", str(uninterrupted), "--workers", "1", "--quiet"]
    process = started("-m", "ge_drake.collect", *argv)
    wait_for_lines(log, 1, process)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    line = stderr.strip().splitlines()[-1]
    assert line.startswith("SIGINT: stopped with ") and "Traceback" not in stderr, stderr
    assert line.endswith(f"resume with: {PYTHON} -m ge_drake.collect " + " ".join(argv)), line
    assert wait_until_gone(process.pid, 5) == [], "a worker outlived the interrupted cache build"
    before = log.read_text()
    episodes = read_dataset(uninterrupted)[0]["episodes"]
    assert 1 <= before.count("\n") < episodes, "the interrupt came after the last episode: nothing was left"

    result = build_cache(uninterrupted, workers=1, progress=False)
    after = log.read_text()
    assert after.startswith(before) and after.count("\n") == episodes  # the rest rendered, once
    assert result["failed"] == 0 and result["mismatched"] == {}, result
    manifest, episodes = read_dataset(uninterrupted)
    assert result["samples"] == manifest["counts"]["samples"]
    for primitive in ("grasp", "push"):
        data = EvaluatorSamples(uninterrupted, primitive, split="all")
        if not len(data):
            continue
        item = data[0]
        assert item["heightmap"].shape == item["target_mask"].shape == item["action_mask"].shape == (1, 224, 224)
        assert item["target_mask"].sum() > 10 and float(item["label"]) in (0.0, 1.0, 2.0)
        assert item["action_mask"].max() == 1.0
        train, val = (EvaluatorSamples(uninterrupted, primitive, split=s) for s in ("train", "val"))
        assert len(train) + len(val) == len(data)
        assert not set(train.episodes()) & set(val.episodes())


def test_the_d415_cache_renders_the_same_states_through_the_noisy_camera(uninterrupted):
    """`collect cache --camera d415`: every sample again, into cache-d415, as the camera-only
    planner would see it: noisy depth near the ideal render's, the segmenter's target mask near
    the label image's."""
    import numpy as np

    from ge_drake.learning.dataset import cache_path

    build_cache(uninterrupted, workers=1, progress=False)
    result = run_cli("collect", "cache", "--data", uninterrupted, "--camera", "d415", "--workers", "1", "--quiet")
    assert result.returncode == 0, result.stderr
    assert "cache-d415" in result.stdout
    manifest, episodes = read_dataset(uninterrupted)
    for episode in episodes:
        with np.load(cache_path(uninterrupted, episode["episode"])) as ideal:
            with np.load(cache_path(uninterrupted, episode["episode"], "d415")) as noisy:
                depth_error = np.abs(noisy["depth_heightmap_m"].astype(float) - ideal["depth_heightmap_m"])
                assert depth_error.max() > 0, "the d415 cache is the ideal render"
                assert np.median(depth_error) < 0.003
                for label_mask, segmented in zip(ideal["target_mask"], noisy["target_mask"]):
                    overlap = (label_mask & segmented).sum() / max(1, (label_mask | segmented).sum())
                    assert label_mask.sum() < 10 or overlap > 0.6, overlap
    data = EvaluatorSamples(uninterrupted, "grasp", split="all", camera="d415")
    assert len(data) == len(EvaluatorSamples(uninterrupted, "grasp", split="all"))


def test_a_tampered_fingerprint_is_reported_by_the_cache(uninterrupted, tmp_path):
    """One sample's recorded fingerprint changed: the cache's re-render of that episode names
    that step, and of another episode nothing."""
    import shutil

    copy = tmp_path / "tampered"
    shutil.copytree(uninterrupted, copy, ignore=shutil.ignore_patterns("cache"))
    log = copy / "episodes.jsonl"
    lines = log.read_text().splitlines()
    record = json.loads(lines[0])
    sample = record["result"]["samples"][0]
    sample["observed"]["depth"] = "0" * len(sample["observed"]["depth"])
    lines[0] = json.dumps(record, separators=(",", ":"))
    log.write_text("\n".join(lines) + "\n")
    from ge_drake.learning.collection import pool_capacity_for
    from ge_drake.learning.dataset import RenderTask

    task = RenderTask(str(copy), pool_capacity_for(OPTIONS, Config()))  # the cache's own task, in this process
    task.setup()
    assert task.run(record["job"])["mismatched_steps"] == [sample["step"]]
    untouched = json.loads(lines[1])["job"]
    assert task.run(untouched)["mismatched_steps"] == []


def test_the_split_is_by_episode_and_pinned():
    """The validation episodes are fixed by their ids (a hash of the id): pinned here, so a
    change to the split shows, and about a tenth of them."""
    val = [k for k in range(200) if is_validation_episode(k)]
    assert val == [3, 5, 44, 45, 56, 83, 90, 109, 114, 115, 119, 144, 150, 153, 165, 195]
    assert 0.07 < sum(is_validation_episode(k) for k in range(2000)) / 2000 < 0.13


def test_training_interrupted_keeps_its_checkpoint_and_resumes(uninterrupted, tmp_path):
    """SIGTERM mid-training (a cluster's preemption, `kill`): exit 143, one line with the epochs
    done and the command that resumes; the checkpoint holds every finished epoch, and the same
    command goes on from it, until a SIGINT (exit 130)."""
    from ge_drake.learning.training import checkpoint_epochs

    build_cache(uninterrupted, workers=1, progress=False)
    out = tmp_path / "weights"
    args = ["--data", str(uninterrupted), "--primitive", "grasp", "--out", str(out), "--epochs", "400", "--quiet"]
    process, stderr = train_until(args, out / "checkpoint.pt", 2, signal.SIGTERM)
    assert process.returncode == 143, stderr
    line = stderr.strip().splitlines()[-1]
    done = checkpoint_epochs(out / "checkpoint.pt")
    assert line.startswith(f"SIGTERM: stopped with {done} of 400 epochs done") and "Traceback" not in stderr, stderr
    assert line.endswith(f"resume with: {PYTHON} -m ge_drake.train " + " ".join(args))
    process, stderr = train_until(args, out / "checkpoint.pt", done + 1, signal.SIGINT)  # the same command goes on
    assert process.returncode == 130 and stderr.strip().splitlines()[-1].startswith("SIGINT: stopped with "), stderr
    assert checkpoint_epochs(out / "checkpoint.pt") > done


def train_until(args: list[str], checkpoint: Path, epochs: int, signum: int) -> tuple[subprocess.Popen, str]:
    """`python -m ge_drake.train ARGS`, sent `signum` once its checkpoint holds `epochs` epochs."""
    process = started("-m", "ge_drake.train", *args)
    wait_until(lambda: checkpoint_epochs_safe(checkpoint) >= epochs, process, 120)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    return process, stderr


def checkpoint_epochs_safe(path: Path) -> int:
    from ge_drake.learning.training import checkpoint_epochs

    try:
        return checkpoint_epochs(path)
    except Exception:  # being replaced as we read
        return 0


def test_two_runs_on_one_folder_the_second_refuses_naming_the_first(tmp_path):
    """The first run holds the folder's lock: the second exits 2 with one line naming it and
    writes nothing."""
    from ge_drake.core.signals import folder_lock

    out = tmp_path / "busy"
    with folder_lock(out, "--out", ["-m", "ge_drake.collect", "--out", str(out)]):
        second = run_cli("collect", "--out", out, "--workers", "1", *ARGS)
    assert second.returncode == 2
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "in use by another run" in lines[0] and f"pid {os.getpid()}" in lines[0], lines
    assert not (out / "episodes.jsonl").exists()


@pytest.fixture
def small_filesystem(tmp_path):
    """A 2 MB tmpfs of our own, to fill or make read-only under a running collector (root only:
    mounting needs it)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small filesystem needs root")
    mount = tmp_path / "small"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.decode().strip()}")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(filesystem: Path, leave_bytes: int = 0) -> Path:
    """The filesystem full, to the last block but `leave_bytes`: a file of zeros written until
    it fails (after a reserve of that size, removed at the end)."""
    reserve, filler = filesystem / "reserve", filesystem / "filler"
    reserve.write_bytes(b"\0" * leave_bytes)
    with open(filler, "wb") as f:
        try:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        except OSError:
            pass
    reserve.unlink()
    return filler


def stopped_on_a_write_fault(process: subprocess.Popen, out: Path, fault: str) -> int:
    """The collector's one-line stop on `fault` (exit 1, the resume command, no traceback) and a
    log of whole records only; the number of records."""
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 1, stderr
    line = stderr.strip().splitlines()[-1]
    assert fault in line and f"resume with: {PYTHON} -m ge_drake.collect" in line, stderr
    assert "Traceback" not in stderr
    text = (out / "episodes.jsonl").read_text()
    assert text.endswith("\n") and all(json.loads(record)["ok"] for record in text.splitlines())
    assert f"stopped with {len(text.splitlines())} episodes done" in line, line
    return len(text.splitlines())


def test_a_full_disk_and_a_read_only_folder_stop_the_run_with_whole_lines(small_filesystem):
    """Issue 31, under a running collector: the disk filled (ENOSPC), then, resumed, its folder
    made read-only (a read-only bind mount): each time the run stops with one line and exit 1,
    and the log holds whole records only. Then, in this process, a record that no longer fits
    is cut back by the log's own append, not left half-written."""
    from ge_drake.core.jobs import ResultLog

    out = small_filesystem / "data"
    process = run_collect(out)
    wait_for_lines(out / "episodes.jsonl", 1, process)
    filler = fill(small_filesystem)
    done = stopped_on_a_write_fault(process, out, "No space left on device")

    filler.unlink()
    process = run_collect(out)  # the same command, resumed
    wait_for_lines(out / "episodes.jsonl", done + 1, process)
    subprocess.run(["mount", "--bind", str(out), str(out)], check=True)
    subprocess.run(["mount", "-o", "remount,bind,ro", str(out)], check=True)
    try:
        assert stopped_on_a_write_fault(process, out, "Read-only file system") > done
    finally:
        subprocess.run(["umount", str(out)], check=False)

    fill(small_filesystem)
    log = ResultLog(out / "episodes.jsonl")
    before = log.path.read_bytes()
    with pytest.raises(OSError, match="No space left on device") as raised:
        log.append({"job": 10**6, "ok": True, "result": {"padding": "x" * 20000}})
    assert log.path.read_bytes() == before and raised.value.filename == str(log.path)


def test_training_on_a_full_disk_stops_with_one_line_and_leaves_no_partial_file(uninterrupted, small_filesystem):
    """Issue 31 for training: the weights folder on a filesystem with room for the folder's lock
    but not for a checkpoint: exit 1, one line naming the file, the fault and the command that
    resumes, and no checkpoint or temporary file half-written there."""
    build_cache(uninterrupted, workers=1, progress=False)
    out = small_filesystem / "weights"
    out.mkdir()
    fill(small_filesystem, leave_bytes=64 * 1024)
    args = ["--data", str(uninterrupted), "--primitive", "grasp", "--out", str(out), "--epochs", "1", "--quiet"]
    result = run_cli("train", *args)
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "Traceback" not in result.stderr, lines
    assert str(out / "checkpoint.pt") in lines[0], lines
    resumes = f"the finished epochs are kept: {PYTHON} -m ge_drake.train {' '.join(args)} resumes"
    assert lines[0].endswith(resumes), lines
    assert [p.name for p in out.iterdir() if p.name != LOCK_FILE] == [], lines
