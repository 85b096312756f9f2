"""When a robot can touch its target within the coming decision: the shared space's shape gate.

The native vector env (:mod:`spacecapture_env.shared_space`) keeps a slot's
shapes out of the space while no contact is possible, because N robots at one
origin would otherwise make every pair of their shapes a broad-phase pair.
"Possible" is decided from a lower bound on the gap between the target's circle
and the robot's shapes at the decision's start (the base's circumscribed circle,
each link's capsule) against how far the two can close within the decision: the
target's chord speed plus a bound on the speed of any point of the robot, times
the period, with a safety factor and a clearance; a slot whose gap lasts k
decisions at that closing speed is looked at again only after them (one whose
target has random accelerations, every decision).  The robot's speed bound
follows from the physics guard's limits (``spacecapture_env.soundness``): joint
rates ≤ 1.5× their limit, wheel momentum ≤ 1.5× its capacity, angular momentum
≤ its guard, so the base rate is at most (|L| + |h_w| + Σ|H_Θ|·|θ̇|) / H_b.
A step whose physics left those bounds raises before the next decision.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from .dynamics import REL_TO_ABS, FreeFloatingModel
from .params import ActuatorLimits, RobotParams
from .soundness import MOMENTUM_GUARD_FACTOR, SPEED_LIMIT_GUARD, momentum_bound

GATE_SPEED_SAFETY = 2.0  # the speed bound is taken twice over (its base-rate part is a grid maximum)
GATE_CLEARANCE_M = 0.05  # extra gap before shapes go in (m)
GATE_HYSTERESIS_M = 0.5  # shapes come out only once the gap exceeds the entry gap by this much (m)
GATE_TARGET_SPEED_MARGIN_M_S = 0.05  # cushion on a held target's speed (lines and arcs keep theirs; see needed)
GATE_HOLD_MAX_DECISIONS = 20  # a slot is looked at again after at most this many decisions
INERTIA_GRID = 37  # θ1, θ2 samples (10° apart) for the smallest H_b and largest |H_Θ|


@functools.lru_cache(maxsize=16)
def robot_speed_bound(params: RobotParams, limits: ActuatorLimits) -> float:
    """Largest speed (m/s) any point of the robot's shapes can reach inside the physics guard's limits."""
    model = FreeFloatingModel.from_params(params)
    # FreeFloatingModel.momentum_coefficients over a (θ1, θ2) grid at once (θ0 drops out of M).
    th1, th2 = (g.ravel() for g in np.meshgrid(*[np.linspace(-math.pi, math.pi, INERTIA_GRID)] * 2))
    phi = np.stack((np.zeros_like(th1), th1, th1 + th2), axis=1)
    mm = model.coupling * np.cos(phi[:, :, None] - phi[:, None, :])
    mm[:, np.arange(3), np.arange(3)] += model.body_inertias
    mm[:, 0, 0] += model.rotor_inertia
    rel = REL_TO_ABS.T @ mm @ REL_TO_ABS
    h_b_min, h_theta_max = float(rel[:, 0, 0].min()), np.abs(rel[:, 0, 1:]).max(axis=0)
    joint_rates = np.array(limits.joint_rate_max) * SPEED_LIMIT_GUARD
    momentum = MOMENTUM_GUARD_FACTOR * momentum_bound(params, limits)
    wheel = SPEED_LIMIT_GUARD * limits.wheel_momentum_max
    base_rate = (momentum + wheel + float(h_theta_max @ joint_rates)) / h_b_min
    body_rates = base_rate + np.concatenate([[0.0], np.cumsum(joint_rates)])  # |φ̇| of base, link 1, link 2
    extents = shape_extents(params)
    com_speed = np.abs(model.com_coeffs) @ body_rates
    return float(np.max(com_speed + np.array(extents) * body_rates))


def shape_extents(params: RobotParams) -> tuple[float, float, float]:
    """Farthest point of each body's shapes from its centre of mass (m): base, link 1, link 2 (gripper in)."""
    a, b, r = params.joint_to_com, params.com_to_next, params.link_radius
    return (params.base_half_size * math.sqrt(2.0), max(a[0], b[0]) + r, max(a[1], b[1]) + r)


def robot_radius(params: RobotParams) -> float:
    """Radius (m) of a disc about the system CoM that holds the robot's shapes in every configuration.

    Body b's CoM is Σ_k C[b,k]·u(φ_k) (:class:`FreeFloatingModel`), so it lies within Σ_k |C[b,k]|.
    """
    model = FreeFloatingModel.from_params(params)
    return float(np.max(np.abs(model.com_coeffs).sum(axis=1) + np.array(shape_extents(params))))


class ContactGate:
    """Decides per slot whether its shapes must be in the shared space for the coming decision.

    A slot found far from contact is not looked at again for as many decisions as its gap lasts
    at the closing-speed bound (``hold``, at most :data:`GATE_HOLD_MAX_DECISIONS`), so most
    decisions cost one integer decrement per env.
    """

    def __init__(
        self, params: RobotParams, limits: ActuatorLimits, target_radius: float, period: float, num_envs: int
    ) -> None:
        self.speed = GATE_SPEED_SAFETY * robot_speed_bound(params, limits)
        self.period = period
        self.target_radius = target_radius
        self.base_radius = params.base_half_size * math.sqrt(2.0)
        self.robot_radius = robot_radius(params)
        self.link_radius = params.link_radius
        a, b = params.joint_to_com, params.com_to_next
        self._link_ends = np.array([[-a[0], b[0]], [-a[1], b[1]]])  # along each link's x axis from its CoM (m)
        self.hold = np.zeros(num_envs, dtype=np.int64)  # decisions after the next in which no contact can occur

    def needed(
        self,
        rows: np.ndarray | slice,
        bodies: np.ndarray,
        target_position: np.ndarray,
        target_speed: np.ndarray,
        present: np.ndarray,
        accelerated: np.ndarray,
    ) -> np.ndarray:
        """Whether the shapes of the slots ``rows`` must be in for a decision starting now.

        ``bodies``, ``target_position`` (m), ``target_speed`` (m/s, chord speed over the decision),
        ``present`` (shapes in now; they come out only past a hysteresis band) and ``accelerated``
        (a target with random accelerations, whose later speed is unknown: looked at every decision)
        are those rows'.
        """
        hold = self.hold[rows]  # a copy for an index array, a view for a slice: written back below
        needed = np.empty(len(hold), dtype=bool)
        _needed_rows(
            hold,
            present,
            bodies,
            target_position,
            target_speed,
            accelerated,
            (self.speed, self.period, self.base_radius, self.link_radius, self.robot_radius, self.target_radius),
            self._link_ends,
            needed,
        )
        self.hold[rows] = hold
        return needed


@njit(cache=True, error_model="numpy")
def gap_bound(
    bodies: np.ndarray,
    tx: float,
    ty: float,
    link_ends: np.ndarray,
    base_radius: float,
    link_radius: float,
    robot_radius: float,
    target_radius: float,
) -> float:
    """Lower bound on the gap (m) between a target's circle at (``tx``, ``ty``) and its robot's shapes.

    ``bodies`` is one slot's (5, 6) rows of :meth:`SharedSpace.read_bodies`; ``link_ends`` (2, 2) each
    link's back and front end along its x axis from its CoM (m).  The base as its circumscribed disc,
    each link as a capsule, and the whole robot's disc about the CoM as a second bound.
    """
    gap = math.hypot(tx - bodies[0, 1], ty - bodies[0, 2]) - base_radius
    for k in range(2):
        back, front = link_ends[k, 0], link_ends[k, 1]
        angle, x, y = bodies[k + 1, 0], bodies[k + 1, 1], bodies[k + 1, 2]
        c, s = math.cos(angle), math.sin(angle)
        x0, y0 = x + back * c, y + back * s
        dx, dy = (front - back) * c, (front - back) * s  # the link's axis, CoM-back to CoM-front
        along = min(max(((tx - x0) * dx + (ty - y0) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        gap = min(gap, math.hypot(tx - x0 - along * dx, ty - y0 - along * dy) - link_radius)
    disc = math.hypot(tx, ty) - robot_radius
    return max(gap, disc) - target_radius


@njit(cache=True, error_model="numpy")
def _needed_rows(
    hold: np.ndarray,
    present: np.ndarray,
    bodies: np.ndarray,
    target_position: np.ndarray,
    target_speed: np.ndarray,
    accelerated: np.ndarray,
    constants: tuple[float, float, float, float, float, float],
    link_ends: np.ndarray,
    needed: np.ndarray,
) -> None:
    """:meth:`ContactGate.needed` per row: ``hold`` counted down and refreshed in place, ``needed`` filled."""
    speed, period, base_radius, link_radius, robot_radius, target_radius = constants
    for j in range(hold.shape[0]):
        left = hold[j] - 1
        needed[j] = False
        if left < 0 or present[j]:
            closing = (speed + target_speed[j] + GATE_TARGET_SPEED_MARGIN_M_S) * period
            limit = closing + GATE_CLEARANCE_M + (GATE_HYSTERESIS_M if present[j] else 0.0)
            gap = gap_bound(
                bodies[j],
                target_position[j, 0],
                target_position[j, 1],
                link_ends,
                base_radius,
                link_radius,
                robot_radius,
                target_radius,
            )
            if not gap > limit:  # NaN included: when unsure, the shapes go in
                needed[j], left = True, 0
            elif accelerated[j]:
                left = 0
            else:  # safe for ⌊(gap − clearance) / closing⌋ decisions, this one included
                free = min(math.floor((gap - GATE_CLEARANCE_M) / closing), GATE_HOLD_MAX_DECISIONS)
                left = max(free, 1) - 1
        hold[j] = left
