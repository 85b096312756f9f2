"""One whole decision of attitude-hold, gjm, cpc-paper and cpc (torque mode), compiled (numba).

After :class:`~baselines.capture.CapturePolicy` has decoded the observation, updated its filter and
computed the decision's mass matrices, :func:`decide` runs the rest of ``act`` in one call: the hold
while the estimate is unsure, the capture case (Fig. 3), the attitude goal, the capture point (the
chord's best point with no admissibility check, or gjm's GWS aim), eq 35's t_left, the plan from eq 36
on (:func:`~baselines.decision_kernels.plan_rates`), §3.6's yield and eq 53's torques
(:func:`~baselines.decision_kernels.torque_action`).  Where the Python decision would hand a question
to a slower exact computation (a sample at a workspace's edge, two joint-space gaps too near to order),
the kernel answers ``FALLBACK`` before changing anything, and the Python decision decides.
:func:`fast_act` applies the answer to the policy's state as the Python decision would have.

Every operation is the Python decision's, in its order, so the actions are the same bit for bit
(``tests/test_decision_kernels.py`` runs whole episodes both ways).  cpc's capture point, asked of
its admissibility checks, is found inside the call too (:func:`baselines.compiled_choice.capture_search`);
where that search hands a branch back, or the arm must evade, decide answers ``NEEDS_CHOICE`` and
cpc's Python search finds the point (``tests/test_compiled_choice.py``).  The rate mode of the
``-Learn`` ids keeps the Python decision.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numba import njit

from . import clearance, kernels
from .compiled_choice import CHOSEN, HANDED_BACK, capture_search, chord_line
from .decision_kernels import (
    _py_max,
    best_on_chord,
    gws_aim,
    limited_base_rate,
    plan_rates,
    rendezvous,
    torque_action,
    wrap,
)
from .planning import Plan
from .robot_model import Reading

# The attitude goal and capture point of each kind of policy
HOLD_ATTITUDE = 0  # attitude-hold: the initial attitude; the chord's best point
RENDEZVOUS = 1  # cpc-paper: θ0_bst (eq 28); the chord's best point
GWS_AIM = 2  # gjm: no attitude goal; the middle of the path's chord with the GWS
GIVEN_CHOICE = 3  # cpc: θ0_bst (eq 28); its own capture-point search (``search``), or the Python one's ``choice``

# decide's outcomes
FALLBACK = -1  # a question the kernel cannot call: the Python decision decides (nothing was changed)
HOLD = 0  # the estimate is not yet good enough to plan on: hold still
CASE_D = 1  # the path never enters the RWS: hold still, nothing planned
NO_POINT = 2  # no feasible capture point: turn the base, keep the arm still
CAPTURE = 3  # a capture point: the plan of eqs 35–52
NEEDS_CHOICE = 4  # GIVEN_CHOICE, its search handed back: the caller must find the capture point (nothing changed)

# decide's switches (beside plan_rates'), in the order of its ``flags`` array
FLAGS = ("wait_for_estimate", "tie_to_previous_plan", "terminal_tracking", "uses_wheel", "arm_torque_cut")
# decide's numbers (beside plan_rates' constants), in the order of its ``numbers`` array
NUMBERS = (
    "warmup_steps",
    "velocity_sigma_to_plan",  # m/s
    "t_left_floor_s",
    "no_point_t_left_s",
    "ramp_time_s",
    "hold_band_attitude_deg",
    "hold_band_rate_deg_s",
    "classify_samples",
    "classify_step_s",
    "gws_radius",  # m
    "cws_radius",
    "rws_radius",
    "joint_1_min",  # rad
    "joint_1_max",
    "joint_2_min",
    "joint_2_max",
    "chord_points",
    "chord_shrink",
    "tie_band",
    "unsure_gap",
)


@njit(cache=True, error_model="numpy")
def _ramp_gain(t: float, t_s: float) -> float:
    """``planning.ramp_gain`` with k0 = 1."""
    k0 = 1.0
    if t >= t_s:
        return k0
    if t <= 0.0:
        return 0.0
    return k0 * (3.0 / t_s**2 - 2.0 * t / t_s**3) * t * t


@njit(cache=True, error_model="numpy")
def decide(
    kind: int,
    values: np.ndarray,
    x: np.ndarray,
    cov: np.ndarray,
    updates: int,
    relative: np.ndarray,
    mm: np.ndarray,
    diff: np.ndarray,
    coupling: np.ndarray,
    t: float,
    initial_attitude: float,
    plan_config: np.ndarray,
    terminal: bool,
    planned_attitude: float,
    memory: np.ndarray,
    switches: np.ndarray,
    constants: np.ndarray,
    flags: np.ndarray,
    numbers: np.ndarray,
    gains: np.ndarray,
    torque_limits: np.ndarray,
    choice: np.ndarray,
    search: tuple,
    elbow_state: float,
    adopted: np.ndarray,
) -> tuple[int, int, float, float, float, float, float, float, float, float, float, float, int, bool, bool, float,
           float, float]:  # fmt: skip
    """(outcome, case index, action ×3, goal (NaN: none), Θ_bst ×2, p_bst ×2, D, t_left (s), N', terminal,
    yielded, attitude error (rad; NaN: none), ω0d (rad/s), planned attitude (rad; NaN: none)).

    ``values``: decode's array; ``x``, ``cov``: the filter's state and covariance after this reading,
    ``updates`` its readings; ``relative``, ``mm``, ``diff``: ``kernels.mass_matrices`` at this reading;
    ``t``: the policy's clock (s); ``plan_config``: the previous Θ_bst (NaN: none); ``planned_attitude``:
    the previous θ0d (NaN: none); ``memory``: plan_rates' (its ω0d entry is the previous ω0d), written
    only when the outcome is CAPTURE; ``switches``, ``constants``: plan_rates'; ``flags``, ``numbers``:
    in the order of :data:`FLAGS`, :data:`NUMBERS`; ``gains``, ``torque_limits``: torque_action's;
    ``choice``: for GIVEN_CHOICE, [given (0: not yet, NEEDS_CHOICE is answered with the case and goal),
    Θ_bst ×2, p_bst ×2, D, time to p_bst (s), N'] (a search that found none leaves the decision to the
    caller).  Outcomes other than CAPTURE carry no capture point (zeros) and, for HOLD and CASE_D, no goal.
    ``search``: ``compiled_choice.search_arguments`` (GIVEN_CHOICE: the search runs here, NEEDS_CHOICE only
    where it hands back; its first entry False: always NEEDS_CHOICE); ``elbow_state``: the elbow branch cpc's
    both_elbows adopted (NaN: none); ``adopted[0]``: set to the branch this search adopts (0.0: none).
    """
    wait, tie, tracking, uses_wheel, cut = flags[0], flags[1], flags[2], flags[3], flags[4]
    dt, b0 = constants[0], constants[9]
    attitude, rate, joint_2 = values[0], values[1], values[3]
    omega0_d_prev = memory[4]
    nan = math.nan
    state = values[:6]
    planned = np.zeros(2)
    outcome, case, goal, omega0_d, error, hold = HOLD, 3, nan, 0.0, nan, True
    c1, c2, point_x, point_y, dexterity, t_left, feasible = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
    unsure = wait and math.sqrt(_py_max(cov[2, 2], cov[3, 3])) > numbers[1]
    if not (updates < numbers[0] or unsure):
        p_x, p_y, v_x, v_y = x[0], x[1], x[2], x[3]
        radii = (numbers[9], numbers[10], numbers[11])
        case = clearance.capture_case(p_x, p_y, v_x, v_y, attitude, b0, radii, int(numbers[7]), numbers[8])
        if case == kernels.UNSURE:
            return FALLBACK, case, 0.0, 0.0, 0.0, nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, terminal, False, nan, 0.0, nan
        if case == 3:
            outcome = CASE_D
        else:
            if kind == HOLD_ATTITUDE:
                goal = initial_attitude
            elif kind == RENDEZVOUS or kind == GIVEN_CHOICE:
                goal = rendezvous(p_x, p_y, v_x, v_y)[0]
            found = False
            time_to_point = 0.0
            adopted[0] = 0.0
            # the chord's fixed numbers (compiled_choice.chord_line): b̂0, L̂1, L̂2, joint limits, N, shrink, ties
            line_numbers = (b0, constants[10], constants[11], numbers[12], numbers[13], numbers[14], numbers[15],
                            int(numbers[16]), numbers[17], numbers[18], numbers[19])  # fmt: skip
            if kind == GIVEN_CHOICE and choice[0] == 0.0:
                status = HANDED_BACK
                if search[0]:  # cpc's capture_target, compiled
                    prefer_1, prefer_2 = plan_config[0], plan_config[1]
                    if tie and prefer_1 != prefer_1:  # no previous Θ_bst: ties go toward the current Θ
                        prefer_1, prefer_2 = values[2], values[3]
                    status, elbow, c1, c2, point_x, point_y, dexterity, time_to_point, feasible = capture_search(
                        search, elbow_state, terminal, values, p_x, p_y, v_x, v_y, goal, line_numbers, tie, prefer_1,
                        prefer_2,
                    )  # fmt: skip
                    adopted[0] = elbow
                if status == HANDED_BACK:
                    return NEEDS_CHOICE, case, 0.0, 0.0, 0.0, goal, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, terminal, False, \
                        nan, 0.0, nan  # fmt: skip
                found = status == CHOSEN
            elif kind == GIVEN_CHOICE:
                found = True
                c1, c2, point_x, point_y, dexterity, time_to_point = choice[1], choice[2], choice[3], choice[4], \
                    choice[5], choice[6]  # fmt: skip
                feasible = int(choice[7])
            elif kind == GWS_AIM:
                found, point_x, point_y, time_to_point = gws_aim(p_x, p_y, v_x, v_y, numbers[9])
                c1, c2, feasible = values[2], values[3], 1
            else:
                prefer_1, prefer_2 = plan_config[0], plan_config[1]
                if tie and prefer_1 != prefer_1:  # no previous Θ_bst: ties go toward the current Θ
                    prefer_1, prefer_2 = values[2], values[3]
                line = chord_line(line_numbers, goal, p_x, p_y, v_x, v_y, not joint_2 >= 0)  # the arm's branch
                i, feasible, c1, c2, point_x, point_y, dexterity, time_to_point = best_on_chord(
                    line, 0.0, tie, prefer_1, prefer_2, numbers[18], numbers[19]
                )
                if i == kernels.UNSURE:
                    return FALLBACK, case, 0.0, 0.0, 0.0, nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, terminal, False, nan, \
                        0.0, nan  # fmt: skip
                found = i >= 0  # not NO_CHORD, not kernels.NO_POINT
            gain = _ramp_gain(t - numbers[0] * dt, numbers[4])
            has_goal = goal == goal
            if not found:  # CapturePolicy.no_capture_point
                outcome, feasible = NO_POINT, 0
                c1, c2, point_x, point_y, dexterity = 0.0, 0.0, 0.0, 0.0, 0.0
                omega0_d = gain * wrap(goal - attitude) / numbers[3] if has_goal else 0.0
                error = wrap(goal - attitude) if has_goal else nan
                if switches[3]:  # base_rate_limit
                    omega0_d = limited_base_rate(omega0_d, relative[0, 0], constants[3], constants[2], constants[4],
                                                 error, omega0_d_prev, dt)  # fmt: skip
                hold = not has_goal
            else:
                outcome = CAPTURE
                if tracking and (terminal or time_to_point <= numbers[2]):
                    terminal = True
                    time_to_point = 0.0
                t_left = _py_max(time_to_point, numbers[2])
                switches[0] = terminal
                omega0_d, error, planned[0], planned[1] = plan_rates(
                    state, values[7:9], x, relative, goal, c1, c2, t_left, gain, memory, switches, constants
                )
                hold = False
    yielded = False
    if uses_wheel and planned_attitude == planned_attitude and not hold:  # §3.6: the arm yields
        attitude_error = abs(math.degrees(wrap(attitude - planned_attitude)))
        rate_error = abs(math.degrees(rate - omega0_d_prev))
        excess = _py_max(attitude_error / numbers[5], rate_error / numbers[6])
        if excess > 1.0:
            planned[0], planned[1] = planned[0] / excess, planned[1] / excess
            yielded = True
    action, attitude_d = torque_action(
        relative, mm, diff, coupling, state, planned, omega0_d, gains, torque_limits, uses_wheel, cut
    )
    return (outcome, case, action[0], action[1], action[2], goal, c1, c2, point_x, point_y, dexterity, t_left,
            feasible, terminal, yielded, error, omega0_d, attitude_d)  # fmt: skip


def pack(flags: Mapping[str, bool], numbers: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """(flags, numbers) arrays of :func:`decide`, in the order of :data:`FLAGS` and :data:`NUMBERS`.

    ``ValueError`` naming the keys missing or unknown (each must be given exactly once).
    """
    for given, names, what in ((flags, FLAGS, "flags"), (numbers, NUMBERS, "numbers")):
        if set(given) != set(names):
            raise ValueError(f"decide's {what} are {', '.join(names)}; got {', '.join(given)}")
    return (
        np.array([bool(flags[key]) for key in FLAGS]),
        np.array([float(numbers[key]) for key in NUMBERS]),
    )


_NO_CHOICE = np.zeros(8)  # decide's ``choice`` when the kind does not take one, or before the search


def fast_act(policy: Any, r: Reading, mass: np.ndarray) -> np.ndarray | None:
    """The rest of a ``CapturePolicy``'s ``act`` after its mass matrix, by :func:`decide`, applied to its state
    as ``act`` would; None: the Python decision decides (nothing was changed)."""
    plan = policy.plan
    config = plan.capture_configuration
    plan_config = policy._plan_config
    if config is None:
        plan_config[0] = plan_config[1] = math.nan
    else:
        plan_config[0], plan_config[1] = config.tolist()
    memory = policy.plan_memory()
    flt = policy.filter
    _, diff, mm, _ = policy._dynamics
    planned_attitude = policy._planned_attitude
    initial = policy.initial_attitude
    args = (
        policy.compiled_kind, r.values, flt.x, flt.P, flt.updates, mass, mm, diff, policy.model.coupling, policy.t,
        math.nan if initial is None else initial, plan_config, policy.terminal,
        math.nan if planned_attitude is None else planned_attitude, memory, policy._plan_switches,
        policy._plan_constants, policy._decision_flags, policy._decision_numbers, policy._control_gains,
        policy._torque_limits,
    )  # fmt: skip
    elbow = getattr(policy, "_elbow", None)  # cpc's both_elbows: the branch adopted
    search = (policy._search, math.nan if elbow is None else elbow, policy._adopted)
    (outcome, case, a0, a1, a2, goal, c1, c2, x, y, dexterity, t_left, feasible, terminal, yielded, error, omega0_d,
     attitude_d) = decide(*args, _NO_CHOICE, *search)  # fmt: skip
    if outcome == FALLBACK:
        return None
    # cpc's capture_target ran in decide: its record of the path it planned on (RENDEZVOUS: no search, the same)
    searched = policy.compiled_kind == RENDEZVOUS or (
        policy.compiled_kind == GIVEN_CHOICE and (outcome == CAPTURE or outcome == NO_POINT)
    )
    if outcome == NEEDS_CHOICE:  # cpc: its own search, then the rest of the decision compiled
        plan.case = clearance.CASES[case]
        best = policy.capture_target(r, flt.position, flt.velocity, goal)
        if best is None:
            return policy.no_capture_point(r, mass, goal)
        config, point, dexterity, time_to_point, feasible = best
        (p0, p1), (q0, q1) = config.tolist(), np.asarray(point).tolist()
        choice = np.array([1.0, p0, p1, q0, q1, dexterity, time_to_point, feasible])
        (outcome, case, a0, a1, a2, goal, c1, c2, x, y, dexterity, t_left, feasible, terminal, yielded, error,
         omega0_d, attitude_d) = decide(*args, choice, *search)  # fmt: skip
        if outcome == FALLBACK:  # (the same reading gives the same case: not seen, but the Python rest is exact)
            return policy.plan_to_capture(r, mass, goal, best)
    goal_or_none = None if goal != goal else goal
    if outcome == CASE_D:
        policy.plan = Plan(case="D", replans=policy.replans)
    elif outcome != HOLD:
        plan.case = clearance.CASES[case]
        if searched:
            policy._path = (flt.position, flt.velocity)
            policy.evading = False
            if policy._adopted[0] != 0.0:  # both_elbows took the other branch
                policy._elbow = float(policy._adopted[0])
        policy._attitude_error = None if error != error else error
        if outcome == NO_POINT:
            policy._set_plan(goal_or_none, None, None, None, None, 0)
        else:
            policy.terminal = terminal
            if terminal and plan.capture_configuration is not None:
                plan.t_left = t_left
            else:
                policy._set_plan(goal_or_none, np.array([c1, c2]), np.array([x, y]), dexterity, t_left, feasible)
            policy._rel_integral = memory[0:2].copy()
            policy._rates_prev = memory[2:4].copy()
    if yielded:
        policy.replans += 1
        policy.plan.replans = policy.replans
    if policy.uses_wheel:
        policy._omega0_d_prev = omega0_d
        policy._planned_attitude = attitude_d
    else:
        policy._planned_attitude = None
    return np.array([a0, a1, a2])
