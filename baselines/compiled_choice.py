"""cpc's capture-point search on one elbow branch in one compiled call (numba).

:meth:`baselines.cpc.CPCPolicy._branch_choice` asks one chord grid up to three questions: the most
dexterous admissible point; where none is admissible, the most dexterous one (best effort, or the
signal to evade); with ``reach_in_time``, the best one the arm reaches before the target does.  Its
Python form builds the grid, a memo of verdicts and a check object per decision, and their glue was
most of a cpc decision's cost.  :func:`branch_choice` asks the same questions of the same grid with
the same kernels (:func:`~baselines.decision_kernels.chord_on_line`,
:func:`~baselines.checked_search.best_checked`, :func:`~baselines.kernels.best_unchecked`), each
point's verdict kept for the later question as the memo keeps it, so its answer is the Python one's
bit for bit.  Where any of them hands a question back (a tie numpy must order, a verdict at a
check's edge, a grid with a NaN dexterity), the whole branch is ``HANDED_BACK`` and the Python search
answers it from the start; nothing here is kept between calls.

:func:`capture_search` is ``CPCPolicy.capture_target`` around it (the arm's elbow branch, then with
``both_elbows`` the other one), called inside the compiled decision
(:func:`baselines.compiled_decision.decide`) so that a cpc decision is one call.  Where a branch is
handed back, or the answer is to evade (the arm clears the path: its Python plan), the decision is
left to the Python search (``HANDED_BACK``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .admissibility import CONTACT, PATH, TIP, question_parameters
from .checked_search import UNKNOWN, best_checked
from .decision_kernels import _py_max, chord_on_line, wrap
from .kernels import NO_POINT, UNSURE, best_unchecked

CHOSEN = 0  # a capture point: the rest of the answer holds it
NO_CHOICE = 1  # no capture point (the line misses the CWS, or nothing is feasible)
EVADE = 2  # collision_aware: only points the target reaches after touching the robot (clear its path)
HANDED_BACK = 3  # a question the compiled search cannot call: the Python search answers the branch


@njit(cache=True, error_model="numpy")
def branch_choice(
    line: tuple,
    checks: tuple,
    reach_in_time: bool,
    collision_aware: bool,
    has_prefer: bool,
    prefer_1: float,
    prefer_2: float,
    j0: float,
    j1: float,
    motion_time_margin: float,
    rate_max: float,
    tie_band: float,
    unsure_gap: float,
    block: int,
) -> tuple[int, bool, float, float, float, float, float, float, int]:
    """(status, ready, θ1, θ2, p_x, p_y, D, time to the point (s), feasible points) of ``_branch_choice``.

    ``line``: :func:`~baselines.decision_kernels.chord_on_line`'s arguments (the branch is its elbow sign);
    ``checks``: :func:`baselines.admissibility.combined_verdicts`' tuple (its ``use`` all False: no check);
    (``j0``, ``j1``): the measured joints (rad), from which the arm's travel time is
    ``motion_time_margin`` × the larger joint gap / ``rate_max`` (rad/s), the gap the short way round,
    or with ``checks``' ``in_limit`` the plain difference.  ``ready``: the choice is admissible and in
    time.  Only ``CHOSEN`` comes with a point.
    """
    nothing = (NO_CHOICE, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    handed_back = (HANDED_BACK, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    found, speed, s, points, t1, t2, ok, dexterity, ranked = chord_on_line(*line)
    if not found:
        return nothing
    use, in_limit = checks[0], checks[7]
    checked = use[0] or use[1] or use[2]
    if checked and len(ranked) != np.count_nonzero(ok):
        return handed_back  # a NaN dexterity: no ranking given, the ranked search orders the points
    codes = np.full(len(t1), UNKNOWN, np.int8)  # the memo: each point's verdict, asked at most once
    args = (t1, t2, s, ok, dexterity, ranked, has_prefer, prefer_1, prefer_2, tie_band, unsure_gap, block, codes)
    first, feasible = _question(0.0 * speed, checked, checks, args)  # max(earliest_s = 0, 0)·speed
    if first == UNSURE:
        return handed_back
    clear = first >= 0
    if first == NO_POINT and checked:
        first, feasible = _question(0.0 * speed, False, checks, args)  # nothing admissible: best effort
        if first == UNSURE:
            return handed_back
        checked = False
        if first >= 0 and collision_aware:
            return (EVADE, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    if first < 0:
        return nothing
    if reach_in_time:  # the points the arm reaches in time (travel time with margin); if none, the best effort
        gap_1, gap_2 = t1[first] - j0, t2[first] - j1
        if in_limit:
            gap = _py_max(abs(gap_1), abs(gap_2))
        else:
            gap = _py_max(abs(wrap(gap_1)), abs(wrap(gap_2)))
        earliest = motion_time_margin * gap / rate_max
        reach_s = _py_max(earliest, 0.0) * speed
        timed, timed_feasible = NO_POINT, 0
        if reach_s == reach_s:  # NaN: no point passes the comparison
            timed, timed_feasible = _question(reach_s, checked, checks, args)
        if timed == UNSURE:
            return handed_back
        if timed >= 0:
            return _answer(timed, clear, timed_feasible, speed, s, points, t1, t2, dexterity)
        clear = False
    return _answer(first, clear, feasible, speed, s, points, t1, t2, dexterity)


@njit(cache=True, error_model="numpy")
def _question(reach_s: float, checked: bool, checks: tuple, args: tuple) -> tuple[int, int]:
    """(index, feasible) of ``ChordCandidates.best`` from ``reach_s`` (m) on, with the checks or without."""
    t1, t2, s, ok, dexterity, ranked, has_prefer, prefer_1, prefer_2, tie_band, unsure_gap, block, codes = args
    if checked:
        return best_checked(
            ranked, dexterity, t1, t2, s, ok, reach_s, has_prefer, prefer_1, prefer_2, tie_band, unsure_gap, block,
            codes, checks,
        )  # fmt: skip
    return best_unchecked(s, ok, dexterity, t1, t2, reach_s, has_prefer, prefer_1, prefer_2, tie_band, unsure_gap)


@njit(cache=True, error_model="numpy")
def _answer(
    i: int,
    ready: bool,
    feasible: int,
    speed: float,
    s: np.ndarray,
    points: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    dexterity: np.ndarray,
) -> tuple[int, bool, float, float, float, float, float, float, int]:
    return CHOSEN, ready, t1[i], t2[i], points[i, 0], points[i, 1], dexterity[i], s[i] / speed, feasible


def search_arguments(
    enabled: bool,
    reach_in_time: bool,
    collision_aware: bool,
    both_elbows: bool,
    templates: tuple[np.ndarray, np.ndarray, np.ndarray],
    use: np.ndarray,
    path_weights: np.ndarray,
    outline_weights: np.ndarray,
    lengths: np.ndarray,
    edge_margin: float,
    motion_time_margin: float,
    rate_max: float,
    block: int,
) -> tuple:
    """:func:`capture_search`'s ``search``: whether it runs, a cpc policy's switches and the checks' fixed parameters.

    ``templates``: ``CPCPolicy._admissibility_templates``; ``use`` … ``edge_margin``: the fields of
    ``admissibility.CheckArguments`` that do not change between decisions; ``rate_max`` (rad/s) and
    ``motion_time_margin``: the arm's travel time; ``block``: ``chord.ADMISSIBLE_BLOCK``.
    """
    tip, path, contact = (np.ascontiguousarray(a, dtype=np.float64) for a in templates)
    return (
        bool(enabled), bool(reach_in_time), bool(collision_aware), bool(both_elbows), tip, path, contact,
        np.ascontiguousarray(use, dtype=np.bool_), np.ascontiguousarray(path_weights, dtype=np.float64),
        np.ascontiguousarray(outline_weights, dtype=np.float64), np.ascontiguousarray(lengths, dtype=np.float64),
        float(edge_margin), float(motion_time_margin), float(rate_max), int(block),
    )  # fmt: skip


def no_search() -> tuple:
    """A ``search`` of :func:`capture_search`'s types for a policy without it (its first entry False)."""
    templates = (np.zeros(len(TIP)), np.zeros(len(PATH)), np.zeros(len(CONTACT)))
    return search_arguments(False, False, False, False, templates, np.zeros(3, bool), np.zeros((3, 3)),
                            np.zeros((3, 3)), np.zeros(2), 0.0, 0.0, 1.0, 1)  # fmt: skip


@njit(cache=True, error_model="numpy")
def capture_search(
    search: tuple,
    elbow_state: float,
    terminal: bool,
    state: np.ndarray,
    p_x: float,
    p_y: float,
    v_x: float,
    v_y: float,
    attitude: float,
    line_numbers: tuple,
    has_prefer: bool,
    prefer_1: float,
    prefer_2: float,
) -> tuple[int, float, float, float, float, float, float, float, int]:
    """(status, the elbow branch adopted (0.0: unchanged), θ1, θ2, p_x, p_y, D, time to the point (s), feasible)
    of ``CPCPolicy.capture_target`` for the predicted line (p, v) and θ0_bst ``attitude`` (rad).

    ``search``: :func:`search_arguments`; ``elbow_state``: the branch ``both_elbows`` adopted (NaN: none);
    ``terminal``: the policy's terminal phase; ``state``: [θ0, ω0, θ1, θ2, …] as measured; ``line_numbers``:
    (b̂0, L̂1, L̂2 (m), θ1 min, θ1 max, θ2 min, θ2 max (rad), chord points, shrink, tie band, unsure gap).
    Status ``CHOSEN``, ``NO_CHOICE`` or ``HANDED_BACK`` (a branch handed back, or the answer is to evade).
    """
    reach_in_time, collision_aware, both_elbows = search[1], search[2], search[3]
    tip_template, path_template, contact_template, use, path_weights, outline_weights, lengths = search[4:11]
    edge_margin, motion_time_margin, rate_max, block = search[11], search[12], search[13], search[14]
    tie_band, unsure_gap = line_numbers[9], line_numbers[10]
    handed_back = (HANDED_BACK, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    j0, j1 = state[2], state[3]
    current = 1.0 if j1 >= 0 else -1.0
    elbow = elbow_state if both_elbows and elbow_state == elbow_state else current
    tip, path, contact = question_parameters(
        tip_template, path_template, contact_template, p_x, p_y, v_x, v_y, attitude, state[0], j0, j1
    )
    rest = (reach_in_time, collision_aware, has_prefer, prefer_1, prefer_2, j0, j1, motion_time_margin, rate_max,
            tie_band, unsure_gap, block)  # fmt: skip
    checks = (use, tip, path, path_weights, contact, outline_weights, lengths, False, edge_margin)
    first = branch_choice(chord_line(line_numbers, attitude, p_x, p_y, v_x, v_y, elbow < 0), checks, *rest)
    if first[0] == HANDED_BACK or first[0] == EVADE:
        return handed_back
    if both_elbows and not first[1] and not terminal:
        # The other branch, its travel timed along the in-limit joint path: taken if it is ready.
        checks = (use, tip, path, path_weights, contact, outline_weights, lengths, True, edge_margin)
        other = branch_choice(chord_line(line_numbers, attitude, p_x, p_y, v_x, v_y, not elbow < 0), checks, *rest)
        if other[0] == HANDED_BACK:
            return handed_back
        if other[1]:
            return other[0], -elbow, other[2], other[3], other[4], other[5], other[6], other[7], other[8]
    return first[0], 0.0, first[2], first[3], first[4], first[5], first[6], first[7], first[8]


@njit(cache=True, error_model="numpy")
def chord_line(
    line_numbers: tuple, attitude: float, p_x: float, p_y: float, v_x: float, v_y: float, down: bool
) -> tuple:
    """``chord.line_arguments`` of the elbow-down (``down``) or elbow-up branch (``chord.line_parts``' rules),
    for the compiled decisions; ``line_numbers`` as :func:`capture_search` takes them."""
    b0, l1, l2, t1_min, t1_max, t2_min, t2_max, n, shrink = line_numbers[:9]
    return (b0, l1, l2, attitude, p_x, p_y, v_x, v_y, down, t1_min, t1_max, t2_min, t2_max, down or t2_min > 0.0,
            (not down) or t2_max < 0.0, n, shrink)  # fmt: skip
