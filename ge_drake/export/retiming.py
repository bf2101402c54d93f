"""The executed motion resampled at the servo rate and, where too fast for the limits,
retimed by TOPP-RA: only the parts too fast slow down.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
from pydrake.trajectories import PiecewisePolynomial

from ge_drake.export.limits import ExportError, Limits, validate

# ------------------------------------------------------------------ resampling and retiming
SMOOTHING_KNOT_S = 0.02


def _smoothing_knots(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, q) with repeated times dropped, the 20 ms knots, and q at the knots."""
    t = np.asarray(t, float)
    keep = np.r_[True, np.diff(t) > 1e-9]
    t, q = t[keep], q[keep]
    knots = np.unique(np.r_[np.arange(t[0], t[-1], SMOOTHING_KNOT_S), t[-1]])
    q_knots = np.array([[np.interp(k, t, q[:, j]) for j in range(q.shape[1])] for k in knots])
    return t, q, np.column_stack([knots, q_knots])


def smooth_executed(t: np.ndarray, q: np.ndarray, rate_hz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The executed positions through a C2 cubic spline with knots every 20 ms (at rest at both
    ends), sampled at rate_hz. The simulated arm's velocity carries the 10 ms steps of its
    diff-IK command and contact jolts, which a real servo loop should not be fed; the spline
    keeps the path (its largest joint deviation from the executed samples is returned)."""
    t, q, knot_rows = _smoothing_knots(t, q)
    knots, q_knots = knot_rows[:, 0], knot_rows[:, 1:]
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        knots, q_knots.T, np.zeros(q.shape[1]), np.zeros(q.shape[1])
    )
    n = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-6)) + 1
    times = t[0] + np.arange(n) / rate_hz
    positions = np.array([spline.value(s)[:, 0] for s in times])
    velocities = np.array([spline.EvalDerivative(s, 1)[:, 0] for s in times])
    executed = np.array([[np.interp(s, t, q[:, j]) for j in range(q.shape[1])] for s in times])
    return times - t[0], positions, velocities, float(np.abs(positions - executed).max())


# Toppra gets limits this far inside the validated ones, trying the next when the samples break
# them: it enforces them at its grid points, and its path acceleration jumps between them, which
# the exported samples' finite differences see.
TOPPRA_LIMIT_MARGINS = (0.9, 0.8, 0.7, 0.6, 0.5)


_CLOCK_PLANT = None


def _clock_plant():
    """Toppra sizes its problem by a plant: seven free prismatic joints, one per path row (the
    six arm joints and the path's own clock). Its joint limits use only the path."""
    global _CLOCK_PLANT
    if _CLOCK_PLANT is None:
        plant = MultibodyPlant(0.0)
        parent = plant.world_frame()
        for i in range(7):
            body = plant.AddRigidBody(f"link{i}", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
            plant.AddJoint(PrismaticJoint(f"joint{i}", parent, body.body_frame(), [1.0, 0.0, 0.0]))
            parent = body.body_frame()
        plant.Finalize()
        _CLOCK_PLANT = plant
    return _CLOCK_PLANT


def retime_toppra(t: np.ndarray, q: np.ndarray, rate_hz: int, limits: Limits):
    """The executed path (the same 20 ms spline `smooth_executed` samples), re-timed by Drake's
    TOPP-RA within the joint velocity and acceleration limits and never faster than it was
    executed: a seventh path row is the path's own clock tau, whose speed is capped at 1, so
    free-space and contact segments keep their executed speed and only the parts too fast for
    the UR5e slow down. Returns the samples (t, q, qd) at rate_hz and tau -> t (a function),
    or None if TOPP-RA finds no parameterization whose samples keep the limits."""
    t, q, knot_rows = _smoothing_knots(t, q)
    knots = knot_rows[:, 0]
    rows = np.column_stack([knot_rows[:, 1:], knots]).T  # (7, K): the joints, then tau
    start = np.r_[np.zeros(q.shape[1]), 1.0]
    path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(knots, rows, start, start)
    grid = Toppra.CalcGridPoints(path, CalcGridPointsOptions())
    for margin in TOPPRA_LIMIT_MARGINS:
        toppra = Toppra(path, _clock_plant(), grid)
        v = np.r_[np.full(q.shape[1], margin * limits.velocity), 1.0]
        a = np.r_[np.full(q.shape[1], margin * limits.acceleration), 1e3]
        toppra.AddJointVelocityLimit(-v, v)
        toppra.AddJointAccelerationLimit(-a, a)
        s_of_t = toppra.SolvePathParameterization()
        if s_of_t is None:
            return None
        samples = _sample_retimed(path, s_of_t, rate_hz, q.shape[1], t[0])
        try:
            validate("retimed", *samples[:3], limits)
        except ExportError:
            continue
        return samples
    return None


def _sample_retimed(path, s_of_t, rate_hz: int, n_joints: int, tau0: float):
    n = int(np.floor((s_of_t.end_time() - s_of_t.start_time()) * rate_hz + 1e-6)) + 1
    times = s_of_t.start_time() + np.arange(n) / rate_hz
    tau = np.array([s_of_t.value(x)[0, 0] for x in times])
    tau_dot = np.array([s_of_t.EvalDerivative(x, 1)[0, 0] for x in times])
    positions = np.array([path.value(x)[:n_joints, 0] for x in tau])
    velocities = np.array([path.EvalDerivative(x, 1)[:n_joints, 0] for x in tau]) * tau_dot[:, None]
    times = times - times[0]

    def time_of(tau_value: float) -> float:
        """The retimed time of the executed time tau_value (s from the action's start)."""
        return float(np.interp(tau_value + tau0, tau, times))

    return times, positions, velocities, time_of


def retime_factor(q: np.ndarray, qd: np.ndarray, dt: float, limits: Limits) -> float:
    """The smallest uniform slow-down (>= 1) that keeps velocity and acceleration in limits."""
    v = float(np.abs(qd).max(initial=0.0))
    a = float(np.abs(np.diff(qd, axis=0)).max(initial=0.0) / dt)
    return max(1.0, v / limits.velocity * 1.001, np.sqrt(a / limits.acceleration) * 1.001)
