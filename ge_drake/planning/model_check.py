"""Exact collision checks of grasp and push candidates with python-fcl, on the RG2's geometry.

The gripper's FCL model comes from `gripper.RG2` (the same definition as the Drake model); the
candidate's tool pose from `primitives` (the same mapping the execution uses). The scene
(`SceneQueries`) is either the blocks at their true poses with the table (`fcl_scene`, the
truth's), or the camera's perceived columns (`column_raster.ColumnScene`).

Checks, for a candidate:
- grasp: the open gripper's vertical descent from the approach height to the grasp depth touches
  nothing (the swept volume of each part is its box stretched along the descent), and the closing
  region between the open pads intersects a block (a force closure is possible);
- push: the closed gripper's descent to the push height at the start touches nothing.
A grasp may stand higher than the rule puts it (`safe_grasp_forms`' raises): the same checks at
that height.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ge_drake.core.config import DEFAULT_CONFIG, Workspace
from ge_drake.core.gripper import RG2, RG2Geometry
from ge_drake.planning.fcl_scene import TOUCH_TOLERANCE_M, SceneQueries, SweptBox
from ge_drake.planning.generators import Candidates
from ge_drake.planning.primitives import (
    PrimitiveConfig,
    R_WT_top_down_matrix,
    edge_push_geometry,
    grasp_tool_height_m,
    push_tool_height_m,
)

# Within this of a raise, a descent's need (`ExactChecker._descent_needs`) is a tie that the exact
# query decides: far above the float error of the need's sum, far below any raise step.
NEED_TIE_M = 1e-9


@dataclass(frozen=True)
class GraspVerdicts:
    descent_free: np.ndarray  # (N,) bool
    closes_on_block: np.ndarray  # (N,) bool

    @property
    def valid(self) -> np.ndarray:
        return self.descent_free & self.closes_on_block


def _touches_raised(reach: np.ndarray, raise_m: float, exact) -> np.ndarray:
    """(N,) whether boxes that reach `reach` below the top of what they meet (-inf: nothing; NaN:
    unknown, counted as touching) still touch it `raise_m` higher; at a tie, `exact(indices)`."""
    touches = ~(reach < raise_m - NEED_TIE_M)
    tie = np.flatnonzero(np.abs(reach - raise_m) <= NEED_TIE_M)
    touches[tie] = exact(tie)
    return touches


class _SweptParts:
    """The gripper's parts as reusable FCL objects, stretched along the descent; each query only
    moves them (numpy poses: pydrake transforms per candidate would dominate the time)."""

    def __init__(self, rg2: RG2Geometry, opening_m: float, lift_m: float, clearance_m: float = 0.0) -> None:
        self.boxes, self.offsets_G, self.bottoms_G = [], [], []
        for part in rg2.parts(opening_m):
            size = np.array(part.size, float)
            size[:2] += 2 * clearance_m  # sideways only: the descent's end is where it is meant to be
            size[2] += lift_m
            p_GBo = np.array(part.p_GBo, float)
            p_GBo[2] -= lift_m / 2
            self.boxes.append(SweptBox.of_size(size))
            self.offsets_G.append(p_GBo)
            self.bottoms_G.append(part.p_GBo[2] + part.size[2] / 2)


class ExactChecker:
    """Exact checks of candidates against one FclScene. `clearance_m` > 0 grows the gripper's
    swept parts sideways by that much: a safety margin for the arm's tracking error (the
    crosscheck uses 0, the exact geometry). `target`: the scene object a grasp must hold alone;
    a grasp whose closing region meets it and another block fails (the pads would lift both).
    None: any block in the closing region will do. `raise_margin_m`: a grasp raised above the
    rule's height must descend free this much lower than it goes (the camera's check: its depth
    step, since a top reads up to a step off and the raise is chosen to just clear one).
    `merged`: scene objects that are several blocks the scene cannot tell apart (a camera's);
    `beneath`: where the target may lie hidden under another object (a camera's): a closing
    region that meets it meets the target."""

    def __init__(
        self,
        scene: SceneQueries,
        depth_heightmap_m: np.ndarray,
        *,
        rg2: RG2Geometry = RG2,
        workspace: Workspace = DEFAULT_CONFIG.workspace,
        primitives: PrimitiveConfig = PrimitiveConfig(),
        clearance_m: float = 0.0,
        target: int | None = None,
        raise_margin_m: float = 0.0,
        merged: frozenset[int] = frozenset(),
        beneath: SceneQueries | None = None,
    ) -> None:
        self.scene, self.beneath = scene, beneath
        self.target = target
        self.raise_margin_m = raise_margin_m
        self.merged = merged
        self.depth = depth_heightmap_m
        self.rg2 = rg2
        self.workspace = workspace
        self.primitives = primitives
        self._lift_m, self.clearance_m = primitives.approach_height_m, clearance_m
        self._open_at: dict[float, tuple[_SweptParts, SweptBox]] = {}  # per pre-grasp opening
        self._closed = _SweptParts(rg2, 0.0, self._lift_m, clearance_m)
        self._closing_offset_G = np.array([0.0, 0.0, rg2.finger_box(+1, rg2.max_opening_m).p_GBo[2]])
        self._p_TG_T = -np.asarray(rg2.p_GT)

    def _open_parts(self, opening_m: float) -> tuple[_SweptParts, SweptBox]:
        """The open gripper's swept parts and its closing region (the box between the pads) at
        a pre-grasp opening, made once per opening."""
        key = round(opening_m, 6)
        if key not in self._open_at:
            rg2 = self.rg2
            closing = SweptBox.of_size((opening_m, rg2.finger_width_m, rg2.finger_length_m))
            self._open_at[key] = (_SweptParts(rg2, opening_m, self._lift_m, self.clearance_m), closing)
        return self._open_at[key]

    def _pose_G(self, pixel, z_T: float, angle_rad: float) -> tuple[np.ndarray, np.ndarray]:
        return self._pose_G_at(self.workspace.xy_of_pixel(*pixel), z_T, angle_rad)

    def _pose_G_at(self, xy: np.ndarray, z_T: float, angle_rad: float) -> tuple[np.ndarray, np.ndarray]:
        R = R_WT_top_down_matrix(angle_rad)
        return R, np.array([xy[0], xy[1], z_T]) + R @ self._p_TG_T

    def _swept_near(self, parts: _SweptParts, R: np.ndarray, p_WG: np.ndarray):
        """(part, its center) for the parts whose sweep reaches down to the blocks or the table."""
        for box, offset, bottom in zip(parts.boxes, parts.offsets_G, parts.bottoms_G):
            if p_WG[2] - bottom > self.scene.top_z_m + TOUCH_TOLERANCE_M:
                continue  # wholly above every block and the table: no query needed
            yield box, p_WG + R @ offset

    def _descent_free(self, parts: _SweptParts, R: np.ndarray, p_WG: np.ndarray) -> bool:
        return not any(self.scene.hits(box, R, p) for box, p in self._swept_near(parts, R, p_WG))

    def _grasp_pose(self, pixel, angle_rad: float, opening_m: float | None, raise_m: float = 0.0):
        parts, closing = self._open_parts(self.rg2.opening_or_max(opening_m))
        return parts, closing, *self._grasp_pose_G(pixel, angle_rad, raise_m)

    def _grasp_pose_G(self, pixel, angle_rad: float, raise_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        z_T = grasp_tool_height_m(float(self.depth[pixel]), self.primitives, self.workspace) + raise_m
        return self._pose_G(pixel, z_T, angle_rad)

    def grasp(
        self, pixel: tuple[int, int], angle_rad: float, opening_m: float | None = None, raise_m: float = 0.0
    ) -> tuple[bool, bool]:
        """(the open gripper's descent touches nothing, the closing region meets a block it can
        hold: with a `target`, not the target beside another block), the fingers open to
        `opening_m` (the full stroke by default), T `raise_m` above the rule's grasp height."""
        parts, closing, R, p_WG = self._grasp_pose(pixel, angle_rad, opening_m, raise_m)
        free = self._descent_free(parts, R, p_WG - [0.0, 0.0, self._descent_margin_m(raise_m)])
        if free and raise_m > 0 and self.target is not None:
            free = self.target not in self._descent_owners(parts, R, p_WG - [0.0, 0.0, raise_m])
        p_close = p_WG + R @ self._closing_offset_G
        closes = self.scene.hits(closing, R, p_close, blocks_only=True)
        if closes and free and self.target is not None:
            closes = not self._takes_the_target_with_another(closing, R, p_close)
        return free, closes

    def _descent_margin_m(self, raise_m: float) -> float:
        """How much lower than a grasp at `raise_m` its descent must be free (`raise_margin_m`)."""
        return min(self.raise_margin_m, raise_m) if raise_m > 0 else 0.0

    def _takes_the_target_with_another(self, closing: SweptBox, R: np.ndarray, p_close: np.ndarray) -> bool:
        """Whether the closing region at (R, p_close) meets the target and another block."""
        return self._with_another(self._closing_met(closing, R, p_close))

    def _with_another(self, met: set[int]) -> bool:
        """Whether the blocks `met` are the target and another."""
        return self.target in met and len(met) > 1

    def _closing_met(self, closing: SweptBox, R: np.ndarray, p_close: np.ndarray) -> set[int]:
        """`_closing_met_many` at one pose (the raster's single-pose path)."""
        met = self.scene.owners_met(closing, R, p_close, blocks_only=True)
        return met if self.beneath is None else met | self.beneath.owners_met(closing, R, p_close, blocks_only=True)

    def _closing_met_many(self, closing: SweptBox, R: np.ndarray, p_close: np.ndarray) -> list[set[int]]:
        """The blocks the closing region at each pose (R, p_close) meets, and the target where it
        meets the space the target may lie hidden in (`beneath`)."""
        met = self.scene.owners_met_many(closing, R, p_close, blocks_only=True)
        if self.beneath is None or not len(p_close):
            return met
        return [m | u for m, u in zip(met, self.beneath.owners_met_many(closing, R, p_close, blocks_only=True))]

    def closing_owners(
        self, pixel: tuple[int, int], angle_rad: float, opening_m: float | None = None, raise_m: float = 0.0
    ) -> set[int]:
        """The blocks (scene objects) in the grasp's closing region: what the pads would close on."""
        _, closing, R, p_WG = self._grasp_pose(pixel, angle_rad, opening_m, raise_m)
        return self._closing_met(closing, R, p_WG + R @ self._closing_offset_G)

    def closing_owners_of(self, candidates: Candidates) -> list[set[int]]:
        """`closing_owners` of each grasp candidate (at its opening and raise), a batch per opening."""
        out: list[set[int]] = [set() for _ in range(len(candidates))]
        for width, k, R, p_WG in self._batches_by_opening(candidates):
            closing = self._open_parts(width)[1]
            met = self._closing_met_many(closing, R, p_WG + R @ self._closing_offset_G)
            for i, m in zip(k.tolist(), met):
                out[i] = m
        return out

    def _batches_by_opening(self, candidates: Candidates):
        """(opening, indices, R, p_WG) for each opening the grasp candidates take: their gripper
        poses at their raises, one batch per opening."""
        raises = [candidates.raise_m(k) for k in range(len(candidates))]
        R, p_WG = self._grasp_poses(candidates.pixels, candidates.angles_rad, raises)
        widths = np.array([self.rg2.opening_or_max(candidates.opening_m(k)) for k in range(len(candidates))])
        for width in np.unique(widths):
            k = np.flatnonzero(widths == width)
            yield float(width), k, R[k], p_WG[k]

    def descent_blockers(
        self, pixel: tuple[int, int], angle_rad: float, opening_m: float | None = None, raise_m: float = 0.0
    ) -> set[int]:
        """What the open gripper's descent strikes: the blocks' scene objects, TABLE for the table."""
        parts, _, R, p_WG = self._grasp_pose(pixel, angle_rad, opening_m, raise_m)
        return self._descent_owners(parts, R, p_WG)

    def descent_blockers_of(self, candidates: Candidates) -> list[set[int]]:
        """`descent_blockers` of each grasp candidate (at its opening and raise), each part's
        sweep asked as one batch per opening (the blocker rule probes 72 grasps a decision)."""
        out: list[set[int]] = [set() for _ in range(len(candidates))]
        for width, k, R, p_WG in self._batches_by_opening(candidates):
            for i, met in zip(k.tolist(), self._descent_owners_many(self._open_parts(width)[0], R, p_WG)):
                out[i] = met
        return out

    def _descent_owners(self, parts: _SweptParts, R: np.ndarray, p_WG: np.ndarray) -> set[int]:
        met: set[int] = set()
        for box, p in self._swept_near(parts, R, p_WG):
            met |= self.scene.owners_met(box, R, p)
        return met

    def _descent_owners_many(self, parts: _SweptParts, R: np.ndarray, p_WG: np.ndarray) -> list[set[int]]:
        """(N,) `_descent_owners` of each pose, each part's sweep one batch over the poses it
        reaches down from (as `_swept_near`)."""
        out: list[set[int]] = [set() for _ in range(len(p_WG))]
        for box, offset, bottom in zip(parts.boxes, parts.offsets_G, parts.bottoms_G):
            k = np.flatnonzero(p_WG[:, 2] - bottom <= self.scene.top_z_m + TOUCH_TOLERANCE_M)
            for i, met in zip(k.tolist(), self.scene.owners_met_many(box, R[k], p_WG[k] + R[k] @ offset)):
                out[i] |= met
        return out

    def widest_safe_openings(self, candidates: Candidates, openings_m: tuple[float, ...]) -> np.ndarray:
        """(N,) the widest opening of `openings_m` (widest first), no wider than the candidate's
        own, at which its grasp passes the exact check at the rule's height; NaN where none does."""
        return self.safe_grasp_forms(candidates, openings_m)[0]

    def safe_grasp_forms(
        self, candidates: Candidates, openings_m: tuple[float, ...], raises_m: tuple[float, ...] = (0.0,)
    ) -> tuple[np.ndarray, np.ndarray]:
        """((N,) openings, (N,) raises): each grasp at the lowest raise of `raises_m` (lowest
        first) above the rule's height at which it passes the exact check at some opening of
        `openings_m` (widest first) no wider than its own, and the widest such opening; NaN
        where none does. Each (raise, opening) is one batch of the candidates not yet passed:
        each query asked of the whole batch at once (a raster scene answers a batch in a few
        array passes, and says at once how high each descent must stand: `_descent_needs`)."""
        openings, raises = np.full(len(candidates), np.nan), np.full(len(candidates), np.nan)
        own = np.array([candidates.opening_m(k) or self.rg2.max_opening_m for k in range(len(candidates))])
        R, p_WG = self._grasp_poses(candidates.pixels, candidates.angles_rad)  # the rule's height
        pending = np.ones(len(candidates), bool)
        reaches: dict[float, tuple[np.ndarray, np.ndarray] | None] = {}
        for raise_m in raises_m:
            for opening in openings_m:
                ask = np.flatnonzero(pending & (opening <= own + 1e-9))
                if opening not in reaches:  # first asked at the lowest raise: later asks are fewer
                    reaches[opening] = self._grasp_reaches(opening, R, p_WG, ask, max(raises_m))
                passed = ask[self._grasps_pass_raised(opening, R[ask], p_WG[ask], raise_m, reaches[opening], ask)]
                openings[passed], raises[passed], pending[passed] = opening, raise_m, False
        return openings, raises

    def _grasp_poses(self, pixels: np.ndarray, angles_rad: np.ndarray, raises_m=None) -> tuple[np.ndarray, np.ndarray]:
        """(R (N, 3, 3), p_WG (N, 3)): the grasps' gripper poses, each as `grasp` computes it, at
        the rule's height or `raises_m` (N,) above it."""
        raises_m = [0.0] * len(pixels) if raises_m is None else raises_m
        poses = [self._grasp_pose_G(tuple(px), float(a), r) for px, a, r in zip(pixels, angles_rad, raises_m)]
        return np.array([R for R, _ in poses]).reshape(-1, 3, 3), np.array([p for _, p in poses]).reshape(-1, 3)

    def _descent_needs(
        self, parts: _SweptParts, R: np.ndarray, p_WG: np.ndarray, ask: np.ndarray, up_to_m: float
    ) -> np.ndarray | None:
        """(N,) for the poses `ask`, how much higher each descent must end to touch nothing: the
        most by which a part's sweep reaches below the top of what it meets (at most 0: free;
        NaN: not asked). A pose found to need more than `up_to_m` is not asked of its other parts
        (its figure is then a lower bound). None: the scene cannot say how high what it meets
        stands (FCL's boxes say only whether they touch)."""
        need = np.full(len(p_WG), np.nan)
        need[ask] = -np.inf
        for box, offset, bottom in zip(parts.boxes, parts.offsets_G, parts.bottoms_G):
            near = (p_WG[:, 2] - bottom <= self.scene.top_z_m + TOUCH_TOLERANCE_M) & (need <= up_to_m + NEED_TIE_M)
            k = np.flatnonzero(near)
            p = p_WG[k] + R[k] @ offset
            met = self.scene.tops_met_many(box, R[k], p)
            if met is None:
                return None
            need[k] = np.maximum(need[k], met - (p[:, 2] - box.half_m[2]))
        return need

    def _grasp_reaches(
        self, opening_m: float, R: np.ndarray, p_WG: np.ndarray, ask: np.ndarray, up_to_m: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """(N,) for the grasps `ask` at the rule's height: (how much higher the descent must end
        to touch nothing, `_descent_needs`; how far the closing region reaches below the top of
        the highest block it meets, for those the first may free), -inf where nothing is met,
        NaN where not asked. None where the scene cannot say (FCL)."""
        parts, closing = self._open_parts(self.rg2.opening_or_max(opening_m))
        need = self._descent_needs(parts, R, p_WG, ask, up_to_m)
        if need is None:
            return None
        may = np.flatnonzero(need <= up_to_m + NEED_TIE_M)
        p_close = p_WG[may] + R[may] @ self._closing_offset_G
        reach = np.full(len(p_WG), np.nan)
        met = self.scene.tops_met_many(closing, R[may], p_close, blocks_only=True)
        reach[may] = met - (p_close[:, 2] - closing.half_m[2])
        return need, reach

    def _grasps_pass_raised(
        self, opening_m: float, R: np.ndarray, p_WG: np.ndarray, raise_m: float, reaches, ask: np.ndarray
    ) -> np.ndarray:
        """(N,) whether each grasp at (R, p_WG), `raise_m` higher, passes: its descent touches
        nothing and its closing region meets a block it can hold (with a `target`, not the target
        beside another block). From the `reaches` where they are clear either way, by the exact
        query at a tie and where there are none, so that every verdict is the exact query's.
        A raised grasp's descent must be free `raise_margin_m` lower than it goes; with a
        `target`, one whose descent at the rule's height meets the target itself is not raised:
        the raise clears a neighbour level with the fingertips, and a finger on the target's own
        flank (a slope or an edge the camera reads low) only lands higher on it. (Table I v6, with
        neither rule, struck twice with raised grasps, both fingers on the target.)"""
        parts, closing = self._open_parts(self.rg2.opening_or_max(opening_m))
        p_close = p_WG + R @ self._closing_offset_G + np.array([0.0, 0.0, raise_m])  # the tool points down
        free_at = raise_m - self._descent_margin_m(raise_m)
        p_free = p_WG + np.array([0.0, 0.0, free_at])
        if reaches is None:
            ok = self._descents_free(parts, R, p_free)
            k = np.flatnonzero(ok)
            ok[k] = self.scene.hits_many(closing, R[k], p_close[k], blocks_only=True)
        else:
            need, reach = reaches[0][ask], reaches[1][ask]
            ok = ~_touches_raised(need, free_at, lambda k: ~self._descents_free(parts, R[k], p_free[k]))
            ok &= _touches_raised(reach, raise_m, lambda k: self.scene.hits_many(closing, R[k], p_close[k], True))
        if self.target is None:
            return ok
        k = np.flatnonzero(ok)
        met = self._closing_met_many(closing, R[k], p_close[k])
        ok[k] = [not self._with_another(m) for m in met]
        if raise_m > 0:
            k = np.flatnonzero(ok)
            ok[k] = [self.target not in met for met in self._descent_owners_many(parts, R[k], p_WG[k])]
        return ok

    def _descents_free(self, parts: _SweptParts, R: np.ndarray, p_WG: np.ndarray) -> np.ndarray:
        """(N,) `_descent_free` of each pose, part by part over the poses still free."""
        free = np.ones(len(p_WG), bool)
        for box, offset, bottom in zip(parts.boxes, parts.offsets_G, parts.bottoms_G):
            ask = np.flatnonzero(free & (p_WG[:, 2] - bottom <= self.scene.top_z_m + TOUCH_TOLERANCE_M))
            free[ask] = ~self.scene.hits_many(box, R[ask], p_WG[ask] + R[ask] @ offset)
        return free

    def push(self, pixel: tuple[int, int], angle_rad: float) -> bool:
        """The closed gripper's descent to the push height at the start touches nothing."""
        return self._descent_free(self._closed, *self._push_pose(pixel, angle_rad))

    def _push_pose(self, pixel: tuple[int, int], angle_rad: float) -> tuple[np.ndarray, np.ndarray]:
        z_T = push_tool_height_m(float(self.depth[pixel]), self.primitives, self.rg2, self.workspace)
        return self._pose_G(pixel, z_T, angle_rad + np.pi / 2)

    def edge_push(self, pixel: tuple[int, int], angle_rad: float) -> bool:
        """The edge rule's push (primitives.edge_push_geometry): the closed gripper's descent at
        its start, outside the workspace, touches nothing."""
        start, _, z_T = edge_push_geometry(pixel, angle_rad, self.depth, self.workspace, self.primitives, self.rg2)
        R, p_WG = self._pose_G_at(start, z_T, angle_rad + np.pi / 2)
        return self._descent_free(self._closed, R, p_WG)

    def check(self, candidates: Candidates) -> np.ndarray:
        """Exact verdicts (N,) bool for grasp or push candidates."""
        if candidates.kind == "grasp":
            return self.check_grasps(candidates).valid
        return self.pushes_free(candidates.pixels, candidates.angles_rad)

    def pushes_free(self, pixels: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
        """(N,) `push` of each, its queries asked of the whole batch at once."""
        if not len(pixels):
            return np.zeros(0, bool)
        poses = [self._push_pose(tuple(px), float(a)) for px, a in zip(pixels, angles_rad)]
        return self._descents_free(self._closed, np.stack([R for R, _ in poses]), np.stack([p for _, p in poses]))

    def check_grasps(self, candidates: Candidates) -> GraspVerdicts:
        out = [
            self.grasp(tuple(p), a, candidates.opening_m(k), candidates.raise_m(k))
            for k, (p, a) in enumerate(zip(candidates.pixels, candidates.angles_rad))
        ]
        arr = np.array(out, dtype=bool).reshape(-1, 2)
        return GraspVerdicts(arr[:, 0], arr[:, 1])
