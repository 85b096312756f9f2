"""Observation modes: the raw sensors, sensors plus the target estimate, or a goal-conditioned ``Dict``.

=================  ==================================================================================
``sensors``        ``Box(12,)``: the robot's sensors (the env docstring's table) — the default.
``estimate``       ``Box(19,)``: the 12 sensor entries, then :data:`~spacecapture_env.estimation.
                   ESTIMATE_NAMES` — the filtered target position and velocity relative to the measured
                   end effector (m, m/s, inertial frame), log10 of the filter's speed σ, the estimated
                   distance and the elapsed-time fraction.  The estimate is the expert's own Kalman
                   filter run on the same noisy observations: no privileged state.
``estimate_body``  ``Box(21,)``: the same information seen from the base
                   (:data:`BODY_NAMES`): the sensors less the base attitude's cos/sin, the estimate's
                   relative position and velocity in the base's axes, then the filtered target position
                   (from the system CoM) and velocity, also in the base's axes.  The free-floating robot
                   with its CoM fixed is symmetric under a rotation of the whole scene about the CoM; in
                   this mode a rotated scenario gives the same observations (tested), so a learner need
                   not learn each path heading apart.
``goal``           ``Dict``: ``observation`` (the 12 sensors and the time fraction), ``achieved_goal``
                   (measured end-effector position and velocity, 4) and ``desired_goal`` (filtered
                   target position and velocity, 4), for goal-conditioned learners and HER.  The
                   reward is then :meth:`GoalObservation.compute_reward` of those two: 0 when the
                   estimated gap meets the capture test, else −1 (success and the episode's end still
                   use the true state).
=================  ==================================================================================

The modes change what a policy sees, never the physics or the capture test.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from .estimation import ESTIMATE_NAMES, TargetEstimate, TargetEstimator, estimate_features
from .kinematics import VirtualManipulator
from .params import ActuatorLimits, SensorNoise
from .sensors import OBSERVATION_NAMES, OBSERVATION_SIZE

OBS_MODES = ("sensors", "estimate", "estimate_body", "goal")
GOAL_SIZE = 4  # position (2) and velocity (2)
ANGLE_ENTRIES = (0, 1, 3, 4, 5, 6)  # the cos/sin entries of the sensors, bounded by 1


def sensor_space() -> spaces.Box:
    """``Box(12,)`` of the raw sensors: cos/sin entries in [−1, 1], the rest unbounded."""
    high = np.full(OBSERVATION_SIZE, np.inf, dtype=np.float32)
    high[list(ANGLE_ENTRIES)] = 1.0
    return spaces.Box(-high, high, dtype=np.float32)


class SensorObservation:
    """``obs_mode="sensors"``: the raw 12 entries."""

    def __init__(self) -> None:
        self.space = sensor_space()

    def reset(self) -> None:
        return None

    def build(self, raw: np.ndarray, time_fraction: float) -> np.ndarray:
        return raw


class EstimateObservation:
    """``obs_mode="estimate"``: the sensors with the target estimate appended (19 entries)."""

    def __init__(self, estimator: TargetEstimator) -> None:
        self.estimator = estimator
        raw = sensor_space()
        extra = np.full(len(ESTIMATE_NAMES), np.inf, dtype=np.float32)
        self.space = spaces.Box(np.concatenate([raw.low, -extra]), np.concatenate([raw.high, extra]), dtype=np.float32)

    def reset(self) -> None:
        self.estimator.reset()

    def build(self, raw: np.ndarray, time_fraction: float) -> np.ndarray:
        estimate = self.estimator.update(raw)
        return np.concatenate([raw, estimate_features(estimate, time_fraction)]).astype(np.float32)


# estimate_body: the sensors less cos/sin of the base attitude (the one entry a rotation of the scene changes) ...
BODY_SENSOR_ENTRIES = tuple(range(2, OBSERVATION_SIZE))
BODY_NAMES = (
    *(OBSERVATION_NAMES[i] for i in BODY_SENSOR_ENTRIES),
    "target_minus_ee_x_base",  # m, the estimate's relative position in the base's axes
    "target_minus_ee_y_base",
    "target_minus_ee_vx_base",  # m/s, its relative velocity (inertial) in the base's axes
    "target_minus_ee_vy_base",
    "log10_target_velocity_sigma",
    "target_distance",  # m
    "time_fraction",
    "target_x_base",  # m, filtered target position from the system CoM, in the base's axes
    "target_y_base",
    "target_vx_base",  # m/s, filtered target velocity (inertial), in the base's axes
    "target_vy_base",
)


class BodyEstimateObservation:
    """``obs_mode="estimate_body"``: the estimate mode's information in the base's axes (:data:`BODY_NAMES`)."""

    def __init__(self, estimator: TargetEstimator) -> None:
        self.estimator = estimator
        raw = sensor_space()
        extra = np.full(len(BODY_NAMES) - len(BODY_SENSOR_ENTRIES), np.inf, dtype=np.float32)
        low, high = raw.low[list(BODY_SENSOR_ENTRIES)], raw.high[list(BODY_SENSOR_ENTRIES)]
        self.space = spaces.Box(np.concatenate([low, -extra]), np.concatenate([high, extra]), dtype=np.float32)

    def reset(self) -> None:
        self.estimator.reset()

    def build(self, raw: np.ndarray, time_fraction: float) -> np.ndarray:
        e = self.estimator.update(raw)
        features = estimate_features(e, time_fraction).astype(np.float64)
        # R(−θ0) with the measured attitude, the one the estimate's inertial frame was built from.
        norm = math.hypot(float(raw[0]), float(raw[1]))
        c, s = float(raw[0]) / norm, float(raw[1]) / norm

        def to_base(x: float, y: float) -> tuple[float, float]:
            return c * x + s * y, -s * x + c * y

        body = (
            *to_base(features[0], features[1]),
            *to_base(features[2], features[3]),
            *features[4:7].tolist(),
            *to_base(*e.target_position.tolist()),
            *to_base(*e.target_velocity.tolist()),
        )
        return np.concatenate([raw[list(BODY_SENSOR_ENTRIES)], np.array(body)]).astype(np.float32)


class GoalObservation:
    """``obs_mode="goal"``: a goal-conditioned ``Dict`` with :meth:`compute_reward` for HER."""

    def __init__(self, estimator: TargetEstimator, capture_tolerance_m: float, capture_speed_max_m_s: float) -> None:
        self.estimator = estimator
        self.capture_tolerance_m = capture_tolerance_m
        self.capture_speed_max_m_s = capture_speed_max_m_s
        raw = sensor_space()
        goal = spaces.Box(-np.inf, np.inf, shape=(GOAL_SIZE,), dtype=np.float32)
        self.space = spaces.Dict(
            {
                "observation": spaces.Box(
                    np.append(raw.low, 0.0).astype(np.float32), np.append(raw.high, np.inf).astype(np.float32)
                ),
                "achieved_goal": goal,
                "desired_goal": goal,
            }
        )
        self.last: TargetEstimate | None = None

    def reset(self) -> None:
        self.estimator.reset()

    def build(self, raw: np.ndarray, time_fraction: float) -> dict[str, np.ndarray]:
        e = self.estimator.update(raw)
        self.last = e
        return {
            "observation": np.append(raw, time_fraction).astype(np.float32),
            "achieved_goal": np.concatenate([e.ee_position, e.ee_velocity]).astype(np.float32),
            "desired_goal": np.concatenate([e.target_position, e.target_velocity]).astype(np.float32),
        }

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray | float:
        """0 where the gap meets the capture test (position and speed), else −1; batched over leading axes."""
        gap = np.asarray(desired_goal, dtype=np.float64) - np.asarray(achieved_goal, dtype=np.float64)
        close = np.linalg.norm(gap[..., :2], axis=-1) <= self.capture_tolerance_m
        slow = np.linalg.norm(gap[..., 2:], axis=-1) <= self.capture_speed_max_m_s
        reward = np.where(close & slow, 0.0, -1.0)
        return float(reward) if reward.ndim == 0 else reward


def make_observation(
    obs_mode: str,
    vm: VirtualManipulator,
    limits: ActuatorLimits,
    decision_period: float,
    noise: SensorNoise,
    capture_tolerance_m: float,
    capture_speed_max_m_s: float,
) -> SensorObservation | EstimateObservation | BodyEstimateObservation | GoalObservation:
    """The observation of ``obs_mode``; the estimate and goal modes run the expert's filter at the decision period."""
    if obs_mode == "sensors":
        return SensorObservation()
    estimator = TargetEstimator(
        vm,
        limits.wheel_momentum_max,
        decision_period,
        noise.camera_m,
        math.radians(noise.angle_deg),
    )
    if obs_mode == "estimate":
        return EstimateObservation(estimator)
    if obs_mode == "estimate_body":
        return BodyEstimateObservation(estimator)
    return GoalObservation(estimator, capture_tolerance_m, capture_speed_max_m_s)
