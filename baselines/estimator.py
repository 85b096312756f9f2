"""Target path prediction from the hand-eye camera stream (paper step 5).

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

import math

import numpy as np

DEFAULT_ACCEL_NOISE = 2e-4  # m/s² (white acceleration spectral level, per axis)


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
        z = np.asarray(measured_position, dtype=float)
        # Three angle errors, each times a lever arm ≲ |z| from the CoM.
        r_var = self.camera_var + 3.0 * self.angle_var * float(z @ z)
        if self.x is None:
            self.x = np.array([z[0], z[1], 0.0, 0.0])
            self.P = np.diag([r_var, r_var, 0.1**2, 0.1**2])  # speeds up to ~0.1 m/s a priori
            self.updates = 1
            return
        x = self.F @ self.x
        p = self.F @ self.P @ self.F.T + self.Q
        s = p[:2, :2] + np.eye(2) * r_var
        k = p[:, :2] @ np.linalg.inv(s)
        self.x = x + k @ (z - x[:2])
        self.P = p - k @ p[:2, :]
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
