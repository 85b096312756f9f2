"""The single env's per-step arithmetic over N envs at once, operation for operation.

Each function here is the numpy form of a scalar function of the single env,
named beside it, with the same operations in the same order, so every float is
bit-identical (``tests/test_vector_env.py`` compares whole trajectories):
numpy's float64 ``+ − × ÷``, ``abs``, ``cos`` and ``sin`` give the same bits
as Python's here, but ``np.hypot`` and Python's ``min``/``max`` on signed zeros
do not, so the distances use ``math.hypot`` and the clips :func:`py_min` /
:func:`py_max`.  Random draws stay per env, from each env's own generator, in
the single env's order.
"""

from __future__ import annotations

import math
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from .sensors import OBSERVATION_SIZE
from .task import WHEEL_SATURATION_ONSET
from .world import SOFT_STOP_PERIODS

if TYPE_CHECKING:
    from .env import SpaceCaptureEnv

ANGLE_COLUMNS = [0, 2, 3]  # θ0, θ1, θ2 in a sensed row
COS_ENTRIES, SIN_ENTRIES = [0, 3, 5], [1, 4, 6]  # their cos and sin in the observation
SENSED_SIZE = 14  # RobotWorld.sense(): θ0, ω0, θ1, θ2, θ̇1, θ̇2, h_w, p_e (2), v_e (2), L, P (2)
WHEEL_SATURATION_BAND = 0.1  # task.py's (frac − onset) / 0.1: the last 10 % of the wheel's capacity
TIME_LIMIT_ROUND_OFF_S = 1e-9  # env.py's t ≥ time_limit_s − 1e-9
ACCEL_FREE_TURN_RATE = 1e-12  # target.py: |turn rate| below this is a straight line (rad/s)
# Python 3.12 made sum() of floats compensated; before it, a left-to-right sum, which numpy repeats.
SUM_IS_SEQUENTIAL = sys.version_info < (3, 12)


def py_min(a: Any, b: Any) -> np.ndarray:
    """Python's ``min(a, b)`` elementwise: ``a`` unless ``b < a`` (so signed zeros come out as Python's)."""
    return np.where(b < a, b, a)


def py_max(a: Any, b: Any) -> np.ndarray:
    """Python's ``max(a, b)`` elementwise: ``a`` unless ``b > a``."""
    return np.where(b > a, b, a)


def hypot(xy: np.ndarray) -> np.ndarray:
    """``math.hypot`` of each row's two entries (``np.hypot`` differs from it in the last bit)."""
    h = math.hypot
    return np.array([h(a, b) for a, b in xy.tolist()])


class RobotConstants:
    """The per-robot numbers the batched step needs, read from one env's world (all envs share them)."""

    def __init__(self, env: SpaceCaptureEnv) -> None:
        world = env.world
        masses = [m for _, m, _ in world._mass_table]
        moments = [i for _, _, i in world._mass_table]
        self.masses, self.moments = masses, moments  # base, link 1, link 2, wheel
        self.mass_column, self.mass_row = np.array(masses)[:, None], np.array(masses)
        self.moment_row = np.array(moments)
        self.total_mass = world._total_mass
        self.ee_offset = world._ee_offset
        self.rotor_inertia = world._rotor_inertia
        self.stop_lo, self.stop_hi = world._stop_angles
        self.brake_times = world._stop_brake_times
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
    """:meth:`RobotWorld.sense` of every row of ``bodies`` (:meth:`SharedSpace.read_bodies`): (N, 14).

    The four bodies (and x, y, vx, vy) go through each operation together; every sum keeps
    ``sense``'s left-to-right order over base, link 1, link 2, wheel.
    """
    r = bodies[:, :4]  # base, link 1, link 2, wheel × (angle, x, y, vx, vy, ω)
    mr = r[:, :, 1:5] * k.mass_column  # m·(x, y, vx, vy)
    s = mr[:, 0] + mr[:, 1] + mr[:, 2] + mr[:, 3]  # (mx, my, P_x, P_y)
    moment = k.mass_row * (r[:, :, 1] * r[:, :, 4] - r[:, :, 2] * r[:, :, 3])  # m·(x·vy − y·vx)
    spin = k.moment_row * r[:, :, 5]
    cross = moment[:, 0] + moment[:, 1] + moment[:, 2] + moment[:, 3]
    ang_mom = (
        cross
        - (s[:, 0] * s[:, 3] - s[:, 1] * s[:, 2]) / k.total_mass
        + spin[:, 0]
        + spin[:, 1]
        + spin[:, 2]
        + spin[:, 3]
    )
    aw = r[:, :, ::5]  # (angle, ω) of each body
    out = np.empty((len(bodies), SENSED_SIZE))
    out[:, 0:2] = aw[:, 0]
    out[:, 2:6] = (aw[:, 1:3] - aw[:, 0:2]).transpose(0, 2, 1).reshape(-1, 4)  # θ1, θ2, θ̇1, θ̇2
    out[:, 6] = k.rotor_inertia * (aw[:, 3, 1] - aw[:, 0, 1])
    link2, d = r[:, 2], k.ee_offset
    c2, s2 = np.cos(link2[:, 0]), np.sin(link2[:, 0])
    w2d = link2[:, 5] * d
    out[:, 7], out[:, 8] = link2[:, 1] + d * c2, link2[:, 2] + d * s2
    out[:, 9], out[:, 10] = link2[:, 3] - w2d * s2, link2[:, 4] + w2d * c2
    out[:, 11] = ang_mom
    out[:, 12:14] = s[:, 2:4]
    return out


def motor_values(
    angles: np.ndarray, tracking: np.ndarray, commands: np.ndarray, duration: float, k: RobotConstants
) -> np.ndarray:
    """``RobotWorld._apply_commands`` then ``GovernedMotor.apply`` for N robots: (N, 12) motor values.

    ``angles`` (N, 3): base, link 1, link 2 body angles (rad); ``tracking`` (N, 3) bool and
    ``commands`` (N, 3): each motor's stored command (wheel, joint 1, joint 2; N·m or rad/s).
    Row layout: per motor (wheel, joint 1, joint 2) the up motor's max force and rate, then the
    down motor's.  The two joints go through each operation together.
    """
    n = len(angles)
    out = np.empty((n, 3, 4))
    theta = angles[:, 1:3] - angles[:, 0:2]  # θ1, θ2
    gain = np.array([1.0 / max(SOFT_STOP_PERIODS * duration, brake) for brake in k.brake_times])
    rate_max, torque_max = k.joint_rate_max_array, k.joint_torque_max_array
    lower = py_max(py_min((k.stop_lo_array - theta) * gain, 0.0), -rate_max)
    upper = py_min(py_max((k.stop_hi_array - theta) * gain, 0.0), rate_max)
    tau, track = commands[:, 1:3], tracking[:, 1:3]
    if track.any():
        out[:, 1:, 0] = np.where(track, torque_max, 0.5 * (torque_max + tau))
        out[:, 1:, 1] = np.where(track, -py_min(py_max(tau, lower), upper), -upper)
        out[:, 1:, 2] = np.where(track, 0.0, 0.5 * (torque_max - tau))
    else:
        out[:, 1:, 0], out[:, 1:, 1], out[:, 1:, 2] = 0.5 * (torque_max + tau), -upper, 0.5 * (torque_max - tau)
    out[:, 1:, 3] = -lower
    # The wheel: never tracking, its bounds its full band (GovernedMotor.apply(−ω_max, ω_max)).
    wheel_tau, wheel_max, wheel_rate = commands[:, 0], k.wheel_torque_max, k.wheel_rate_max
    out[:, 0, 0], out[:, 0, 1] = 0.5 * (wheel_max + wheel_tau), -wheel_rate
    out[:, 0, 2], out[:, 0, 3] = 0.5 * (wheel_max - wheel_tau), wheel_rate
    return out.reshape(n, 12)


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


def rewards(terms: dict[str, np.ndarray], captured: np.ndarray, sparse: bool) -> np.ndarray:
    """``CaptureTask.evaluate``'s reward from its terms (a left-to-right sum, as Python's ``sum``)."""
    if sparse:
        return np.where(captured, 1.0, 0.0)
    if not SUM_IS_SEQUENTIAL:  # pragma: no cover - Python ≥ 3.12 sums floats with compensation
        return np.array([sum(row) for row in zip(*(v.tolist() for v in terms.values()), strict=True)])
    total = np.zeros(len(captured))
    for value in terms.values():
        total = total + value
    return total


def evaluate(
    task: Any,
    previous_distance: np.ndarray,
    distance: np.ndarray,
    relative_speed: np.ndarray,
    sensed: np.ndarray,
    action_sq_norm: np.ndarray,
    collided: np.ndarray,
    capture_tolerance: np.ndarray,
    capture_speed_max: np.ndarray,
) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """``CaptureTask.evaluate`` for N envs: (reward, terms, captured, collided).

    ``task`` gives the settings all envs share (weights, limits, period); the capture test is per
    env (m, m/s), since ``set_capture_test`` may move one env's and not another's.
    """
    w, dt = task.w, task.dt
    captured = ~collided & (distance <= capture_tolerance) & (relative_speed <= capture_speed_max)
    frac = np.abs(sensed[:, 6]) / task.wheel_momentum_max
    joints = sensed[:, 2:4]
    at_limit = ((joints <= np.array(task._limit_lo)) | (joints >= np.array(task._limit_hi))).sum(axis=1)
    terms = {
        "progress": w.progress * (previous_distance - distance),
        "capture": np.where(captured, w.capture, 0.0),
        "attitude_disturbance": -w.attitude_disturbance * np.abs(sensed[:, 1]) * dt,
        "wheel_saturation": -w.wheel_saturation
        * dt
        * py_max(0.0, (frac - WHEEL_SATURATION_ONSET) / WHEEL_SATURATION_BAND),
        "joint_limit": -w.joint_limit * dt * at_limit,
        "control_effort": -w.control_effort * dt * action_sq_norm / 3.0,
        "collision": np.where(collided, -w.collision, 0.0),
    }
    return rewards(terms, captured, task.sparse), terms, captured, collided


def observe(
    sensed: np.ndarray, target_position: np.ndarray, noise: np.ndarray, scale: np.ndarray, wheel_momentum_max: float
) -> np.ndarray:
    """:meth:`Sensors.observe` of N envs, ``noise`` (N, 9) the standard normals each env's generator drew."""
    n = noise * scale
    measured = sensed[:, ANGLE_COLUMNS] + n[:, :3]  # θ0, θ1, θ2 with the encoder noise
    cos_m, sin_m = np.cos(measured), np.sin(measured)
    th0, th1, th2 = sensed[:, 0], sensed[:, 2], sensed[:, 3]
    d = target_position - sensed[:, 7:9]
    dx, dy = d[:, 0], d[:, 1]
    hand = th0 + th1 + th2
    c, s = np.cos(hand), np.sin(hand)
    out = np.empty((len(sensed), OBSERVATION_SIZE), dtype=np.float32)  # each float64 rounded once, as np.array
    out[:, COS_ENTRIES], out[:, SIN_ENTRIES] = cos_m, sin_m
    out[:, 2] = sensed[:, 1] + n[:, 3]
    out[:, 7:9] = sensed[:, 4:6] + n[:, 4:6]
    out[:, 9] = (sensed[:, 6] + n[:, 8]) / wheel_momentum_max
    out[:, 10], out[:, 11] = c * dx + s * dy + n[:, 6], -s * dx + c * dy + n[:, 7]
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
