"""Coordinated planning (paper §3.2–3.5): rendezvous attitude, capture configuration, rates.

Pure functions of the predicted target line and the measured robot state, so
each step can be checked against hand-computed values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from spacecapture_env.kinematics import VirtualManipulator, wrap_angle
from spacecapture_env.kinematics import line_chord as line_chord

from . import decision_kernels
from .chord import ADMISSIBLE_BLOCK as ADMISSIBLE_BLOCK
from .chord import CHORD_POINTS, best_unchecked_capture, chord_candidates
from .chord import TIE_BAND as TIE_BAND
from .chord import AdmissibleMemo as AdmissibleMemo
from .chord import ChordCandidates as ChordCandidates
from .clearance import EDGE_MARGIN_M as EDGE_MARGIN_M
from .clearance import _arm_clears_path_every_sample as _arm_clears_path_every_sample
from .clearance import _point_segment_distances as _point_segment_distances
from .clearance import arm_clears_path as arm_clears_path
from .clearance import samples_within_circle as samples_within_circle

RAMP_TIME_S = 2.0  # t_s of eqs 37, 38, 40
T_LEFT_FLOOR_S = 2.0  # t_left never below this: the last approach becomes a 2 s-time-constant tracker
SINGULARITY_BAND = 0.1  # |sin θ2| below which the damped reciprocal engages
SINGULARITY_DAMPING = 0.05  # λ_s at sin θ2 = 0
WHEEL_SAFETY_FACTOR = 1.5  # eq 48: L_max = h_max / 1.5


@dataclasses.dataclass
class Plan:
    """The expert's current plan (exposed as ``policy.plan``)."""

    case: str  # "A"–"D" for the predicted path and the current attitude
    rendezvous_attitude: float | None = None  # θ0_bst (rad)
    capture_configuration: np.ndarray | None = None  # Θ_bst = [θ1, θ2] (rad)
    capture_point: np.ndarray | None = None  # p_bst (m)
    dexterity: float | None = None  # D at Θ_bst, in [0, 1]
    t_left: float | None = None  # s until the target reaches p_bst (eq 35), floored
    feasible_points: int = 0  # N' of eq 31
    replans: int = 0  # how many times §3.6's bounds made the arm yield so far
    mode: str = "capture"  # "capture"; "evade": no capture point is reachable before contact, the arm clears the path


def ramp_gain(t: float, k0: float = 1.0, t_s: float = RAMP_TIME_S) -> float:
    """Smooth start k(t) = k0·(3/t_s² − 2t/t_s³)·t² for t ≤ t_s, k0 after (eqs 37, 38, 40)."""
    if t >= t_s:
        return k0
    if t <= 0.0:
        return 0.0
    return k0 * (3.0 / t_s**2 - 2.0 * t / t_s**3) * t * t


def rendezvous_attitude(point: np.ndarray, direction: np.ndarray) -> tuple[float, np.ndarray]:
    """θ0_bst = atan2(y_m, x_m) with M the foot of the perpendicular from the CoM to the line (eqs 27–28).

    Putting the CWS centre b̂0·u(θ0) on that perpendicular gives the CWS the
    longest chord with the line.  Returns (θ0_bst, M).
    """
    (p_x, p_y), (d_x, d_y) = np.asarray(point, dtype=float).tolist(), np.asarray(direction, dtype=float).tolist()
    attitude, foot_x, foot_y = decision_kernels.rendezvous(p_x, p_y, d_x, d_y)  # compiled: once per decision
    return attitude, np.array([foot_x, foot_y])


def best_capture_configuration(
    vm: VirtualManipulator,
    base_attitude: float,
    point: np.ndarray,
    velocity: np.ndarray,
    elbow_sign: float,
    joint_min: tuple[float, float],
    joint_max: tuple[float, float],
    n_points: int = CHORD_POINTS,
    earliest_s: float = 0.0,
    prefer: np.ndarray | None = None,
    admissible: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, float, float, int] | None:
    """Θ_bst over the chord of the line with the CWS at ``base_attitude`` (eqs 29–34).

    The chord P1P2 is split into ``n_points`` points; those the target reaches
    before ``earliest_s`` seconds from now, those whose inverse kinematics (on
    the arm's current branch, ``elbow_sign``) is out of reach or outside the
    joint limits are dropped (eqs 30–31); the most dexterous one, D =
    1/cond(Ĵ_m2), is kept (eq 34).  D depends on θ2 alone, so two chord points
    (where the chord crosses the circle of best reach) tie; among the points
    within ``TIE_BAND`` of the best D, the one closest in joint space to
    ``prefer`` (the previous Θ_bst, else the current Θ) is kept, so that
    sensor noise cannot make the plan flip between them.  ``admissible(θ1, θ2,
    s)`` may drop more points (the expert drops those whose arm would stand in
    the target's way).  Returns (Θ_bst, p_bst, D, time to p_bst (s),
    N') or None when no chord point is feasible.

    With no ``admissible`` it is one compiled call (:func:`~baselines.chord.best_unchecked_capture`);
    else :func:`chord_candidates` then :meth:`ChordCandidates.best`; a caller that asks
    several questions of the same chord (the expert: with and without ``earliest_s``) builds the
    candidates once.
    """
    if admissible is None:  # one question, no check: in one compiled call
        args = (vm, base_attitude, point, velocity, elbow_sign, joint_min, joint_max, n_points, earliest_s, prefer)
        return best_unchecked_capture(*args)
    candidates = chord_candidates(vm, base_attitude, point, velocity, elbow_sign, joint_min, joint_max, n_points)
    if candidates is None:
        return None
    return candidates.best(earliest_s, prefer, candidates.memo(admissible))


def end_effector_velocity(
    target_rel: np.ndarray, target_velocity: np.ndarray, t_left: float, gain: float
) -> np.ndarray:
    """v_ed = K_p·Δp/t_left + K_t·v_t (eq 36) with both gains the ramped ``gain`` (eqs 37–38)."""
    (dx, dy), (vx, vy) = target_rel.tolist(), target_velocity.tolist()  # per axis: the same operations, fewer calls
    return np.array([gain * (dx / t_left + vx), gain * (dy / t_left + vy)])


def base_rate(attitude_goal: float, attitude: float, t_left: float, gain: float) -> float:
    """ω0d = K_b·(θ0_bst − θ0)/t_left (eq 39), the error taken the short way round."""
    return gain * wrap_angle(attitude_goal - attitude) / t_left


def damped_reciprocal_damping(k_s: float) -> float:
    """λ_s: zero outside the singular band, rising smoothly to ``SINGULARITY_DAMPING`` at k_s = 0.

    The rule of Nakamura & Hanafusa (1986), the paper's ref. [20] family:
    λ² = λ0²·(1 − (k_s/ε)²) inside |k_s| < ε.
    """
    if abs(k_s) >= SINGULARITY_BAND:
        return 0.0
    return SINGULARITY_DAMPING * math.sqrt(1.0 - (k_s / SINGULARITY_BAND) ** 2)


def joint_rates(
    vm: VirtualManipulator,
    base_attitude: float,
    joint_angles: np.ndarray,
    v_ed: np.ndarray,
    omega0_d: float,
) -> np.ndarray:
    """Θ̇d = (⁰Ĵ_m2)⁻¹_damped·[⁰v_ed − ⁰Ĵ_b2·ω0d] (eqs 42–46, 50 with the errata fixed).

    Ĵ_b2 = [−p_e,y, p_e,x] with p_e from eq 14, and the damped reciprocal of
    :func:`damped_reciprocal_damping` applied to ``vm.base_frame_inverse_factors``' matrix, in one compiled
    call (:func:`baselines.decision_kernels.virtual_joint_rates`).
    """
    (t1, t2), (v_x, v_y) = np.asarray(joint_angles, dtype=float).tolist(), np.asarray(v_ed, dtype=float).tolist()
    rates = decision_kernels.virtual_joint_rates(
        vm.b0_hat, vm.L1_hat, vm.L2_hat, float(base_attitude), t1, t2, v_x, v_y, float(omega0_d),
        SINGULARITY_BAND, SINGULARITY_DAMPING,
    )  # fmt: skip
    return np.array(rates)


def limit_joint_rates(rates: np.ndarray, rate_max: float, h_theta: np.ndarray, momentum_max: float) -> np.ndarray:
    """Scale Θ̇d down to Θ̇_Limit = min(Θ̇_max, L_max/‖H_Θ‖) when larger (eqs 47–51)."""
    (r1, r2), (h1, h2) = np.asarray(rates, dtype=float).tolist(), np.asarray(h_theta, dtype=float).tolist()
    return np.array(decision_kernels.limited_joint_rates(r1, r2, float(rate_max), h1, h2, float(momentum_max)))
