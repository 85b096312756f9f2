"""What the robot can know of the target from its own sensors: observation decoding and the target filter.

Shared by the scripted expert (``baselines``) and the learner's observation
(``SpaceCaptureEnv(obs_mode="estimate" | "goal")``), so both see the target
through the same filter and no policy reads privileged state.

Decoding: the 12-entry observation back into physical quantities with the
robot's own (noisy) kinematics — the end effector from eq 14, the camera
reading rotated into the inertial frame by the measured angles.

Target filter (paper step 5):
Model: a Kalman filter on the target's inertial position and velocity with a
*constant-velocity* model driven by white acceleration noise (the "nearly
constant velocity" model of tracking texts).  Why this model: the paper's
target moves on a line, for which it is exact; a slowly turning or jittering
target (arcs of ≤ 0.5 °/s at ≤ 0.08 m/s need ≤ 7e-4 m/s² of centripetal
acceleration) is absorbed by the process noise, and the planner re-plans from
the filter's latest state every step, so the predicted line follows the bend.
A coordinated-turn model would fit arcs better but is badly conditioned on
straight paths, the common case.

Measurements: the camera reading mapped to the inertial frame with the robot's
own (noisy) joint angles, so its noise is the camera's 5 mm plus the angle
noise times the lever arm from the system CoM; the filter uses that variance.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .kinematics import VirtualManipulator
from .sensors import OBSERVATION_SIZE

DEFAULT_ACCEL_NOISE = 2e-4  # m/s² (white acceleration spectral level, per axis)
VELOCITY_SIGMA_FLOOR = 1e-6  # m/s: keeps log10 finite for a noise-free camera


@njit(cache=True, error_model="numpy")
def _kalman_step(
    f: np.ndarray, q: np.ndarray, x: np.ndarray, p: np.ndarray, z0: float, z1: float, r_var: float
) -> tuple[np.ndarray, np.ndarray]:
    """(x, P) after predicting one period (F, Q) and fusing the position reading (z0, z1) of variance r_var.

    The textbook update, x⁻ = F x, P⁻ = F P Fᵀ + Q, K = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹, x = x⁻ + K (z − H x⁻),
    P = P⁻ − K H P⁻ with H = [I 0], written out over the 4×4 and 2×2 blocks.  Compiled: one call per
    step instead of a dozen small numpy ones (a third of a scripted policy's own cost per decision).
    """
    n = 4
    predicted = np.zeros(n)
    fp = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            predicted[i] += f[i, k] * x[k]
            for j in range(n):
                fp[i, j] += f[i, k] * p[k, j]
    prior = q.copy()
    for i in range(n):
        for j in range(n):
            for k in range(n):
                prior[i, j] += fp[i, k] * f[j, k]
    s00, s01, s10, s11 = prior[0, 0] + r_var, prior[0, 1], prior[1, 0], prior[1, 1] + r_var
    det = s00 * s11 - s01 * s10
    inv00, inv01, inv10, inv11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    innovation0, innovation1 = z0 - predicted[0], z1 - predicted[1]
    gain = np.empty((n, 2))
    for i in range(n):
        gain[i, 0] = prior[i, 0] * inv00 + prior[i, 1] * inv10
        gain[i, 1] = prior[i, 0] * inv01 + prior[i, 1] * inv11
    state = np.empty(n)
    posterior = np.empty((n, n))
    for i in range(n):
        state[i] = predicted[i] + gain[i, 0] * innovation0 + gain[i, 1] * innovation1
        for j in range(n):
            posterior[i, j] = prior[i, j] - (gain[i, 0] * prior[0, j] + gain[i, 1] * prior[1, j])
    return state, posterior


@njit(cache=True, error_model="numpy")
def _reading_variance(z: np.ndarray, camera_var: float, angle_var: float) -> float:
    """The variance (m²) of a position reading z: the camera's plus three angle errors, each times a lever arm
    ≲ |z| from the CoM."""
    return camera_var + 3.0 * angle_var * (z[0] * z[0] + z[1] * z[1])


@njit(cache=True, error_model="numpy")
def _kalman_update(
    f: np.ndarray, q: np.ndarray, x: np.ndarray, p: np.ndarray, z: np.ndarray, camera_var: float, angle_var: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_kalman_step` with the reading's variance (:func:`_reading_variance`)."""
    return _kalman_step(f, q, x, p, z[0], z[1], _reading_variance(z, camera_var, angle_var))


class TargetKalmanFilter:
    """Constant-velocity Kalman filter, state [x, y, vx, vy] (m, m/s)."""

    def __init__(self, dt: float, camera_sigma: float, angle_sigma: float, accel_noise: float = DEFAULT_ACCEL_NOISE):
        self.dt = dt
        self.camera_var = camera_sigma**2
        self.angle_var = angle_sigma**2
        self.accel_noise = accel_noise
        self.x: np.ndarray | None = None
        self.P = np.eye(4)
        self.updates = 0
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        self.F = f
        q = accel_noise**2
        g = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * q
        self.Q = np.zeros((4, 4))
        self.Q[np.ix_([0, 2], [0, 2])] = g
        self.Q[np.ix_([1, 3], [1, 3])] = g

    def reset(self) -> None:
        self.x = None
        self.updates = 0

    def update(self, measured_position: np.ndarray) -> None:
        """Predict one period ahead and fuse a new position measurement (m)."""
        z = np.asarray(measured_position, dtype=np.float64)
        if self.x is None:
            r_var = _reading_variance(z, self.camera_var, self.angle_var)
            self.x = np.array([z[0], z[1], 0.0, 0.0])
            self.P = np.diag([r_var, r_var, 0.1**2, 0.1**2])  # speeds up to ~0.1 m/s a priori
            self.updates = 1
            return
        self.x, self.P = _kalman_update(self.F, self.Q, self.x, self.P, z, self.camera_var, self.angle_var)
        self.updates += 1

    @property
    def position(self) -> np.ndarray:
        return self.x[:2].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[2:].copy()

    @property
    def velocity_sigma(self) -> float:
        """1-σ uncertainty of the speed estimate (m/s)."""
        return math.sqrt(max(self.P[2, 2], self.P[3, 3]))


class Reading(NamedTuple):
    """One decoded observation (SI units, inertial frame at the system CoM); immutable.

    A named tuple, not a frozen dataclass: one is built every decision, and a frozen dataclass's
    ``__init__`` costs several times a tuple's.
    """

    base_attitude: float
    base_rate: float
    joint_angles: np.ndarray  # [θ1, θ2]
    joint_rates: np.ndarray
    wheel_momentum: float
    end_effector: np.ndarray  # from the robot's own kinematics (eq 14)
    target_position: np.ndarray  # camera reading mapped to the inertial frame
    # decode's entries as one array, [θ0, ω0, θ1, θ2, θ̇1, θ̇2, h_w, p_e, target] (the vectors above are its
    # views), or None for a reading built field by field
    values: np.ndarray | None = None


@njit(cache=True, error_model="numpy")
def _decoded(o: np.ndarray, b0: float, l1: float, l2: float, wheel_momentum_max: float) -> np.ndarray:
    """[θ0, ω0, θ1, θ2, θ̇1, θ̇2, h_w, p_e (2), target (2)] of :func:`decode`, compiled.

    The angles from their (cos, sin) pairs (libm's atan2, as Python's math), p_e by
    ``VirtualManipulator.end_effector``'s operations (eq 14), the camera reading rotated by the hand's
    measured angle θ0 + θ1 + θ2.
    """
    th0 = math.atan2(o[1], o[0])
    th1 = math.atan2(o[4], o[3])
    th2 = math.atan2(o[6], o[5])
    phi1 = th0 + th1
    phi2 = phi1 + th2
    ee_x = b0 * math.cos(th0) + l1 * math.cos(phi1) + l2 * math.cos(phi2)
    ee_y = b0 * math.sin(th0) + l1 * math.sin(phi1) + l2 * math.sin(phi2)
    hand = th0 + th1 + th2
    c, s = math.cos(hand), math.sin(hand)
    out = np.empty(11)
    out[0], out[1], out[2], out[3], out[4], out[5] = th0, o[2], th1, th2, o[7], o[8]
    out[6] = o[9] * wheel_momentum_max
    out[7], out[8] = ee_x, ee_y
    out[9], out[10] = ee_x + (c * o[10] - s * o[11]), ee_y + (s * o[10] + c * o[11])
    return out


def decode(obs: np.ndarray, vm: VirtualManipulator, wheel_momentum_max: float) -> Reading:
    """Measured state from a 12-entry observation (see the env's Observation Space table)."""
    o = np.asarray(obs, dtype=np.float64)
    if o.shape != (OBSERVATION_SIZE,):
        raise ValueError(f"observation must have shape ({OBSERVATION_SIZE},), got {o.shape}")
    out = _decoded(o, vm.b0_hat, vm.L1_hat, vm.L2_hat, float(wheel_momentum_max))
    th0, rate, _, _, _, _, wheel = out[:7].tolist()
    # The vectors are views of one array: a reading is read, never written.
    return Reading(th0, rate, out[2:4], out[4:6], wheel, out[7:9], out[9:11], out)


ESTIMATE_NAMES = (
    "target_minus_ee_x",  # m, inertial frame, filtered target position minus measured end effector
    "target_minus_ee_y",
    "target_minus_ee_vx",  # m/s, filtered target velocity minus measured end-effector velocity
    "target_minus_ee_vy",
    "log10_target_velocity_sigma",  # log10 of the filter's 1-σ speed uncertainty (m/s)
    "target_distance",  # m, norm of the first two
    "time_fraction",  # elapsed time / time limit
)


@dataclasses.dataclass(frozen=True)
class TargetEstimate:
    """The target and end effector as the robot's own sensors and filter see them (SI, inertial frame)."""

    ee_position: np.ndarray
    ee_velocity: np.ndarray
    target_position: np.ndarray
    target_velocity: np.ndarray
    velocity_sigma: float


class TargetEstimator:
    """Decodes each observation and runs the expert's :class:`TargetKalmanFilter` on the camera stream.

    The end-effector velocity is the virtual manipulator's Ĵ_b2·ω0 + Ĵ_m2·Θ̇ (eqs 16–17) with the
    measured rates, so nothing here reads the simulator's state.
    """

    def __init__(
        self, vm: VirtualManipulator, wheel_momentum_max: float, dt: float, camera_sigma: float, angle_sigma: float
    ) -> None:
        self.vm = vm
        self.wheel_momentum_max = wheel_momentum_max
        self.filter = TargetKalmanFilter(dt, camera_sigma, angle_sigma)

    def reset(self) -> None:
        self.filter.reset()

    def update(self, obs: np.ndarray) -> TargetEstimate:
        """Fuse one 12-entry observation; returns the current estimate."""
        r = decode(obs, self.vm, self.wheel_momentum_max)
        self.filter.update(r.target_position)
        j_b, j_m = self.vm.jacobians(r.base_attitude, r.joint_angles)
        ee_velocity = j_b * r.base_rate + j_m @ r.joint_rates
        return TargetEstimate(
            r.end_effector, ee_velocity, self.filter.position, self.filter.velocity, self.filter.velocity_sigma
        )


def estimate_features(estimate: TargetEstimate, time_fraction: float) -> np.ndarray:
    """The :data:`ESTIMATE_NAMES` entries of an estimate (float32)."""
    rel_p = estimate.target_position - estimate.ee_position
    rel_v = estimate.target_velocity - estimate.ee_velocity
    return np.array(
        (
            rel_p[0],
            rel_p[1],
            rel_v[0],
            rel_v[1],
            math.log10(max(estimate.velocity_sigma, VELOCITY_SIGMA_FLOOR)),
            math.hypot(rel_p[0], rel_p[1]),
            time_fraction,
        ),
        dtype=np.float32,
    )
