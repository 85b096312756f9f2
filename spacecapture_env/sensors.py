"""The robot's own sensors: encoders, gyro, wheel tachometer and the hand-eye camera.

The observation is what these give, with zero-mean white noise (paper eqs
54–56).  Angles are encoded as (cos, sin) so an MLP never sees the ±π jump; the
noise is added to the angle before encoding.  The camera sits on the end
effector and reports the target's position in its own frame (link 2's axes).
"""

from __future__ import annotations

import math

import numpy as np

from .params import SensorNoise

OBSERVATION_NAMES = (
    "cos_base_attitude",
    "sin_base_attitude",
    "base_rate",
    "cos_joint1",
    "sin_joint1",
    "cos_joint2",
    "sin_joint2",
    "joint1_rate",
    "joint2_rate",
    "wheel_momentum_fraction",
    "target_x_camera",
    "target_y_camera",
)
OBSERVATION_SIZE = len(OBSERVATION_NAMES)


class Sensors:
    """Turns the true state into a noisy observation vector (float32)."""

    def __init__(self, noise: SensorNoise, wheel_momentum_max: float) -> None:
        self.noise = noise
        self.wheel_momentum_max = wheel_momentum_max
        self._scale = np.array(
            [math.radians(noise.angle_deg)] * 3
            + [math.radians(noise.rate_deg_s)] * 3
            + [noise.camera_m] * 2
            + [noise.wheel_momentum]
        )

    def observe(
        self,
        sensed: tuple[float, ...],
        target_position: tuple[float, float],
        rng: np.random.Generator,
    ) -> np.ndarray:
        """Observation from the true state of ``RobotWorld.sense()`` and the target position (SI)."""
        th0, w0, th1, th2, w1, w2, h_w, ee_x, ee_y = sensed[:9]
        n = (rng.standard_normal(9) * self._scale).tolist()
        m0, m1, m2 = th0 + n[0], th1 + n[1], th2 + n[2]
        dx = target_position[0] - ee_x
        dy = target_position[1] - ee_y
        hand = th0 + th1 + th2  # the camera's true orientation: the noise is in the image, not the frame
        c, s = math.cos(hand), math.sin(hand)
        return np.array(
            (
                math.cos(m0),
                math.sin(m0),
                w0 + n[3],
                math.cos(m1),
                math.sin(m1),
                math.cos(m2),
                math.sin(m2),
                w1 + n[4],
                w2 + n[5],
                (h_w + n[8]) / self.wheel_momentum_max,
                c * dx + s * dy + n[6],
                -s * dx + c * dy + n[7],
            ),
            dtype=np.float32,
        )
