"""Coordinated planning (paper §3.2–3.5): rendezvous attitude, capture configuration, rates.

Pure functions of the predicted target line and the measured robot state, so
each step can be checked against hand-computed values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.kinematics import VirtualManipulator, line_chord, wrap_angle

CHORD_POINTS = 100  # N of eq 29 (the paper's value)
RAMP_TIME_S = 2.0  # t_s of eqs 37, 38, 40
T_LEFT_FLOOR_S = 2.0  # t_left never below this: the last approach becomes a 2 s-time-constant tracker
SINGULARITY_BAND = 0.1  # |sin θ2| below which the damped reciprocal engages
SINGULARITY_DAMPING = 0.05  # λ_s at sin θ2 = 0
WHEEL_SAFETY_FACTOR = 1.5  # eq 48: L_max = h_max / 1.5
TIE_BAND = 0.001  # chord points within 0.1 % of the best dexterity count as tied
ADMISSIBLE_BLOCK = 8  # chord points tested at a time against an admissibility check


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
    d = direction / np.linalg.norm(direction)
    foot = point - (point @ d) * d
    return math.atan2(foot[1], foot[0]), foot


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
    """
    speed = float(np.linalg.norm(velocity))
    if speed < 1e-9:
        return None
    chord = line_chord(point, velocity / speed, vm.cws_center(base_attitude), vm.cws_radius)
    if chord is None:
        return None
    s_lo, s_hi = chord
    # The grid spans the whole chord, fixed in space as the target moves along it; points the target
    # reaches before ``earliest_s`` are masked out rather than the grid re-spread over what is left,
    # which would slide every point forward each step.
    shrink = 1.0 - 1e-9  # keep the endpoints strictly inside the CWS (IK of a boundary point is singular)
    mid = 0.5 * (s_lo + s_hi)
    s_values = np.linspace(mid - shrink * (mid - s_lo), mid + shrink * (s_hi - mid), n_points)
    points = point[None, :] + (velocity / speed)[None, :] * s_values[:, None]
    t1, t2, ok = vm.inverse_kinematics_batch(points, base_attitude, elbow_sign)
    ok &= (t1 >= joint_min[0]) & (t1 <= joint_max[0]) & (t2 >= joint_min[1]) & (t2 <= joint_max[1])
    ok &= s_values >= max(earliest_s, 0.0) * speed
    feasible = int(ok.sum())
    if feasible == 0:
        return None
    dex = np.where(ok, vm.dexterity_batch(t2), -1.0)
    if admissible is not None:
        # Test the most dexterous points first, a few at a time: the check is costly, and the first
        # admissible block nearly always holds the answer.
        order = np.argsort(-dex)[:feasible]
        keep = np.zeros(len(dex), bool)
        for start in range(0, feasible, ADMISSIBLE_BLOCK):
            block = order[start : start + ADMISSIBLE_BLOCK]
            keep[block] = admissible(t1[block], t2[block], s_values[block])
            if keep.any():
                break
        if not keep.any():
            return None
        dex = np.where(keep, dex, -1.0)
    i = int(np.argmax(dex))
    if prefer is not None:
        near_best = np.flatnonzero(dex >= (1.0 - TIE_BAND) * dex[i])
        gaps = np.hypot(t1[near_best] - prefer[0], t2[near_best] - prefer[1])
        i = int(near_best[np.argmin(gaps)])
    return np.array([t1[i], t2[i]]), points[i], float(dex[i]), float(s_values[i] / speed), feasible


def end_effector_velocity(
    target_rel: np.ndarray, target_velocity: np.ndarray, t_left: float, gain: float
) -> np.ndarray:
    """v_ed = K_p·Δp/t_left + K_t·v_t (eq 36) with both gains the ramped ``gain`` (eqs 37–38)."""
    return gain * (target_rel / t_left + target_velocity)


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
    """Θ̇d = (⁰Ĵ_m2)⁻¹_damped·[⁰v_ed − ⁰Ĵ_b2·ω0d] (eqs 42–46, 50 with the errata fixed)."""
    j_b, _ = vm.jacobians(base_attitude, joint_angles)
    c, s = math.cos(base_attitude), math.sin(base_attitude)
    inertial = v_ed - j_b * omega0_d
    in_base = np.array([c * inertial[0] + s * inertial[1], -s * inertial[0] + c * inertial[1]])
    inv = vm.base_frame_inverse(joint_angles, damped_reciprocal_damping(math.sin(joint_angles[1])))
    return inv @ in_base


def limit_joint_rates(rates: np.ndarray, rate_max: float, h_theta: np.ndarray, momentum_max: float) -> np.ndarray:
    """Scale Θ̇d down to Θ̇_Limit = min(Θ̇_max, L_max/‖H_Θ‖) when larger (eqs 47–51)."""
    h_norm = float(np.linalg.norm(h_theta))
    limit = min(rate_max, momentum_max / h_norm) if h_norm > 0 else rate_max
    norm = float(np.linalg.norm(rates))
    return rates * (limit / norm) if norm > limit else rates


def arm_clears_path(
    model: FreeFloatingModel,
    base_attitude: float,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    path_start: np.ndarray,
    path_direction: np.ndarray,
    clearance: float,
    gripper_length: float,
    sample_m: float = 0.05,
) -> np.ndarray:
    """Mask of capture configurations whose arm stays ``clearance`` (m) from the target's incoming path.

    Our addition: a capture configuration whose link 1 or link 2 (less its gripper) lies across the
    path the target travels *before* reaching the capture point would be hit first (the env ends such
    an episode as a collision).  Candidate i captures at path parameter ``capture_s[i]`` (m from
    ``path_start`` along the unit ``path_direction``); path samples within ``clearance + gripper_length``
    of it are the gripper's business and not tested.
    """
    n = len(t1)
    phi = np.stack([np.full(n, base_attitude), base_attitude + t1, base_attitude + t1 + t2], axis=1)  # n×3
    ux, uy = np.cos(phi), np.sin(phi)
    com = model.com_coeffs  # r_i = Σ_k C[i,k] u(φ_k)
    p = model.params
    link1 = np.stack([ux @ com[1], uy @ com[1]], axis=1)
    link2 = np.stack([ux @ com[2], uy @ com[2]], axis=1)
    joint1 = np.stack([ux @ com[0], uy @ com[0]], axis=1) + p.base_to_joint1 * np.stack([ux[:, 0], uy[:, 0]], axis=1)
    joint2 = link1 + p.com_to_next[0] * np.stack([ux[:, 1], uy[:, 1]], axis=1)
    wrist = link2 + (p.com_to_next[1] - gripper_length) * np.stack([ux[:, 2], uy[:, 2]], axis=1)
    path_s = np.arange(0.0, max(float(capture_s.max()), 0.0) + sample_m, sample_m)
    points = path_start[None, :] + path_direction[None, :] * path_s[:, None]  # K×2
    tested = path_s[None, :] < (capture_s - clearance - gripper_length)[:, None]  # n×K
    clear = np.ones(n, bool)
    for a, b in ((joint1, joint2), (joint2, wrist)):
        dist = _point_segment_distances(points, a, b)  # n×K
        clear &= np.all((dist > clearance) | ~tested, axis=1)
    return clear


def _point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (n×K) from each of K points to each of n segments a[i]–b[i]."""
    ab = b - a  # n×2
    rel = points[None, :, :] - a[:, None, :]  # n×K×2
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    u = np.clip(np.einsum("ikj,ij->ik", rel, ab) / denom[:, None], 0.0, 1.0)
    closest = a[:, None, :] + u[..., None] * ab[:, None, :]
    return np.linalg.norm(points[None, :, :] - closest, axis=2)
