"""Which blocks an action simulates: resting blocks far from anything moving sleep.

Contact among free blocks is what an action costs (0.3-0.7 ms per free block per step, against
about 0.6 ms for the robot and the parked pool with every block asleep). Most blocks of a
cluttered scene sit still through an action, so the Sleeper checks every
`SleepConfig.check_period_s`:

- a block is *moving* until it has moved less than the settling tolerances (scaled to one
  check) for `rest_checks` checks in a row;
- the *seeds* are the moving blocks and the blocks within `robot_margin_m` of the robot;
- the seeds and their neighbours stay awake: a block is a seed's neighbour within
  `contact_margin_m` plus `lookahead_checks` times the distance the seed's farthest point
  travelled over the last check (a block a closing finger strikes moves 3 mm per check, more
  than the bare margin). Every other block sleeps: its floating joint is locked (`Joint.Lock`,
  zero velocity) and its contacts with the table and the other sleepers are filtered out (they
  cannot move, so computing those contact surfaces each step would be wasted). The robot and
  awake blocks still collide with it.

In `only_near_robot` mode (the top of a lift, when what matters is whether the held block stays
held) moving blocks are not seeds: only the blocks near the robot and their neighbours are
simulated, and blocks frozen mid-motion resume, as moving, once the mode is off.

A sleeper wakes as soon as it becomes a seed or a seed's neighbour. A resting block with nothing
moving near it stays at rest anyway, so sleeping changes nothing it should not; the cost is a
lag of at most one check before a block that something starts to push responds (at 0.5 m/s the
gripper moves 1 cm per check, less than the margin).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

from ge_drake.core.blocks import SHAPES
from ge_drake.core.config import SleepConfig


@dataclass
class SleepStats:
    checks: int = 0
    awake_sum: int = 0
    late_wakes: int = 0  # a moving block found touching a sleeper: it woke a check too late

    @property
    def mean_awake(self) -> float:
        return self.awake_sum / self.checks if self.checks else 0.0


@dataclass
class Sleeper:
    """Owns the locks and the collision filter of the scene's blocks for one action: call
    `update()` between simulator steps (or use `advance_to`), and `release()` at the end."""

    station: object
    cfg: SleepConfig
    enabled: bool = True  # False: every block stays free (full fidelity), checks still run
    only_near_robot: bool = False
    stats: SleepStats = field(default_factory=SleepStats)

    def __post_init__(self) -> None:
        station = self.station
        plant = station.plant
        self._blocks = [o for o in station.blocks.active if o.in_scene]
        self._block_of_geometry = {
            g: k for k, o in enumerate(self._blocks) for g in plant.GetCollisionGeometriesForBody(o.body)
        }
        robot_bodies = [
            plant.get_body(i) for i in plant.GetBodyIndices(station.arm) + plant.GetBodyIndices(station.gripper)
        ]
        self._robot_geometries = {g for body in robot_bodies for g in plant.GetCollisionGeometriesForBody(body)}
        self._table_geometries = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table"))
        self._rest_count = [self.cfg.rest_checks] * len(self._blocks)  # the scene was settled
        self._last_poses = [plant.EvalBodyPoseInWorld(station.plant_context, o.body) for o in self._blocks]
        self._radius_m = [0.5 * float(np.linalg.norm(SHAPES[o.shape].extent_m)) for o in self._blocks]
        self._travel_m = [0.0] * len(self._blocks)  # of each block's farthest point, last check
        sim = station.config.sim
        scale = self.cfg.check_period_s / sim.settle_window_s
        self._rest_translation_m = sim.settle_translation_tol_m * scale
        self._rest_rotation_rad = sim.settle_rotation_tol_rad * scale
        self._asleep: set[int] = set()
        self._frozen_moving: set[int] = set()  # put to sleep mid-motion by only_near_robot
        self._filter_id = None
        rolling_context = station.rolling.GetMyMutableContextFromRoot(station.context)
        self._rolling_all = station.rolling.bodies(rolling_context)

    def update(self) -> int:
        """Decides who sleeps now; returns the number of awake blocks."""
        if not self.enabled:
            self.stats.checks += 1
            self.stats.awake_sum += len(self._in_scene())
            return len(self._in_scene())
        self._count_rest()
        moving = {k for k, n in enumerate(self._rest_count) if n < self.cfg.rest_checks} & self._in_scene()
        near_robot, neighbours, touching = self._proximity()
        if not self.only_near_robot:  # there, touching a frozen block is the approximation itself
            self.stats.late_wakes += sum(
                1 for a, b in touching if a in moving and a not in self._asleep and b in self._asleep
            )
        if self.only_near_robot:
            seeds = near_robot
        else:
            moving |= self._frozen_moving & self._in_scene()
            seeds = moving | near_robot
        awake = seeds | {b for a in seeds for b in neighbours.get(a, ())}
        frozen_now = (moving - awake) if self.only_near_robot else set()
        self._set_asleep(self._in_scene() - awake)
        if self.only_near_robot:
            self._frozen_moving |= frozen_now
        else:
            for k in self._frozen_moving & awake:
                self._rest_count[k] = 0  # it was moving when frozen
            self._frozen_moving -= awake
        self.stats.checks += 1
        self.stats.awake_sum += len(awake)
        return len(awake)

    def advance_to(self, t_end: float, on_chunk=None, chunk_s: float | None = None, stop=None) -> None:
        """Simulates to t_end, updating who sleeps every check period; `on_chunk()` runs after
        every chunk (default: one check period), and `stop()`, if given, ends it early."""
        simulator = self.station.simulator
        chunk = chunk_s or self.cfg.check_period_s
        next_check = simulator.get_context().get_time()
        t = next_check
        while t < t_end - 1e-9:
            if t >= next_check - 1e-9:
                self.update()
                next_check = t + self.cfg.check_period_s
            t = min(t + chunk, t_end)
            simulator.AdvanceTo(t)
            if on_chunk is not None:
                on_chunk()
            if stop is not None and stop():
                return

    def all_asleep(self) -> bool:
        return self._asleep >= self._in_scene()

    def settle(self, time_cap_s: float) -> tuple[bool, float]:
        """Simulates until every block sleeps (all at rest, nothing moving near them) or the
        cap; returns (settled, simulated seconds)."""
        context = self.station.simulator.get_context()
        start = context.get_time()
        while True:
            self.update()
            if self.all_asleep():
                return True, context.get_time() - start
            if context.get_time() - start >= time_cap_s - 1e-9:
                return False, context.get_time() - start
            self.station.simulator.AdvanceTo(context.get_time() + self.cfg.check_period_s)

    def release(self) -> None:
        """Wakes every block and removes the filter."""
        self._set_asleep(set())

    # ------------------------------------------------------------------ internals
    def _in_scene(self) -> set[int]:
        """A block lifted out (parked) during the action is no longer ours to lock or free."""
        return {k for k, o in enumerate(self._blocks) if o.in_scene}

    def _count_rest(self) -> None:
        plant, context = self.station.plant, self.station.plant_context
        for k, obj in enumerate(self._blocks):
            X_now = plant.EvalBodyPoseInWorld(context, obj.body)
            X_then, self._last_poses[k] = self._last_poses[k], X_now
            if k in self._asleep:
                self._travel_m[k] = 0.0
                continue
            moved_m = float(np.linalg.norm(X_now.translation() - X_then.translation()))
            turned_rad = X_then.rotation().InvertAndCompose(X_now.rotation()).ToAngleAxis().angle()
            self._travel_m[k] = moved_m + turned_rad * self._radius_m[k]
            resting = moved_m < self._rest_translation_m and turned_rad < self._rest_rotation_rad
            self._rest_count[k] = self._rest_count[k] + 1 if resting else 0

    def _restrict_rolling_resistance(self) -> None:
        """A locked body ignores applied forces: computing them (in Python, every step) is waste."""
        asleep_bodies = {int(self._blocks[k].body.index()) for k in self._asleep}
        rolling = self.station.rolling
        rolling.set_bodies(
            rolling.GetMyMutableContextFromRoot(self.station.context),
            [entry for entry in self._rolling_all if entry.body_index not in asleep_bodies],
        )

    def _proximity(self) -> tuple[set[int], dict[int, set[int]], set[tuple[int, int]]]:
        """Blocks near the robot, each block's near neighbours, and the pairs of blocks in
        contact, both ways round (pairs among sleepers are filtered out of the query; they are
        not needed)."""
        query = self.station.diagram.GetOutputPort("query_object").Eval(self.station.context)
        reach = [self.cfg.contact_margin_m + self.cfg.lookahead_checks * t for t in self._travel_m]
        margin = max(self.cfg.robot_margin_m, max(reach, default=0.0))
        near_robot: set[int] = set()
        neighbours: dict[int, set[int]] = {}
        touching: set[tuple[int, int]] = set()
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(margin):
            a = self._block_of_geometry.get(pair.id_A)
            b = self._block_of_geometry.get(pair.id_B)
            if a is not None and b is not None:
                if a != b and pair.distance < max(reach[a], reach[b]):
                    neighbours.setdefault(a, set()).add(b)
                    neighbours.setdefault(b, set()).add(a)
                if a != b and pair.distance <= 0.0:
                    touching |= {(a, b), (b, a)}
                continue
            block = a if a is not None else b
            other = pair.id_B if a is not None else pair.id_A
            if block is not None and other in self._robot_geometries and pair.distance < self.cfg.robot_margin_m:
                near_robot.add(block)
        return near_robot, neighbours, touching

    def _set_asleep(self, asleep: set[int]) -> None:
        self._asleep &= self._in_scene()
        if asleep == self._asleep:
            return
        context = self.station.plant_context
        for k in asleep - self._asleep:
            self._blocks[k].body.Lock(context)
        for k in self._asleep - asleep:
            self._blocks[k].body.Unlock(context)
            self._rest_count[k] = self.cfg.rest_checks
        self._asleep = asleep
        self._restrict_rolling_resistance()
        manager = self.station.scene_graph.collision_filter_manager(
            self.station.scene_graph.GetMyMutableContextFromRoot(self.station.context)
        )
        if self._filter_id is not None:
            manager.RemoveDeclaration(self._filter_id)
            self._filter_id = None
        if asleep:
            plant = self.station.plant
            ids = list(self._table_geometries)
            for k in asleep:
                ids += plant.GetCollisionGeometriesForBody(self._blocks[k].body)
            self._filter_id = manager.ApplyTransient(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))
