"""What a scripted policy may know: the robot's own parameters and the decision period.

Policies are built from a :class:`RobotKnowledge` — the published parameters of
the robot (mass properties, actuator limits, sensor noise figures) and the
control period — never from the environment's internal state.  Decoding an
observation (:func:`decode`, :class:`Reading`) lives in
``spacecapture_env.estimation``, shared with the learner's observation.
"""

from __future__ import annotations

import dataclasses

from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.estimation import Reading, decode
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


__all__ = ["Reading", "RobotKnowledge", "decode"]
