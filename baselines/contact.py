"""Time to contact along the predicted path: when the target would reach the base or an arm link (our addition).

The paper picks the capture point by dexterity alone (eq 34).  When the target's
line crosses the guaranteed workspace (Case A) it can reach the base box or the
arm before it reaches that point.  These functions predict, for candidate
capture configurations, whether the target would touch the robot while the arm
moves there and waits: the target runs along its predicted line p + v·t, the
joints go straight in joint space from Θ to Θ_bst in the arm's travel time,
and the base turns linearly from θ0 to θ0_bst by the capture time.  Positions
come from the free-floating model (CoM fixed at the origin).
"""

from __future__ import annotations

import math

import numpy as np

from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.params import RobotParams

from . import kernels
from .clearance import EDGE_MARGIN_M, _arm_point_weights, _point_segment_distances

CONTACT_SAMPLE_M = 0.05  # target travel between two contact tests (m)
MAX_CONTACT_SAMPLES = 2000  # bounds the cost of one test of a slow target
REACH_MARGIN_M = 1e-6  # a sample this much beyond the robot's reach plus the clearance is not measured


def robot_outline(
    model: FreeFloatingModel, params: RobotParams, attitude: np.ndarray, t1: np.ndarray, t2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(base centre, joint 1, joint 2, wrist) positions (m, shape (..., 2)) of configurations (rad, any shape).

    The wrist is where link 2's gripper begins: the gripper may touch the target, the rest may not.
    """
    phi = np.stack(np.broadcast_arrays(attitude, attitude + t1, attitude + t1 + t2), axis=-1)  # (..., 3)
    u = np.stack([np.cos(phi), np.sin(phi)], axis=-1)  # (..., 3, 2)
    com = np.einsum("ik,...kj->...ij", model.com_coeffs, u)  # body CoMs (..., 3, 2)
    base = com[..., 0, :]
    joint1 = base + params.base_to_joint1 * u[..., 0, :]
    joint2 = com[..., 1, :] + params.com_to_next[0] * u[..., 1, :]
    wrist = com[..., 2, :] + (params.com_to_next[1] - params.gripper_length) * u[..., 2, :]
    return base, joint1, joint2, wrist


def wrist_clears_path_end(
    model: FreeFloatingModel,
    params: RobotParams,
    attitude: float,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    path_start: np.ndarray,
    direction: np.ndarray,
    clearance: float,
    stretch_m: float,
) -> np.ndarray:
    """Mask of configurations whose wrist stays ``clearance`` (m) from the path's stretch before its capture point.

    Candidate i captures at path parameter ``capture_s[i]`` (m from ``path_start`` along the unit
    ``direction``); the stretch is [capture_s[i] − ``stretch_m``, capture_s[i]], cut at the path's start.
    The wrist comes from the links' weights, in a compiled loop (:mod:`baselines.kernels`); a gap within
    :data:`~baselines.clearance.EDGE_MARGIN_M` of the clearance sends the question to
    :func:`_wrist_clears_path_end_by_outline` (the reference), so the verdicts are exactly its own.
    """
    w20, w21, w22 = _arm_point_weights(model, params.gripper_length)[2]
    verdicts, decided = kernels.wrist_path_end_verdicts(
        w20,
        w21,
        w22,
        float(attitude),
        float(path_start[0]),
        float(path_start[1]),
        float(direction[0]),
        float(direction[1]),
        np.asarray(t1, dtype=float),
        np.asarray(t2, dtype=float),
        np.asarray(capture_s, dtype=float),
        float(clearance),
        float(stretch_m),
        EDGE_MARGIN_M,
    )
    if not decided:
        args = (model, params, attitude, t1, t2, capture_s, path_start, direction, clearance, stretch_m)
        return _wrist_clears_path_end_by_outline(*args)
    return verdicts == 1


def _wrist_clears_path_end_by_outline(
    model: FreeFloatingModel,
    params: RobotParams,
    attitude: float,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    path_start: np.ndarray,
    direction: np.ndarray,
    clearance: float,
    stretch_m: float,
) -> np.ndarray:
    """:func:`wrist_clears_path_end` with the wrist of :func:`robot_outline` (its reference, and its fallback)."""
    wrist = robot_outline(model, params, np.full(len(t1), attitude), t1, t2)[3]
    along = (wrist - path_start) @ direction  # m along the path from its predicted start
    across = (wrist - path_start) @ np.array([-direction[1], direction[0]])
    nearest = np.clip(along, np.maximum(capture_s - stretch_m, 0.0), capture_s)
    return np.hypot(along - nearest, across) > clearance


def box_distances(points: np.ndarray, centres: np.ndarray, attitudes: np.ndarray, half_size: float) -> np.ndarray:
    """Distance (m) from each point to the square base box of that row's centre and attitude (0 inside)."""
    rel = points - centres
    c, s = np.cos(attitudes), np.sin(attitudes)
    local = np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], axis=-1)
    outside = np.maximum(np.abs(local) - half_size, 0.0)
    return np.linalg.norm(outside, axis=-1)


def contact_free_capture(
    model: FreeFloatingModel,
    params: RobotParams,
    attitude_now: float,
    attitude_goal: float,
    joints_now: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    path_start: np.ndarray,
    velocity: np.ndarray,
    arm_travel_s: np.ndarray,
    clearance: float,
) -> np.ndarray:
    """Mask of candidates i whose capture at path parameter ``capture_s[i]`` (m) comes before any contact.

    Candidate i moves the joints from ``joints_now`` to (t1[i], t2[i]) in ``arm_travel_s[i]`` seconds and
    holds them; the base turns from ``attitude_now`` to ``attitude_goal`` (rad) by the capture time.  The
    target (at ``path_start``, moving at ``velocity``) must stay ``clearance`` (m, surface to axis) from the
    base box and from links 1 and 2 (less the gripper) until it is within ``clearance + gripper_length`` of
    the capture point, where the gripper takes it.

    The verdicts are those of :func:`_contact_free_capture_every_sample`, found with less work: samples
    beyond the robot's reach are skipped, the rest are measured with the links' own directions and
    lengths, and a candidate with a distance within :data:`~baselines.clearance.EDGE_MARGIN_M` of the
    clearance is measured the plain way.
    """
    speed = math.sqrt(float(velocity @ velocity))  # = np.linalg.norm (the same dot product)
    n = len(t1)
    if speed <= 0.0 or n == 0:
        return np.zeros(n, bool)
    reach, weights, lengths = _outline_weights(model, params)
    (vx, vy), (px, py), (j0, j1) = velocity.tolist(), path_start.tolist(), joints_now.tolist()
    verdicts, decided = kernels.contact_verdicts(
        speed, vx, vy, px, py, float(attitude_now), float(attitude_goal), j0, j1,
        np.asarray(t1, dtype=float), np.asarray(t2, dtype=float), np.asarray(capture_s, dtype=float),
        np.asarray(arm_travel_s, dtype=float), float(clearance), params.gripper_length,
        reach + clearance + REACH_MARGIN_M, weights, lengths, params.base_half_size, CONTACT_SAMPLE_M,
        MAX_CONTACT_SAMPLES, EDGE_MARGIN_M,
    )  # fmt: skip
    if not decided:
        # A NaN or an infinity, or a distance too near the clearance to call: the plain computation decides.
        plain = (model, params, attitude_now, attitude_goal, joints_now, t1, t2, capture_s, path_start, velocity)
        return _contact_free_capture_every_sample(*plain, arm_travel_s, clearance)
    return verdicts == 1


_OUTLINE: dict[int, tuple[FreeFloatingModel, RobotParams, tuple[float, np.ndarray, np.ndarray]]] = {}


def _outline_weights(model: FreeFloatingModel, params: RobotParams) -> tuple[float, np.ndarray, np.ndarray]:
    """(reach (m), W (3×3), link lengths (2, m)): base centre, joint 1, joint 2 are Σ_k W[j, k]·u(φ_k).

    ``reach`` bounds the distance from the CoM of every point of the base box and of links 1–2 (less the
    gripper) in any configuration; link 1 runs from joint 1 along u(φ1), link 2 from joint 2 along u(φ2).
    """
    entry = _OUTLINE.get(id(model))
    if entry is not None and entry[0] is model and entry[1] is params:
        return entry[2]
    com = np.asarray(model.com_coeffs, dtype=float)  # base centre, link 1 CoM, link 2 CoM
    weights = np.stack([com[0], com[0], com[1]])
    weights[1, 0] += params.base_to_joint1
    weights[2, 1] += params.com_to_next[0]
    wrist = com[2].copy()
    wrist[2] += params.com_to_next[1] - params.gripper_length
    bounds = np.abs(np.vstack([weights, wrist])).sum(axis=1)  # |Σ_k W[j, k]·u(φ_k)| ≤ Σ_k |W[j, k]|
    reach = float(max(bounds[0] + math.sqrt(2.0) * params.base_half_size, *bounds[1:]))
    lengths = np.array([params.joint_to_com[0] + params.com_to_next[0], params.joint_to_com[1] + params.com_to_next[1]])
    lengths[1] -= params.gripper_length
    if len(_OUTLINE) > 64:
        _OUTLINE.clear()
    _OUTLINE[id(model)] = (model, params, (reach, weights, lengths))
    return _OUTLINE[id(model)][2]


def _contact_free_capture_every_sample(
    model: FreeFloatingModel,
    params: RobotParams,
    attitude_now: float,
    attitude_goal: float,
    joints_now: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    path_start: np.ndarray,
    velocity: np.ndarray,
    arm_travel_s: np.ndarray,
    clearance: float,
) -> np.ndarray:
    """:func:`contact_free_capture` on every sample by the plain formulas (its reference, and its fallback)."""
    speed = float(np.linalg.norm(velocity))
    n = len(t1)
    if speed <= 0.0 or n == 0:
        return np.zeros(n, bool)
    step_s = CONTACT_SAMPLE_M / speed
    horizon = max(float(np.max(capture_s)) / speed, 0.0)
    times = np.arange(0.0, horizon + step_s, step_s)[:MAX_CONTACT_SAMPLES]  # K
    capture_t = capture_s / speed  # n
    arm_frac = np.clip(times[None, :] / np.maximum(arm_travel_s, 1e-9)[:, None], 0.0, 1.0)  # n×K
    base_frac = np.clip(times[None, :] / np.maximum(capture_t, 1e-9)[:, None], 0.0, 1.0)
    theta1 = joints_now[0] + arm_frac * (t1 - joints_now[0])[:, None]
    theta2 = joints_now[1] + arm_frac * (t2 - joints_now[1])[:, None]
    attitude = attitude_now + base_frac * (attitude_goal - attitude_now)
    base, joint1, joint2, wrist = robot_outline(model, params, attitude, theta1, theta2)  # n×K×2
    target = path_start[None, :] + times[:, None] * velocity[None, :]  # K×2
    tested = times[None, :] * speed < (capture_s - clearance - params.gripper_length)[:, None]  # n×K
    near = box_distances(target[None, :, :], base, attitude, params.base_half_size) <= clearance
    for a, b in ((joint1, joint2), (joint2, wrist)):
        near |= _segment_distances(target, a, b) <= clearance
    return ~np.any(near & tested, axis=1)


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (n×K) from point k to the segment a[i, k]–b[i, k] (the segment moves with time)."""
    ab = b - a
    rel = points[None, :, :] - a
    denom = np.maximum(np.einsum("ikj,ikj->ik", ab, ab), 1e-12)
    u = np.clip(np.einsum("ikj,ikj->ik", rel, ab) / denom, 0.0, 1.0)
    return np.linalg.norm(rel - u[..., None] * ab, axis=-1)


def evasion_configuration(
    model: FreeFloatingModel,
    params: RobotParams,
    attitude: float,
    path_start: np.ndarray,
    velocity: np.ndarray,
    horizon_s: float,
    joint_min: tuple[float, float],
    joint_max: tuple[float, float],
    grid_step: float,
) -> tuple[np.ndarray, float]:
    """The in-limit joint configuration whose links stay farthest from the path over ``horizon_s`` (s).

    Returns (Θ_evade (rad), its least link-to-path distance (m)); the grid spans the joint limits in
    ``grid_step`` (rad).  The base cannot leave the path, only turn: it stays on its plan.
    """
    g1 = np.arange(joint_min[0], joint_max[0] + 1e-9, grid_step)
    g2 = np.arange(joint_min[1], joint_max[1] + 1e-9, grid_step)
    t1, t2 = (a.ravel() for a in np.meshgrid(g1, g2, indexing="ij"))
    speed = float(np.linalg.norm(velocity))
    step_s = CONTACT_SAMPLE_M / max(speed, 1e-9)
    times = np.arange(0.0, max(horizon_s, 0.0) + step_s, step_s)[:MAX_CONTACT_SAMPLES]
    target = path_start[None, :] + times[:, None] * velocity[None, :]
    _, joint1, joint2, wrist = robot_outline(model, params, np.full(len(t1), attitude), t1, t2)
    gap = np.minimum(
        _point_segment_distances(target, joint1, joint2), _point_segment_distances(target, joint2, wrist)
    ).min(axis=1)
    best = int(np.argmax(gap))
    return np.array([t1[best], t2[best]]), float(gap[best])
