"""One scripted decision's small arithmetic, compiled (numba): eq 53's torques and the rate limits.

A decision of the classical baselines and of cpc-paper is ≈ 100 µs of Python, spread over a dozen
helpers of a few scalar operations each; each kernel here replaces a run of them with one call.
Every kernel does the Python code's floating-point operations in its order (IEEE ``+ − × ÷``,
``sqrt``, libm's ``cos``/``sin``, no fused multiply-add), so the decisions stay bit for bit those of
the Python code (``tests/test_decision_kernels.py`` holds that code as the reference).  ``min``/``max``
are written as Python's: ``max(a, b)`` is ``b`` only if ``b > a``.

``error_model="numpy"`` and ``cache=True`` as in :mod:`baselines.kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kernels import NO_POINT, best_unchecked, chord_grid, wheel_torques


@njit(cache=True, inline="always")
def _py_max(a: float, b: float) -> float:
    return b if b > a else a


@njit(cache=True, inline="always")
def _py_min(a: float, b: float) -> float:
    return b if b < a else a


@njit(cache=True, inline="always")
def _clip(value: float, bound: float) -> float:
    """``min(max(value, -bound), bound)`` as Python evaluates it."""
    return _py_min(_py_max(value, -bound), bound)


@njit(cache=True, error_model="numpy")
def torque_action(
    relative: np.ndarray,
    mm: np.ndarray,
    diff: np.ndarray,
    coupling: np.ndarray,
    state: np.ndarray,
    planned: np.ndarray,
    omega0_d: float,
    gains: np.ndarray,
    limits: np.ndarray,
    uses_wheel: bool,
    arm_torque_cut: bool,
) -> tuple[np.ndarray, float]:
    """(normalized [wheel, joint 1, joint 2] torques, planned attitude (rad)) of eq 53 with §3.6's torque cut.

    ``relative``, ``mm``, ``diff``: this decision's :func:`baselines.kernels.mass_matrices`;
    ``state``: measured [θ0, ω0, θ1, θ2, θ̇1, θ̇2] (rad, rad/s); ``planned``: Θ̇d (rad/s);
    ``gains``: [k_p, joint time constant (s), k_p0, base time constant (s), decision period (s)];
    ``limits``: [τ1 max, τ2 max, wheel τ max] (N·m).  The joints' PD torques track Θd = Θ + Θ̇d·dt
    (eq 52); the wheel's is the base's PD on θ0d = θ0 + ω0d·dt (eq 41) plus the feed-forward that
    cancels the arm's reaction, the arm's torques cut (``arm_torque_cut``) to what the wheel can cancel.
    Without the wheel (``uses_wheel`` False) the wheel's entry is 0 and the planned attitude NaN.
    """
    joint_kp, joint_time, base_kp, base_time, dt = gains[0], gains[1], gains[2], gains[3], gains[4]
    attitude, rate = state[0], state[1]
    tau = np.empty(2)
    for j in range(2):
        kd = relative[j + 1, j + 1] / joint_time
        joint_d = state[2 + j] + planned[j] * dt  # eq 52
        torque = joint_kp * (joint_d - state[2 + j]) + kd * (planned[j] - state[4 + j])
        tau[j] = _clip(torque, limits[j])
    out = np.empty(3)
    if not uses_wheel:
        out[0] = 0.0
        out[1], out[2] = tau[0] / limits[0], tau[1] / limits[1]
        return out, math.nan
    kd0 = relative[0, 0] / base_time
    attitude_d = attitude + omega0_d * dt  # eq 41
    pd = base_kp * (attitude_d - attitude) + kd0 * (omega0_d - rate)
    w0, w1, w2 = state[1], state[4], state[5]
    rates = np.array([w0, w0 + w1, w0 + w1 + w2])  # φ̇ = R q̇
    torques = np.array([[0.0, 0.0], [tau[0], tau[1]]])
    ff = wheel_torques(coupling, diff, mm, rates, torques, 0.0)  # no planned acceleration fed forward
    ff_none, ff_full = ff[0], ff[1]
    tau_max = limits[2]
    scale = 1.0
    if arm_torque_cut and abs(pd + ff_full) > tau_max:
        # Largest s in [0, 1] with |pd + ff_none + s·(ff_full − ff_none)| ≤ τ_max.
        base, slope = pd + ff_none, ff_full - ff_none
        if abs(base) >= tau_max or slope == 0.0:
            scale = 0.0
        else:
            bound = math.copysign(tau_max, slope)
            scale = _py_min(_py_max((bound - base) / slope, 0.0), 1.0)
    tau_b = pd + ff_none + scale * (ff_full - ff_none)
    out[0] = _clip(tau_b / tau_max, 1.0)
    out[1], out[2] = tau[0] * scale / limits[0], tau[1] * scale / limits[1]
    return out, attitude_d


NO_CHORD = -3  # best_on_chord: the line misses the CWS, or the target is at rest


@njit(cache=True, error_model="numpy")
def chord_on_line(
    b0: float,
    l1: float,
    l2: float,
    base_attitude: float,
    p_x: float,
    p_y: float,
    v_x: float,
    v_y: float,
    elbow_down: bool,
    t1_min: float,
    t1_max: float,
    t2_min: float,
    t2_max: float,
    test_t2_min: bool,
    test_t2_max: bool,
    n: int,
    shrink: float,
) -> tuple[bool, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(found, speed (m/s), s, points, θ1, θ2, ok, D, ranked) of :func:`baselines.chord.chord_candidates`.

    The line p + s·v/|v| against the CWS at ``base_attitude`` (``kinematics.line_chord``'s arithmetic, its
    dot products written out), then :func:`baselines.kernels.chord_grid`; ``ranked``: the feasible points
    by D descending, equal D by index (Python's stable ``sorted(..., reverse=True)``), empty when a D is
    NaN.  Not found (empty arrays): the target is at rest, or the line misses the CWS.
    """
    empty = np.empty(0)
    none = np.empty(0, np.int64)
    speed = math.sqrt(v_x * v_x + v_y * v_y)  # = np.linalg.norm: the same dot product
    if speed < 1e-9:
        return False, speed, empty, np.empty((0, 2)), empty, empty, np.empty(0, np.bool_), empty, none
    d_x, d_y = v_x / speed, v_y / speed
    centre_x, centre_y = b0 * math.cos(base_attitude), b0 * math.sin(base_attitude)
    rel_x, rel_y = p_x - centre_x, p_y - centre_y
    radius = l1 + l2
    a = d_x * d_x + d_y * d_y
    b = rel_x * d_x + rel_y * d_y
    c = (rel_x * rel_x + rel_y * rel_y) - radius * radius
    disc = b * b - a * c
    if a == 0.0 or disc < 0.0:
        return False, speed, empty, np.empty((0, 2)), empty, empty, np.empty(0, np.bool_), empty, none
    root = math.sqrt(disc)
    s, points, t1, t2, ok, dexterity = chord_grid(
        (-b - root) / a, (-b + root) / a, n, shrink, d_x, d_y, p_x, p_y, centre_x, centre_y, l1, l2,
        base_attitude, elbow_down, t1_min, t1_max, t2_min, t2_max, test_t2_min, test_t2_max,
    )  # fmt: skip
    feasible = np.flatnonzero(ok)
    ranked = none
    if not np.isnan(dexterity[feasible]).any():
        ranked = feasible[np.argsort(-dexterity[feasible], kind="mergesort")]
    return True, speed, s, points, t1, t2, ok, dexterity, ranked


@njit(cache=True, error_model="numpy")
def best_on_chord(
    line: tuple,
    reach_s_per_speed: float,
    has_prefer: bool,
    prefer_1: float,
    prefer_2: float,
    tie_band: float,
    unsure_gap: float,
) -> tuple[int, int, float, float, float, float, float, float]:
    """:func:`baselines.chord.chord_candidates` then ``best`` with no admissibility check, in one call.

    ``line``: :func:`chord_on_line`'s arguments; ``reach_s_per_speed``: ``max(earliest_s, 0)`` (s).
    Returns (index or ``NO_CHORD``/``kernels.NO_POINT``/``kernels.UNSURE``, feasible points, θ1, θ2,
    p_x, p_y, D, time to the point (s)); only an index comes with a point.
    """
    found, speed, s, points, t1, t2, ok, dexterity, _ = chord_on_line(*line)
    if not found:
        return NO_CHORD, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    reach_s = reach_s_per_speed * speed
    if reach_s != reach_s:
        return NO_POINT, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # NaN: no point passes the comparison
    i, feasible = best_unchecked(
        s, ok, dexterity, t1, t2, reach_s, has_prefer, prefer_1, prefer_2, tie_band, unsure_gap
    )
    if i < 0:
        return i, feasible, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return i, feasible, t1[i], t2[i], points[i, 0], points[i, 1], dexterity[i], s[i] / speed


# plan_rates' switches, in the order of its ``switches`` array
SWITCHES = (
    "terminal",
    "terminal_integral",
    "arrive_early",
    "base_rate_limit",
    "joint_limit_guard",
    "arm_momentum_slew",
    "generalized_jacobian",
)
# plan_rates' constants, in the order of its ``constants`` array
CONSTANTS = (
    "decision_period_s",
    "joint_rate_max",  # rad/s
    "momentum_max",  # N·m·s, the arm's and the base's share of the wheel
    "wheel_torque",  # N·m, the wheel's torque less the safety factor
    "base_rate_top",  # rad/s, the most ω0d a rate action can ask for (inf in torque mode)
    "terminal_integral_band_m",
    "terminal_integral_s",
    "early_turn_time_s",
    "approach_switch_rad",
    "b0",  # m, b̂0, L̂1, L̂2
    "l1",
    "l2",
    "singularity_band",
    "singularity_damping",
    "jg_damping_squared",  # m²
)


@njit(cache=True, error_model="numpy")
def wrap(angle: float) -> float:
    """``kinematics.wrap_angle``: into [−π, π) (numba's float ``%`` is Python's)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, error_model="numpy")
def virtual_joint_rates(
    b0: float, l1: float, l2: float, attitude: float, t1: float, t2: float,
    v_x: float, v_y: float, omega0_d: float, band: float, damping_top: float,
) -> tuple[float, float]:  # fmt: skip
    """``planning.joint_rates``: Θ̇d of eqs 42–46 and 50 (errata fixed), damped near sin θ2 = 0.

    ``band``, ``damping_top``: the damped reciprocal's |sin θ2| band and λ_s at sin θ2 = 0
    (``planning.damped_reciprocal_damping``).
    """
    phi1 = attitude + t1
    phi2 = phi1 + t2
    p_x = b0 * math.cos(attitude) + l1 * math.cos(phi1) + l2 * math.cos(phi2)
    p_y = b0 * math.sin(attitude) + l1 * math.sin(phi1) + l2 * math.sin(phi2)
    c, s = math.cos(attitude), math.sin(attitude)
    inertial_x = v_x - -p_y * omega0_d
    inertial_y = v_y - p_x * omega0_d
    in_x, in_y = c * inertial_x + s * inertial_y, -s * inertial_x + c * inertial_y
    k_s = math.sin(t2)
    damping = 0.0 if abs(k_s) >= band else damping_top * math.sqrt(1.0 - (k_s / band) ** 2)
    s1, c1 = math.sin(t1), math.cos(t1)
    s12, c12 = math.sin(t1 + t2), math.cos(t1 + t2)
    recip = k_s / (k_s * k_s + damping * damping) if damping > 0.0 else 1.0 / k_s
    scale = recip / (l1 * l2)
    a, b, c2, d = l2 * c12, l2 * s12, -l1 * c1 - l2 * c12, -l1 * s1 - l2 * s12
    return scale * (a * in_x + b * in_y), scale * (c2 * in_x + d * in_y)


@njit(cache=True, error_model="numpy")
def generalized_joint_rates(
    b0: float, l1: float, l2: float, attitude: float, t1: float, t2: float,
    h_b: float, h1: float, h2: float, v_x: float, v_y: float, lam2: float,
) -> tuple[float, float]:  # fmt: skip
    """gjm's Θ̇d = J_gᵀ (J_g J_gᵀ + λ² I)⁻¹ v_ed, J_g = Ĵ_m2 − Ĵ_b2 H_Θ / H_b (the model's generalized Jacobian).

    ``h_b, h1, h2``: the locked inertia's first row; Ĵ_b2, Ĵ_m2 as ``VirtualManipulator.jacobians``; the
    2×2 solve written out.
    """
    phi1 = attitude + t1
    phi2 = phi1 + t2
    s01, c01, s012, c012 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
    p_x = b0 * math.cos(attitude) + l1 * math.cos(phi1) + l2 * math.cos(phi2)
    p_y = b0 * math.sin(attitude) + l1 * math.sin(phi1) + l2 * math.sin(phi2)
    jb0, jb1 = -p_y, p_x
    m00, m01 = -l1 * s01 - l2 * s012, -l2 * s012
    m10, m11 = l1 * c01 + l2 * c012, l2 * c012
    g00, g01 = m00 - jb0 * h1 / h_b, m01 - jb0 * h2 / h_b
    g10, g11 = m10 - jb1 * h1 / h_b, m11 - jb1 * h2 / h_b
    a00, a01, a11 = g00 * g00 + g01 * g01 + lam2, g00 * g10 + g01 * g11, g10 * g10 + g11 * g11 + lam2
    det = a00 * a11 - a01 * a01
    y0, y1 = (a11 * v_x - a01 * v_y) / det, (a00 * v_y - a01 * v_x) / det
    return g00 * y0 + g10 * y1, g01 * y0 + g11 * y1


@njit(cache=True, error_model="numpy")
def limited_joint_rates(
    rate_1: float, rate_2: float, rate_max: float, h1: float, h2: float, momentum_max: float
) -> tuple[float, float]:
    """``planning.limit_joint_rates``: Θ̇d scaled down to min(Θ̇_max, L_max/‖H_Θ‖) when larger (eqs 47–51)."""
    h_norm = math.sqrt(h1 * h1 + h2 * h2)
    limit = _py_min(rate_max, momentum_max / h_norm) if h_norm > 0 else rate_max
    norm = math.sqrt(rate_1 * rate_1 + rate_2 * rate_2)
    if norm > limit:
        factor = limit / norm
        return rate_1 * factor, rate_2 * factor
    return rate_1, rate_2


@njit(cache=True, error_model="numpy")
def limited_base_rate(
    omega0_d: float, h_base: float, wheel_torque: float, momentum_max: float, base_rate_top: float,
    error: float, previous: float, dt: float,
) -> float:  # fmt: skip
    """``CapturePolicy.limit_base_rate``: ω0d within what the wheel stores, can brake to rest at the goal
    (attitude ``error``, rad; NaN: no goal) and changes per step; ``wheel_torque`` less its safety factor."""
    accel = wheel_torque / h_base  # rad/s², the wheel's share
    top = _py_min(momentum_max / h_base, base_rate_top)
    if error == error:
        top = _py_min(top, math.sqrt(2.0 * accel * abs(error)))
    omega0_d = _clip(omega0_d, top)
    step = accel * dt
    return _py_min(_py_max(omega0_d, previous - step), previous + step)


@njit(cache=True, error_model="numpy")
def slewed_rates(
    rate_1: float, rate_2: float, previous_1: float, previous_2: float, h1: float, h2: float, step: float
) -> tuple[float, float]:
    """``CapturePolicy.limit_arm_momentum_change``: Θ̇d blended from the previous rates until H_Θ·Θ̇ moves ≤ ``step``."""
    new, old = h1 * rate_1 + h2 * rate_2, h1 * previous_1 + h2 * previous_2
    if abs(new - old) > step:
        wanted = old + math.copysign(step, new - old)
        denom = new - old
        frac = (wanted - old) / denom if denom != 0.0 else 0.0
        return previous_1 + frac * (rate_1 - previous_1), previous_2 + frac * (rate_2 - previous_2)
    return rate_1, rate_2


@njit(cache=True, error_model="numpy")
def plan_rates(
    state: np.ndarray,
    end_effector: np.ndarray,
    target: np.ndarray,
    mass: np.ndarray,
    goal: float,
    config_1: float,
    config_2: float,
    t_left: float,
    gain: float,
    memory: np.ndarray,
    switches: np.ndarray,
    constants: np.ndarray,
) -> tuple[float, float, float, float]:
    """(ω0d (rad/s), attitude error (rad; NaN: no goal), Θ̇d (rad/s) ×2) of a decision with a capture point.

    ``CapturePolicy.act`` from eq 36 on: v_ed (eqs 36–38, with terminal_integral's integral), ω0d (eq 39,
    within :func:`limited_base_rate`), Θ̇d (:func:`virtual_joint_rates` or gjm's
    :func:`generalized_joint_rates`), the joint guard and arrive_early's joint-space move, eqs 47–51's
    limit and the arm-momentum slew.  ``state``: measured [θ0, ω0, θ1, θ2, θ̇1, θ̇2]; ``target``: the
    filter's [x, y, vx, vy]; ``goal``: θ0_bst (rad; NaN: none); ``config``: Θ_bst; ``memory``: [∫gap x,
    ∫gap y (m·s), previous Θ̇d ×2 (rad/s), previous ω0d (rad/s)], its first four updated in place;
    ``switches``, ``constants``: in the order of :data:`SWITCHES`, :data:`CONSTANTS`.
    """
    terminal, integral, early, base_limit = switches[0], switches[1], switches[2], switches[3]
    guard, slew, generalized = switches[4], switches[5], switches[6]
    dt, rate_max, momentum_max, wheel_torque = constants[0], constants[1], constants[2], constants[3]
    b0, l1, l2 = constants[9], constants[10], constants[11]
    attitude, joint_1, joint_2 = state[0], state[2], state[3]
    rel_x, rel_y = target[0] - end_effector[0], target[1] - end_effector[1]
    v_x, v_y = gain * (rel_x / t_left + target[2]), gain * (rel_y / t_left + target[3])  # eq 36
    if integral and terminal:
        if math.sqrt(rel_x * rel_x + rel_y * rel_y) < constants[5]:
            memory[0], memory[1] = memory[0] + rel_x * dt, memory[1] + rel_y * dt
        v_x, v_y = v_x + gain * memory[0] / constants[6], v_y + gain * memory[1] / constants[6]
    turn_time = _py_min(t_left, constants[7]) if early else t_left
    has_goal = goal == goal
    omega0_d = gain * wrap(goal - attitude) / turn_time if has_goal else 0.0  # eq 39
    error = wrap(goal - attitude) if has_goal else math.nan
    if base_limit:
        omega0_d = limited_base_rate(
            omega0_d, mass[0, 0], wheel_torque, momentum_max, constants[4], error, memory[4], dt
        )
    if generalized:
        h_b, h1, h2 = mass[0, 0], mass[0, 1], mass[0, 2]
        rate_1, rate_2 = generalized_joint_rates(b0, l1, l2, attitude, joint_1, joint_2, h_b, h1, h2, v_x, v_y,
                                                 constants[14])  # fmt: skip
    else:
        base = state[1] if terminal else omega0_d  # tracking: the base's measured rate, not its plan
        rate_1, rate_2 = virtual_joint_rates(b0, l1, l2, attitude, joint_1, joint_2, v_x, v_y, base,
                                             constants[12], constants[13])  # fmt: skip
    gap_1, gap_2 = config_1 - joint_1, config_2 - joint_2
    if guard and not terminal and rate_1 * gap_1 + rate_2 * gap_2 < 0.0:
        rate_1, rate_2 = gain * gap_1 / t_left, gain * gap_2 / t_left  # the straight joint path, inside the limits
    if early and not terminal:
        largest = _py_max(abs(gap_1), abs(gap_2))
        if largest > constants[8]:
            rate_1, rate_2 = gain * rate_max * gap_1 / largest, gain * rate_max * gap_2 / largest
    rate_1, rate_2 = limited_joint_rates(rate_1, rate_2, rate_max, mass[0, 1], mass[0, 2], momentum_max)
    if slew:
        rate_1, rate_2 = slewed_rates(rate_1, rate_2, memory[2], memory[3], mass[0, 1], mass[0, 2], wheel_torque * dt)
        memory[2], memory[3] = rate_1, rate_2
    return omega0_d, error, rate_1, rate_2


@njit(cache=True, error_model="numpy")
def gws_aim(p_x: float, p_y: float, v_x: float, v_y: float, radius: float) -> tuple[bool, float, float, float]:
    """gjm's aim point: (found, x, y (m), time to it (s)) — the middle of the line's chord with the GWS
    (``radius``, m, centred on the CoM), else the line's point nearest the CoM; never behind the target.
    Not found: the target is at rest."""
    speed = math.sqrt(v_x * v_x + v_y * v_y)  # = np.linalg.norm
    if speed < 1e-9:
        return False, 0.0, 0.0, 0.0
    d_x, d_y = v_x / speed, v_y / speed
    # kinematics.line_chord about the origin, its dot products written out
    a = d_x * d_x + d_y * d_y
    b = p_x * d_x + p_y * d_y
    disc = b * b - a * ((p_x * p_x + p_y * p_y) - radius * radius)
    if a != 0.0 and disc >= 0.0:
        root = math.sqrt(disc)
        s = 0.5 * ((-b - root) / a + (-b + root) / a)
    else:
        s = -b
    s = _py_max(s, 0.0)
    return True, p_x + d_x * s, p_y + d_y * s, s / speed


@njit(cache=True, error_model="numpy")
def rendezvous(p_x: float, p_y: float, d_x: float, d_y: float) -> tuple[float, float, float]:
    """``planning.rendezvous_attitude``: (θ0_bst (rad), M (m) ×2), M the foot of the perpendicular from the
    CoM to the line through p along d (eqs 27–28)."""
    norm = math.sqrt(d_x * d_x + d_y * d_y)
    u_x, u_y = d_x / norm, d_y / norm
    along = p_x * u_x + p_y * u_y
    foot_x, foot_y = p_x - along * u_x, p_y - along * u_y
    return math.atan2(foot_y, foot_x), foot_x, foot_y
