"""Rolling resistance: a torque against each round block's rolling, applied by a LeafSystem as
externally applied spatial forces (Drake's contact model has none of its own).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce_
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Context, LeafSystem


class RollingResistance(LeafSystem):
    """Rolling resistance for blocks resting on the table, which Drake's contact models lack
    (a round block on its side would roll forever; Bullet, the paper's engine, has rolling
    friction). Applies tau = -c (omega - omega_z z_W) to each listed body whose origin is within
    `reach_m` of the table, with c = I_max / time_constant: a low roll dies out within a few
    time constants, a push or a fall is barely touched.

    Input `state`: the plant's state [q; v]. A listed body has a floating joint on the world, so
    its origin's height and its angular velocity in W are entries of the state (reading them
    there, not from the plant's body-pose and body-velocity lists, saves converting every body's
    pose to Python on every step). Output `forces`: a list of ExternallyAppliedSpatialForce."""

    def __init__(self, num_states: int, time_constant_s: float = 0.1, reach_m: float = 0.06) -> None:
        super().__init__()
        self._force_type = ExternallyAppliedSpatialForce_[float]
        self._bodies = self.DeclareAbstractParameter(AbstractValue.Make([]))
        self._state = self.DeclareVectorInputPort("state", num_states)
        self.DeclareAbstractOutputPort("forces", lambda: AbstractValue.Make([self._force_type()]), self._calc_forces)
        self._time_constant_s = time_constant_s
        self._reach_m = reach_m

    def set_bodies(self, context: Context, bodies: list["RollingBody"]) -> None:
        """The blocks of the scene that roll on the table."""
        context.get_mutable_abstract_parameter(self._bodies).set_value(list(bodies))

    def bodies(self, context: Context) -> list["RollingBody"]:
        return list(context.get_abstract_parameter(self._bodies).get_value())

    def coefficient(self, max_inertia_kg_m2: float) -> float:
        """c for a body whose largest principal moment of inertia is given (kg m^2)."""
        return max_inertia_kg_m2 / self._time_constant_s

    def _calc_forces(self, context: Context, output) -> None:
        bodies = context.get_abstract_parameter(self._bodies).get_value()
        if not bodies:
            output.set_value([])
            return
        x = self._state.Eval(context)
        forces = []
        for body in bodies:
            if x[body.z_index] > self._reach_m:
                continue
            force = self._force_type()
            force.body_index = BodyIndex(body.body_index)
            force.p_BoBq_B = np.zeros(3)
            force.F_Bq_W = SpatialForce(-body.c * np.array([x[body.w_index], x[body.w_index + 1], 0.0]), np.zeros(3))
            forces.append(force)
        output.set_value(forces)


@dataclass(frozen=True)
class RollingBody:
    """A block under rolling resistance: its body index, where its floating joint's z (of
    p_WB) and w_WB start in the plant's state [q; v], and its coefficient c (N m s)."""

    body_index: int
    z_index: int
    w_index: int
    c: float
