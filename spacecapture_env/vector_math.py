"""The single env's per-step arithmetic over N envs at once, operation for operation.

Each function here is the batched form of a scalar function of the single env, named beside it,
with the same operations in the same order, so every float is bit-identical
(``tests/test_vector_env.py`` compares whole trajectories).  The arithmetic runs in compiled loops
(:mod:`.vector_kernels`, which says why each operation gives the single env's bits); the distances
use ``math.hypot`` itself (:func:`hypot`).  Random draws stay per env, from each env's own
generator, in the single env's order.
"""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from . import vector_kernels as kernels
from .sensors import OBSERVATION_SIZE
from .task import REWARD_TERMS, WHEEL_SATURATION_BAND, WHEEL_SATURATION_ONSET
from .world import SOFT_STOP_PERIODS

if TYPE_CHECKING:
    from .env import SpaceCaptureEnv

SENSED_SIZE = 14  # RobotWorld.sense(): θ0, ω0, θ1, θ2, θ̇1, θ̇2, h_w, p_e (2), v_e (2), L, P (2)
TIME_LIMIT_ROUND_OFF_S = 1e-9  # env.py's t ≥ time_limit_s − 1e-9
ACCEL_FREE_TURN_RATE = 1e-12  # target.py: |turn rate| below this is a straight line (rad/s)
# Python 3.12 made sum() of floats compensated; before it, a left-to-right sum, which the kernels repeat.
SUM_IS_SEQUENTIAL = sys.version_info < (3, 12)


def hypot(xy: np.ndarray) -> np.ndarray:
    """``math.hypot`` of each row's two entries (``np.hypot`` and libm's ``hypot`` differ from it in the last bit)."""
    h = math.hypot
    return np.array([h(a, b) for a, b in xy.tolist()])


class RobotConstants:
    """The per-robot numbers the batched step needs, read from one env's world (all envs share them)."""

    def __init__(self, env: SpaceCaptureEnv) -> None:
        world = env.world
        # base, link 1, link 2, wheel
        self.mass_array = np.array([m for _, m, _ in world._mass_table], dtype=float)
        self.moment_array = np.array([i for _, _, i in world._mass_table], dtype=float)
        self.total_mass = world._total_mass
        self.ee_offset = world._ee_offset
        self.rotor_inertia = world._rotor_inertia
        self.stop_lo, self.stop_hi = world._stop_angles
        # RobotWorld._apply_commands's soft-stop gains for a decision of the env's period (1/s).
        self.stop_gain = np.array(
            [1.0 / max(SOFT_STOP_PERIODS * env.decision_period, brake) for brake in world._stop_brake_times]
        )
        self.wheel_torque_max = world.wheel_motor.torque_max
        self.wheel_rate_max = world.wheel_motor.rate_max
        self.joint_torque_max = (world.joint1_motor.torque_max, world.joint2_motor.torque_max)
        self.joint_rate_max = (world.joint1_motor.rate_max, world.joint2_motor.rate_max)
        self.joint_rate_max_array, self.joint_torque_max_array = (
            np.array(self.joint_rate_max),
            np.array(self.joint_torque_max),
        )
        self.stop_lo_array, self.stop_hi_array = np.array(self.stop_lo), np.array(self.stop_hi)


def sense(bodies: np.ndarray, k: RobotConstants) -> np.ndarray:
    """:meth:`RobotWorld.sense` of every row of ``bodies`` (:meth:`SharedSpace.read_bodies`): (N, 14)."""
    out = np.empty((len(bodies), SENSED_SIZE))
    kernels.sense_rows(bodies, k.mass_array, k.moment_array, k.total_mass, k.rotor_inertia, k.ee_offset, out)
    return out


def motor_values(angles: np.ndarray, tracking: np.ndarray, commands: np.ndarray, k: RobotConstants) -> np.ndarray:
    """``RobotWorld._apply_commands`` then ``GovernedMotor.apply`` for N robots: (N, 12) motor values.

    ``angles`` (N, 3): base, link 1, link 2 body angles (rad); ``tracking`` (N, 3) bool and
    ``commands`` (N, 3): each motor's stored command (wheel, joint 1, joint 2; N·m or rad/s).
    Row layout: per motor (wheel, joint 1, joint 2) the up motor's max force and rate, then the
    down motor's.
    """
    out = np.empty((len(angles), 12))
    kernels.motor_rows(
        angles,
        tracking,
        commands,
        k.stop_gain,
        k.stop_lo_array,
        k.stop_hi_array,
        k.joint_rate_max_array,
        k.joint_torque_max_array,
        k.wheel_torque_max,
        k.wheel_rate_max,
        out,
    )
    return out


def step_targets(
    position: np.ndarray,
    velocity: np.ndarray,
    turn_rate: np.ndarray,
    accel: np.ndarray | None,
    accelerated: np.ndarray | None,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`TargetMotion.step` of N targets (m, m/s, rad/s) over ``dt`` s.

    ``accel`` (N, 2): the random accelerations (m/s²) drawn for the rows where ``accelerated``
    (None: no target is accelerated); the other rows add nothing (not even a 0.0, which would
    turn a −0.0 into 0.0).
    """
    arc = np.abs(turn_rate) >= ACCEL_FREE_TURN_RATE
    if accel is None and not arc.any():  # straight lines at constant velocity: the common case
        return position + velocity * dt, velocity.copy()
    vx, vy = velocity[:, 0], velocity[:, 1]
    dx, dy = vx * dt, vy * dt
    nvx, nvy = vx, vy
    w = turn_rate
    if arc.any():
        safe_w = np.where(arc, w, 1.0)
        s, c = np.sin(safe_w * dt), np.cos(safe_w * dt)
        dx = np.where(arc, (s * vx - (1.0 - c) * vy) / safe_w, dx)
        dy = np.where(arc, ((1.0 - c) * vx + s * vy) / safe_w, dy)
        nvx, nvy = np.where(arc, c * vx - s * vy, nvx), np.where(arc, s * vx + c * vy, nvy)
    if accel is not None and accelerated is not None:
        ax, ay = accel[:, 0], accel[:, 1]
        dx = np.where(accelerated, dx + 0.5 * ax * dt * dt, dx)
        dy = np.where(accelerated, dy + 0.5 * ay * dt * dt, dy)
        nvx = np.where(accelerated, nvx + ax * dt, nvx)
        nvy = np.where(accelerated, nvy + ay * dt, nvy)
    return np.stack((position[:, 0] + dx, position[:, 1] + dy), axis=1), np.stack((nvx, nvy), axis=1)


class TaskConstants:
    """The reward settings all envs share, read once from one env's :class:`~spacecapture_env.task.CaptureTask`."""

    def __init__(self, task: Any) -> None:
        self.weights = np.array([getattr(task.w, name) for name in REWARD_TERMS], dtype=float)
        self.dt, self.sparse, self.wheel_momentum_max = task.dt, task.sparse, task.wheel_momentum_max
        self.limit_lo, self.limit_hi = np.array(task._limit_lo, dtype=float), np.array(task._limit_hi, dtype=float)


def evaluate(
    task: TaskConstants,
    previous_distance: np.ndarray,
    distance: np.ndarray,
    relative_speed: np.ndarray,
    sensed: np.ndarray,
    actions: np.ndarray,
    collided: np.ndarray,
    capture_tolerance: np.ndarray,
    capture_speed_max: np.ndarray,
    guard_limits: np.ndarray,
) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """``CaptureTask.evaluate`` for N envs: (reward, terms, captured, suspect).

    The capture test is per env (m, m/s), since ``set_capture_test`` may move one env's and not
    another's.  ``suspect``: the rows with a sensed entry not within ``guard_limits``, for the
    physics guard's exact check.
    """
    n = len(distance)
    terms = np.empty((len(REWARD_TERMS), n))
    captured, suspect = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    kernels.outcome_rows(
        previous_distance,
        distance,
        relative_speed,
        sensed,
        actions,
        collided,
        capture_tolerance,
        capture_speed_max,
        task.weights,
        task.dt,
        task.wheel_momentum_max,
        WHEEL_SATURATION_ONSET,
        WHEEL_SATURATION_BAND,
        task.limit_lo,
        task.limit_hi,
        guard_limits,
        terms,
        captured,
        suspect,
    )
    if task.sparse:
        reward = np.where(captured, 1.0, 0.0)
    elif SUM_IS_SEQUENTIAL:
        reward = np.empty(n)
        kernels.sequential_sum(terms, reward)
    else:  # pragma: no cover - Python ≥ 3.12 sums floats with compensation
        reward = np.array([sum(column) for column in terms.T.tolist()])
    return reward, dict(zip(REWARD_TERMS, terms, strict=True)), captured, suspect


def observe(
    sensed: np.ndarray, target_position: np.ndarray, noise: np.ndarray, scale: np.ndarray, wheel_momentum_max: float
) -> np.ndarray:
    """:meth:`Sensors.observe` of N envs, ``noise`` (N, 9) the standard normals each env's generator drew."""
    out = np.empty((len(sensed), OBSERVATION_SIZE), dtype=np.float32)
    kernels.observe_rows(sensed, target_position, noise, scale, wheel_momentum_max, out)
    return out


def step_infos(
    sensed: np.ndarray,
    reason: np.ndarray,
    terms: dict[str, np.ndarray],
    t: np.ndarray,
    distance: np.ndarray,
    relative_speed: np.ndarray,
    target_position: np.ndarray,
    target_velocity: np.ndarray,
    case: np.ndarray,
) -> dict[str, Any]:
    """:func:`spacecapture_env.info.step_info` of N envs as gymnasium's vector info (arrays and ``_key`` masks)."""
    info: dict[str, Any] = {
        "is_success": reason == "captured",
        "termination_reason": reason,
        "t": t,
        "capture_error": distance,
        "relative_speed": relative_speed,
        "base_attitude": sensed[:, 0],  # views: ``sensed`` is this step's own array
        "base_rate": sensed[:, 1],
        "joint_angles": sensed[:, 2:4],
        "joint_rates": sensed[:, 4:6],
        "wheel_momentum": sensed[:, 6],
        "ee_position": sensed[:, 7:9],
        "target_position": target_position.copy(),
        "target_velocity": target_velocity.copy(),
        "angular_momentum": sensed[:, 11],
        "linear_momentum": sensed[:, 12:14],
        "case": case.copy(),
    }
    for name, value in terms.items():
        info["reward_" + name] = value
    masks = np.ones((len(info), len(t)), dtype=bool)  # one row per key: every env reports every key
    for key, mask in zip(list(info), masks, strict=True):
        info["_" + key] = mask
    return info
