"""python -m ge_drake.benchmark: the task benchmark, how often a policy gets the target and in
how many motions (method_notes.md, Metrics).

    python -m ge_drake.benchmark run --protocol random --policy ge --policy baseline --trials 30 \\
        --workers 2 --out results/table1
    python -m ge_drake.benchmark report results/table1

Protocols (`--protocol`):
- `random`: seeded random clutter of 10, 15 and 20 objects (`--objects` to choose), `--trials`
  scenes each; trial t of n objects is `random_scene(n, RANDOM_SEED_BASE + 1000 n + t)`, the
  same scenes for every policy (paired). A drawn target buried after the drop is replaced by
  another colored block in view (seeded; `target_redrawn` in the trial's record).
- `gi`: the grasping-invisible coordination presets (`--cases-dir`, default
  `../shared/peer_cases/gi_coordination`), `--trials` each. The simulation is deterministic,
  so a trial varies what a physical rerun varies: every object's start pose is jittered by a
  seeded +-`--jitter-mm` in the plane and +-`--jitter-deg` in yaw (trial 0 unjittered), and
  the policy's sampling seed is the trial number.
- `cases`: the project's own adversarial cases (ge_drake/core/cases), as `gi`.
- `files`: the preset files given with `--files` (and `--target-index`), as `gi`.
- `novel`: seeded clutter of 10 objects (`--objects`), half of them blocks and half meshes from
  `--mesh-dir` (each *.obj at the scale its meshes.yaml gives), the target a colored mesh:
  objects nobody trained on (the shipped evaluators saw blocks only).

A trial ends with success (the target lifted alone), when the motion budget (`--budget`, 5) is
spent, or earlier when the episode stops (target lifted with another block, target out of view,
a simulator fault, no action left). Trials run on `core.jobs.run_jobs`: one log per policy
(`OUT/POLICY/trials.jsonl`), appended as each trial finishes; rerunning the command skips
finished trials; a crashed trial is recorded with its reason; `--ray` runs them on a cluster.
`OUT/summary.json` and `OUT/summary.md` hold the figures per policy and case: success rate with
its 95% Wilson interval, motions per success and motions over all trials (failures counted at
the budget), grasp success rate, pushes per trial, why trials failed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import matplotlib
from tqdm import tqdm

from ge_drake.core.config import load_config, plain_config, with_camera
from ge_drake.core.files import atomic_write_json
from ge_drake.core.jobs import ResultLog, run_jobs
from ge_drake.core.scene import SceneError, parse_object_counts
from ge_drake.core.scene_files import case_names, mesh_folder
from ge_drake.core.signals import RunStopped, folder_lock
from ge_drake.core.validation import (
    MAX_MOTIONS_RANGE,
    OneLineParser,
    in_range,
    integer_in_range,
    number,
    one_line,
    output_folder,
)
from ge_drake.planning.evaluators.weights import EvaluatorError
from ge_drake.planning.policy import POLICIES, default_weights, make_policy, policy_settings
from ge_drake.sim.camera_noise import CAMERA_MODELS
from ge_drake.study.benchmark import (
    DEFAULT_GI_DIR,
    DEFAULT_OBJECTS,
    TRIAL_STRIDE,
    BenchmarkError,
    Protocol,
    TrialTask,
    pool_capacity,
    weights_digest,
)
from ge_drake.study.summary import markdown, read_run, write_summary

matplotlib.use("Agg")


# ------------------------------------------------------------------ the command
def protocol_from_args(args: argparse.Namespace) -> Protocol:
    integer_in_range(args.trials, (1, TRIAL_STRIDE - 1), "--trials")
    integer_in_range(args.budget, (1, MAX_MOTIONS_RANGE[1]), "--budget")
    in_range(number(args.jitter_mm, "--jitter-mm"), 0.0, 20.0, "--jitter-mm", " mm")
    in_range(number(args.jitter_deg, "--jitter-deg"), 0.0, 30.0, "--jitter-deg", " deg")
    common = {"trials": args.trials, "budget": args.budget, "jitter_mm": args.jitter_mm, "jitter_deg": args.jitter_deg}
    if args.mesh_size_mm is not None and args.protocol != "novel":
        raise BenchmarkError("--mesh-size-mm: applies to --protocol novel only (with --mesh-dir)")
    if args.protocol in ("random", "novel"):
        counts = parse_object_counts(args.objects or DEFAULT_OBJECTS[args.protocol])
        cases = tuple(f"objects{n}" for n in counts)
        if args.protocol == "random":
            return Protocol("random", cases, **common)
        if args.mesh_dir is None:
            raise BenchmarkError("--mesh-dir: needed by --protocol novel; expected a folder of OBJ files")
        return Protocol("novel", cases, meshes=mesh_folder(args.mesh_dir, size_mm=args.mesh_size_mm), **common)
    if args.protocol == "cases":
        return Protocol("cases", tuple(case_names()), **common)
    if args.protocol == "gi":
        folder = Path(args.cases_dir or DEFAULT_GI_DIR)
        files = sorted(str(p) for p in folder.glob("*.txt")) if folder.is_dir() else []
        if not files:
            raise BenchmarkError(
                f"--cases-dir: {folder}: no preset files (*.txt); expected the grasping-invisible coordination cases"
            )
        return Protocol("gi", tuple(files), **common)
    if not args.files:
        raise BenchmarkError("--files: expected one or more preset files for --protocol files")
    missing = [f for f in args.files if not Path(f).is_file()]
    if missing:
        raise BenchmarkError(f"--files: {missing[0]}: not found; expected a preset file")
    return Protocol(
        "files", tuple(str(Path(f).resolve()) for f in args.files), target_index=args.target_index, **common
    )


# A protocol field a run.json lacks was added after it was written: it ran with the default.
_PROTOCOL_DEFAULTS = json.loads(
    json.dumps({f.name: f.default for f in dataclasses.fields(Protocol) if f.default is not dataclasses.MISSING})
)


def _what_was_run(run: dict[str, Any]) -> dict[str, Any]:
    """The parts of run.json that trials depend on; the number of trials is not one of them."""
    protocol = _PROTOCOL_DEFAULTS | run["protocol"]
    return {
        "protocol": {k: v for k, v in protocol.items() if k != "trials"},
        **{k: run.get(k) for k in ("weights_digest", "rule")},
        "config": plain_config(run["config"], "run.json: config"),
    }


def run_main(args: argparse.Namespace, command: list[str]) -> int:
    config = with_camera(load_config(args.config), args.camera)
    args.weights = args.weights or default_weights(config.camera.model)
    protocol = protocol_from_args(args)
    for job in protocol.jobs()[:: max(1, protocol.trials)]:  # every case loads, before anything runs
        protocol.scene(job, config)
    policies = list(dict.fromkeys(args.policy or ["ge"]))
    needs_weights = [p for p in policies if p not in ("baseline", "sct", "random_choice")]
    for policy in needs_weights[:1]:
        make_policy(policy, args.weights)  # a missing weights file is refused now, not in every trial
    out = output_folder(args.out, "--out")
    with folder_lock(out, "--out", command):
        return _run_policies(args, config, protocol, policies, out)


def _run_policies(args: argparse.Namespace, config, protocol: Protocol, policies: list[str], out: Path) -> int:
    # A foreign or broken run.json is refused here, before anything runs or is written.
    previous = read_run(out) if (out / "run.json").is_file() else None
    run = _run_record(args, config, protocol, policies)
    if previous is not None:
        run = _extended(previous, run, policies, out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "run.json", run)
    # The pool of the run's largest extent: an extended run's trials play out as they did.
    capacity = pool_capacity(dataclasses.replace(protocol, trials=run["protocol"]["trials"]), config)
    for policy in policies:
        failures = str(out / policy / "failures") if args.record_failures else None
        task = TrialTask(
            config, protocol, policy, str(args.weights), args.rule, run["weights_digest"], capacity, failures
        )
        try:
            _run_trials(task, ResultLog(out / policy / "trials.jsonl"), args)
        finally:  # a stopped run's finished trials are summarized too
            write_summary(out)
    summary = write_summary(out)
    print(markdown(summary), end="")
    return 0


def _run_record(args: argparse.Namespace, config, protocol: Protocol, policies: list[str]) -> dict[str, Any]:
    """run.json of this command, as it will read back."""
    return json.loads(
        json.dumps(
            {
                "protocol": asdict(protocol),
                "policies": policies,
                "weights": str(args.weights),
                "weights_digest": weights_digest(args.weights),
                "rule": args.rule,
                "config": config.to_dict(),
                "policy_settings": {p: policy_settings(p, args.rule) for p in policies},
            }
        )
    )


def _extended(previous: dict[str, Any], run: dict[str, Any], policies: list[str], out: Path) -> dict[str, Any]:
    """The run folder's run.json extended by this command (more trials or policies); refused
    when the folder ran another protocol, weights, configuration or policy settings."""
    if _what_was_run(previous) != _what_was_run(run):
        raise BenchmarkError(
            f"{out}: holds a run with another protocol, weights or configuration; expected the "
            "same command (--trials may grow), or another --out"
        )
    settings = previous.get("policy_settings", {})
    stale = [p for p in policies if p in settings and settings[p] != run["policy_settings"][p]]
    if stale:
        raise BenchmarkError(
            f"{out}: its {stale[0]} trials ran with other policy settings than this version's; expected another --out"
        )
    # More trials extend a run (trial t is the same scene at any --trials).
    run["protocol"]["trials"] = max(run["protocol"]["trials"], previous["protocol"]["trials"])
    run["policies"] = list(dict.fromkeys(previous["policies"] + policies))
    run["policy_settings"] = settings | run["policy_settings"]
    return run


def _run_trials(task: TrialTask, log: ResultLog, args: argparse.Namespace) -> None:
    """One policy's trials not yet in its log, with a progress bar of its success rate."""
    done = log.records()
    wins = [sum(1 for r in done.values() if r["ok"] and r["result"]["success"]), len(done)]
    jobs = task.protocol.jobs()
    bar = tqdm(total=len(jobs), initial=len(done), desc=task.policy, unit="trial", disable=args.quiet)

    def on_record(record: dict) -> None:
        wins[0] += bool(record["ok"] and record["result"]["success"])
        wins[1] += 1
        bar.set_postfix_str(f"SR {100 * wins[0] / wins[1]:.1f}% of {wins[1]}")
        bar.update(1)

    try:
        run_jobs(task, jobs, log, workers=args.workers, ray_address=args.ray, on_record=on_record)
    except RunStopped as stopped:
        stopped.policy = task.policy  # the line names the policy whose trials were running
        raise
    finally:
        bar.close()


def report_main(args: argparse.Namespace) -> int:
    if not (args.dir / "run.json").is_file():
        raise BenchmarkError(f"{args.dir}: no run.json; expected a folder written by python -m ge_drake.benchmark run")
    print(markdown(write_summary(args.dir)), end="")
    print(f"plots: {args.dir / 'success_rates.png'}, {args.dir / 'motions_histogram.png'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="python -m ge_drake.benchmark", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run (or resume) the trials of a protocol for one or more policies")
    run.add_argument("--protocol", choices=("random", "gi", "cases", "files", "novel"), default="random")
    run.add_argument(
        "--policy", action="append", choices=POLICIES, help="a policy to run (repeat for more; default ge)"
    )
    run.add_argument("--trials", type=int, default=30, help="trials per case (random: scenes per object count)")
    run.add_argument(
        "--objects",
        default=None,
        help=f"random and novel protocols: object counts (default {DEFAULT_OBJECTS['random']} and "
        f"{DEFAULT_OBJECTS['novel']})",
    )
    run.add_argument("--budget", type=int, default=5, help="motions per trial")
    run.add_argument("--cases-dir", type=Path, default=None, help="gi protocol: the folder of preset files")
    run.add_argument("--files", nargs="*", default=None, help="files protocol: preset files")
    run.add_argument(
        "--mesh-dir", type=Path, default=None, help="novel protocol: a folder of OBJ meshes (scales in its meshes.yaml)"
    )
    run.add_argument(
        "--mesh-size-mm",
        type=float,
        default=None,
        help="novel protocol: scale each mesh so that its largest extent is this many mm (meshes.yaml ignored)",
    )
    run.add_argument("--target-index", type=int, default=None, help="files protocol: the target's object line")
    run.add_argument("--jitter-mm", type=float, default=2.0, help="preset protocols: start-pose jitter per trial")
    run.add_argument("--jitter-deg", type=float, default=2.0, help="preset protocols: start-yaw jitter per trial")
    run.add_argument(
        "--weights",
        type=Path,
        default=None,
        help="evaluator weights (grasp/, push/); default: those trained on the camera's frames "
        "(models/evaluators/fast-d415 for d415, fast for ideal)",
    )
    run.add_argument("--rule", choices=("paper", "reference"), default="paper")
    run.add_argument("--config", type=Path, default=None, help="YAML overriding the default configuration")
    run.add_argument(
        "--camera",
        choices=CAMERA_MODELS,
        default="d415",
        help="the camera: d415 (a RealSense D415's noise and holes, the default: the planner sees what a "
        "real camera gives) or ideal (the exact render, as the tables before 2026-12-21 ran)",
    )
    run.add_argument("--workers", type=int, default=2, help="local worker processes (one station each)")
    run.add_argument(
        "--ray", default=None, metavar="ADDRESS", help="run the trials on a Ray cluster ('auto', an address)"
    )
    run.add_argument("--out", type=Path, required=True, help="the run's folder (resumed if it exists)")
    run.add_argument(
        "--record-failures",
        action="store_true",
        help="keep a Meshcat HTML recording of each failed trial (OUT/POLICY/failures/CASE_trialNNN.html)",
    )
    run.add_argument("--quiet", action="store_true")
    report = commands.add_parser("report", help="print a run's tables again and write its plots")
    report.add_argument("dir", type=Path)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    command = ["-m", "ge_drake.benchmark", *map(str, argv)]
    try:
        if args.command == "run":
            integer_in_range(args.workers, (1, 256), "--workers")
            return run_main(args, command)
        return report_main(args)
    except (BenchmarkError, SceneError, EvaluatorError, ValueError) as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 2
    except RunStopped as stopped:
        print(stopped.line(f"trials of {stopped.policy}", args.out, command), file=sys.stderr)
        return stopped.exit_code
    except OSError as error:
        print(f"error: {one_line(error)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
