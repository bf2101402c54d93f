"""One episode: build the scene in the station, settle it, observe, act, record.

The station comes from a `station.StationCache` (one per process); `sim.observe` renders the
camera into the `Observation` a policy reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydrake.math import RigidTransform

from ge_drake.core.decisions import NoAction
from ge_drake.core.files import atomic_save_npz, atomic_write_json, pose_record
from ge_drake.core.scene import SceneSpec
from ge_drake.core.timing import Stopwatch
from ge_drake.perception.frame_files import save_frame
from ge_drake.perception.observation import Observation
from ge_drake.sim.observe import observed_frame
from ge_drake.sim.outcomes import Failure, SimulatorFault, Stop
from ge_drake.sim.station import Q_HOME, Station, StationCache, hold_arm, load_scene, penetrations, settle

__all__ = [
    "EpisodeRecord",
    "prepare_scene",
    "run_episode",
    "save_step",
    "scene_record",
]


def scene_record(spec: SceneSpec, settled_poses: list[RigidTransform] | None) -> dict[str, Any]:
    objects = []
    for k, obj in enumerate(spec.objects):
        entry = {
            "index": k,
            "shape": obj.shape,
            "label": obj.label,
            "rgb": list(obj.rgb),
            "source": obj.source,
            "pose_initial": pose_record(obj.X_WO),
        }
        if settled_poses is not None:
            entry["pose_settled"] = pose_record(settled_poses[k])
        objects.append(entry)
    target = spec.target
    return {
        "kind": spec.kind,
        "name": spec.name,
        "seed": spec.seed,
        "description": spec.description,
        "notes": list(spec.notes),
        "objects": objects,
        "target": {"index": spec.target_index, "label": target.label, "shape": target.shape},
    }


def save_step(out_dir: Path, step: int, obs: Observation) -> Path:
    arrays = {
        "color_heightmap": obs.color_heightmap,
        "depth_heightmap": obs.depth_heightmap_m,
        "target_mask": obs.target_mask,
        "label_heightmap": obs.label_heightmap,
    }
    if obs.target_mask_segmented is not None:
        arrays["target_mask_segmented"] = obs.target_mask_segmented
    path = out_dir / f"step_{step:02d}.npz"
    atomic_save_npz(path, **arrays)
    return path


@dataclass
class EpisodeRecord:
    """Everything episode.json holds; written again after every action, atomically."""

    scene: dict[str, Any]
    config: dict[str, Any]
    settle: dict[str, Any]
    penetrations: list[dict[str, Any]]
    actions: list[dict[str, Any]]
    result: dict[str, Any]
    executed: list = field(default_factory=list)  # the ActionOutcomes, with their trajectories

    def to_json(self) -> dict[str, Any]:
        return {
            "format": "ge_drake.episode/1",
            "scene": self.scene,
            "settle": self.settle,
            "penetrations_at_start": self.penetrations,
            "actions": self.actions,
            "result": self.result,
            "config": self.config,
        }


def prepare_scene(station: Station, spec: SceneSpec) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Loads and settles the scene; returns the settle record and the start penetrations.
    Raises SimulatorFault when the physics fails doing so."""
    try:
        return _loaded_and_settled(station, spec)
    except RuntimeError as error:
        hold_arm(station, Q_HOME)  # the arm as every episode starts; the next load resets the blocks
        raise SimulatorFault(str(error).splitlines()[0][:200] if str(error) else type(error).__name__) from None


def _loaded_and_settled(station: Station, spec: SceneSpec) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    load_scene(station, spec)
    start = [
        {
            "object": p.object_index,
            "source": spec.objects[p.object_index].source,
            "other": p.other,
            "depth_m": p.depth_m,
        }
        for p in penetrations(station)
    ]
    report = settle(station)
    record = {
        "settled": report.settled,
        "sim_time_s": report.sim_time_s,
        "wall_time_s": report.wall_time_s,
        "still_moving": list(report.moving),
        "below_table": list(report.below_table),
        "outside_workspace": list(report.outside_workspace),
    }
    return record, start


def _no_decision(decision: NoAction | None) -> tuple[Stop, str]:
    """Why the episode stops when the policy gives no decision, as a Stop and as text."""
    if decision is None:  # the target is out of sight: knocked away, buried, or lifted with another
        return Stop.NO_TARGET_IN_VIEW, "no_action: the policy found no target in view"
    return Stop.NO_ACTION, f"no_action: {decision.reason}"


def _carry_out(station: Station, spec: SceneSpec, decision, policy, executor, teller, step: int, record: EpisodeRecord):
    """The executor's outcome of `decision`, recorded as the episode's next action (with the
    policy's log of the decision, when it keeps one) and told to the storyteller."""
    t_start = station.context.get_time()
    outcome = executor(station, spec, decision)
    action = outcome.to_json()
    decision_log = getattr(policy, "last_log", None)  # what the decision did (GEPolicy)
    if decision_log is not None:
        action["decision"] = decision_log.to_json()
    if teller is not None:
        teller.step(step, action, t_start, station.context.get_time())
    record.actions.append(action)
    record.executed.append(outcome)
    return outcome


def _result(
    success: bool,
    motions: int,
    stop: Stop | None,
    stop_failure,
    stop_reason: str | None,
    wall_s: float,
    obs: Observation | None,
) -> dict[str, Any]:
    """episode.json's result: code reads `stop` and `stop_failure`; `stop_reason` is for people.
    `obs`: the last observation (None when the scene never settled)."""
    return {
        "success": success,
        "motions": motions,
        "stop_reason": stop_reason,
        "stop": None if stop is None else stop.value,
        "stop_failure": None if stop_failure is None else stop_failure.value,
        "wall_time_s": wall_s,
        "target_pixels": 0 if obs is None else int(obs.target_mask.sum()),
        "segmentation_iou": None if obs is None else obs.segmentation_iou,
    }


def _faulted(cache: StationCache, spec: SceneSpec, message: str, wall_s: float, out_dir: Path | None) -> EpisodeRecord:
    """The record of an episode whose scene the simulator could not load or settle."""
    settle_record = {"settled": False, "fault": message}
    record = EpisodeRecord(scene_record(spec, None), cache.config.to_dict(), settle_record, [], [], {})
    reason = f"simulator_fault: {message}"
    record.result = _result(False, 0, Stop.SIMULATOR_FAULT, Failure.SIMULATOR_FAULT, reason, wall_s, None)
    if out_dir is not None:
        atomic_write_json(out_dir / "episode.json", record.to_json())
    return record


def run_episode(
    cache: StationCache,
    spec: SceneSpec,
    *,
    max_motions: int,
    out_dir: Path | None,
    policy=None,
    executor=None,
    on_decision=None,
    story=None,
    save_frames: bool = False,
) -> EpisodeRecord:
    """Settles the scene, then up to `max_motions` actions chosen by `policy` and carried out by
    `executor`; writes step_KK.npz before every action and episode.json after each.
    `on_decision(step, obs, decision, policy)` is told each decision before it is carried out
    (`study.plots.decision_plotter` draws it); `story(station, spec)` makes the recording's
    storyteller (recording.EpisodeStory), told the scene, each action and the result. With
    `save_frames`, frame_KK/ holds each step's camera frame as a real camera writes it
    (perception.frame_files)."""
    clock = Stopwatch()
    station = cache.for_scene(spec)
    try:
        settle_record, start_penetrations = prepare_scene(station, spec)
    except SimulatorFault as fault:
        return _faulted(cache, spec, str(fault), clock.elapsed_s, out_dir)
    teller = story(station, spec) if story is not None else None
    if teller is not None:
        teller.begin()
    record = EpisodeRecord(
        scene_record(spec, station.object_poses()), cache.config.to_dict(), settle_record, start_penetrations, [], {}
    )
    success, stop, stop_failure, stop_reason = False, None, None, None
    for step in range(max_motions + 1):
        obs, frame = observed_frame(station, spec)
        if out_dir is not None:
            save_step(out_dir, step, obs)
            if save_frames:
                save_frame(out_dir / f"frame_{step:02d}", frame)
        if step == max_motions or policy is None or success:
            break
        decision = policy(obs, station, spec, record)
        if decision is None or isinstance(decision, NoAction):
            stop, stop_reason = _no_decision(decision)
            break
        if on_decision is not None:
            on_decision(step, obs, decision, policy)
        outcome = _carry_out(station, spec, decision, policy, executor, teller, step, record)
        success = bool(outcome.lifted_target)
        record.result = {"success": success, "motions": len(record.actions)}
        if out_dir is not None:
            atomic_write_json(out_dir / "episode.json", record.to_json())
        if outcome.stop_episode:
            stop, stop_failure, stop_reason = Stop.ACTION_STOPPED, outcome.failure, f"stopped: {outcome.reason}"
            break
    record.result = _result(success, len(record.actions), stop, stop_failure, stop_reason, clock.elapsed_s, obs)
    if teller is not None:
        teller.end(record.result, station.context.get_time())
    if out_dir is not None:
        atomic_write_json(out_dir / "episode.json", record.to_json())
    return record
