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
"""

from __future__ import annotations

import numpy as np
from numba import njit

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
