"""python -m ge_drake.benchmark: the task benchmark, how often a policy gets the target and in
how many motions (method_notes.md, Metrics).

    python -m ge_drake.benchmark run --protocol random --policy ge --policy baseline --trials 30 \
        --workers 2 --out results/table1
    python -m ge_drake.benchmark report results/table1

Protocols (`--protocol`):
- `random`: seeded random clutter of 10, 15 and 20 objects (`--objects` to choose), `--trials`
  scenes each; trial t of n objects is `random_scene(n, RANDOM_SEED_BASE + 1000 n + t)`, the
  same scenes for every policy (paired). A drawn target buried after the drop is replaced by
  another coloured block in view (seeded; `target_redrawn` in the trial's record).
- `gi`: the grasping-invisible coordination presets (`--cases-dir`, default
  `../shared/peer_cases/gi_coordination`), `--trials` each. The simulation is deterministic,
  so a trial varies what a physical rerun varies: every object's start pose is jittered by a
  seeded +-`--jitter-mm` in the plane and +-`--jitter-deg` in yaw (trial 0 unjittered), and
  the policy's sampling seed is the trial number.
- `cases`: the project's own adversarial cases (ge_drake/cases), as `gi`.
- `files`: the preset files given with `--files` (and `--target-index`), as `gi`.
- `novel`: seeded clutter of 10 objects (`--objects`), half of them blocks and half meshes from
  `--mesh-dir` (each *.obj at the scale its meshes.yaml gives), the target a coloured mesh:
  objects nobody trained on (the shipped evaluators saw blocks only).

A trial ends with success (the target lifted alone), when the motion budget (`--budget`, 5) is
spent, or earlier when the episode stops (target lifted with another block, target out of view,
a simulator fault, no action left). Trials run on `runner.run_jobs`: one log per policy
(`OUT/POLICY/trials.jsonl`), appended as each trial finishes; rerunning the command skips
finished trials; a crashed trial is recorded with its reason; `--ray` runs them on a cluster.
`OUT/summary.json` and `OUT/summary.md` hold the figures per policy and case: success rate with
its 95% Wilson interval, motions per success and motions over all trials (failures counted at
the budget), grasp success rate, pushes per trial, why trials failed.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import json
import math
import sys
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from pydrake.geometry import Meshcat
from tqdm import tqdm

from .config import Config, load_config
from .episode import StationCache, prepare_scene, run_episode
from .evaluators import EvaluatorError
from .execution import execute
from .inputs import (MAX_MOTIONS_RANGE, OneLineParser, in_range, integer_in_range, number, one_line, output_folder,
                     read_text)
from .io import atomic_save_figure, atomic_write_json, atomic_write_text
from .policy import DEFAULT_WEIGHTS, POLICIES, make_policy, policy_settings
from .recording import EpisodeStory
from .runner import ResultLog, run_jobs
from .scene import (SceneError, SceneSpec, case_names, load_case, load_preset, mesh_folder, parse_object_counts,
                    random_scene)
from .station import build_station, capacity_for
from .stats import wilson_interval
from .study import visible_target

matplotlib.use("Agg")
from matplotlib import pyplot as plt  # noqa: E402  (after choosing the headless backend)

DEFAULT_GI_DIR = Path(__file__).resolve().parents[2] / "shared" / "peer_cases" / "gi_coordination"
RANDOM_SEED_BASE = 500_000  # far from the training data's scene seeds (collection seed * 1e6 + episode)
NOVEL_SEED_BASE = 600_000
DEFAULT_OBJECTS = {"random": "10,15,20", "novel": "10"}  # --objects when not given
TRIAL_STRIDE = 10_000  # job id = case index * TRIAL_STRIDE + trial
FAILURES = ("budget_spent", "target_lifted_with_another", "target_out_of_workspace", "no_target_in_view",
            "simulator_fault", "ik_failure", "no_action_left", "crashed")


class BenchmarkError(ValueError):
    """A bad benchmark input; the message names it."""


# ------------------------------------------------------------------ what the trials are
@dataclass(frozen=True)
class Protocol:
    name: str
    cases: tuple[str, ...]  # "objects10", or a preset file / case name
    trials: int
    budget: int = 5
    jitter_mm: float = 2.0
    jitter_deg: float = 2.0
    target_index: int | None = None
    meshes: tuple[str, ...] = ()  # the novel protocol's mesh objects

    def jobs(self) -> list[int]:
        return [c * TRIAL_STRIDE + t for c in range(len(self.cases)) for t in range(self.trials)]

    def scene(self, job: int, config: Config) -> SceneSpec:
        case, trial = divmod(job, TRIAL_STRIDE)
        name = self.cases[case]
        if self.name in ("random", "novel"):
            n = int(name.removeprefix("objects"))
            novel = self.name == "novel"
            return random_scene(n, (NOVEL_SEED_BASE if novel else RANDOM_SEED_BASE) + 1000 * n + trial,
                                workspace=config.workspace, scene=config.scene, meshes=self.meshes,
                                target_is_mesh=novel)
        spec = (load_case(name, workspace=config.workspace) if self.name == "cases"
                else load_preset(name, target_index=self.target_index, workspace=config.workspace))
        return jittered(spec, trial, self.jitter_mm * 1e-3, math.radians(self.jitter_deg))


def jittered(spec: SceneSpec, trial: int, shift_m: float, yaw_rad: float) -> SceneSpec:
    """The scene with each object moved by a seeded uniform +-shift_m in x and y and turned by
    +-yaw_rad about z; trial 0 is the scene as given."""
    if trial == 0 or (shift_m == 0 and yaw_rad == 0):
        return spec
    rng = np.random.default_rng([trial, int(hashlib.sha256(spec.name.encode()).hexdigest()[:8], 16)])
    objects = []
    for o in spec.objects:
        dx, dy = rng.uniform(-shift_m, shift_m, 2)
        roll, pitch, yaw = o.rpy_WO
        objects.append(type(o)(o.shape, o.label, o.rgb, (o.p_WO[0] + dx, o.p_WO[1] + dy, o.p_WO[2]),
                               (roll, pitch, yaw + rng.uniform(-yaw_rad, yaw_rad)), o.source))
    return SceneSpec(spec.kind, f"{spec.name}/trial{trial}", tuple(objects), spec.target_index, seed=spec.seed,
                     description=spec.description, drop=spec.drop)


def failure_of(result: dict[str, Any], actions: list[dict[str, Any]], budget: int) -> str | None:
    """Why a trial failed (one of FAILURES), None for a success."""
    if result["success"]:
        return None
    reason = result.get("stop_reason") or ""
    if "target_lifted_with_another" in reason:
        return "target_lifted_with_another"
    if "simulator_fault" in reason:
        return "simulator_fault"
    if actions and "ik_failed" in actions[-1].get("reason", "") and len(actions) < budget:
        return "ik_failure"
    if "no target in view" in reason:
        target_left = any(a.get("target_left_workspace") for a in actions)
        return "target_out_of_workspace" if target_left else "no_target_in_view"
    if reason.startswith("no_action"):
        return "no_action_left"
    return "budget_spent"


def left_workspace(reason: str) -> list[int]:
    """The objects an action's reason says left the workspace ('object_left_workspace: [3, 5]')."""
    if not reason.startswith("object_left_workspace: "):
        return []
    return [int(v) for v in reason.split(": ", 1)[1].strip("[]").split(",") if v.strip()]


def scene_digest(scene: dict[str, Any]) -> str:
    """A digest of an episode's scene record (every object's shape, colour, initial and settled
    pose): two policies' trials of one job were run on the same scene when their digests agree."""
    return hashlib.sha256(json.dumps(scene["objects"], sort_keys=True).encode()).hexdigest()[:16]


# ------------------------------------------------------------------ the runner's task
@dataclass
class TrialTask:
    """One policy's trials of one protocol (job = case index * TRIAL_STRIDE + trial)."""

    config: Config
    protocol: Protocol
    policy: str
    weights: str
    rule: str = "paper"
    weights_digest: str = ""
    capacity: dict[str, int] = field(default_factory=dict)
    record_failures: str | None = None  # a folder: a Meshcat HTML recording of each failed trial goes there

    @property
    def identity(self) -> str:
        return json.dumps({"config": self.config.to_dict(), "protocol": asdict(self.protocol), "policy": self.policy,
                           "rule": self.rule, "weights": self.weights_digest}, sort_keys=True)

    def setup(self) -> None:
        # Recording needs a Meshcat in the diagram; it only publishes, so the physics is the same.
        meshcat = Meshcat() if self.record_failures else None
        self.cache = StationCache(self.config, meshcat=meshcat)
        self.cache.station = build_station(self.config, capacity=self.capacity, meshcat=meshcat)

    def run(self, job: int) -> dict[str, Any]:
        spec = self.protocol.scene(job, self.config)
        case, trial = divmod(job, TRIAL_STRIDE)
        drawn = spec.target_index
        if self.protocol.name in ("random", "novel"):
            # A random scene's drawn target can end buried after the drop: the trial's target is
            # then another coloured block the camera sees (seeded), as in data collection. The
            # episode drops and settles the scene again, to the same state (same drop, same pool).
            station = self.cache.for_scene(spec)
            prepare_scene(station, spec)
            spec = visible_target(station, spec, np.random.default_rng([trial, 1]))
        policy = make_policy(self.policy, Path(self.weights), self.rule, seed=trial)
        visualizer = self.cache.station.visualizer if self.record_failures else None
        story = functools.partial(EpisodeStory, budget=self.protocol.budget) if visualizer is not None else None
        record = run_episode(self.cache, spec, max_motions=self.protocol.budget, out_dir=None, policy=policy,
                             executor=execute, story=story)
        recording = None
        if visualizer is not None:  # the story recorded the episode
            if not record.result["success"]:
                recording = self._save_recording(Path(self.protocol.cases[case]).stem, trial)
            visualizer.DeleteRecording()
        actions = [{k: a.get(k) for k in ("primitive", "outcome", "reason", "lifted_target", "lifted_object",
                                          "struck_on_descent")}
                   | {"rule": (a.get("decision") or {}).get("rule"),
                      "value": ((a.get("decision") or {}).get("chosen") or {}).get("value"),
                      "target_left_workspace": spec.target_index in left_workspace(a.get("reason", ""))}
                   for a in record.actions]
        result = record.result
        return {"case": self.protocol.cases[case], "trial": trial, "scene": spec.name,
                "scene_sha256": scene_digest(record.scene),
                "target_index": spec.target_index, "target_redrawn": spec.target_index != drawn,
                "success": result["success"],
                "motions": result["motions"], "stop_reason": result.get("stop_reason"),
                "failure": failure_of(result, actions, self.protocol.budget), "actions": actions,
                "settled": record.settle["settled"], "wall_s": result["wall_time_s"], "recording": recording}

    def _save_recording(self, case: str, trial: int) -> str:
        """The trial's Meshcat recording as one HTML file a browser opens offline; its name."""
        self.cache.station.visualizer.PublishRecording()
        name = f"{case}_trial{trial:03d}.html"
        folder = Path(self.record_failures)
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / name, self.cache.station.meshcat.StaticHtml())
        return name


def pool_capacity(protocol: Protocol, config: Config) -> dict[str, int]:
    """Blocks per shape for every trial's scene: one pool, so that a trial plays out the same in
    any worker, fresh or not."""
    return capacity_for(protocol.scene(job, config) for job in protocol.jobs())


def weights_digest(weights: Path) -> str:
    digest = hashlib.sha256()
    for primitive in ("grasp", "push"):
        path = Path(weights) / primitive / "model.safetensors"
        digest.update(path.read_bytes() if path.is_file() else b"none")
    return digest.hexdigest()[:16]


# ------------------------------------------------------------------ the figures
def figures(trials: list[dict[str, Any]], budget: int, crashed: int = 0) -> dict[str, Any]:
    """SR with its Wilson interval, motions both ways, grasp success, pushes, failures."""
    n = len(trials) + crashed
    wins = [t for t in trials if t["success"]]
    low, high = wilson_interval(len(wins), n)
    grasps = [a for t in trials for a in t["actions"] if a["primitive"] == "grasp"]
    failures = Counter(t["failure"] for t in trials if t["failure"])
    if crashed:
        failures["crashed"] += crashed
    return {"trials": n, "successes": len(wins), "sr": len(wins) / n if n else float("nan"),
            "sr_low": low, "sr_high": high,
            "motions_per_success": float(np.mean([t["motions"] for t in wins])) if wins else float("nan"),
            "motions_all": float(np.mean([t["motions"] if t["success"] else budget for t in trials] + [budget] * crashed))
            if n else float("nan"),
            # Grasps that lifted one object alone (the target or another), of all grasps.
            "grasp_success": (sum(a.get("outcome") == "success" for a in grasps) / len(grasps)) if grasps
            else float("nan"),
            "pushes_per_trial": (sum(a["primitive"] != "grasp" for t in trials for a in t["actions"]) / len(trials))
            if trials else float("nan"),
            # Grasps whose fingers touched a block on the way down (what the model check prevents).
            "strikes_on_descent": sum(bool(a.get("struck_on_descent")) for a in grasps),
            "failures": dict(sorted(failures.items()))}


def memory_of(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Each worker process's resident memory after its first and its last trial (records in the
    order they finished), and the largest growth: a worker that leaks shows it here."""
    workers: dict[int, list[float]] = {}
    for record in records:
        worker = record.get("worker") or {}
        if worker.get("rss_mb") is not None:
            workers.setdefault(worker["pid"], []).append(float(worker["rss_mb"]))
    rows = [{"pid": pid, "trials": len(rss), "rss_first_mb": rss[0], "rss_last_mb": rss[-1],
             "growth_mb": rss[-1] - rss[0]} for pid, rss in workers.items()]
    return {"workers": rows, "max_trials_per_worker": max((r["trials"] for r in rows), default=0),
            "max_growth_mb": max((r["growth_mb"] for r in rows), default=float("nan"))}


def summarise(out: Path) -> dict[str, Any]:
    """Figures per policy, overall and per case, from the logs under `out`."""
    run = read_run(out)
    budget = run["protocol"]["budget"]
    policies = {}
    for policy in run["policies"]:
        records = ResultLog(out / policy / "trials.jsonl").records()
        trials = [r["result"] for r in records.values() if r["ok"]]
        crashed = {job: r for job, r in records.items() if not r["ok"]}
        cases = {}
        for index, case in enumerate(run["protocol"]["cases"]):
            mine = [t for t in trials if t["case"] == case]
            crashed_here = sum(1 for job in crashed if job // TRIAL_STRIDE == index)
            cases[case] = figures(mine, budget, crashed_here)
        policies[policy] = {"all": figures(trials, budget, len(crashed)), "cases": cases,
                            "crashed": {str(j): r["error"] for j, r in crashed.items()},
                            "memory": memory_of(list(records.values())),
                            "wall_s": sum(r.get("wall_s", 0.0) for r in records.values()),
                            "motions_histogram": motions_histogram(trials, budget)}
    return {"protocol": run["protocol"], "policies": policies, "weights": run.get("weights"),
            "weights_digest": run.get("weights_digest")}


def motions_histogram(trials: list[dict[str, Any]], budget: int) -> dict[str, int]:
    """Successful trials by their number of motions ("1" .. budget), and the failures."""
    counts = Counter(str(t["motions"]) for t in trials if t["success"])
    return {**{str(m): counts.get(str(m), 0) for m in range(1, budget + 1)},
            "failed": sum(1 for t in trials if not t["success"])}


def _pct(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{100 * value:.1f}"


def markdown(summary: dict[str, Any]) -> str:
    lines = ["| policy | case | trials | SR % [95% Wilson] | motions/success | motions, all | grasps lifting one object % "
             "| pushes/trial | strikes on descent | failures |", "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    for policy, block in summary["policies"].items():
        rows = [("all", block["all"])] + (list(block["cases"].items()) if len(block["cases"]) > 1 else [])
        for case, f in rows:
            failures = ", ".join(f"{k} {v}" for k, v in f["failures"].items()) or "-"
            lines.append(f"| {policy} | {Path(case).stem if case != 'all' else 'all'} | {f['trials']} | "
                         f"{_pct(f['sr'])} [{_pct(f['sr_low'])}, {_pct(f['sr_high'])}] | "
                         f"{f['motions_per_success']:.2f} | {f['motions_all']:.2f} | {_pct(f['grasp_success'])} | "
                         f"{f['pushes_per_trial']:.2f} | {f.get('strikes_on_descent', 0)} | {failures} |")
    lines.append("")
    for policy, block in summary["policies"].items():
        memory = block.get("memory") or {}
        workers = ", ".join(f"{w['rss_first_mb']:.0f} -> {w['rss_last_mb']:.0f} MB over {w['trials']}"
                            for w in memory.get("workers", []))
        if workers:
            lines.append(f"- {policy}: worker memory (RSS after the first and the last trial) {workers}; "
                         f"trial compute {block.get('wall_s', 0.0) / 3600:.2f} h")
    return "\n".join(lines) + "\n"


def plot_summary(summary: dict[str, Any], out: Path) -> None:
    """SR with its 95% Wilson interval per policy and case."""
    policies = list(summary["policies"])
    cases = list(summary["protocol"]["cases"]) + (["all"] if len(summary["protocol"]["cases"]) > 1 else [])
    figure, ax = plt.subplots(figsize=(min(14, max(6, 0.5 * len(cases) * len(policies))), 3.8))
    width = 0.8 / len(policies)
    for i, policy in enumerate(policies):
        block = summary["policies"][policy]
        rows = [block["cases"][c] if c != "all" else block["all"] for c in cases]
        x = np.arange(len(cases)) + i * width
        sr = np.array([r["sr"] for r in rows]) * 100
        err = np.array([[r["sr"] - r["sr_low"], r["sr_high"] - r["sr"]] for r in rows]).T * 100
        ax.bar(x, sr, width, yerr=err, capsize=3, label=policy)
    ax.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, [Path(c).stem for c in cases], rotation=30, ha="right")
    ax.set_ylabel("success rate % (95% Wilson)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8)
    figure.tight_layout()
    atomic_save_figure(out / "success_rates.png", figure, dpi=100)
    plt.close(figure)


def plot_motions(summary: dict[str, Any], out: Path) -> None:
    """How many motions each policy's trials took: successes by motions, then the failures."""
    policies = list(summary["policies"])
    bins = list(next(iter(summary["policies"].values()))["motions_histogram"]) if policies else []
    figure, ax = plt.subplots(figsize=(min(12, max(6, 0.3 * len(bins) * len(policies))), 3.6))
    width = 0.8 / max(1, len(policies))
    for i, policy in enumerate(policies):
        histogram = summary["policies"][policy]["motions_histogram"]
        total = max(1, sum(histogram.values()))
        ax.bar(np.arange(len(bins)) + i * width, [100 * histogram[b] / total for b in bins], width, label=policy)
    ax.set_xticks(np.arange(len(bins)) + 0.4 - width / 2, [f"{b} motion{'s' * (b != '1')}" if b != "failed"
                                                           else "failed" for b in bins])
    ax.set_ylabel("% of trials")
    ax.set_title("motions to lift the target")
    ax.legend(fontsize=8)
    figure.tight_layout()
    atomic_save_figure(out / "motions_histogram.png", figure, dpi=100)
    plt.close(figure)


def write_summary(out: Path) -> dict[str, Any]:
    summary = summarise(out)
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "summary.md", markdown(summary))
    plot_summary(summary, out)
    plot_motions(summary, out)
    return summary


# ------------------------------------------------------------------ the command
def protocol_from_args(args: argparse.Namespace) -> Protocol:
    integer_in_range(args.trials, (1, TRIAL_STRIDE - 1), "--trials")
    integer_in_range(args.budget, (1, MAX_MOTIONS_RANGE[1]), "--budget")
    in_range(number(args.jitter_mm, "--jitter-mm"), 0.0, 20.0, "--jitter-mm", " mm")
    in_range(number(args.jitter_deg, "--jitter-deg"), 0.0, 30.0, "--jitter-deg", " deg")
    common = {"trials": args.trials, "budget": args.budget, "jitter_mm": args.jitter_mm, "jitter_deg": args.jitter_deg}
    if args.protocol in ("random", "novel"):
        counts = parse_object_counts(args.objects or DEFAULT_OBJECTS[args.protocol])
        cases = tuple(f"objects{n}" for n in counts)
        if args.protocol == "random":
            return Protocol("random", cases, **common)
        if args.mesh_dir is None:
            raise BenchmarkError("--mesh-dir: needed by --protocol novel; expected a folder of OBJ files")
        return Protocol("novel", cases, meshes=mesh_folder(args.mesh_dir), **common)
    if args.protocol == "cases":
        return Protocol("cases", tuple(case_names()), **common)
    if args.protocol == "gi":
        folder = Path(args.cases_dir or DEFAULT_GI_DIR)
        files = sorted(str(p) for p in folder.glob("*.txt")) if folder.is_dir() else []
        if not files:
            raise BenchmarkError(f"--cases-dir: {folder}: no preset files (*.txt); expected the grasping-invisible "
                                 "coordination cases")
        return Protocol("gi", tuple(files), **common)
    if not args.files:
        raise BenchmarkError("--files: expected one or more preset files for --protocol files")
    missing = [f for f in args.files if not Path(f).is_file()]
    if missing:
        raise BenchmarkError(f"--files: {missing[0]}: not found; expected a preset file")
    return Protocol("files", tuple(str(Path(f).resolve()) for f in args.files), target_index=args.target_index,
                    **common)


def read_run(out: Path) -> dict[str, Any]:
    """OUT/run.json, refused with its name when it is not one this command wrote."""
    path = out / "run.json"
    expected = "the run.json python -m ge_drake.benchmark run writes"
    text = read_text(path, expected)
    try:
        run = json.loads(text)
    except json.JSONDecodeError as error:
        raise BenchmarkError(f"{path}:{error.lineno}: not valid JSON ({error.msg}); expected {expected}") from None
    if not isinstance(run, dict) or not isinstance(run.get("protocol"), dict) \
            or not isinstance(run.get("policies"), list) or "trials" not in run["protocol"]:
        raise BenchmarkError(f"{path}: is not a benchmark run; expected {expected}")
    return run


# A protocol field a run.json lacks was added after it was written: it ran with the default.
_PROTOCOL_DEFAULTS = json.loads(json.dumps({f.name: f.default for f in dataclasses.fields(Protocol)
                                            if f.default is not dataclasses.MISSING}))


def _what_was_run(run: dict[str, Any]) -> dict[str, Any]:
    """The parts of run.json that trials depend on; the number of trials is not one of them."""
    protocol = _PROTOCOL_DEFAULTS | run["protocol"]
    return {"protocol": {k: v for k, v in protocol.items() if k != "trials"},
            **{k: run.get(k) for k in ("weights_digest", "rule", "config")}}


def run_main(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    protocol = protocol_from_args(args)
    for job in protocol.jobs()[:: max(1, protocol.trials)]:  # every case loads, before anything runs
        protocol.scene(job, config)
    policies = list(dict.fromkeys(args.policy or ["ge"]))
    needs_weights = [p for p in policies if p not in ("baseline", "sct", "random_choice")]
    for policy in needs_weights[:1]:
        make_policy(policy, args.weights)  # a missing weights file is refused now, not in every trial
    out = output_folder(args.out, "--out")
    # A foreign or broken run.json is refused here, before anything runs or is written.
    previous = read_run(out) if (out / "run.json").is_file() else None
    run = json.loads(json.dumps({"protocol": asdict(protocol), "policies": policies, "weights": str(args.weights),
                                 "weights_digest": weights_digest(args.weights), "rule": args.rule,
                                 "config": config.to_dict(),
                                 "policy_settings": {p: policy_settings(p, args.rule) for p in policies}}))
    # (as run.json will read back)
    if previous is not None:
        if _what_was_run(previous) != _what_was_run(run):
            raise BenchmarkError(f"{out}: holds a run with another protocol, weights or configuration; expected the "
                                 "same command (--trials may grow), or another --out")
        stale = [p for p in policies if p in previous.get("policy_settings", {})
                 and previous["policy_settings"][p] != run["policy_settings"][p]]
        if stale:
            raise BenchmarkError(f"{out}: its {stale[0]} trials ran with other policy settings than this version's; "
                                 "expected another --out")
        # More trials extend a run (trial t is the same scene at any --trials).
        run["protocol"]["trials"] = max(run["protocol"]["trials"], previous["protocol"]["trials"])
        run["policies"] = list(dict.fromkeys(previous["policies"] + policies))
        run["policy_settings"] = previous.get("policy_settings", {}) | run["policy_settings"]
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "run.json", run)
    # The pool of the run's largest extent: an extended run's trials play out as they did.
    capacity = pool_capacity(dataclasses.replace(protocol, trials=run["protocol"]["trials"]), config)
    for policy in policies:
        task = TrialTask(config, protocol, policy, str(args.weights), args.rule, run["weights_digest"], capacity,
                         str(out / policy / "failures") if args.record_failures else None)
        log = ResultLog(out / policy / "trials.jsonl")
        done = log.records()
        wins = [sum(1 for r in done.values() if r["ok"] and r["result"]["success"]), len(done)]
        bar = tqdm(total=len(protocol.jobs()), initial=len(done), desc=policy, unit="trial", disable=args.quiet)

        def on_record(record: dict, bar=bar, wins=wins) -> None:
            wins[0] += bool(record["ok"] and record["result"]["success"])
            wins[1] += 1
            bar.set_postfix_str(f"SR {100 * wins[0] / wins[1]:.1f}% of {wins[1]}")
            bar.update(1)

        run_jobs(task, protocol.jobs(), log, workers=args.workers, ray_address=args.ray, on_record=on_record)
        bar.close()
        write_summary(out)
    summary = write_summary(out)
    print(markdown(summary), end="")
    return 0


def report_main(args: argparse.Namespace) -> int:
    if not (args.dir / "run.json").is_file():
        raise BenchmarkError(f"{args.dir}: no run.json; expected a folder written by python -m ge_drake.benchmark run")
    print(markdown(write_summary(args.dir)), end="")
    print(f"plots: {args.dir / 'success_rates.png'}, {args.dir / 'motions_histogram.png'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m ge_drake.benchmark", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run (or resume) the trials of a protocol for one or more policies")
    run.add_argument("--protocol", choices=("random", "gi", "cases", "files", "novel"), default="random")
    run.add_argument("--policy", action="append", choices=POLICIES, help="a policy to run (repeat for more; default ge)")
    run.add_argument("--trials", type=int, default=30, help="trials per case (random: scenes per object count)")
    run.add_argument("--objects", default=None,
                     help=f"random and novel protocols: object counts (default {DEFAULT_OBJECTS['random']} and "
                          f"{DEFAULT_OBJECTS['novel']})")
    run.add_argument("--budget", type=int, default=5, help="motions per trial")
    run.add_argument("--cases-dir", type=Path, default=None, help="gi protocol: the folder of preset files")
    run.add_argument("--files", nargs="*", default=None, help="files protocol: preset files")
    run.add_argument("--mesh-dir", type=Path, default=None,
                     help="novel protocol: a folder of OBJ meshes (scales in its meshes.yaml)")
    run.add_argument("--target-index", type=int, default=None, help="files protocol: the target's object line")
    run.add_argument("--jitter-mm", type=float, default=2.0, help="preset protocols: start-pose jitter per trial")
    run.add_argument("--jitter-deg", type=float, default=2.0, help="preset protocols: start-yaw jitter per trial")
    run.add_argument("--weights", type=Path, default=DEFAULT_WEIGHTS, help="evaluator weights (grasp/, push/)")
    run.add_argument("--rule", choices=("paper", "reference"), default="paper")
    run.add_argument("--config", type=Path, default=None, help="YAML overriding the default configuration")
    run.add_argument("--workers", type=int, default=2, help="local worker processes (one station each)")
    run.add_argument("--ray", default=None, metavar="ADDRESS", help="run the trials on a Ray cluster ('auto', an address)")
    run.add_argument("--out", type=Path, required=True, help="the run's folder (resumed if it exists)")
    run.add_argument("--record-failures", action="store_true",
                     help="keep a Meshcat HTML recording of each failed trial (OUT/POLICY/failures/CASE_trialNNN.html)")
    run.add_argument("--quiet", action="store_true")
    report = commands.add_parser("report", help="print a run's tables again and write its plots")
    report.add_argument("dir", type=Path)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            integer_in_range(args.workers, (1, 256), "--workers")
            return run_main(args)
        return report_main(args)
    except (BenchmarkError, SceneError, EvaluatorError, ValueError) as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
