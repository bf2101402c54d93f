"""GE-Grasp's decision (`GEPolicy`): the generators' candidates, model-checked, scored by the
evaluators and chosen by the conditional-greedy rule (`choose`); the named ablations and
`make_policy`, which builds any policy a command can name.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ge_drake.core.config import Config
from ge_drake.core.decisions import Decision, NoAction
from ge_drake.core.files import MODELS_DIR
from ge_drake.core.gripper import RG2
from ge_drake.core.timing import timed
from ge_drake.perception.masks import mask_center
from ge_drake.perception.perceive import camera_view
from ge_drake.planning.baselines import baseline_policy, sct_grasp_policy
from ge_drake.planning.blockers import BLOCKER_RULE, blocker_grasp, target_probe_grasps
from ge_drake.planning.candidates import (
    MODEL_CHECK_CLEARANCE_M,
    CandidateSettings,
    CheckedCandidates,
    checked_candidates,
)
from ge_drake.planning.decision_log import DecisionLog, log_proposals
from ge_drake.planning.evaluators import load_evaluator
from ge_drake.planning.generators import Candidates, SCTConfig
from ge_drake.planning.model_check import ExactChecker
from ge_drake.planning.primitives import PrimitiveConfig


@dataclass(frozen=True)
class GEConfig:
    """The GE-Grasp decision (method_notes.md, Policy). `rule`: "paper" takes the best grasp when
    its value reaches `grasp_threshold`, else the best candidate of either kind; "reference"
    pushes whenever the best grasp is below it."""

    rule: Literal["paper", "reference"] = "paper"
    grasp_threshold: float = 1.0
    failed_grasps_before_push: int = 2  # a push is forced after this many grasps that missed the target
    edge_margin_px: int = 45  # a push for a target centered this close to the map's edge pushes it back in
    # The paper's ablations (Table I): without pushes; without grasps not centered on the target;
    # candidates drawn uniformly over the region of interest instead of by the generators; a
    # random choice among the candidates instead of the evaluators'.
    pushes: bool = True
    nontarget_grasps: bool = True
    sampler: Literal["generators", "uniform"] = "generators"
    choice: Literal["evaluators", "random"] = "evaluators"
    model_checked: bool = True
    clearance_m: float | None = None  # None: the scene model's own (CandidateSettings)
    # A grasp opens only as wide as the scene allows (RG2.pregrasp_openings_m, widest first): the
    # SCT runs at each opening and the model check takes the widest that is free. False: the
    # paper's grasps, always at the full stroke.
    adaptive_opening: bool = True
    # A grasp stands only as high as the scene needs: at the rule's height where the check
    # passes it, else at the lowest raise of PrimitiveConfig.grasp_raises_m that frees it
    # (its descent, at any opening). False: always the rule's height, as the paper grasps.
    adaptive_height: bool = True
    # The model check knows the scene's objects, not only its geometry. A grasp whose pads would
    # close on the target beside another block lifts both (a failure): removed like a strike.
    exclusive_target_grasps: bool = True
    # With no target grasp left, the check's record of what blocks them: the target's grasps
    # probed (`blocker_probes` pixels spread over it x `blocker_angles`), each block in a probe's
    # way weighted by 1/(the blocks in that probe's way) (`blocker_weights`). The non-target
    # grasp (value at least `blocker_min_value`) that lifts the heaviest blocker is chosen
    # before any push or other grasp.
    blocker_aware: bool = True
    # The same probes, where the model check passes them (widest free opening, pads on the
    # target alone), join the grasp candidates: the SCT samples the whole region of interest
    # and can miss the few free grasps a crowded target has.
    probe_target_grasps: bool = True
    blocker_probes: int = 9
    blocker_angles: int = 8
    blocker_min_value: float = 0.3
    sct: SCTConfig = field(default_factory=SCTConfig)
    # "camera": the decision reads only the frame (planning.scene_model's perceived scene, the
    # color segmenter's target mask), as on a real arm; "truth": the model check reads the
    # blocks' true poses and identities and the label image's target mask (the oracle
    # ablation, `ge_oracle`).
    scene_model: Literal["truth", "camera"] = "camera"
    # The camera's scene with the label image's instances instead of its own segmentation (an
    # oracle ablation, `ge_label_instances`: what segmentation costs).
    instances: Literal["camera", "labels"] = "camera"

    @property
    def openings_m(self) -> tuple[float, ...] | None:
        return RG2.pregrasp_openings_m if self.adaptive_opening else None

    @property
    def raises_m(self) -> tuple[float, ...] | None:
        return PrimitiveConfig().grasp_raises_m if self.adaptive_height else None

    @property
    def candidates(self) -> CandidateSettings:
        """How this policy's candidates are proposed and checked (`candidates.checked_candidates`)."""
        return CandidateSettings(
            sct=self.sct,
            sampler=self.sampler,
            target_grasps_only=not self.nontarget_grasps,
            pushes=self.pushes,
            model_checked=self.model_checked,
            clearance_m=self.clearance_m,
            openings_m=self.openings_m,
            raises_m=self.raises_m,
            exclusive_target=self.exclusive_target_grasps,
            scene_source=self.scene_model,
            instances=self.instances,
        )


def choose(
    grasp_values: np.ndarray, push_values: np.ndarray, cfg: GEConfig, push_due: bool
) -> tuple[str, int, str] | None:
    """The conditional-greedy rule on scored candidates: (primitive, index, the rule that chose)
    or None when there is nothing to choose from."""
    best_grasp = float(np.max(grasp_values)) if len(grasp_values) else -np.inf
    best_push = float(np.max(push_values)) if len(push_values) else -np.inf
    if not len(grasp_values) and not len(push_values):
        return None
    if push_due and len(push_values):
        return "push", int(np.argmax(push_values)), "forced_push_after_failed_grasps"
    if len(grasp_values) and best_grasp >= cfg.grasp_threshold and not push_due:
        return "grasp", int(np.argmax(grasp_values)), "best_grasp_at_or_above_threshold"
    if cfg.rule == "reference" and len(push_values):
        return "push", int(np.argmax(push_values)), "reference_push_below_threshold"
    if best_push > best_grasp:
        return "push", int(np.argmax(push_values)), "best_candidate_is_a_push"
    return "grasp", int(np.argmax(grasp_values)), "best_candidate_is_a_grasp"


def edge_push(center: tuple[int, int], depth_heightmap_m: np.ndarray, cells: int, margin_px: int) -> Decision | None:
    """The edge rule: for a target centered within `margin_px` of the map's border, a push from
    outside the nearest edge, straight in through the target's center (primitives.plan_edge_push);
    None when the target is farther in."""
    row, col = center
    # Distance to each edge, with the inward direction (world angle: col is x, row is y).
    edges = [(col, 0.0), (cells - 1 - col, np.pi), (row, np.pi / 2), (cells - 1 - row, -np.pi / 2)]
    distance, angle = min(edges, key=lambda e: e[0])
    if distance > margin_px:
        return None
    return Decision("edge_push", (int(row), int(col)), float(angle), source="ge_edge_rule")


def failed_grasps_in_a_row(actions: list[dict[str, Any]]) -> int:
    """Grasps at the end of the episode so far that did not lift the target. A grasp chosen to
    lift a blocker that lifted one did what it was for: it ends the run of failures."""
    count = 0
    for action in reversed(actions):
        if action["primitive"] != "grasp" or action.get("lifted_target"):
            break
        if (action.get("decision") or {}).get("rule") == BLOCKER_RULE and action.get("lifted_object") is not None:
            break
        count += 1
    return count


class GEPolicy:
    """GE-Grasp's decision: the generators' candidates, the model check (every candidate whose
    gripper geometry would strike the scene removed before scoring), the evaluators' values and
    the conditional-greedy rule. Called as a policy: (obs, station, spec, record) -> a Decision,
    NoAction or None (no target in view); `last_log` holds the decision's `DecisionLog`.
    When a push is chosen and the target lies within `edge_margin_px` of the map's edge, the edge
    rule's push replaces it (if the model check passes it)."""

    def __init__(self, grasp_evaluator, push_evaluator, cfg: GEConfig = GEConfig(), seed: int = 0) -> None:
        self.grasp_evaluator, self.push_evaluator = grasp_evaluator, push_evaluator
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.last_log: DecisionLog | None = None
        self.last_scored: dict = {}  # the last decision's scored candidates, for plots
        self.last_checked: dict[str, Candidates] = {}  # the candidates the last decision scored, by kind
        self.last_scene = None  # the scene the last decision's model check read (None: unchecked)

    def __call__(self, obs, station, spec=None, record=None) -> Decision | NoAction | None:
        self.last_log = log = DecisionLog()
        self.last_scored, self.last_checked = {}, {}
        if self.cfg.scene_model == "camera":
            obs = camera_view(obs, keep_labels=self.cfg.instances == "labels")
        center = mask_center(obs.target_mask)
        if center is None:
            return None
        target = spec.target_index if spec is not None and self.cfg.scene_model == "truth" else None
        checked = checked_candidates(obs, station, self.rng, self.cfg.candidates, target)
        self.last_scene = checked.checker.scene if checked.checker is not None else None
        target = checked.target
        grasps = self._with_target_probes(checked, obs, center, target, log)
        pushes = checked.pushes
        log_proposals(log, checked, grasps)
        with timed(log.wall_s, "evaluate"):
            grasp_values, push_values = self._values(obs, grasps, pushes)
        log.grasp.scored, log.push.scored = len(grasp_values), len(push_values)
        log.best_grasp_value = float(grasp_values.max()) if len(grasp_values) else None
        log.best_push_value = float(push_values.max()) if len(push_values) else None
        self.last_checked = {"grasp": grasps, "push": pushes}
        chosen = self._choice(checked, obs, center, target, grasps, grasp_values, push_values, record, log)
        if chosen is None:
            log.rule = "nothing_left"
            return NoAction(
                "every candidate was removed by the model check"
                if self.cfg.model_checked
                else "the generators proposed no candidate"
            )
        self.last_scored = {
            "grasp": (grasps.pixels, grasps.angles_rad, grasp_values),
            "push": (pushes.pixels, pushes.angles_rad, push_values),
        }
        primitive, k, log.rule = chosen
        candidates, values = (grasps, grasp_values) if primitive == "grasp" else (pushes, push_values)
        decision = self._decision(
            primitive, candidates, values, k, checked.checker, obs, center, station.config.workspace.cells, log
        )
        log.chosen = {
            "primitive": primitive,
            "pixel": list(decision.pixel),
            "angle_rad": decision.angle_rad,
            "value": decision.score,
            "opening_m": decision.opening_m,
            "raise_m": decision.raise_m,
        }
        return decision

    def _with_target_probes(
        self, checked: CheckedCandidates, obs, center, target: int | None, log: DecisionLog
    ) -> Candidates:
        """The checked grasps, joined by the target's own probes that pass the check."""
        if checked.checker is None or target is None or not self.cfg.probe_target_grasps:
            return checked.grasps
        with timed(checked.wall_s, "check"):
            probes = target_probe_grasps(checked.checker, obs.target_mask, center, target, self.cfg)
        log.grasp.probed = len(probes)
        return checked.grasps.concat(probes)

    def _values(self, obs, grasps: Candidates, pushes: Candidates) -> tuple[np.ndarray, np.ndarray]:
        """The evaluators' values; for the random-choice ablation, random values that make a
        random candidate the best (a grasp or a push with equal odds)."""
        if self.cfg.choice == "random":
            grasp_values = self.rng.random(len(grasps)) * 0.5 if len(grasps) else np.zeros(0)
            push_values = self.rng.random(len(pushes)) * 0.5 if len(pushes) else np.zeros(0)
            if len(grasps) and len(pushes):
                (grasp_values if self.rng.random() < 0.5 else push_values)[:] += 1.0
            return grasp_values, push_values
        return (
            self.grasp_evaluator(obs, grasps) if len(grasps) else np.zeros(0),
            self.push_evaluator(obs, pushes) if len(pushes) else np.zeros(0),
        )

    def _choice(
        self,
        checked: CheckedCandidates,
        obs,
        center,
        target: int | None,
        grasps: Candidates,
        grasp_values: np.ndarray,
        push_values: np.ndarray,
        record,
        log: DecisionLog,
    ):
        """The conditional-greedy rule's choice, replaced by the grasp that lifts the target's
        heaviest blocker when the check knows one (blocker_aware)."""
        actions = record.actions if record is not None else []
        push_due = failed_grasps_in_a_row(actions) >= self.cfg.failed_grasps_before_push
        chosen = choose(grasp_values, push_values, self.cfg, push_due)
        if chosen is None or push_due or not self.cfg.blocker_aware or checked.checker is None or target is None:
            return chosen
        with timed(log.wall_s, "blockers"):
            k = blocker_grasp(checked.checker, obs.target_mask, center, target, grasps, grasp_values, self.cfg)
        return ("grasp", k, BLOCKER_RULE) if k is not None else chosen

    def _decision(
        self,
        primitive: str,
        candidates: Candidates,
        values: np.ndarray,
        k: int,
        checker: ExactChecker | None,
        obs,
        center,
        cells: int,
        log: DecisionLog,
    ) -> Decision:
        """Candidate k as a Decision; a push for a target near the map's edge becomes the edge
        rule's push when the check passes it."""
        decision = Decision(
            primitive,
            tuple(int(v) for v in candidates.pixels[k]),
            float(candidates.angles_rad[k]),
            score=float(values[k]),
            source="ge",
            opening_m=candidates.opening_m(k) if primitive == "grasp" else None,
            raise_m=candidates.raise_m(k) if primitive == "grasp" else 0.0,
        )
        if primitive != "push":
            return decision
        edge = edge_push(center, obs.depth_heightmap_m, cells, self.cfg.edge_margin_px)
        if edge is not None and (not self.cfg.model_checked or checker.edge_push(edge.pixel, edge.angle_rad)):
            decision, log.rule = edge, log.rule + "+edge_rule"
        return decision


@dataclass(frozen=True)
class PlanningContext:
    """What the camera-only planner knows besides the frame: the configuration (its workspace).
    It stands in for the station where a decision is made from a frame alone (a real camera's):
    `GEPolicy` with `scene_model="camera"` reads nothing else of the station."""

    config: Config


ABLATIONS = {  # --policy NAME: the GEConfig changes of the paper's comparison rows
    "ge": {},  # GE-Grasp as a real arm runs it: from the camera's frame alone (issue 28)
    # The oracle: the model check reads the simulator's true poses and identities and the
    # label image's target mask. What the camera costs, measured against it; never deployable.
    # Its grasps stand at the rule's height: the true geometry has no depth step to clear.
    "ge_oracle": {"scene_model": "truth", "adaptive_height": False},
    # The camera's geometry and target mask, the label image's instances: what segmentation
    # costs (an oracle ablation; `--camera ideal` is the other, what the camera's noise costs).
    "ge_label_instances": {"instances": "labels"},
    "no_push": {"pushes": False},
    "no_nontarget_grasp": {"nontarget_grasps": False},
    "random_sampler": {"sampler": "uniform"},
    "random_choice": {"choice": "random"},
    # The paper had no model check: GE-Grasp with the SCT's verdicts alone, to measure what it costs.
    "ge_unchecked": {"model_checked": False},
    # Grasps always fully open, as in the paper: what the adaptive opening adds.
    "ge_full_stroke": {"adaptive_opening": False},
    # Without the model check's object knowledge (no exclusive target grasps, no probed target
    # grasps, no blocker-aware choice): GE-Grasp as Table I and II first measured it.
    # An oracle too: the true geometry, without the identities.
    "ge_geometry_only": {
        "exclusive_target_grasps": False,
        "probe_target_grasps": False,
        "blocker_aware": False,
        "scene_model": "truth",
        "adaptive_height": False,
    },
    # The object-aware check without its blocker rule: with no target grasp free, the evaluators'
    # choice stands. What the blocker grasps cost in motions and buy in success.
    "ge_no_blocker_rule": {"blocker_aware": False},
}


POLICIES = ("baseline", "sct", *ABLATIONS)  # every policy a command can name


DEFAULT_WEIGHTS = MODELS_DIR / "evaluators" / "fast"  # the shipped evaluators: grasp/, push/
D415_WEIGHTS = MODELS_DIR / "evaluators" / "fast-d415"  # the same, trained on the d415 camera's frames


def default_weights(camera_model: str) -> Path:
    """The shipped evaluators trained on frames from `camera_model`."""
    return D415_WEIGHTS if camera_model == "d415" else DEFAULT_WEIGHTS


def policy_settings(name: str, rule: str = "paper") -> dict[str, Any]:
    """What decides a policy's choices besides its weights, as plain data: a benchmark's record
    of what its trials ran (a changed default makes earlier trials of that policy stale)."""
    if name in ("baseline", "sct"):
        return {"policy": name, "model_checked": name == "sct", "clearance_m": MODEL_CHECK_CLEARANCE_M}
    cfg = GEConfig(rule=rule, **ABLATIONS[name])
    return {"policy": name, **asdict(cfg), "clearance_m": cfg.candidates.clearances_m}


def make_policy(name: str, weights: Path, rule: str = "paper", seed: int = 0):
    """The policy called `name` (one of POLICIES); `weights` a folder holding grasp/ and push/
    evaluators (unused by baseline, sct and random_choice). Raises EvaluatorError for missing or
    broken weights."""
    if name in ("baseline", "sct"):
        return baseline_policy if name == "baseline" else sct_grasp_policy
    cfg = GEConfig(rule=rule, **ABLATIONS[name])
    if cfg.choice == "random":
        return GEPolicy(None, None, cfg, seed=seed)
    return GEPolicy(load_evaluator(Path(weights) / "grasp"), load_evaluator(Path(weights) / "push"), cfg, seed=seed)
