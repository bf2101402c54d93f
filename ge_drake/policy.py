"""Policies: map an observation to a decision.

`baseline_policy`: grasp the target at its mask centroid across its narrow axis. It stays a
comparison row once the generators and evaluators exist. `sct_grasp_policy`: the nearest
SCT-valid grasp on the target, model-checked by default (nothing unchecked goes on).
`GEPolicy`: GE-Grasp itself, the generators' candidates, model-checked, scored by the evaluators
and chosen by the conditional-greedy rule (`choose`).
"""

from __future__ import annotations

import time
from pathlib import Path
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from .collision import TABLE, ExactChecker, scene_from_station
from .decisions import Decision, NoAction
from .evaluators import load_evaluator
from .models import MODELS_DIR
from .gripper import RG2
from .generators import Candidates, SCTConfig, fallback_push, generate, grasp_sct, push_sct, roi_pixels
from .perception import mask_centre

MODEL_CHECKED_DEFAULT = True
# Sideways clearance the model check demands of the fingers' descent: the simulated arm tracks
# its key poses within a few millimetres, so a zero-clearance pass can still graze a block.
MODEL_CHECK_CLEARANCE_M = 0.003
BLOCKER_RULE = "grasp_lifts_blocker"  # the decision rule of a grasp chosen by `blocker_grasp`


def narrow_axis_angle_rad(mask: np.ndarray) -> float:
    """World angle of the mask's narrow axis (the jaw axis that closes across the object).
    Pixel (row, col) maps to world (y, x), so a pixel direction (d_col, d_row) is a world (dx, dy)."""
    rows, cols = np.nonzero(mask)
    pts = np.column_stack([cols, rows]).astype(float)
    pts -= pts.mean(axis=0)
    if len(pts) < 3:
        return 0.0
    eigenvalues, eigenvectors = np.linalg.eigh(pts.T @ pts)
    minor = eigenvectors[:, 0]
    return float(np.arctan2(minor[1], minor[0]) % np.pi)


def baseline_policy(obs, station=None, spec=None, record=None) -> Decision | None:
    centre = mask_centre(obs.target_mask)
    if centre is None:
        return None
    return Decision("grasp", centre, narrow_axis_angle_rad(obs.target_mask), source="baseline")


def sct_grasp_policy(obs, station, spec=None, record=None, *, model_checked: bool = MODEL_CHECKED_DEFAULT,
                     log: list | None = None) -> Decision | NoAction | None:
    """The baseline on the generators: of the SCT-valid grasps (whole region of interest, every
    orientation) whose centre lies on the target, the one nearest the target's centre; in
    model-checked mode the nearest that the exact checker (true geometry) also confirms, the
    rejected ones counted.

    When none is left: without the model check, the centroid baseline. In model-checked mode
    nothing unchecked goes on: the baseline grasp if the exact check confirms it, else the
    SCT-valid push start nearest the target whose descent the check confirms (the fixed
    fallback push when no start is SCT-valid), else `NoAction` with the reason.
    `log` receives {"sct": accepted on target, "removed_by_exact": n, "kept": 0 or 1,
    "fallback": None or the source of the fallback decision}."""
    centre = mask_centre(obs.target_mask)
    if centre is None:
        return None
    ws = station.config.workspace
    cfg = SCTConfig()
    roi = roi_pixels(centre, cfg.roi_size_px, ws.cells)
    grasps = grasp_sct(obs.depth_heightmap_m, roi, cfg, workspace=ws)
    on_target = grasps.valid & obs.target_mask[grasps.pixels[:, 0], grasps.pixels[:, 1]]
    grasps = grasps.subset(np.flatnonzero(on_target))
    order = np.argsort(np.linalg.norm(grasps.pixels - np.asarray(centre), axis=1), kind="stable")
    chosen, removed = None, 0
    checker = (ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws,
                            clearance_m=MODEL_CHECK_CLEARANCE_M)
               if model_checked else None)
    for index in order:
        pixel, angle = tuple(int(v) for v in grasps.pixels[index]), float(grasps.angles_rad[index])
        if checker is not None and not all(checker.grasp(pixel, angle)):
            removed += 1
            continue
        chosen = Decision("grasp", pixel, angle, source="sct_model_checked" if model_checked else "sct")
        break
    kept = chosen is not None
    if chosen is None:
        chosen = _fallback(obs, centre, roi, checker, cfg, ws)
    if log is not None:
        log.append({"sct": int(len(grasps)), "removed_by_exact": removed, "kept": int(kept),
                    "fallback": None if kept else getattr(chosen, "source", "no_action")})
    return chosen


def _fallback(obs, centre, roi, checker: ExactChecker | None, cfg: SCTConfig, ws) -> Decision | NoAction:
    """What `sct_grasp_policy` does when no SCT grasp is left (see there)."""
    grasp = baseline_policy(obs)
    if checker is None:
        return Decision(grasp.primitive, grasp.pixel, grasp.angle_rad, source="baseline_fallback")
    if all(checker.grasp(grasp.pixel, grasp.angle_rad)):
        return Decision(grasp.primitive, grasp.pixel, grasp.angle_rad, source="baseline_fallback_model_checked")
    pushes = push_sct(obs.depth_heightmap_m, roi, centre, cfg, workspace=ws)
    pushes = pushes.subset(np.flatnonzero(pushes.valid))
    if len(pushes) == 0:
        pushes = fallback_push(centre, ws.cells, cfg)
    order = np.argsort(np.linalg.norm(pushes.pixels - np.asarray(centre), axis=1), kind="stable")
    for index in order:
        pixel, angle = tuple(int(v) for v in pushes.pixels[index]), float(pushes.angles_rad[index])
        if checker.push(pixel, angle):
            return Decision("push", pixel, angle, source="push_fallback_model_checked")
    return NoAction("model check: the exact check rejected every SCT grasp on the target, the "
                    "baseline grasp and every push start")


# ------------------------------------------------------------------ the benchmarks' seeded choices
def random_object_grasp(obs, rng: np.random.Generator, min_pixels: int = 150) -> Decision | None:
    """A grasp at the mask centre of a randomly chosen visible object, across its narrow axis."""
    labels, counts = np.unique(obs.label_heightmap[obs.depth_heightmap_m > 0.005], return_counts=True)
    visible = [int(l) for l, c in zip(labels, counts) if c >= min_pixels and l >= 0]
    if not visible:
        return None
    label = visible[int(rng.integers(len(visible)))]
    mask = obs.label_heightmap == label
    return Decision("grasp", mask_centre(mask), narrow_axis_angle_rad(mask), source="random_object")


def push_towards_target(obs, rng: np.random.Generator, workspace, before_m: float = 0.09,
                        tries: int = 12) -> Decision | None:
    """A push aimed at the target centre from `before_m` away, in a random direction whose
    start cell is free enough for the closed gripper (the push SCT's height difference)."""
    centre = mask_centre(obs.target_mask)
    if centre is None:
        return None
    target_h = float(obs.depth_heightmap_m[centre])
    p_target = workspace.xy_of_pixel(*centre)
    for _ in range(tries):
        angle = float(rng.uniform(-np.pi, np.pi))
        start = p_target - before_m * np.array([np.cos(angle), np.sin(angle)])
        if not workspace.contains_xy(*start):
            continue
        row, col = workspace.pixel_of_xy(*start)
        if target_h - float(obs.depth_heightmap_m[row, col]) >= SCTConfig().push_height_diff_m:
            return Decision("push", (row, col), angle, source="towards_target")
    return None


# ------------------------------------------------------------------ GE-Grasp: generators, evaluators, conditional greedy
@dataclass(frozen=True)
class GEConfig:
    """The GE-Grasp decision (method_notes.md, Policy). `rule`: "paper" takes the best grasp when
    its value reaches `grasp_threshold`, else the best candidate of either kind; "reference"
    pushes whenever the best grasp is below it."""

    rule: Literal["paper", "reference"] = "paper"
    grasp_threshold: float = 1.0
    failed_grasps_before_push: int = 2  # a push is forced after this many grasps that missed the target
    edge_margin_px: int = 45  # a push for a target centred this close to the map's edge pushes it back in
    # The paper's ablations (Table I): without pushes; without grasps not centred on the target;
    # candidates drawn uniformly over the region of interest instead of by the generators; a
    # random choice among the candidates instead of the evaluators'.
    pushes: bool = True
    nontarget_grasps: bool = True
    sampler: Literal["generators", "uniform"] = "generators"
    choice: Literal["evaluators", "random"] = "evaluators"
    model_checked: bool = True
    clearance_m: float = MODEL_CHECK_CLEARANCE_M
    # A grasp opens only as wide as the scene allows (RG2.pregrasp_openings_m, widest first): the
    # SCT runs at each opening and the model check takes the widest that is free. False: the
    # paper's grasps, always at the full stroke.
    adaptive_opening: bool = True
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

    @property
    def openings_m(self) -> tuple[float, ...] | None:
        return RG2.pregrasp_openings_m if self.adaptive_opening else None


@dataclass
class StageCounts:
    proposed: int = 0  # sampled by the generator (SCT-valid by construction, or the fallback push)
    removed_by_exact: int = 0
    probed: int = 0  # grasps: the target's own probes that passed the model check and were added
    scored: int = 0


@dataclass
class DecisionLog:
    """What one decision did, for episode.json."""

    grasp: StageCounts = field(default_factory=StageCounts)
    push: StageCounts = field(default_factory=StageCounts)
    sct_valid_grasps: int = 0  # over the whole region of interest, before sampling
    sct_valid_pushes: int = 0
    fallback_push: bool = False
    best_grasp_value: float | None = None
    best_push_value: float | None = None
    rule: str = ""
    chosen: dict[str, Any] | None = None
    wall_s: dict[str, float] = field(default_factory=dict)  # generate, check, evaluate

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def choose(grasp_values: np.ndarray, push_values: np.ndarray, cfg: GEConfig, push_due: bool) -> tuple[str, int, str] | None:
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


def uniform_candidates(centre: tuple[int, int], n_grasps: int, n_pushes: int, cells: int, sct: SCTConfig,
                       rng: np.random.Generator) -> tuple[Candidates, Candidates]:
    """The random-sampler ablation: grasps at uniform pixels of the region of interest and
    uniform angles, pushes at uniform pixels in a uniform direction, with no SCT at all."""
    roi = roi_pixels(centre, sct.roi_size_px, cells)
    g, p = roi[rng.integers(len(roi), size=n_grasps)], roi[rng.integers(len(roi), size=n_pushes)]
    return (Candidates("grasp", g, rng.uniform(0, np.pi, n_grasps), np.ones(n_grasps, bool)),
            Candidates("push", p, rng.uniform(-np.pi, np.pi, n_pushes), np.ones(n_pushes, bool)))


def edge_push(centre: tuple[int, int], depth_heightmap_m: np.ndarray, cells: int, margin_px: int) -> Decision | None:
    """The edge rule: for a target centred within `margin_px` of the map's border, a push from
    outside the nearest edge, straight in through the target's centre (primitives.plan_edge_push);
    None when the target is farther in."""
    row, col = centre
    # Distance to each edge, with the inward direction (world angle: col is x, row is y).
    edges = [(col, 0.0), (cells - 1 - col, np.pi), (row, np.pi / 2), (cells - 1 - row, -np.pi / 2)]
    distance, angle = min(edges, key=lambda e: e[0])
    if distance > margin_px:
        return None
    return Decision("edge_push", (int(row), int(col)), float(angle), source="ge_edge_rule")


def probe_pixels(target_mask: np.ndarray, centre: tuple[int, int], n: int) -> np.ndarray:
    """(n, 2) target pixels for probing its grasps: the centre, then pixels spread over the
    mask (a stride through them ordered by distance to the centre)."""
    rows, cols = np.nonzero(target_mask)
    pixels = np.column_stack([rows, cols])
    order = np.argsort(np.linalg.norm(pixels - np.asarray(centre), axis=1), kind="stable")
    picks = order[np.linspace(0, len(order) - 1, min(n, len(order))).round().astype(int)] if len(order) else order
    return np.vstack([np.asarray(centre)[None], pixels[picks]])[:n]


def probe_grasps(target_mask: np.ndarray, centre: tuple[int, int], cfg: GEConfig) -> Candidates:
    """The target's grasp probes: `blocker_probes` target pixels x `blocker_angles` jaw angles."""
    pixels = probe_pixels(target_mask, centre, cfg.blocker_probes)
    angles = np.arange(cfg.blocker_angles) * np.pi / cfg.blocker_angles
    pixels, angles = np.repeat(pixels, len(angles), axis=0), np.tile(angles, len(pixels))
    return Candidates("grasp", pixels.astype(int), angles, np.ones(len(angles), bool))


def target_probe_grasps(checker: ExactChecker, target_mask: np.ndarray, centre: tuple[int, int], target: int,
                        cfg: GEConfig) -> Candidates:
    """The probes that pass the model check and close on `target` (alone, when the checker
    knows the target), each at its widest free opening."""
    probes = probe_grasps(target_mask, centre, cfg)
    if cfg.openings_m is not None:
        probes = probes.with_openings(checker.widest_safe_openings(probes, cfg.openings_m))
        passed = np.isfinite(probes.openings_m)
    else:
        passed = checker.check(probes)
    keep = [k for k in np.flatnonzero(passed)
            if target in checker.closing_owners(tuple(int(v) for v in probes.pixels[k]),
                                                        float(probes.angles_rad[k]), probes.opening_m(k))]
    return probes.subset(np.asarray(keep, int))


def blocker_weights(checker: ExactChecker, target_mask: np.ndarray, centre: tuple[int, int], target: int,
                    cfg: GEConfig) -> dict[int, float]:
    """What keeps the target's grasps from passing the model check: for each probe (a target
    pixel x an angle, at the narrowest opening) whose pads would close on the target, the
    blocks its descent strikes and the other blocks between its pads (they would be lifted with
    the target) each get 1/(their number). Probes that land on the target itself or strike the
    table say nothing about blockers."""
    opening = cfg.openings_m[-1] if cfg.openings_m else None
    weights: dict[int, float] = {}
    for pixel in probe_pixels(target_mask, centre, cfg.blocker_probes):
        pixel = (int(pixel[0]), int(pixel[1]))
        for angle in np.arange(cfg.blocker_angles) * np.pi / cfg.blocker_angles:
            struck = checker.descent_blockers(pixel, float(angle), opening)
            if target in struck or TABLE in struck:
                continue
            between = checker.closing_owners(pixel, float(angle), opening)
            if target not in between:
                continue
            blockers = struck | (between - {target})
            for block in blockers:
                weights[block] = weights.get(block, 0.0) + 1.0 / len(blockers)
    return weights


def blocker_grasp(checker: ExactChecker, target_mask: np.ndarray, centre: tuple[int, int], target: int,
                  grasps: Candidates, values: np.ndarray, cfg: GEConfig) -> int | None:
    """The index of the checked grasp that lifts the target's heaviest blocker (its value at
    least `cfg.blocker_min_value`; the best value among equals), or None: when some checked
    grasp would close on the target, when nothing blocks it, or when no grasp lifts a blocker."""
    owners = [checker.closing_owners(tuple(int(v) for v in p), float(a), grasps.opening_m(k))
              for k, (p, a) in enumerate(zip(grasps.pixels, grasps.angles_rad))]
    if any(target in met for met in owners):
        return None
    weights = blocker_weights(checker, target_mask, centre, target, cfg)
    scored = [(max((weights.get(b, 0.0) for b in met), default=0.0), float(values[k]), k)
              for k, met in enumerate(owners) if values[k] >= cfg.blocker_min_value]
    scored = [s for s in scored if s[0] > 0]
    return max(scored)[2] if scored else None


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

    def __call__(self, obs, station, spec=None, record=None) -> Decision | NoAction | None:
        centre = mask_centre(obs.target_mask)
        self.last_log = log = DecisionLog()
        self.last_scored, self.last_checked = {}, {}
        if centre is None:
            return None
        ws = station.config.workspace
        start = time.perf_counter()
        generated = generate(obs.depth_heightmap_m, centre, self.rng, self.cfg.sct, workspace=ws,
                             openings_m=self.cfg.openings_m)
        grasps, pushes = generated.grasps, generated.pushes
        if self.cfg.sampler == "uniform":
            grasps, pushes = uniform_candidates(centre, len(grasps) or self.cfg.sct.max_candidates,
                                                len(pushes) or self.cfg.sct.max_candidates, ws.cells, self.cfg.sct,
                                                self.rng)
        if not self.cfg.nontarget_grasps:
            grasps = grasps.subset(np.flatnonzero(obs.target_mask[grasps.pixels[:, 0], grasps.pixels[:, 1]]))
        if not self.cfg.pushes:
            pushes = pushes.subset(np.zeros(0, int))
        log.sct_valid_grasps, log.sct_valid_pushes = generated.n_grasp_valid, generated.n_push_valid
        log.fallback_push = generated.used_fallback_push
        log.grasp.proposed, log.push.proposed = len(grasps), len(pushes)
        log.wall_s["generate"] = time.perf_counter() - start
        start = time.perf_counter()
        target = spec.target_index if spec is not None else None
        checker = None
        if self.cfg.model_checked:
            checker = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=ws,
                                   clearance_m=self.cfg.clearance_m,
                                   target=target if self.cfg.exclusive_target_grasps else None)
            if self.cfg.openings_m is not None and len(grasps):
                openings = checker.widest_safe_openings(grasps, self.cfg.openings_m)
                keep = np.flatnonzero(np.isfinite(openings))
                grasps = grasps.with_openings(openings).subset(keep)
            elif len(grasps):
                grasps = grasps.subset(np.flatnonzero(checker.check(grasps)))
            pushes = pushes.subset(np.flatnonzero(checker.check(pushes))) if len(pushes) else pushes
        if checker is not None and target is not None and self.cfg.probe_target_grasps:
            probes = target_probe_grasps(checker, obs.target_mask, centre, target, self.cfg)
            log.grasp.probed = len(probes)
            grasps = grasps.concat(probes)
        log.grasp.removed_by_exact = log.grasp.proposed - len(grasps) + log.grasp.probed
        log.push.removed_by_exact = log.push.proposed - len(pushes)
        log.wall_s["check"] = time.perf_counter() - start
        start = time.perf_counter()
        if self.cfg.choice == "random":  # no evaluators: every candidate alike, a random one chosen
            grasp_values = self.rng.random(len(grasps)) * 0.5 if len(grasps) else np.zeros(0)
            push_values = self.rng.random(len(pushes)) * 0.5 if len(pushes) else np.zeros(0)
            if len(grasps) and len(pushes):  # a grasp or a push with equal odds
                (grasp_values if self.rng.random() < 0.5 else push_values)[:] += 1.0
        else:
            grasp_values = self.grasp_evaluator(obs, grasps) if len(grasps) else np.zeros(0)
            push_values = self.push_evaluator(obs, pushes) if len(pushes) else np.zeros(0)
        log.grasp.scored, log.push.scored = len(grasp_values), len(push_values)
        self.last_checked = {"grasp": grasps, "push": pushes}
        log.wall_s["evaluate"] = time.perf_counter() - start
        log.best_grasp_value = float(grasp_values.max()) if len(grasp_values) else None
        log.best_push_value = float(push_values.max()) if len(push_values) else None
        actions = record.actions if record is not None else []
        push_due = failed_grasps_in_a_row(actions) >= self.cfg.failed_grasps_before_push
        chosen = choose(grasp_values, push_values, self.cfg, push_due)
        if chosen is not None and not push_due and self.cfg.blocker_aware and checker is not None and target is not None:
            start = time.perf_counter()
            k = blocker_grasp(checker, obs.target_mask, centre, target, grasps, grasp_values, self.cfg)
            log.wall_s["blockers"] = time.perf_counter() - start
            if k is not None:
                chosen = ("grasp", k, BLOCKER_RULE)
        if chosen is None:
            log.rule = "nothing_left"
            return NoAction("every candidate was removed by the model check" if self.cfg.model_checked
                            else "the generators proposed no candidate")
        self.last_scored = {"grasp": (grasps.pixels, grasps.angles_rad, grasp_values),
                            "push": (pushes.pixels, pushes.angles_rad, push_values)}
        primitive, k, log.rule = chosen
        candidates, values = (grasps, grasp_values) if primitive == "grasp" else (pushes, push_values)
        decision = Decision(primitive, tuple(int(v) for v in candidates.pixels[k]), float(candidates.angles_rad[k]),
                            score=float(values[k]), source="ge",
                            opening_m=candidates.opening_m(k) if primitive == "grasp" else None)
        if primitive == "push":
            edge = edge_push(centre, obs.depth_heightmap_m, ws.cells, self.cfg.edge_margin_px)
            if edge is not None and (not self.cfg.model_checked or checker.edge_push(edge.pixel, edge.angle_rad)):
                decision, log.rule = edge, log.rule + "+edge_rule"
        log.chosen = {"primitive": primitive, "pixel": list(decision.pixel), "angle_rad": decision.angle_rad,
                      "value": decision.score, "opening_m": decision.opening_m}
        return decision


ABLATIONS = {  # --policy NAME: the GEConfig changes of the paper's comparison rows
    "ge": {}, "no_push": {"pushes": False}, "no_nontarget_grasp": {"nontarget_grasps": False},
    "random_sampler": {"sampler": "uniform"}, "random_choice": {"choice": "random"},
    # The paper had no model check: GE-Grasp with the SCT's verdicts alone, to measure what it costs.
    "ge_unchecked": {"model_checked": False},
    # Grasps always fully open, as in the paper: what the adaptive opening adds.
    "ge_full_stroke": {"adaptive_opening": False},
    # Without the model check's object knowledge (no exclusive target grasps, no probed target
    # grasps, no blocker-aware choice): GE-Grasp as Table I and II first measured it.
    "ge_geometry_only": {"exclusive_target_grasps": False, "probe_target_grasps": False, "blocker_aware": False},
    # The object-aware check without its blocker rule: with no target grasp free, the evaluators'
    # choice stands. What the blocker grasps cost in motions and buy in success.
    "ge_no_blocker_rule": {"blocker_aware": False},
}


POLICIES = ("baseline", "sct", *ABLATIONS)  # every policy a command can name
DEFAULT_WEIGHTS = MODELS_DIR / "evaluators" / "fast"  # the shipped evaluators: grasp/, push/


def policy_settings(name: str, rule: str = "paper") -> dict[str, Any]:
    """What decides a policy's choices besides its weights, as plain data: a benchmark's record
    of what its trials ran (a changed default makes earlier trials of that policy stale)."""
    if name in ("baseline", "sct"):
        return {"policy": name, "model_checked": name == "sct", "clearance_m": MODEL_CHECK_CLEARANCE_M}
    return {"policy": name, **asdict(GEConfig(rule=rule, **ABLATIONS[name]))}


def make_policy(name: str, weights: Path, rule: str = "paper", seed: int = 0):
    """The policy called `name` (one of POLICIES); `weights` a folder holding grasp/ and push/
    evaluators (unused by baseline, sct and random_choice). Raises EvaluatorError for missing or
    broken weights."""
    if name == "baseline":
        return baseline_policy
    if name == "sct":
        return sct_grasp_policy
    cfg = GEConfig(rule=rule, **ABLATIONS[name])
    if cfg.choice == "random":
        return GEPolicy(None, None, cfg, seed=seed)
    return GEPolicy(load_evaluator(Path(weights) / "grasp"), load_evaluator(Path(weights) / "push"), cfg, seed=seed)
