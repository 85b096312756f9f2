"""Sampled clearance tests, decided from the few samples that can decide them (our additions' geometry).

* :func:`arm_clears_path` — whether a capture configuration's arm stays clear of the target's
  incoming path, sampled every ``sample_m`` along it;
* :func:`samples_within_circle` — whether a sampled line comes within a circle (the capture case).

Both distances are convex along the line, so the samples around the continuous nearest point
decide; a sample within :data:`EDGE_MARGIN_M` of the threshold sends the question to the plain
computation over every sample, so the verdicts are exactly those of measuring every sample.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from spacecapture_env.dynamics import FreeFloatingModel

from . import kernels

EDGE_MARGIN_M = 1e-9  # a sampled distance this near a threshold is measured the long way (exactly as before)


@njit(cache=True, error_model="numpy")
def _samples_within(
    p0: float, p1: float, v0: float, v1: float, c0: float, c1: float, radius: float, n: int, step: float
) -> int:
    """:func:`samples_within_circle` compiled: 1 within, 0 not, ``kernels.UNSURE`` for None.

    Its ``math.hypot`` is libm's, which may differ from CPython's in the last bit; a distance that near
    the radius is within :data:`EDGE_MARGIN_M` of it and handed back, so the verdicts are the same.
    """
    a = v0 * v0 + v1 * v1
    if not a > 1e-12:
        return kernels.UNSURE
    r0, r1 = p0 - c0, p1 - c1
    k_real = -(r0 * v0 + r1 * v1) / a / step
    k = 0 if k_real <= 0.0 else (n - 1 if k_real >= n - 1 else math.floor(k_real))
    nearest = math.inf
    for j in (k, k + 1 if k < n - 1 else k):
        t = j * step
        gap = math.hypot(r0 + t * v0, r1 + t * v1)
        if gap < nearest:
            nearest = gap
    if abs(nearest - radius) <= EDGE_MARGIN_M:
        return kernels.UNSURE
    return 1 if nearest < radius else 0


def samples_within_circle(
    p0: float, p1: float, v0: float, v1: float, c0: float, c1: float, radius: float, n: int, step: float
) -> bool | None:
    """Whether any point p + k·step·v, k = 0 … n − 1, lies within ``radius`` of c (m).

    The distance is convex along the line, so the samples around the closest approach decide; None
    when the nearest is within :data:`EDGE_MARGIN_M` of the circle (or the line barely moves): then
    the caller tests every sample.
    """
    inside = _samples_within(p0, p1, v0, v1, c0, c1, radius, n, step)
    return None if inside == kernels.UNSURE else bool(inside)


CASES = "ABCD"  # capture_case's answers, by index


@njit(cache=True, error_model="numpy")
def capture_case(
    p0: float, p1: float, v0: float, v1: float, attitude: float, b0: float, radii: tuple[float, float, float],
    n: int, step: float,
) -> int:  # fmt: skip
    """Index in :data:`CASES` of the sampled line p + k·step·v, k < n (paper Fig. 3), or ``kernels.UNSURE``.

    A: within the GWS; B: the CWS at ``attitude`` (centre b̂0·u(θ0)); C: the RWS (``radii``: theirs, m);
    D: none.  UNSURE: a test :func:`samples_within_circle` hands back (a sample at a workspace's edge).
    """
    centres = ((0.0, 0.0), (b0 * math.cos(attitude), b0 * math.sin(attitude)), (0.0, 0.0))
    for case in range(3):
        inside = _samples_within(p0, p1, v0, v1, centres[case][0], centres[case][1], radii[case], n, step)
        if inside != 0:
            return inside if inside == kernels.UNSURE else case
    return 3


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
    ``path_start`` along the unit ``path_direction``); the path is tested at the samples s = k·``sample_m``
    (k = 0, 1, …) short of ``capture_s[i] − clearance − gripper_length`` (nearer samples are the
    gripper's business).

    The distance from the path point at s to a link is convex in s, so over the samples it is least at
    one of those around the least distance's s (the link's crossing of the path, or its end nearest the
    path): only a few samples per link are measured, not the whole path.
    """
    weights = np.array(_arm_point_weights(model, gripper_length))
    dx, dy = float(path_direction[0]), float(path_direction[1])
    sx, sy = float(path_start[0]), float(path_start[1])
    # In the path's frame (along it from its start, across it) a point Σ_k W[j, k]·u(φ_k) is
    # Σ_k W[j, k]·(cos, sin)(φ_k − heading) less the start's own coordinates.
    heading = math.atan2(dy, dx)
    verdicts, unsure_count = kernels.arm_path_verdicts(
        weights,
        float(base_attitude) - heading,
        sx * dx + sy * dy,
        sy * dx - sx * dy,
        np.asarray(t1, dtype=float),
        np.asarray(t2, dtype=float),
        np.asarray(capture_s, dtype=float),
        float(clearance),
        float(gripper_length),
        float(sample_m),
        EDGE_MARGIN_M,
    )
    if not unsure_count:
        return verdicts == 1
    # A sample within EDGE_MARGIN_M of the clearance: those candidates measured at every sample, as before.
    clear = verdicts == 1
    index = np.flatnonzero(verdicts == kernels.UNSURE)
    clear[index] = _arm_clears_path_every_sample(
        model,
        base_attitude,
        t1[index],
        t2[index],
        capture_s[index],
        path_start,
        path_direction,
        clearance,
        gripper_length,
        sample_m,
    )
    return clear


def _arm_clears_path_every_sample(
    model: FreeFloatingModel,
    base_attitude: float,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    path_start: np.ndarray,
    path_direction: np.ndarray,
    clearance: float,
    gripper_length: float,
    sample_m: float,
) -> np.ndarray:
    """:func:`arm_clears_path` measured at every path sample (its reference, and its fallback at the edge)."""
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


_ARM_WEIGHTS: dict[int, tuple[FreeFloatingModel, float, tuple[tuple[float, float, float], ...]]] = {}


def _arm_point_weights(model: FreeFloatingModel, gripper_length: float) -> tuple[tuple[float, float, float], ...]:
    """W (3×3): joint 1, joint 2 and the wrist (where the gripper begins) are Σ_k W[j, k]·u(φ_k) (m)."""
    entry = _ARM_WEIGHTS.get(id(model))
    if entry is not None and entry[0] is model and entry[1] == gripper_length:
        return entry[2]
    p = model.params
    weights = model.com_coeffs.copy()
    weights[0, 0] += p.base_to_joint1
    weights[1, 1] += p.com_to_next[0]
    weights[2, 2] += p.com_to_next[1] - gripper_length
    rows = tuple(tuple(row) for row in weights.tolist())
    if len(_ARM_WEIGHTS) > 64:
        _ARM_WEIGHTS.clear()
    _ARM_WEIGHTS[id(model)] = (model, gripper_length, rows)
    return rows


def _point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (n×K) from each of K points to each of n segments a[i]–b[i]."""
    ab = b - a  # n×2
    rel = points[None, :, :] - a[:, None, :]  # n×K×2
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    u = np.clip(np.einsum("ikj,ij->ik", rel, ab) / denom[:, None], 0.0, 1.0)
    closest = a[:, None, :] + u[..., None] * ab[:, None, :]
    return np.linalg.norm(points[None, :, :] - closest, axis=2)
