"""The robot's actuator interface: normalized actions to wheel and joint commands.

Two control modes, chosen by the env's ``control_mode`` keyword:

* ``"torque"`` — a ∈ [−1, 1]³ → [wheel torque on the base, τ1, τ2] =
  a ⊙ [wheel_torque_max, joint_torque_max] (N·m), held over the decision period.
* ``"rate"`` — a → [desired base rate, θ̇1, θ̇2] = a ⊙ [base_rate_max,
  joint_rate_max] (rad/s).  The joint motors track their rates inside the
  physics solver at full torque; the base rate is tracked by a proportional
  wheel loop run at the decision rate, τ = H_b·(ω0d − ω0)/``BASE_RATE_TIME_CONSTANT_S``,
  with H_b the base's locked inertia including the arm (from the dynamics model).

Out-of-range finite actions are clipped to [−1, 1]; NaN, infinite or
wrong-shaped actions raise ``ValueError``, non-real ones (bool, complex,
string, object dtypes) ``TypeError`` (see :func:`validate_action`).
"""

from __future__ import annotations

import math

import numpy as np

from .config import InputTypeError, short_repr
from .dynamics import FreeFloatingModel
from .params import ActuatorLimits
from .world import RobotWorld

CONTROL_MODES = ("torque", "rate")
BASE_RATE_TIME_CONSTANT_S = 0.5  # rate loop time constant: well above the 0.05 s decision period
ACTION_EXPECTED = "a float array of shape (3,) (e.g. np.float32, entries clipped to [-1, 1])"
REAL_DTYPE_KINDS = "fiu"  # numpy dtype kinds of real numbers: float, signed int, unsigned int
DTYPE_KIND_NAMES = {
    "b": "boolean",
    "c": "complex",
    "U": "string",
    "S": "bytes",
    "M": "datetime",
    "m": "timedelta",
    "O": "Python objects: None, nested or ragged lists, or ints beyond 64 bits",
    "V": "structured",
}


def _action_type_error(action: object, detail: str) -> InputTypeError:
    return InputTypeError(f"action must be {ACTION_EXPECTED}, got {detail}: {short_repr(action)}")


def validate_action(action: object) -> tuple[float, float, float]:
    """Action clipped to [−1, 1]³ as three floats; ``TypeError``/``ValueError`` naming what is wrong.

    Accepted: anything ``numpy.asarray`` turns into a real (float or integer)
    array of shape (3,) — lists, tuples, arrays of any float or int dtype,
    objects with ``__array__``.  Rejected with :class:`InputTypeError`: bool,
    complex, string, datetime and object dtypes (``None``, ragged or huge-int
    entries); with ``ValueError``: a wrong shape or a NaN/infinite entry.
    """
    # Hot path (every step): an ndarray skips asarray; a dtype-kind test and a shape test are ~0.1 µs.
    if type(action) is np.ndarray:
        a = action
    else:
        try:
            a = np.asarray(action)
        except (TypeError, ValueError, OverflowError) as exc:  # ragged nesting, a failing __array__, ...
            raise _action_type_error(action, f"something numpy cannot read as an array ({exc})") from None
    kind = a.dtype.kind
    if kind not in REAL_DTYPE_KINDS:
        raise _action_type_error(action, f"dtype {a.dtype} ({DTYPE_KIND_NAMES.get(kind, 'not a real number')})")
    if a.shape != (3,):
        raise ValueError(f"action must be {ACTION_EXPECTED}, got shape {a.shape}")
    if kind != "f":
        a = a.astype(np.float64)  # ints are fine, but the physics is fed floats
    a0, a1, a2 = a.tolist()
    # x - x is 0.0 only for finite x (NaN and ±inf give NaN): one cheap test for all three.
    if (a0 - a0) + (a1 - a1) + (a2 - a2) != 0.0:
        raise ValueError(f"action entries must be finite, got {[a0, a1, a2]}")
    return (min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0), min(max(a2, -1.0), 1.0))


class SpaceRobot:
    """Maps normalized actions to actuator commands on a :class:`RobotWorld`."""

    def __init__(self, world: RobotWorld, limits: ActuatorLimits, model: FreeFloatingModel, control_mode: str) -> None:
        if control_mode not in CONTROL_MODES:
            raise ValueError(f"control_mode must be one of {CONTROL_MODES}, got {control_mode!r}")
        self.world = world
        self.model = model
        self.mode = control_mode
        self._torque_scale = (limits.wheel_torque_max, *limits.joint_torque_max)
        self._rate_scale = (limits.base_rate_max, *limits.joint_rate_max)
        self._wheel_torque_max = limits.wheel_torque_max

    def set_action(self, a: tuple[float, float, float]) -> tuple[float, float, float]:
        """Apply a validated, clipped action; returns the commanded [τ_base, τ1, τ2] or rates (SI)."""
        if self.mode == "torque":
            cmd = (a[0] * self._torque_scale[0], a[1] * self._torque_scale[1], a[2] * self._torque_scale[2])
            self.world.set_torques(cmd[0], cmd[1:])
            return cmd
        cmd = (a[0] * self._rate_scale[0], a[1] * self._rate_scale[1], a[2] * self._rate_scale[2])
        th0, w0, th1, th2, *_ = self.world.state()
        h_b, _ = self.model.momentum_coefficients((th0, th1, th2))
        tau = h_b * (cmd[0] - w0) / BASE_RATE_TIME_CONSTANT_S
        tau = math.copysign(min(abs(tau), self._wheel_torque_max), tau)
        self.world.set_torques(tau, (0.0, 0.0))
        self.world.set_joint_rate_commands(cmd[1:])
        return cmd
