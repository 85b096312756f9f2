"""The native vector env's per-step arithmetic compiled (numba): one call per part instead of tens of numpy calls.

Each kernel is a loop over the envs doing, per env, the scalar operations of the single env's
function named beside it, in the same order, so every float is the same bit for bit
(``tests/test_vector_env.py`` compares whole trajectories with the single env's, ``==``):

* ``+ − × ÷``, ``abs`` and ``sqrt`` are IEEE operations in numba as in Python (no fused
  multiply-add: numba does not contract without ``fastmath``);
* ``math.cos``/``math.sin`` call the C library's, as Python's ``math`` does (numpy's own SIMD
  versions may differ from it in the last bit on some CPUs; these kernels cannot);
* Python's ``min(a, b)``/``max(a, b)`` keep ``a`` unless ``b`` is strictly smaller/larger, which
  decides the sign of a zero: written out as such (:func:`_py_min`, :func:`_py_max`);
* a float32 observation entry is the float64 value rounded once, as ``np.array(..., float32)``.

``math.hypot`` stays in Python (:func:`spacecapture_env.vector_math.hypot`): CPython computes it with
its own algorithm, which the C library's ``hypot`` differs from in the last bit (≈ 0.5 % of inputs).

Why compiled: at N = 16 the numpy forms cost ≈ 1 µs per call whatever N, ≈ 230 µs of a 1.1 ms
vector step (README, "Native vector env").  ``cache=True`` keeps the machine code beside this file;
``error_model="numpy"``: a division by zero gives inf or NaN, as numpy, not an exception.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _py_min(a: float, b: float) -> float:
    return b if b < a else a


@njit(cache=True, inline="always")
def _py_max(a: float, b: float) -> float:
    return b if b > a else a


@njit(cache=True, error_model="numpy")
def sense_rows(
    bodies: np.ndarray,
    masses: np.ndarray,
    moments: np.ndarray,
    total_mass: float,
    rotor_inertia: float,
    ee_offset: float,
    out: np.ndarray,
) -> None:
    """``RobotWorld.sense`` of every row of ``bodies`` (N, 5, 6) into ``out`` (N, 14).

    Sums run left to right over base, link 1, link 2, wheel, as ``sense``'s.
    """
    for i in range(bodies.shape[0]):
        b = bodies[i]
        mx = b[0, 1] * masses[0] + b[1, 1] * masses[1] + b[2, 1] * masses[2] + b[3, 1] * masses[3]
        my = b[0, 2] * masses[0] + b[1, 2] * masses[1] + b[2, 2] * masses[2] + b[3, 2] * masses[3]
        px = b[0, 3] * masses[0] + b[1, 3] * masses[1] + b[2, 3] * masses[2] + b[3, 3] * masses[3]
        py = b[0, 4] * masses[0] + b[1, 4] * masses[1] + b[2, 4] * masses[2] + b[3, 4] * masses[3]
        cross = masses[0] * (b[0, 1] * b[0, 4] - b[0, 2] * b[0, 3])
        cross = cross + masses[1] * (b[1, 1] * b[1, 4] - b[1, 2] * b[1, 3])
        cross = cross + masses[2] * (b[2, 1] * b[2, 4] - b[2, 2] * b[2, 3])
        cross = cross + masses[3] * (b[3, 1] * b[3, 4] - b[3, 2] * b[3, 3])
        ang = cross - (mx * py - my * px) / total_mass
        ang = ang + moments[0] * b[0, 5] + moments[1] * b[1, 5] + moments[2] * b[2, 5] + moments[3] * b[3, 5]
        o = out[i]
        o[0], o[1] = b[0, 0], b[0, 5]
        o[2], o[3] = b[1, 0] - b[0, 0], b[2, 0] - b[1, 0]  # θ1, θ2
        o[4], o[5] = b[1, 5] - b[0, 5], b[2, 5] - b[1, 5]  # θ̇1, θ̇2
        o[6] = rotor_inertia * (b[3, 5] - b[0, 5])
        c2, s2 = math.cos(b[2, 0]), math.sin(b[2, 0])
        w2d = b[2, 5] * ee_offset
        o[7], o[8] = b[2, 1] + ee_offset * c2, b[2, 2] + ee_offset * s2
        o[9], o[10] = b[2, 3] - w2d * s2, b[2, 4] + w2d * c2
        o[11] = ang
        o[12], o[13] = px, py


@njit(cache=True, error_model="numpy")
def motor_rows(
    angles: np.ndarray,
    tracking: np.ndarray,
    commands: np.ndarray,
    gain: np.ndarray,
    stop_lo: np.ndarray,
    stop_hi: np.ndarray,
    rate_max: np.ndarray,
    torque_max: np.ndarray,
    wheel_torque_max: float,
    wheel_rate_max: float,
    out: np.ndarray,
) -> None:
    """``RobotWorld._apply_commands`` then ``GovernedMotor.apply`` per robot into ``out`` (N, 12).

    Per motor (wheel, joint 1, joint 2): the up SimpleMotor's (max force, rate), then the down one's.
    """
    for i in range(angles.shape[0]):
        o = out[i]
        for j in range(2):
            theta = angles[i, j + 1] - angles[i, j]
            lower = _py_max(_py_min((stop_lo[j] - theta) * gain[j], 0.0), -rate_max[j])
            upper = _py_min(_py_max((stop_hi[j] - theta) * gain[j], 0.0), rate_max[j])
            tau, col = commands[i, j + 1], 4 * (j + 1)
            if tracking[i, j + 1]:
                o[col], o[col + 1], o[col + 2] = torque_max[j], -_py_min(_py_max(tau, lower), upper), 0.0
            else:
                o[col], o[col + 1], o[col + 2] = 0.5 * (torque_max[j] + tau), -upper, 0.5 * (torque_max[j] - tau)
            o[col + 3] = -lower
        # The wheel: never tracking, its bounds its full band (GovernedMotor.apply(−ω_max, ω_max)).
        tau = commands[i, 0]
        o[0], o[1] = 0.5 * (wheel_torque_max + tau), -wheel_rate_max
        o[2], o[3] = 0.5 * (wheel_torque_max - tau), wheel_rate_max


@njit(cache=True, error_model="numpy")
def outcome_rows(
    previous_distance: np.ndarray,
    distance: np.ndarray,
    relative_speed: np.ndarray,
    sensed: np.ndarray,
    actions: np.ndarray,
    collided: np.ndarray,
    capture_tolerance: np.ndarray,
    capture_speed_max: np.ndarray,
    weights: np.ndarray,
    dt: float,
    wheel_momentum_max: float,
    saturation_onset: float,
    saturation_band: float,
    limit_lo: np.ndarray,
    limit_hi: np.ndarray,
    guard_limits: np.ndarray,
    terms: np.ndarray,
    captured: np.ndarray,
    suspect: np.ndarray,
) -> None:
    """``CaptureTask.evaluate``'s terms (``terms`` (7, N), in ``REWARD_TERMS`` order) and capture flags.

    ``weights`` are the terms' weights in that order.  ``suspect[i]``: a sensed entry of env ``i``
    is not within ``guard_limits`` (NaN and ±inf included), so the physics guard checks it exactly.
    """
    for i in range(distance.shape[0]):
        s = sensed[i]
        hit = collided[i]
        captured[i] = (not hit) and distance[i] <= capture_tolerance[i] and relative_speed[i] <= capture_speed_max[i]
        frac = abs(s[6]) / wheel_momentum_max
        at_limit = 0
        for j in range(2):
            if s[2 + j] <= limit_lo[j] or s[2 + j] >= limit_hi[j]:
                at_limit += 1
        a = actions[i]
        sq = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
        terms[0, i] = weights[0] * (previous_distance[i] - distance[i])
        terms[1, i] = weights[1] if captured[i] else 0.0
        terms[2, i] = -weights[2] * abs(s[1]) * dt
        terms[3, i] = -weights[3] * dt * _py_max(0.0, (frac - saturation_onset) / saturation_band)
        terms[4, i] = -weights[4] * dt * at_limit
        terms[5, i] = -weights[5] * dt * sq / 3.0
        terms[6, i] = -weights[6] if hit else 0.0
        out_of_bounds = False
        for j in range(s.shape[0]):
            if not abs(s[j]) < guard_limits[j]:
                out_of_bounds = True
        suspect[i] = out_of_bounds


@njit(cache=True, error_model="numpy")
def sequential_sum(terms: np.ndarray, out: np.ndarray) -> None:
    """Each column of ``terms`` summed top to bottom from 0, as Python < 3.12's ``sum`` of floats."""
    for i in range(terms.shape[1]):
        total = 0.0
        for k in range(terms.shape[0]):
            total = total + terms[k, i]
        out[i] = total


@njit(cache=True, error_model="numpy")
def observe_rows(
    sensed: np.ndarray,
    target_position: np.ndarray,
    noise: np.ndarray,
    scale: np.ndarray,
    wheel_momentum_max: float,
    out: np.ndarray,
) -> None:
    """``Sensors.observe`` of every env into ``out`` (N, 12) float32; ``noise`` (N, 9) each env's normals."""
    for i in range(sensed.shape[0]):
        s, z, o = sensed[i], noise[i], out[i]
        m0, m1, m2 = s[0] + z[0] * scale[0], s[2] + z[1] * scale[1], s[3] + z[2] * scale[2]
        dx, dy = target_position[i, 0] - s[7], target_position[i, 1] - s[8]
        hand = s[0] + s[2] + s[3]
        c, sn = math.cos(hand), math.sin(hand)
        o[0], o[1], o[2] = math.cos(m0), math.sin(m0), s[1] + z[3] * scale[3]
        o[3], o[4], o[5], o[6] = math.cos(m1), math.sin(m1), math.cos(m2), math.sin(m2)
        o[7], o[8] = s[4] + z[4] * scale[4], s[5] + z[5] * scale[5]
        o[9] = (s[6] + z[8] * scale[8]) / wheel_momentum_max
        o[10] = c * dx + sn * dy + z[6] * scale[6]
        o[11] = -sn * dx + c * dy + z[7] * scale[7]
