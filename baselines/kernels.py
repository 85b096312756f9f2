"""The expert's inner loops, compiled (numba): the chord grid and search, the clearance tests, the mass matrix.

Each kernel does, per element, what the numpy or scalar Python code it replaced did: the chord grid
in the same order of floating-point operations (bit for bit where numpy's sin, cos, arccos and arctan2
are libm's, as numba's are); the three clearance tests within far less than
:data:`~baselines.clearance.EDGE_MARGIN_M` (a distance that near its threshold is handed back to the
plain computation, so every verdict stays that of measuring every sample); the mass matrix and the
wheel's feed-forward to rounding.  A decision asks the clearance tests of up to 100 chord points:
compiled, each is one call, not tens of numpy ones (README, "The full scripted benchmark").

``error_model="numpy"``: a division by zero gives inf or NaN as in numpy, not an exception.
``cache=True`` keeps the machine code beside this file (``__pycache__``), so a new process loads it
instead of compiling again (a new checkout's first run compiles these and the decision kernels, ≈ 35 s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

UNSURE = -1  # a verdict too near its threshold to call here: the caller measures it the plain way
_TWO_PI = 2.0 * np.pi


@njit(cache=True, error_model="numpy")
def chord_grid(
    s_lo: float,
    s_hi: float,
    n: int,
    shrink: float,
    d_x: float,
    d_y: float,
    p_x: float,
    p_y: float,
    centre_x: float,
    centre_y: float,
    l1: float,
    l2: float,
    base_attitude: float,
    elbow_down: bool,
    t1_min: float,
    t1_max: float,
    t2_min: float,
    t2_max: float,
    test_t2_min: bool,
    test_t2_max: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(s, points (n×2), θ1, θ2, ok, D) of ``chord.chord_candidates``, by its operations.

    s is ``np.linspace`` of the shrunk chord; the inverse kinematics and D are those of
    ``VirtualManipulator.inverse_kinematics_batch`` and ``dexterity_batch``.
    """
    mid = 0.5 * (s_lo + s_hi)
    start = mid - shrink * (mid - s_lo)
    stop = mid + shrink * (s_hi - mid)
    s = np.empty(n)
    points = np.empty((n, 2))
    t1 = np.empty(n)
    t2 = np.empty(n)
    ok = np.empty(n, np.bool_)
    dexterity = np.empty(n)
    delta = stop - start
    step = delta / (n - 1) if n > 1 else 0.0
    l1l1, l2l2, twice = l1 * l1, l2 * l2, 2.0 * l1 * l2
    frob_k, frob_c, det_k = twice, l1 * l1 + 2.0 * l2 * l2, l1 * l2  # D of eqs 32–33 from sin θ2, cos θ2
    for i in range(n):
        if n == 1:  # np.linspace(start, stop, 1) is [start]
            value = start
        elif step == 0.0:  # np.linspace's own two ways
            value = float(i) / (n - 1) * delta + start
        else:
            value = float(i) * step + start
        if i == n - 1 and n > 1:
            value = stop
        s[i] = value
        x = value * d_x + p_x
        y = value * d_y + p_y
        points[i, 0], points[i, 1] = x, y
        rel_x, rel_y = x - centre_x, y - centre_y
        c2 = (rel_x * rel_x + rel_y * rel_y - l1l1 - l2l2) / twice
        reachable = abs(c2) <= 1.0
        angle2 = math.acos(min(max(c2, -1.0), 1.0))
        if elbow_down:
            angle2 = -angle2
        sin2, cos2 = math.sin(angle2), math.cos(angle2)
        phi = math.atan2(rel_y, rel_x) - math.atan2(l2 * sin2, l1 + l2 * cos2) - base_attitude + np.pi
        angle1 = phi % _TWO_PI - np.pi
        within = angle1 >= t1_min and angle1 <= t1_max
        if test_t2_min:
            within = within and angle2 >= t2_min
        if test_t2_max:
            within = within and angle2 <= t2_max
        t1[i], t2[i] = angle1, angle2
        ok[i] = reachable and within
        frob = frob_k * cos2 + frob_c
        det = det_k * sin2
        root = math.sqrt(max(frob * frob - 4.0 * det * det, 0.0))
        dexterity[i] = math.sqrt(max(frob - root, 0.0) / (frob + root))
    return s, points, t1, t2, ok, dexterity


NO_POINT = -2  # best_unchecked: no chord point is feasible


@njit(cache=True, error_model="numpy")
def first_reached(s: np.ndarray, reach_s: float) -> int:
    """The first point with s ≥ ``reach_s`` (as bisect_left; len(s): none); UNSURE: not ascending at its ends."""
    n = s.shape[0]
    if n >= 2 and not (s[1] >= s[0] and s[n - 1] >= s[n - 2]):
        return UNSURE
    for i in range(n):
        if s[i] >= reach_s:
            return i
    return n


@njit(cache=True, error_model="numpy")
def best_unchecked(
    s: np.ndarray,
    ok: np.ndarray,
    dexterity: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    reach_s: float,
    has_prefer: bool,
    prefer_1: float,
    prefer_2: float,
    tie_band: float,
    unsure_gap: float,
) -> tuple[int, int]:
    """(chosen index, feasible points) of ``ChordCandidates.best`` with no admissibility check.

    Feasible: reachable, from the first point with s ≥ ``reach_s`` (m) on.  The most dexterous (first
    of equals), or the one nearest the preferred (θ1, θ2) among those within ``tie_band`` of its D.
    ``UNSURE``: two gaps within ``unsure_gap`` (relative), or a grid not ascending (the caller's search
    decides: its ``math.hypot`` is not libm's); ``NO_POINT``: nothing feasible.
    """
    n, first = s.shape[0], first_reached(s, reach_s)
    if first == UNSURE:
        return UNSURE, 0
    feasible, top, best = 0, 0.0, -1
    for i in range(first, n):
        if ok[i]:
            feasible += 1
            if best < 0 or dexterity[i] > top:
                top, best = dexterity[i], i
    if feasible == 0:
        return NO_POINT, 0
    if not has_prefer:
        return best, feasible
    threshold = (1.0 - tie_band) * top
    only, nearest, gap_1, gap_2, near = -1, -1, math.inf, math.inf, 0
    for i in range(first, n):
        if ok[i] and dexterity[i] >= threshold:
            near += 1
            only = i
            gap = math.hypot(t1[i] - prefer_1, t2[i] - prefer_2)
            if gap < gap_1:
                nearest, gap_1, gap_2 = i, gap, gap_1
            elif gap < gap_2:
                gap_2 = gap
    if near == 1:
        return only, feasible
    if nearest < 0 or not gap_2 - gap_1 > unsure_gap * (1.0 + gap_1):  # NaN gaps included
        return UNSURE, feasible
    return nearest, feasible


@njit(cache=True, error_model="numpy")
def arm_path_verdicts(
    weights: np.ndarray,
    a0: float,
    start_s: float,
    start_h: float,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    clearance: float,
    gripper_length: float,
    sample_m: float,
    edge_margin: float,
) -> tuple[np.ndarray, int]:
    """(per candidate 1: the arm clears the incoming path, 0: it does not, or UNSURE; how many are UNSURE).

    ``clearance.arm_clears_path``'s test.

    ``weights``: W (3×3) of joint 1, joint 2 and the wrist; ``a0``: the base attitude less the path's
    heading; (``start_s``, ``start_h``): the path's start in the path's frame.
    """
    n = len(t1)
    out = np.ones(n, np.int8)
    unsure = 0
    c0, s0 = math.cos(a0), math.sin(a0)
    far = clearance + edge_margin
    for row in range(n):
        limit = capture_s[row] - clearance - gripper_length
        if not limit > 0.0:
            continue
        last = math.ceil(limit / sample_m) - 1
        if last * sample_m >= limit:
            last -= 1
        if (last + 1) * sample_m < limit:
            last += 1
        a1 = a0 + t1[row]
        a2 = a1 + t2[row]
        c1, s1, c2, s2 = math.cos(a1), math.sin(a1), math.cos(a2), math.sin(a2)
        ends = np.empty(6)  # joint 1, joint 2, wrist: (along, across) each
        for j in range(3):
            ends[2 * j] = weights[j, 0] * c0 - start_s + weights[j, 1] * c1 + weights[j, 2] * c2
            ends[2 * j + 1] = weights[j, 0] * s0 - start_h + weights[j, 1] * s1 + weights[j, 2] * s2
        verdict = 1
        for k in (0, 2):  # link 1 (joint 1 – joint 2), link 2 (joint 2 – wrist)
            a_s, a_h, b_s, b_h = ends[k], ends[k + 1], ends[k + 2], ends[k + 3]
            dh = a_h - b_h
            if a_h * b_h <= 0.0 and dh != 0.0:
                s_near = a_s + (b_s - a_s) * (a_h / dh)  # where the link crosses the path's line
            else:
                if abs(a_h) > far and abs(b_h) > far:
                    continue  # the whole link stays off the path's line
                s_near = a_s if abs(a_h) <= abs(b_h) else b_s
            jf = s_near / sample_m
            j = 0 if jf <= 0.0 else (last if jf >= last else math.floor(jf))
            ab_s, ab_h = b_s - a_s, b_h - a_h
            denom = max(ab_s * ab_s + ab_h * ab_h, 1e-12)
            nearest = math.inf
            for sample in (j, j + 1 if j < last else j):  # the samples around the nearest point
                rel_s = sample * sample_m - a_s
                u = min(max((rel_s * ab_s - a_h * ab_h) / denom, 0.0), 1.0)
                nearest = min(nearest, math.hypot(rel_s - u * ab_s, -a_h - u * ab_h))
            if abs(nearest - clearance) <= edge_margin:
                verdict = UNSURE
            elif nearest <= clearance:
                verdict = 0
                break
        out[row] = verdict
        unsure += verdict == UNSURE
    return out, unsure


@njit(cache=True, error_model="numpy")
def wrist_path_end_verdicts(
    w20: float,
    w21: float,
    w22: float,
    attitude: float,
    start_x: float,
    start_y: float,
    d_x: float,
    d_y: float,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    clearance: float,
    stretch_m: float,
    edge_margin: float,
) -> tuple[np.ndarray, bool]:
    """(per candidate 1: the wrist clears the path's last ``stretch_m``, else 0; decided).

    ``contact.wrist_clears_path_end``'s test; (``start_x``, ``start_y``): the path's start.  Not
    decided: a gap within ``edge_margin`` of the clearance (the caller measures them the plain way).
    """
    n = len(t1)
    out = np.empty(n, np.int8)
    c0, s0 = math.cos(attitude), math.sin(attitude)
    base_x, base_y = w20 * c0 - start_x, w20 * s0 - start_y
    for i in range(n):
        a1 = attitude + t1[i]
        a2 = a1 + t2[i]
        x = base_x + w21 * math.cos(a1) + w22 * math.cos(a2)  # the wrist less the path's start
        y = base_y + w21 * math.sin(a1) + w22 * math.sin(a2)
        along, across = x * d_x + y * d_y, y * d_x - x * d_y
        s = capture_s[i]
        nearest = min(max(along, max(s - stretch_m, 0.0)), s)  # np.clip's order: an empty stretch gives s
        gap = math.hypot(along - nearest, across)
        if abs(gap - clearance) <= edge_margin:
            return out, False
        out[i] = 1 if gap > clearance else 0
    return out, True


@njit(cache=True, error_model="numpy")
def _tested_samples(limit: float, step_s: float, speed: float, samples: int) -> int:
    """How many of the samples k·step_s, k < ``samples``, have k·step_s·speed < ``limit`` (finite)."""
    k = min(max(math.ceil(limit / (step_s * speed)), 0), samples)  # near the answer; then exactly
    while k > 0 and (k - 1) * step_s * speed >= limit:
        k -= 1
    while k < samples and k * step_s * speed < limit:
        k += 1
    return k


@njit(cache=True, error_model="numpy")
def contact_verdicts(
    speed: float,
    v_x: float,
    v_y: float,
    start_x: float,
    start_y: float,
    attitude_now: float,
    attitude_goal: float,
    j0: float,
    j1: float,
    t1: np.ndarray,
    t2: np.ndarray,
    capture_s: np.ndarray,
    arm_travel_s: np.ndarray,
    clearance: float,
    gripper_length: float,
    radius: float,
    weights: np.ndarray,
    lengths: np.ndarray,
    half_size: float,
    sample_m: float,
    max_samples: int,
    edge_margin: float,
) -> tuple[np.ndarray, bool]:
    """(per candidate 1: captured before any contact, else 0; decided) of ``contact.contact_free_capture``.

    ``decided`` is False where a value is not finite or a gap lies within ``edge_margin`` of the
    clearance: the caller then measures every sample the plain way.  ``radius``: the robot's reach plus
    the clearance (and a margin), beyond which a sample touches nothing.
    """
    n = len(t1)
    verdicts = np.ones(n, np.int8)
    finite = True
    for value in (speed, v_x, v_y, start_x, start_y, attitude_now, attitude_goal, j0, j1):
        finite = finite and math.isfinite(value)
    for i in range(n):
        finite = finite and math.isfinite(t1[i]) and math.isfinite(t2[i])
        finite = finite and math.isfinite(capture_s[i]) and math.isfinite(arm_travel_s[i])
    if not finite:
        return verdicts, False
    # The plain computation's samples are times k·step_s, k < K; candidate i tests the first tested[i] of them
    # (reach k·step_s·speed grows with k).  Both counts come from the same floating-point operations.
    step_s = sample_m / speed
    horizon = max(capture_s.max() / speed, 0.0)
    samples = min(math.ceil((horizon + step_s) / step_s), max_samples)  # len(np.arange(...))
    tested = np.empty(n, np.int64)
    for i in range(n):
        tested[i] = _tested_samples(capture_s[i] - clearance - gripper_length, step_s, speed, samples)
    # Only the samples between the line's entry into and exit from the reach circle (one more each side) matter.
    half_b = start_x * v_x + start_y * v_y
    c = start_x * start_x + start_y * start_y - radius * radius
    disc = half_b * half_b - speed * speed * c
    if disc < 0.0:
        return verdicts, True
    root = math.sqrt(disc)
    lo = max(math.floor((-half_b - root) / (speed * speed) / step_s) - 1, 0)
    hi = min(math.ceil((-half_b + root) / (speed * speed) / step_s) + 2, tested.max())
    if hi <= lo:
        return verdicts, True
    turn = attitude_goal - attitude_now
    offsets = np.array([attitude_now, attitude_now + j0, attitude_now + j0 + j1])
    d1 = np.empty(n)
    d12 = np.empty(n)
    arm_durations = np.empty(n)
    base_durations = np.empty(n)
    for i in range(n):
        d1[i] = t1[i] - j0
        d12[i] = d1[i] + t2[i] - j1
        arm_durations[i] = max(arm_travel_s[i], 1e-9)
        base_durations[i] = max(capture_s[i] / speed, 1e-9)
    nearest = contact_nearest(
        lo, hi, tested, step_s, start_x, start_y, v_x, v_y, arm_durations, base_durations, d1, d12, turn,
        offsets, weights, lengths, half_size, clearance - edge_margin,
    )  # fmt: skip
    for i in range(n):
        if abs(nearest[i] - clearance) <= edge_margin:
            return verdicts, False
        verdicts[i] = 1 if nearest[i] > clearance else 0
    return verdicts, True


@njit(cache=True, error_model="numpy")
def contact_nearest(
    lo: int,
    hi: int,
    tested: np.ndarray,
    step_s: float,
    target_x: float,
    target_y: float,
    v_x: float,
    v_y: float,
    arm_durations: np.ndarray,
    base_durations: np.ndarray,
    d1: np.ndarray,
    d12: np.ndarray,
    turn: float,
    offsets: np.ndarray,
    weights: np.ndarray,
    lengths: np.ndarray,
    half_size: float,
    stop_below: float,
) -> np.ndarray:
    """Per candidate i the least gap (m) from the target to the base box and links 1–2.

    The samples are k = lo … min(tested[i], hi) − 1.
    Sample k is time k·``step_s``: the target at (``target_x``, ``target_y``) + t·v; the joints a
    fraction min(t / arm_durations[i], 1) of the way (``d1``, ``d12``: the absolute angles' changes),
    the base min(t / base_durations[i], 1) of ``turn``; ``offsets``: the absolute angles now.
    A candidate stops at its first gap below ``stop_below`` (it is in contact: that gap is returned);
    +inf when no sample is tested.
    """
    n = len(tested)
    nearest = np.full(n, np.inf)
    for i in range(n):
        last = min(tested[i], hi)
        best = np.inf
        for k in range(lo, last):
            t = k * step_s
            px, py = t * v_x + target_x, t * v_y + target_y
            arm = min(t / arm_durations[i], 1.0)
            base = min(t / base_durations[i], 1.0)
            phi0 = base * turn + offsets[0]
            phi1 = arm * d1[i] + base * turn + offsets[1]
            phi2 = arm * d12[i] + base * turn + offsets[2]
            c0, s0 = math.cos(phi0), math.sin(phi0)
            c1, s1 = math.cos(phi1), math.sin(phi1)
            c2, s2 = math.cos(phi2), math.sin(phi2)
            # The base box, in the base's frame: the part of (|x|, |y|) beyond its half size.
            rx = px - (weights[0, 0] * c0 + weights[0, 1] * c1 + weights[0, 2] * c2)
            ry = py - (weights[0, 0] * s0 + weights[0, 1] * s1 + weights[0, 2] * s2)
            bx = max(abs(rx * c0 + ry * s0) - half_size, 0.0)
            by = max(abs(ry * c0 - rx * s0) - half_size, 0.0)
            gap = math.hypot(bx, by)
            # Links 1 and 2 (less the gripper), from joints 1 and 2 along their own directions.
            for j, cj, sj in ((1, c1, s1), (2, c2, s2)):
                rx = px - (weights[j, 0] * c0 + weights[j, 1] * c1 + weights[j, 2] * c2)
                ry = py - (weights[j, 0] * s0 + weights[j, 1] * s1 + weights[j, 2] * s2)
                along = rx * cj + ry * sj
                across = ry * cj - rx * sj
                along -= min(max(along, 0.0), lengths[j - 1])
                gap = min(gap, math.hypot(along, across))
            if gap < best:
                best = gap
                if best < stop_below:
                    break
        nearest[i] = best
    return nearest


@njit(cache=True, error_model="numpy")
def mass_matrices(
    coupling: np.ndarray, body_inertias: np.ndarray, rotor_inertia: float, q0: float, q1: float, q2: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(generalized inertia in q with the wheel locked, M(φ), φ_k − φ_l): ``FreeFloatingModel``'s matrices.

    M(φ)[k, l] = D[k, l]·cos(φ_k − φ_l) plus the bodies' own inertias on its diagonal; in the relative
    angles q (φ = R q, R lower-triangular ones) the locked inertia is Rᵀ M R, whose [a, b] entry is the
    sum of M[k, l] over k ≥ a, l ≥ b (the rotor adds I_w to M[0, 0]).
    """
    phi = np.array([q0, q0 + q1, q0 + q1 + q2])
    diff = np.empty((3, 3))
    mm = np.empty((3, 3))
    for k in range(3):
        for col in range(3):
            diff[k, col] = phi[k] - phi[col]
            mm[k, col] = coupling[k, col] * math.cos(diff[k, col])
        mm[k, k] += body_inertias[k]
    locked = mm.copy()
    locked[0, 0] += rotor_inertia
    relative = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            for k in range(a, 3):
                for col in range(b, 3):
                    relative[a, b] += locked[k, col]
    return relative, mm, diff


@njit(cache=True, error_model="numpy")
def wheel_torques(
    coupling: np.ndarray, diff: np.ndarray, mm: np.ndarray, rates: np.ndarray, joint_torques: np.ndarray, alpha: float
) -> np.ndarray:
    """Wheel torque on the base (N·m) giving base acceleration ``alpha`` for each row [τ1, τ2] of ``joint_torques``.

    ``FreeFloatingModel.wheel_torque_for_base_acceleration`` with M(φ) (``mm``) and φ_k − φ_l (``diff``)
    of :func:`mass_matrices`; ``rates``: the absolute rates φ̇.  Only the first row of M⁻¹ is needed,
    from the cofactors of M's first column.
    """
    centrifugal = np.zeros(3)
    for k in range(3):
        for col in range(3):
            centrifugal[k] += coupling[k, col] * math.sin(diff[k, col]) * (rates[col] * rates[col])
    c0 = mm[1, 1] * mm[2, 2] - mm[1, 2] * mm[2, 1]
    c1 = -(mm[1, 0] * mm[2, 2] - mm[1, 2] * mm[2, 0])
    c2 = mm[1, 0] * mm[2, 1] - mm[1, 1] * mm[2, 0]
    det = mm[0, 0] * c0 + mm[0, 1] * c1 + mm[0, 2] * c2  # M is symmetric: its first row's cofactors serve
    inv0 = np.array([c0 / det, c1 / det, c2 / det])  # first row of M⁻¹ (M symmetric: = first column)
    out = np.empty(len(joint_torques))
    for i in range(len(joint_torques)):
        tau1, tau2 = joint_torques[i, 0], joint_torques[i, 1]
        generalized = (-tau1, tau1 - tau2, tau2)
        free = 0.0
        for k in range(3):
            free += inv0[k] * (generalized[k] - centrifugal[k])
        out[i] = (alpha - free) / inv0[0]
    return out
