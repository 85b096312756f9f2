"""The target's motion: straight lines and circular arcs, optionally with random accelerations.

The target is a point (its grapple fixture) moving on a prescribed path in the
inertial frame.  An arc is a path whose velocity vector turns at a constant
rate; a line is an arc with zero turn rate.  Each decision step is integrated
exactly for that model, so positions do not drift with the step size.  Small
random accelerations (white, held over a step) model an uncooperative target;
they are drawn from the generator the environment passes in.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass
class TargetMotion:
    """Mutable state of the target: position (m), velocity (m/s), turn rate (rad/s), accel noise (m/s²)."""

    position: np.ndarray
    velocity: np.ndarray
    turn_rate: float = 0.0
    accel_std: float = 0.0

    def copy(self) -> TargetMotion:
        return TargetMotion(self.position.copy(), self.velocity.copy(), self.turn_rate, self.accel_std)

    def step(self, dt: float, rng: np.random.Generator | None) -> None:
        """Advance by ``dt`` seconds (exact for the arc model, plus held random acceleration)."""
        w = self.turn_rate
        vx, vy = self.velocity.tolist()
        if abs(w) < 1e-12:
            dx, dy = vx * dt, vy * dt
            nvx, nvy = vx, vy
        else:
            s, c = math.sin(w * dt), math.cos(w * dt)
            dx = (s * vx - (1.0 - c) * vy) / w
            dy = ((1.0 - c) * vx + s * vy) / w
            nvx, nvy = c * vx - s * vy, s * vx + c * vy
        if self.accel_std > 0.0 and rng is not None:
            ax, ay = rng.normal(0.0, self.accel_std, size=2)
            dx += 0.5 * ax * dt * dt
            dy += 0.5 * ay * dt * dt
            nvx += ax * dt
            nvy += ay * dt
        px, py = self.position.tolist()
        self.position = np.array([px + dx, py + dy])
        self.velocity = np.array([nvx, nvy])

    def nominal_path(self, duration: float, dt: float) -> np.ndarray:
        """Positions (N×2, m) over ``duration`` seconds without the random accelerations."""
        probe = TargetMotion(self.position.copy(), self.velocity.copy(), self.turn_rate, 0.0)
        points = [probe.position.copy()]
        for _ in range(max(1, math.ceil(duration / dt))):
            probe.step(dt, None)
            points.append(probe.position.copy())
        return np.array(points)
