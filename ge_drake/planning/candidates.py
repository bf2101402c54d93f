"""Candidates proposed by the generators and model-checked: the one function
(`checked_candidates`) that GE-Grasp's policy and the data collector share. Where they differ,
a `CandidateSettings` field says so: the collector's grasps open fully and its check knows the
scene's geometry only; the policy's grasps open as wide as the scene allows and its check
removes grasps that would close on the target beside another block.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ge_drake.core.config import Workspace
from ge_drake.core.timing import timed
from ge_drake.perception.masks import mask_center
from ge_drake.perception.observation import Observation
from ge_drake.planning.generators import Candidates, Generated, SCTConfig, generate, roi_pixels
from ge_drake.planning.model_check import ExactChecker
from ge_drake.planning.scene_model import perceived_scene
from ge_drake.sim.truth import scene_from_station

# Sideways clearance the model check demands of the fingers' descent: the simulated arm tracks
# its key poses within a few millimetres, so a zero-clearance pass can still graze a block.
MODEL_CHECK_CLEARANCE_M = 0.003
# The camera's check asks half of it of depth that comes in steps (a d415's whole millimetres):
# its columns already stand for all the space its rays leave unexplained and keep each cell's
# highest point, and the full 3 mm on top of them refused target grasps the truth passes, so the
# camera planner pushed three times as often as the oracle at 20 objects (BENCHMARKS.md, "The
# sideways clearance"); at 1.5 mm it pushed at most twice as often. On continuous depth (the
# ideal render) the columns hug the blocks and 1.5 mm is less than the arm's tracking error: it
# struck 5 times in 126 grasps of Table I, so there the check asks the oracle's 3 mm.
CAMERA_CLEARANCE_M = 0.0015


@dataclass(frozen=True)
class CandidateSettings:
    """How one decision's candidates are proposed and checked. The defaults are the collector's."""

    sct: SCTConfig = field(default_factory=SCTConfig)
    # "uniform": the random-sampler ablation, uniform pixels and angles with no SCT at all.
    sampler: Literal["generators", "uniform"] = "generators"
    target_grasps_only: bool = False  # the no-nontarget-grasp ablation
    pushes: bool = True  # False: the no-push ablation
    model_checked: bool = True
    clearance_m: float | None = None  # None: the scene source's own (`check_clearance_m`)
    # The openings a grasp may take, widest first: each grasp takes the widest that the check
    # passes. None: every grasp at the full stroke, checked as it is.
    openings_m: tuple[float, ...] | None = None
    # The raises above the rule's grasp height a grasp may take, lowest first: each grasp takes
    # the lowest at which the check passes it. None: every grasp at the rule's height.
    raises_m: tuple[float, ...] | None = None
    # The check knows the target: a grasp whose pads would close on it beside another block
    # (lifting both, a failure) is removed like a strike.
    exclusive_target: bool = False
    # Where the check's scene comes from: "truth", the blocks' true poses and identities (the
    # simulator's: the collector's labels, the oracle); "camera", the planner's own model of
    # the frame (planning.scene_model: seen geometry, unseen space, segmented instances).
    scene_source: Literal["truth", "camera"] = "truth"
    # With the camera's scene, whose instances: "camera", segmented from the frame; "labels",
    # the render's label image (an oracle ablation: what segmentation costs).
    instances: Literal["camera", "labels"] = "camera"

    def check_clearance_m(self, depth_unit_m: float) -> float:
        """The sideways clearance the check asks of a frame whose depth comes in steps of
        `depth_unit_m` (0: continuous): the one given, else its scene source's own (the camera's
        on stepped depth only)."""
        if self.clearance_m is not None:
            return self.clearance_m
        stepped = self.scene_source == "camera" and depth_unit_m > 0
        return CAMERA_CLEARANCE_M if stepped else MODEL_CHECK_CLEARANCE_M

    @property
    def clearances_m(self) -> dict[str, float]:
        """`check_clearance_m` on stepped and on continuous depth, as a run's record keeps them."""
        return {"stepped_depth": self.check_clearance_m(0.001), "continuous_depth": self.check_clearance_m(0.0)}


COLLECTOR_SETTINGS = CandidateSettings()


@dataclass
class CheckedCandidates:
    """What the check left (`grasps`, `pushes`), with what the generators proposed."""

    grasps: Candidates
    pushes: Candidates
    generated: Generated
    proposed_grasps: int  # sampled (and ablated), before the check
    proposed_pushes: int
    checker: ExactChecker | None  # None when not model-checked
    wall_s: dict[str, float] = field(default_factory=dict)  # generate, check
    target: int | None = None  # the target's object in the checker's scene (perceived or true)


def model_checker(
    station, depth_heightmap_m: np.ndarray, clearance_m: float = MODEL_CHECK_CLEARANCE_M, target: int | None = None
) -> ExactChecker:
    """The exact checker of the station's true scene (`sim.truth`: the oracle, the collector)."""
    return ExactChecker(
        scene_from_station(station),
        depth_heightmap_m,
        workspace=station.config.workspace,
        clearance_m=clearance_m,
        target=target,
    )


def camera_checker(
    obs: Observation, workspace: Workspace, clearance_m: float, exclusive: bool, label_instances: bool = False
):
    """The exact checker of the scene the planner perceives, and the perceived target's id."""
    perceived = perceived_scene(obs, obs.target_mask, workspace, label_instances=label_instances)
    checker = ExactChecker(
        perceived.scene,
        obs.depth_heightmap_m,
        workspace=workspace,
        clearance_m=clearance_m,
        target=perceived.target if exclusive else None,
        raise_margin_m=obs.camera.depth_unit_m,
        merged=perceived.merged,
        beneath=perceived.beneath,
    )
    return checker, perceived.target


def uniform_candidates(
    center: tuple[int, int], n_grasps: int, n_pushes: int, cells: int, sct: SCTConfig, rng: np.random.Generator
) -> tuple[Candidates, Candidates]:
    """The random-sampler ablation: grasps at uniform pixels of the region of interest and
    uniform angles, pushes at uniform pixels in a uniform direction, with no SCT at all."""
    roi = roi_pixels(center, sct.roi_size_px, cells)
    g, p = roi[rng.integers(len(roi), size=n_grasps)], roi[rng.integers(len(roi), size=n_pushes)]
    return (
        Candidates("grasp", g, rng.uniform(0, np.pi, n_grasps), np.ones(n_grasps, bool)),
        Candidates("push", p, rng.uniform(-np.pi, np.pi, n_pushes), np.ones(n_pushes, bool)),
    )


def proposed_candidates(
    obs: Observation,
    generated: Generated,
    center: tuple[int, int],
    workspace: Workspace,
    settings: CandidateSettings,
    rng: np.random.Generator,
) -> tuple[Candidates, Candidates]:
    """The generators' sample, less what the settings' ablations take away."""
    grasps, pushes = generated.grasps, generated.pushes
    if settings.sampler == "uniform":
        n = settings.sct.max_candidates
        grasps, pushes = uniform_candidates(
            center, len(grasps) or n, len(pushes) or n, workspace.cells, settings.sct, rng
        )
    if settings.target_grasps_only:
        grasps = grasps.subset(np.flatnonzero(obs.target_mask[grasps.pixels[:, 0], grasps.pixels[:, 1]]))
    if not settings.pushes:
        pushes = pushes.subset(np.zeros(0, int))
    return grasps, pushes


def passing(
    checker: ExactChecker,
    grasps: Candidates,
    pushes: Candidates,
    openings_m: tuple[float, ...] | None,
    raises_m: tuple[float, ...] | None = None,
) -> tuple[Candidates, Candidates]:
    """The candidates the exact check passes; with `openings_m`, each grasp at its widest free
    opening; with `raises_m`, at its lowest free height."""
    grasps = safe_grasps(checker, grasps, openings_m, raises_m) if len(grasps) else grasps
    pushes = pushes.subset(np.flatnonzero(checker.check(pushes))) if len(pushes) else pushes
    return grasps, pushes


def safe_grasps(
    checker: ExactChecker,
    grasps: Candidates,
    openings_m: tuple[float, ...] | None,
    raises_m: tuple[float, ...] | None,
) -> Candidates:
    """The grasps that pass the exact check at one of `openings_m` (None: their own) and
    `raises_m` (None: the rule's height), each at the widest opening of its lowest free height;
    with neither, each as it is."""
    if openings_m is None and raises_m is None:
        return grasps.subset(np.flatnonzero(checker.check(grasps)))
    own = (checker.rg2.max_opening_m,) if openings_m is None else openings_m
    openings, raises = checker.safe_grasp_forms(grasps, own, (0.0,) if raises_m is None else raises_m)
    if openings_m is not None:
        grasps = grasps.with_openings(openings)
    if raises_m is not None:
        grasps = grasps.with_raises(raises)
    return grasps.subset(np.flatnonzero(np.isfinite(openings)))


def checked_candidates(
    obs: Observation, station, rng: np.random.Generator, settings: CandidateSettings, target: int | None = None
) -> CheckedCandidates:
    """One decision's candidates around the target's mask center: sampled by the generators,
    ablated as the settings say, and (model-checked) less every one the exact check rejects.
    `target`: the target's index, for `exclusive_target`."""
    center = mask_center(obs.target_mask)
    workspace = station.config.workspace
    wall_s: dict[str, float] = {}
    with timed(wall_s, "generate"):
        generated = generate(
            obs.depth_heightmap_m, center, rng, settings.sct, workspace=workspace, openings_m=settings.openings_m
        )
        grasps, pushes = proposed_candidates(obs, generated, center, workspace, settings, rng)
    proposed = len(grasps), len(pushes)
    checker = None
    with timed(wall_s, "check"):
        if settings.model_checked and settings.scene_source == "camera":
            clearance_m = settings.check_clearance_m(obs.camera.depth_unit_m)
            checker, target = camera_checker(
                obs, workspace, clearance_m, settings.exclusive_target, settings.instances == "labels"
            )
        elif settings.model_checked:  # the truth's geometry is exact, whatever the camera's depth
            exclusive = target if settings.exclusive_target else None
            checker = model_checker(station, obs.depth_heightmap_m, settings.check_clearance_m(0.0), exclusive)
        if checker is not None:
            grasps, pushes = passing(checker, grasps, pushes, settings.openings_m, settings.raises_m)
    return CheckedCandidates(grasps, pushes, generated, *proposed, checker, wall_s, target)
