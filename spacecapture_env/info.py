"""The ``info`` dict that ``reset`` and ``step`` return: the outcome, the true state, and the reward terms.

=======================  ==============================================================================
``is_success``           True on capture
``termination_reason``   None, ``"captured"`` or ``"collision"`` (``spacecapture_env.task``)
``t``                    elapsed time (s); inside a decision when a sub-step event ended the step
``capture_error``        end effector to target distance (m)
``relative_speed``       end effector to target speed (m/s)
``base_attitude``        θ0 (rad), and ``base_rate`` ω0 (rad/s)
``joint_angles``         [θ1, θ2] (rad), and ``joint_rates`` (rad/s), arrays
``wheel_momentum``       h_w (N·m·s)
``ee_position``          end effector (m), array
``target_position``      target (m) at ``t``, array; ``target_velocity`` (m/s) on its path at the decision's end
``angular_momentum``     total, about the system CoM (N·m·s); ``linear_momentum`` (kg·m/s), array
``case``                 the capture case of the target's nominal path, fixed at reset
``reward_<name>``        each reward term of the step (0 at reset)
=======================  ==============================================================================

The state entries are read from the true state (``RobotWorld.sense``), never
from the noisy sensors.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


def step_info(
    sensed: tuple[float, ...],
    reason: str | None,
    terms: Mapping[str, float],
    t: float,
    capture_error: float,
    relative_speed: float,
    target_position: tuple[float, float],
    target_velocity: np.ndarray,
    case: str,
) -> dict[str, Any]:
    """The ``info`` dict from ``sensed`` (``RobotWorld.sense``), the step's outcome and its reward terms."""
    info: dict[str, Any] = {
        "is_success": reason == "captured",
        "termination_reason": reason,
        "t": t,
        "capture_error": capture_error,
        "relative_speed": relative_speed,
        "base_attitude": sensed[0],
        "base_rate": sensed[1],
        "joint_angles": np.array(sensed[2:4]),
        "joint_rates": np.array(sensed[4:6]),
        "wheel_momentum": sensed[6],
        "ee_position": np.array(sensed[7:9]),
        "target_position": np.array(target_position, dtype=float),
        "target_velocity": target_velocity.copy(),
        "angular_momentum": sensed[11],
        "linear_momentum": np.array(sensed[12:14]),
        "case": case,
    }
    for name, value in terms.items():
        info["reward_" + name] = value
    return info
