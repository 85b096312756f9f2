"""The capture-point search of the expert (paper eqs 29–34): one chord grid per decision, asked many questions.

:func:`chord_candidates` splits the chord of the predicted line with the CWS into ``CHORD_POINTS``
points and computes each one's inverse kinematics and dexterity once; :meth:`ChordCandidates.best`
answers :func:`baselines.planning.best_capture_configuration`'s question (the most dexterous
feasible point, ties toward a preferred configuration, an admissibility check) for any
``earliest_s``, testing each point's admissibility at most once.  Its answers are those of the
whole-array search :meth:`ChordCandidates.best_by_arrays`, bit for bit.
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from spacecapture_env.kinematics import VirtualManipulator

from . import checked_search, decision_kernels, kernels
from .admissibility import CombinedCheck

CHORD_POINTS = 100  # N of eq 29 (the paper's value)
TIE_BAND = 0.001  # chord points within 0.1 % of the best dexterity count as tied
GAP_TIE_REL = 1e-12  # joint-space gaps this near (relative) are too near to order: numpy's argmin decides
# the compiled search hands back gaps within twice that (libm's and CPython's hypot may differ in the last bit)
UNSURE_GAP_REL = 2.0 * GAP_TIE_REL
ADMISSIBLE_BLOCK = 8  # chord points tested at a time against an admissibility check
CHORD_SHRINK = 1.0 - 1e-9  # the grid's endpoints strictly inside the CWS (IK of a boundary point is singular)


@dataclasses.dataclass(eq=False)
class ChordCandidates:
    """The chord grid of :func:`best_capture_configuration` with each point's inverse kinematics and D.

    Everything here depends only on the predicted line, the base attitude and the arm's branch, so
    one decision computes it once and asks :meth:`best` as many questions as it needs.
    """

    speed: float  # m/s
    s_values: np.ndarray  # path parameter of each chord point (m from the line's point), ascending
    points: np.ndarray  # n×2 (m)
    t1: np.ndarray  # inverse kinematics (rad)
    t2: np.ndarray
    ok: np.ndarray  # reachable on the branch and within the joint limits
    dexterity: np.ndarray  # D of every point (meaningful where ``ok``)
    ranked: np.ndarray | None = None  # the feasible points by D descending, equal D by index (None: not given)
    _ranking: tuple[list[int], list[int], list[float], list[float]] | None = None
    _joint_lists: tuple[list[float], list[float]] | None = None
    _answer: tuple[tuple, tuple | None] | None = None  # (question, answer) of the last call of best

    def memo(self, admissible: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]) -> AdmissibleMemo:
        """``admissible`` over these points, each point tested at most once."""
        return AdmissibleMemo(admissible, self)

    def best(
        self, earliest_s: float = 0.0, prefer: np.ndarray | None = None, admissible: AdmissibleMemo | None = None
    ) -> tuple[np.ndarray, np.ndarray, float, float, int] | None:
        """Θ_bst among the points reached after ``earliest_s`` (s) and kept by ``admissible`` (see above).

        The same answer as :meth:`best_by_arrays` (the whole-array search), found with less work: the
        feasible points are ranked by D once per grid, each question filters that ranking and tests
        only the points that can change its answer, each point's admissibility at most once (the
        memo), and a question asked again (the same feasible points) gets the same answer at once.
        """
        if admissible is None:
            answer = self._best_unchecked(earliest_s, prefer)
            if answer is not kernels.UNSURE:
                return answer
        else:
            answer = self._best_compiled(earliest_s, prefer, admissible)
            if answer is not kernels.UNSURE:
                return answer
        ranking = self.ranking()
        if ranking is None:
            return self.best_by_arrays(earliest_s, prefer, admissible)
        ok_index, _, s_list, _ = ranking
        reach_s = max(earliest_s, 0.0) * self.speed
        if reach_s != reach_s:
            return None  # NaN: no point passes the comparison
        first = bisect.bisect_left(s_list, reach_s)  # the points the target reaches after earliest_s
        cut = bisect.bisect_left(ok_index, first)
        feasible = len(ok_index) - cut
        if feasible == 0:
            return None
        # The same feasible set, the same check and the same preference ask the same question.
        key = (ok_index[cut], admissible, None if prefer is None else (float(prefer[0]), float(prefer[1])))
        if self._answer is not None and self._answer[0] == key:
            config, point, dexterity, time_to_point, count = self._answer[1]
            return config.copy(), point, dexterity, time_to_point, count
        answer = self._best(first, feasible, prefer, admissible, earliest_s)
        self._answer = (key, answer)
        if answer is None:
            return None
        config, point, dexterity, time_to_point, count = answer
        return config.copy(), point, dexterity, time_to_point, count

    def _best_compiled(self, earliest_s: float, prefer: np.ndarray | None, admissible: AdmissibleMemo) -> Any:
        """:meth:`best` by :func:`baselines.checked_search.best_checked`, for cpc's combined check.

        ``kernels.UNSURE`` for another check, a grid whose ranking the kernel did not give (None, or
        empty beside feasible points), or a question the compiled search hands back: then the ranked
        search answers.
        """
        if self.ranked is None or not isinstance(admissible.check, CombinedCheck):
            return kernels.UNSURE
        if len(self.ranked) != np.count_nonzero(self.ok):  # a NaN D: the grid's kernel gave no ranking
            return kernels.UNSURE
        reach_s = max(earliest_s, 0.0) * self.speed
        if reach_s != reach_s:
            return None  # NaN: no point passes the comparison
        has_prefer = prefer is not None
        p1, p2 = (float(prefer[0]), float(prefer[1])) if has_prefer else (0.0, 0.0)
        i, feasible = checked_search.best_checked(
            self.ranked, self.dexterity, self.t1, self.t2, self.s_values, self.ok, reach_s, has_prefer, p1, p2,
            TIE_BAND, UNSURE_GAP_REL, ADMISSIBLE_BLOCK, admissible.codes, admissible.check.checks,
        )  # fmt: skip
        if i == kernels.UNSURE:
            return kernels.UNSURE
        if i == kernels.NO_POINT:
            return None
        time_to_point = float(self.s_values[i]) / self.speed
        return np.array([self.t1[i], self.t2[i]]), self.points[i], float(self.dexterity[i]), time_to_point, feasible

    def _best_unchecked(self, earliest_s: float, prefer: np.ndarray | None) -> Any:
        """:meth:`best` with no admissibility check, compiled (:func:`baselines.kernels.best_unchecked`).

        ``kernels.UNSURE`` when the kernel cannot call it (two joint-space gaps within twice
        ``GAP_TIE_REL``, far beyond libm's and CPython's ``hypot`` differing in the last bit): then
        the ranked search answers.
        """
        reach_s = max(earliest_s, 0.0) * self.speed
        if reach_s != reach_s:
            return None  # NaN: no point passes the comparison
        has_prefer = prefer is not None
        p1, p2 = (float(prefer[0]), float(prefer[1])) if has_prefer else (0.0, 0.0)
        i, feasible = kernels.best_unchecked(
            self.s_values, self.ok, self.dexterity, self.t1, self.t2, reach_s, has_prefer, p1, p2, TIE_BAND,
            UNSURE_GAP_REL,
        )  # fmt: skip
        if i == kernels.UNSURE:
            return kernels.UNSURE
        if i == kernels.NO_POINT:
            return None
        time_to_point = float(self.s_values[i]) / self.speed
        return np.array([self.t1[i], self.t2[i]]), self.points[i], float(self.dexterity[i]), time_to_point, feasible

    def _best(
        self,
        first: int,
        feasible: int,
        prefer: np.ndarray | None,
        admissible: AdmissibleMemo | None,
        earliest_s: float,
    ) -> tuple[np.ndarray, np.ndarray, float, float, int] | None:
        """:meth:`best` for the feasible points from index ``first`` on (``feasible`` of them)."""
        _, ranked, _, values = self._ranking
        # The feasible points, most dexterous first, taken from the ranking only as far as they are asked for.
        later = iter(ranked) if first == 0 else (i for i in ranked if i >= first)
        order = list(itertools.islice(later, ADMISSIBLE_BLOCK + 1))
        if admissible is None:
            top = values[order[0]]
            ordered = itertools.chain(order, later)
            if prefer is None:  # the first of equals: they lead the order
                return self._answer_at(min(itertools.takewhile(lambda j: values[j] == top, ordered)), feasible)
            # Among the points within TIE_BAND of the best D, the one nearest ``prefer`` (first of equals).
            threshold = (1.0 - TIE_BAND) * top
            near_best = sorted(itertools.takewhile(lambda j: values[j] >= threshold, ordered))
            i = near_best[0] if len(near_best) == 1 else self._nearest(near_best, prefer)
            return self._answer_at(i, feasible)
        # Test the most dexterous points first, a block at a time: the check is costly, and the first
        # block with an admissible point holds the answer.  Equal D values sort either way; where such
        # a tie straddles a block's edge the blocks are those of numpy's order (as np.argsort has them).
        numpy_order = False
        start = 0
        while start < feasible:
            end = start + ADMISSIBLE_BLOCK
            if not numpy_order and len(order) <= end:
                order.extend(itertools.islice(later, end + 1 - len(order)))
            if not numpy_order and end < feasible and values[order[end - 1]] == values[order[end]]:
                mask = self.ok.copy()
                mask[:first] = False
                order = np.argsort(-np.where(mask, self.dexterity, -1.0))[:feasible].tolist()
                numpy_order = True
                continue  # the same block again, in numpy's order
            i = self._chosen_in_block(order[start:end], values, prefer, admissible)
            if i is not None:
                return self._answer_at(i, feasible)
            start = end
        return None

    def _chosen_in_block(
        self, block: list[int], values: list[float], prefer: np.ndarray | None, admissible: AdmissibleMemo
    ) -> int | None:
        """The point chosen among ``block``'s admissible ones (None: none is), testing as few as it can.

        The chosen point is the most dexterous admissible one (the first of equals), or with
        ``prefer`` the one nearest it among the admissible ones within TIE_BAND of that D.  The block
        is in descending D: the first admissible point sets that D, and its near-equals are then
        tested in the order of preference, the first kept being the answer.  The block's best and the
        one it would prefer are tested first, together: mostly they settle it.
        """
        wanted = self._wanted(block, values, prefer)
        head = block[:1] if wanted is None or wanted[0] == block[0] else [block[0], wanted[0]]
        verdicts = admissible(head)
        if verdicts[0]:
            found = 0
            if wanted is not None and verdicts[-1]:
                return wanted[0]
        else:
            rest = block[1:]
            found = next((pos for pos, keep in enumerate(admissible(rest), start=1) if keep), None)
            if found is None:
                return None
            wanted = self._wanted(block[found:], values, prefer)
        if wanted is None:  # two joint-space gaps too near to call: test them all, numpy decides
            threshold = (1.0 - TIE_BAND) * values[block[found]]
            near = list(itertools.takewhile(lambda k: values[k] >= threshold, block[found:]))
            kept = sorted(k for k, keep in zip(near, admissible(near), strict=True) if keep)
            return kept[0] if len(kept) == 1 else self._nearest(kept, prefer)
        return next(k for k, keep in zip(wanted, admissible(wanted), strict=True) if keep)

    def _wanted(self, candidates: list[int], values: list[float], prefer: np.ndarray | None) -> list[int] | None:
        """The points that may be chosen if ``candidates[0]`` (the most dexterous) is admissible, in the order
        of preference: its equals by index (no ``prefer``), else those within TIE_BAND by distance to
        ``prefer`` (None: two distances too near to call)."""
        top = values[candidates[0]]
        if prefer is None:
            return sorted(k for k in candidates if values[k] == top)
        threshold = (1.0 - TIE_BAND) * top
        near = [candidates[0]]
        for k in candidates[1:]:
            if values[k] < threshold:
                break
            near.append(k)
        return near if len(near) == 1 else self._by_gap(near, prefer)

    def _answer_at(self, i: int, feasible: int) -> tuple[np.ndarray, np.ndarray, float, float, int]:
        if self._joint_lists is None:
            self._joint_lists = (self.t1.tolist(), self.t2.tolist())
        t1, t2 = self._joint_lists
        _, _, s_list, values = self._ranking  # built: only the ranked search answers here
        return np.array([t1[i], t2[i]]), self.points[i], values[i], s_list[i] / self.speed, feasible

    def best_by_arrays(
        self, earliest_s: float = 0.0, prefer: np.ndarray | None = None, admissible: AdmissibleMemo | None = None
    ) -> tuple[np.ndarray, np.ndarray, float, float, int] | None:
        """:meth:`best` on whole arrays, every tie as numpy orders it (the reference, and the fallback)."""
        ok = self.ok & (self.s_values >= max(earliest_s, 0.0) * self.speed)
        feasible = int(ok.sum())
        if feasible == 0:
            return None
        dex = np.where(ok, self.dexterity, -1.0)
        if admissible is not None:
            order = np.argsort(-dex)[:feasible]
            keep = np.zeros(len(dex), bool)
            for start in range(0, feasible, ADMISSIBLE_BLOCK):
                block = order[start : start + ADMISSIBLE_BLOCK]
                keep[block] = admissible(block.tolist())
                if keep.any():
                    break
            if not keep.any():
                return None
            dex = np.where(keep, dex, -1.0)
        i = int(np.argmax(dex))
        t1, t2 = self.t1, self.t2
        if prefer is not None:
            near_best = np.flatnonzero(dex >= (1.0 - TIE_BAND) * dex[i])
            gaps = np.hypot(t1[near_best] - prefer[0], t2[near_best] - prefer[1])
            i = int(near_best[np.argmin(gaps)])
        return np.array([t1[i], t2[i]]), self.points[i], float(dex[i]), float(self.s_values[i] / self.speed), feasible

    def ranking(self) -> tuple[list[int], list[int], list[float], list[float]] | None:
        """(feasible indices ascending, the same by D descending, s values, D values) as lists, built once.

        None when the grid is not ascending.
        """
        if self._ranking is None:
            values = self.dexterity.tolist()
            ok_index = self.ok.nonzero()[0].tolist()  # = np.flatnonzero (ok is 1-D)
            s_list = self.s_values.tolist()
            # The grid is k·step + start (monotone in k) but for its last point, set to the chord's end.
            ascending = len(s_list) < 2 or (s_list[1] >= s_list[0] and s_list[-1] >= s_list[-2])
            if not ascending:
                self._ranking = ()  # type: ignore[assignment]
            else:
                given = self.ranked
                if given is not None and len(given) == len(ok_index):
                    ranked = given.tolist()  # the grid's kernel sorted them (the same stable order)
                else:
                    ranked = sorted(ok_index, key=values.__getitem__, reverse=True)
                self._ranking = (ok_index, ranked, s_list, values)
        return self._ranking or None

    def _by_gap(self, index: list[int], prefer: np.ndarray) -> list[int] | None:
        """``index`` by joint-space distance to ``prefer``, the first of equals first (None: two too near to call)."""
        if self._joint_lists is None:
            self._joint_lists = (self.t1.tolist(), self.t2.tolist())
        t1, t2 = self._joint_lists
        p0, p1 = float(prefer[0]), float(prefer[1])
        gaps = sorted((math.hypot(t1[j] - p0, t2[j] - p1), j) for j in sorted(index))
        for (a, _), (b, _) in itertools.pairwise(gaps):
            if b - a <= GAP_TIE_REL * (1.0 + a):
                return None
        return [j for _, j in gaps]

    def _nearest(self, index: list[int], prefer: np.ndarray) -> int:
        """The first of ``index`` nearest ``prefer`` in joint space (θ1, θ2)."""
        if self._joint_lists is None:
            self._joint_lists = (self.t1.tolist(), self.t2.tolist())
        t1, t2 = self._joint_lists
        p0, p1 = float(prefer[0]), float(prefer[1])
        gaps = [math.hypot(t1[j] - p0, t2[j] - p1) for j in index]
        order = sorted(range(len(index)), key=gaps.__getitem__)
        if gaps[order[1]] - gaps[order[0]] <= GAP_TIE_REL * (1.0 + gaps[order[0]]):  # too near to call: numpy's
            near = np.array(index)
            exact = np.hypot(self.t1[near] - prefer[0], self.t2[near] - prefer[1])
            return index[int(np.argmin(exact))]
        return index[order[0]]


class AdmissibleMemo:
    """An admissibility check over the points of one :class:`ChordCandidates`, each point tested once.

    The checks decide each point on its own (a point's verdict does not depend on which others are
    tested beside it), so a verdict once computed is reused by every later question of the decision.
    """

    def __init__(self, check: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray], c: ChordCandidates):
        self.check = check
        self.candidates = c
        self.verdicts: dict[int, bool] = {}
        # the compiled search's verdicts (checked_search.UNKNOWN, 1, 0), kept apart from ``verdicts``
        self.codes = np.full(len(c.t1), checked_search.UNKNOWN, np.int8)
        self._columns: np.ndarray | None = None  # θ1, θ2, s of every point, stacked (built on the first test)

    def __call__(self, index: list[int]) -> list[bool]:
        verdicts = self.verdicts
        todo = [i for i in index if i not in verdicts]
        if todo:
            if self._columns is None:
                c = self.candidates
                self._columns = columns = np.empty((3, len(c.t1)))  # as np.stack, without its overhead
                columns[0], columns[1], columns[2] = c.t1, c.t2, c.s_values
            t1, t2, s = self._columns.take(todo, axis=1)  # = [:, todo], with less overhead
            verdicts.update(zip(todo, self.check(t1, t2, s).tolist(), strict=True))
        return [verdicts[i] for i in index]


def line_parts(
    vm: VirtualManipulator,
    elbow_sign: float,
    joint_min: tuple[float, float],
    joint_max: tuple[float, float],
    n_points: int = CHORD_POINTS,
) -> tuple[tuple, tuple]:
    """:func:`line_arguments` less the attitude and the line: (the arguments before them, those after).

    They depend only on the arm and the elbow branch, so a policy may build them once per branch.
    """
    # θ2 = ±arccos(·) lies in [0, π] (elbow up) or [−π, 0]: a limit beyond that side cannot drop a point.
    test_t2_min = elbow_sign < 0 or joint_min[1] > 0.0
    test_t2_max = elbow_sign >= 0 or joint_max[1] < 0.0
    head = (float(vm.b0_hat), float(vm.L1_hat), float(vm.L2_hat))
    tail = (
        bool(elbow_sign < 0), float(joint_min[0]), float(joint_max[0]), float(joint_min[1]), float(joint_max[1]),
        bool(test_t2_min), bool(test_t2_max), int(n_points), CHORD_SHRINK,
    )  # fmt: skip
    return head, tail


def line_arguments(
    vm: VirtualManipulator,
    base_attitude: float,
    point: np.ndarray,
    velocity: np.ndarray,
    elbow_sign: float,
    joint_min: tuple[float, float],
    joint_max: tuple[float, float],
    n_points: int = CHORD_POINTS,
) -> tuple:
    """:func:`baselines.decision_kernels.chord_on_line`'s arguments for this line, attitude and elbow branch."""
    return on_line(line_parts(vm, elbow_sign, joint_min, joint_max, n_points), base_attitude, point, velocity)


def on_line(parts: tuple[tuple, tuple], base_attitude: float, point: np.ndarray, velocity: np.ndarray) -> tuple:
    """:func:`line_arguments` from its :func:`line_parts`, the attitude (rad) and the line (m, m/s)."""
    (p_x, p_y), (v_x, v_y) = np.asarray(point, dtype=float).tolist(), np.asarray(velocity, dtype=float).tolist()
    head, tail = parts
    return (*head, float(base_attitude), p_x, p_y, v_x, v_y, *tail)


def chord_candidates(
    vm: VirtualManipulator,
    base_attitude: float,
    point: np.ndarray,
    velocity: np.ndarray,
    elbow_sign: float,
    joint_min: tuple[float, float],
    joint_max: tuple[float, float],
    n_points: int = CHORD_POINTS,
) -> ChordCandidates | None:
    """The chord grid of :func:`best_capture_configuration` (None: the line misses the CWS).

    The inverse kinematics and D are those of ``vm.inverse_kinematics_batch`` and ``vm.dexterity_batch``,
    computed by the same operations in one compiled pass (:func:`baselines.kernels.chord_grid`; D reuses
    the inverse kinematics' sin θ2 and cos θ2).
    """
    line = line_arguments(vm, base_attitude, point, velocity, elbow_sign, joint_min, joint_max, n_points)
    found, speed, s_values, points, t1, t2, ok, dexterity, ranked = decision_kernels.chord_on_line(*line)
    if not found:
        return None
    return ChordCandidates(speed, s_values, points, t1, t2, ok, dexterity, ranked)


def best_unchecked_capture(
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
) -> tuple[np.ndarray, np.ndarray, float, float, int] | None:
    """``chord_candidates(...).best(earliest_s, prefer)`` — no admissibility check — in one compiled call.

    For a decision that asks its chord a single question (attitude-hold, cpc-paper): the grid is not
    kept.  Where the kernel cannot call a tie (``kernels.UNSURE``) the ranked search answers.
    """
    has_prefer = prefer is not None
    p1, p2 = (float(prefer[0]), float(prefer[1])) if has_prefer else (0.0, 0.0)
    line = line_arguments(vm, base_attitude, point, velocity, elbow_sign, joint_min, joint_max, n_points)
    i, feasible, t1, t2, x, y, dexterity, time_to_point = decision_kernels.best_on_chord(
        line, max(earliest_s, 0.0), has_prefer, p1, p2, TIE_BAND, UNSURE_GAP_REL
    )
    if i >= 0:
        return np.array([t1, t2]), np.array([x, y]), dexterity, time_to_point, feasible
    if i == kernels.UNSURE:
        candidates = chord_candidates(vm, base_attitude, point, velocity, elbow_sign, joint_min, joint_max, n_points)
        return None if candidates is None else candidates.best(earliest_s, prefer)
    return None  # no chord, or no feasible point on it
