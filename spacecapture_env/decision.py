"""One decision step of the world: the target along its chord, and when capture is tested (``capture_check``).

Over a decision period the target moves exactly on its path
(:class:`~spacecapture_env.target.TargetMotion`), while its kinematic body in
the physics follows the chord between the two ends at constant velocity
(:func:`move_target`).  The physics runs its fixed sub-steps under the held
action; with ``capture_check="substep"`` it stops at the first sub-step that
ends in a collision or meets the capture test on the true state
(:func:`substep_event`), but only when the decision starts close enough for a
capture to be possible within it (:func:`substep_gate_open`): farther away,
the sub-steps run without the per-sub-step test.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .target import TargetMotion
    from .task import CaptureTask
    from .world import RobotWorld

CAPTURE_CHECKS = ("decision", "substep")
# Capture within one decision needs the gap closed at a relative speed below this (m/s): far beyond
# the arm's reach at its speed limits (≈ 0.5 m/s) plus the fastest target (0.08 m/s).  Farther away,
# a decision cannot end in a capture, so its sub-steps run without the per-sub-step test.
SUBSTEP_GATE_SPEED_M_S = 1.5


def move_target(
    world: RobotWorld, target: TargetMotion, period: float, rate: float, rng: np.random.Generator
) -> tuple[float, float]:
    """Step ``target`` one decision ``period`` (s; ``rate`` = 1/period) and set its body on the chord; its velocity."""
    x0, y0 = target.position
    target.step(period, rng)
    x1, y1 = target.position
    velocity = ((x1 - x0) * rate, (y1 - y0) * rate)
    world.set_target((x0, y0), velocity)
    return velocity


def substep_gate_open(distance: float, capture_tolerance: float, period: float) -> bool:
    """Whether a decision starting ``distance`` (m) from the target could end in a capture within ``period`` (s)."""
    return distance <= capture_tolerance + SUBSTEP_GATE_SPEED_M_S * period


def gap(
    sensed: tuple[float, ...], target_position: tuple[float, float], target_velocity: tuple[float, float]
) -> tuple[float, float]:
    """(distance m, relative speed m/s) of the end effector in ``sensed`` (``RobotWorld.sense``) to the target."""
    tp, tv = target_position, target_velocity
    return (
        math.hypot(tp[0] - sensed[7], tp[1] - sensed[8]),
        math.hypot(tv[0] - sensed[9], tv[1] - sensed[10]),
    )


def substep_event(world: RobotWorld, task: CaptureTask, target_velocity: tuple[float, float]) -> bool:
    """After a physics sub-step near the target: a collision, or the capture test on the true state."""
    if world.collided:
        return True
    distance, relative_speed = gap(world.sense(), world.target_position(), target_velocity)
    return task.is_captured(distance, relative_speed)
