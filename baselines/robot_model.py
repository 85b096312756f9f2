"""What a scripted policy may know: the robot's own parameters and the decision period.

Policies are built from a :class:`RobotKnowledge` — the published parameters of
the robot (mass properties, actuator limits, sensor noise figures) and the
control period — never from the environment's internal state.  The decoding
of an observation back into physical quantities lives here too.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.kinematics import VirtualManipulator
from spacecapture_env.params import ActuatorLimits, RobotParams, SensorNoise


@dataclasses.dataclass(frozen=True)
class RobotKnowledge:
    """The robot's own known parameters, as a spacecraft team would have them."""

    params: RobotParams
    limits: ActuatorLimits
    noise: SensorNoise
    decision_period: float  # s
    control_mode: str = "torque"
    target_radius: float = 0.05  # m, the grapple fixture's size: a mission parameter, known in advance

    @classmethod
    def from_env(cls, env: object) -> RobotKnowledge:
        """Read the *configuration* of a SpaceCapture env (wrappers allowed) — no state."""
        base = getattr(env, "unwrapped", env)
        for attr in ("robot_params", "limits", "noise", "decision_period", "control_mode", "target_radius"):
            if not hasattr(base, attr):
                raise ValueError(f"env has no {attr!r}: scripted policies need a SpaceCapture environment")
        return cls(
            base.robot_params, base.limits, base.noise, base.decision_period, base.control_mode, base.target_radius
        )

    @property
    def vm(self) -> VirtualManipulator:
        return VirtualManipulator.from_params(self.params)

    @property
    def model(self) -> FreeFloatingModel:
        return FreeFloatingModel.from_params(self.params)


@dataclasses.dataclass(frozen=True)
class Reading:
    """One decoded observation (SI units, inertial frame at the system CoM)."""

    base_attitude: float
    base_rate: float
    joint_angles: np.ndarray  # [θ1, θ2]
    joint_rates: np.ndarray
    wheel_momentum: float
    end_effector: np.ndarray  # from the robot's own kinematics (eq 14)
    target_position: np.ndarray  # camera reading mapped to the inertial frame


def decode(obs: np.ndarray, vm: VirtualManipulator, wheel_momentum_max: float) -> Reading:
    """Measured state from a 12-entry observation (see the env's Observation Space table)."""
    o = np.asarray(obs, dtype=float)
    th0 = math.atan2(o[1], o[0])
    th1 = math.atan2(o[4], o[3])
    th2 = math.atan2(o[6], o[5])
    ee = vm.end_effector(th0, (th1, th2))
    hand = th0 + th1 + th2
    c, s = math.cos(hand), math.sin(hand)
    target = ee + np.array([c * o[10] - s * o[11], s * o[10] + c * o[11]])
    return Reading(th0, float(o[2]), np.array([th1, th2]), o[7:9].copy(), float(o[9]) * wheel_momentum_max, ee, target)
