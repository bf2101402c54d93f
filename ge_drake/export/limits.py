"""What the real UR5e accepts: its joint limits, the velocity and acceleration caps, and the
validation every exported motion passes before a file is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ge_drake.sim.station import ARM_JOINTS, make_control_plant

ACCELERATION_CAP_RAD_S2 = 40.0  # the UR5e's joints reach ~40 rad/s^2; servoj follows what it gets


VELOCITY_LIMIT_RAD_S = np.pi


SERVO_RATES_HZ = (500, 125)


class ExportError(ValueError):
    """An invalid trajectory: the message names the file, the row and the limit."""


def export_error(where: str, problem: str, expected: str) -> ExportError:
    """The one-line error `export check` raises: where, what is wrong, what was expected."""
    return ExportError(f"{where}: {problem}; expected {expected}")


@dataclass(frozen=True)
class Limits:
    lower: np.ndarray
    upper: np.ndarray
    velocity: float = VELOCITY_LIMIT_RAD_S
    acceleration: float = ACCELERATION_CAP_RAD_S2


def ur5e_limits() -> Limits:
    plant, _ = make_control_plant()
    return Limits(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())


# ------------------------------------------------------------------ validation
def validate(name: str, t: np.ndarray, q: np.ndarray, qd: np.ndarray, limits: Limits) -> None:
    """Raises ExportError naming `name`, the row (the CSV file's line: the header is row 1, the
    first sample row 2) and the limit."""
    if len(t) < 2:
        raise ExportError(f"{name}: fewer than 2 samples")
    dt = np.diff(t)
    period = float(np.median(dt))
    bad = np.flatnonzero(np.abs(dt - period) > 1e-6)
    if len(bad):
        raise ExportError(
            f"{name}: row {bad[0] + 3}: time stamps not uniform (step {dt[bad[0]]:.6f} s, expected {period:.6f} s)"
        )
    for row, joint in zip(*np.nonzero((q < limits.lower) | (q > limits.upper))):
        raise ExportError(
            f"{name}: row {row + 2}: {ARM_JOINTS[joint]} = {q[row, joint]:.4f} rad outside "
            f"the joint limits [{limits.lower[joint]:.4f}, {limits.upper[joint]:.4f}]"
        )
    for row, joint in zip(*np.nonzero(np.abs(qd) > limits.velocity + 1e-9)):
        raise ExportError(
            f"{name}: row {row + 2}: {ARM_JOINTS[joint]} velocity {qd[row, joint]:.4f} rad/s "
            f"exceeds the limit {limits.velocity:.4f} rad/s"
        )
    step = np.abs(np.diff(q, axis=0))
    for row, joint in zip(*np.nonzero(step > limits.velocity * period * 1.5 + 1e-9)):
        raise ExportError(
            f"{name}: row {row + 3}: {ARM_JOINTS[joint]} jumps {step[row, joint]:.4f} rad in one "
            f"sample (at most {limits.velocity * period:.4f} rad at {limits.velocity:.4f} rad/s)"
        )
    accel = np.abs(np.diff(qd, axis=0)) / period
    for row, joint in zip(*np.nonzero(accel > limits.acceleration + 1e-9)):
        raise ExportError(
            f"{name}: row {row + 3}: {ARM_JOINTS[joint]} acceleration {accel[row, joint]:.2f} "
            f"rad/s^2 exceeds the cap {limits.acceleration:.2f} rad/s^2"
        )
