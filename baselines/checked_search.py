"""The chord search's questions with cpc's admissibility checks, compiled (numba).

:meth:`baselines.chord.ChordCandidates.best` answers a question with an admissibility check by its
ranked search: the feasible points most dexterous first, a block of ``ADMISSIBLE_BLOCK`` at a time,
the first block with an admissible point holding the answer, ties within ``TIE_BAND`` toward the
preferred configuration.  :func:`best_checked` is that search step for step, asking
:func:`baselines.admissibility.combined_verdicts` for the points it needs and keeping each point's
verdict for the decision's later questions.  Where the ranked search would let numpy decide (equal D
across a block's edge, two joint-space gaps too near to order) or a check hands a point back, it
answers ``UNSURE`` and the ranked search decides.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .admissibility import combined_verdicts
from .kernels import NO_POINT, UNSURE, first_reached

UNKNOWN = -1  # a point's verdict not yet asked


@njit(cache=True, error_model="numpy")
def _ask(index: np.ndarray, codes: np.ndarray, t1: np.ndarray, t2: np.ndarray, s: np.ndarray, checks: tuple) -> bool:
    """Fill in ``codes`` (1 kept, 0 dropped) of the points of ``index`` not yet asked; False: not decided."""
    todo = np.array([i for i in index if codes[i] == UNKNOWN], dtype=np.int64)
    if len(todo) == 0:
        return True
    keep, decided = combined_verdicts(t1[todo], t2[todo], s[todo], checks)
    if not decided:
        return False
    for j in range(len(todo)):
        codes[todo[j]] = 1 if keep[j] else 0
    return True


@njit(cache=True, error_model="numpy")
def _wanted(
    candidates: np.ndarray,
    values: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    has_prefer: bool,
    prefer_1: float,
    prefer_2: float,
    tie_band: float,
    unsure_gap: float,
) -> tuple[np.ndarray, bool]:
    """(``ChordCandidates._wanted``: the points that may be chosen if ``candidates[0]`` is admissible, in the
    order of preference; sure).  Not sure: two joint-space gaps within ``unsure_gap`` (relative)."""
    top = values[candidates[0]]
    if not has_prefer:
        equal = np.array([k for k in candidates if values[k] == top], dtype=np.int64)
        return np.sort(equal), True
    threshold = (1.0 - tie_band) * top
    count = 1
    while count < len(candidates) and not values[candidates[count]] < threshold:
        count += 1
    near = np.sort(candidates[:count])
    if count == 1:
        return near, True
    gaps = np.array([math.hypot(t1[j] - prefer_1, t2[j] - prefer_2) for j in near])
    order = np.argsort(gaps, kind="mergesort")
    for k in range(count - 1):
        a, b = gaps[order[k]], gaps[order[k + 1]]
        if not b - a > unsure_gap * (1.0 + a):  # NaN gaps included
            return near, False
    return near[order], True


@njit(cache=True, error_model="numpy")
def best_checked(
    ranked: np.ndarray,
    values: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    s: np.ndarray,
    ok: np.ndarray,
    reach_s: float,
    has_prefer: bool,
    prefer_1: float,
    prefer_2: float,
    tie_band: float,
    unsure_gap: float,
    block: int,
    codes: np.ndarray,
    checks: tuple,
) -> tuple[int, int]:
    """(the index ``ChordCandidates.best`` chooses, or ``kernels.NO_POINT`` (none admissible) or
    ``kernels.UNSURE``; the feasible points) among the grid's points the target reaches from ``reach_s``
    (m along the path) on.

    ``ranked``: the grid's feasible points by D (``values``) descending, equal D by index; ``ok``: its
    reachable points; ``codes``: each point's verdict (``UNKNOWN``, 1, 0), filled in as asked and kept by
    the caller for its next question; ``checks``: :func:`baselines.admissibility.combined_verdicts`' tuple.
    A grid not ascending in s is UNSURE (the ranked search decides).
    """
    n, first = len(s), first_reached(s, reach_s)
    if first == UNSURE:
        return UNSURE, 0
    feasible = 0
    for i in range(first, n):
        feasible += ok[i]
    if feasible == 0:
        return NO_POINT, 0
    order = np.array([i for i in ranked if i >= first], dtype=np.int64)
    start = 0
    while start < feasible:
        end = start + block
        if end < feasible and values[order[end - 1]] == values[order[end]]:
            return UNSURE, feasible  # a tie across the block's edge: the ranked search takes numpy's order
        points = order[start : min(end, feasible)].copy()
        wanted, sure = _wanted(points, values, t1, t2, has_prefer, prefer_1, prefer_2, tie_band, unsure_gap)
        head = points[:1].copy() if not sure or wanted[0] == points[0] else np.array([points[0], wanted[0]])
        if not _ask(head, codes, t1, t2, s, checks):
            return UNSURE, feasible
        if codes[points[0]] == 1:
            if sure and codes[head[-1]] == 1:
                return wanted[0], feasible
        else:
            if not _ask(points[1:], codes, t1, t2, s, checks):
                return UNSURE, feasible
            found = -1
            for pos in range(1, len(points)):
                if codes[points[pos]] == 1:
                    found = pos
                    break
            if found < 0:
                start = end
                continue
            wanted, sure = _wanted(points[found:], values, t1, t2, has_prefer, prefer_1, prefer_2, tie_band, unsure_gap)
        if not sure:
            return UNSURE, feasible  # two gaps too near to order: the ranked search lets numpy decide
        if not _ask(wanted, codes, t1, t2, s, checks):
            return UNSURE, feasible
        for k in wanted:
            if codes[k] == 1:
                return k, feasible
        return UNSURE, feasible  # unreachable: wanted holds the block's first admissible point
    return NO_POINT, feasible
