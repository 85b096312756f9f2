"""The capture task: success and failure tests and the named reward terms.

Reward terms (each returned by name; the env echoes them as ``reward_<name>``):

======================  ==================================================================
progress                potential-based shaping, w·(d_prev − d) with d the end-effector to
                        target distance (m): Φ(s) = −w·d, so it cannot change the optimal
                        policy (Ng et al., 1999)
capture                 +w once, on capture
attitude_disturbance    −w·|ω0|·Δt: the base's attitude travel in the step (rad)
wheel_saturation        −w·Δt·max(0, (|h_w|/h_max − 0.9)/0.1): grows over the last 10 % of capacity
joint_limit             −w·Δt per joint within ``JOINT_LIMIT_BAND_DEG`` of a limit
control_effort          −w·Δt·‖a‖²/3 with a the normalized action
collision               −w once, when the arm or base touches the target
======================  ==================================================================

``reward_mode="sparse"`` pays 1 on capture and 0 otherwise; the terms are still
reported (unweighted by the sparse reward) so runs can be compared.
"""

from __future__ import annotations

import dataclasses
import math

from .config import spec, validate_fields

JOINT_LIMIT_BAND_DEG = 1.0  # a joint this close to a limit counts as touching it
WHEEL_SATURATION_ONSET = 0.9  # fraction of momentum capacity where the penalty starts
WHEEL_SATURATION_BAND = 0.1  # the penalty grows to its full rate over the last 10 % of the capacity
REWARD_MODES = ("dense", "sparse")
TERMINATION_REASONS = (None, "captured", "collision")


@dataclasses.dataclass(frozen=True)
class RewardWeights:
    """Weights of the dense reward terms (each ≥ 0; set 0 to drop a term)."""

    progress: float = spec(1.0, 0.0, 1e3, "1/m", "shaping per metre of approach")
    capture: float = spec(10.0, 0.0, 1e4, "", "bonus on capture")
    attitude_disturbance: float = spec(1.0, 0.0, 1e3, "1/rad", "per radian of base attitude travel")
    wheel_saturation: float = spec(1.0, 0.0, 1e3, "1/s", "per second fully saturated")
    joint_limit: float = spec(0.1, 0.0, 1e3, "1/s", "per second per joint at a limit")
    control_effort: float = spec(0.01, 0.0, 1e3, "1/s", "per second at full normalized effort")
    collision: float = spec(10.0, 0.0, 1e4, "", "penalty on collision")

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclasses.dataclass(frozen=True)
class StepOutcome:
    reward: float
    terms: dict[str, float]
    terminated: bool
    reason: str | None


# The dense reward's terms, one per weight and in its field order: the order they are summed in,
# and the info's ``reward_<term>`` keys.
REWARD_TERMS = tuple(field.name for field in dataclasses.fields(RewardWeights))


class CaptureTask:
    """Decides capture/collision and computes the reward terms for one decision step."""

    def __init__(
        self,
        weights: RewardWeights,
        reward_mode: str,
        capture_tolerance: float,
        capture_speed_max: float,
        wheel_momentum_max: float,
        joint_angle_min: tuple[float, float],
        joint_angle_max: tuple[float, float],
        decision_period: float,
    ) -> None:
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode must be one of {REWARD_MODES}, got {reward_mode!r}")
        self.w = weights
        self.sparse = reward_mode == "sparse"
        self.capture_tolerance = capture_tolerance
        self.capture_speed_max = capture_speed_max
        self.wheel_momentum_max = wheel_momentum_max
        band = math.radians(JOINT_LIMIT_BAND_DEG)
        self._limit_lo = (joint_angle_min[0] + band, joint_angle_min[1] + band)
        self._limit_hi = (joint_angle_max[0] - band, joint_angle_max[1] - band)
        self.dt = decision_period

    def is_captured(self, distance: float, relative_speed: float) -> bool:
        """Capture: within ε_p of the target and slow enough relative to it for the gripper to close."""
        return distance <= self.capture_tolerance and relative_speed <= self.capture_speed_max

    def evaluate(
        self,
        previous_distance: float,
        distance: float,
        relative_speed: float,
        base_rate: float,
        joint_angles: tuple[float, float],
        wheel_momentum: float,
        action_sq_norm: float,
        collided: bool,
    ) -> StepOutcome:
        """Outcome of a step from distances (m), speeds (m/s, rad/s), angles (rad) and momentum (N·m·s)."""
        w, dt = self.w, self.dt
        captured = (not collided) and self.is_captured(distance, relative_speed)
        frac = abs(wheel_momentum) / self.wheel_momentum_max
        at_limit = sum(
            1 for i in range(2) if joint_angles[i] <= self._limit_lo[i] or joint_angles[i] >= self._limit_hi[i]
        )
        terms = {
            "progress": w.progress * (previous_distance - distance),
            "capture": w.capture if captured else 0.0,
            "attitude_disturbance": -w.attitude_disturbance * abs(base_rate) * dt,
            "wheel_saturation": -w.wheel_saturation
            * dt
            * max(0.0, (frac - WHEEL_SATURATION_ONSET) / WHEEL_SATURATION_BAND),
            "joint_limit": -w.joint_limit * dt * at_limit,
            "control_effort": -w.control_effort * dt * action_sq_norm / 3.0,
            "collision": -w.collision if collided else 0.0,
        }
        reward = (1.0 if captured else 0.0) if self.sparse else sum(terms.values())
        reason = "collision" if collided else ("captured" if captured else None)
        return StepOutcome(reward, terms, reason is not None, reason)
