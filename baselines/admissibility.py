"""cpc's admissibility of chord points — tip first, arm clear of the path, reached before contact — in one call.

The three checks of :class:`~baselines.cpc.CPCPolicy` (``tip_first``, ``avoid_arm_in_path``,
``collision_aware``) each wrap a compiled verdict kernel of :mod:`baselines.kernels` in a Python
closure; a chord search asks them of a few points at a time, many times per decision, and the
closures' and wrappers' Python cost was most of it.  :class:`CombinedCheck` packs the three checks'
parameters once per question set and asks all three kernels in one compiled call
(:func:`combined_verdicts`), with the closures' own arithmetic.  A point's verdict does not depend on
which other points are tested with it, so the AND of the three kernels' verdicts is that of the
closures called in turn; where a kernel cannot decide (a distance within
:data:`~baselines.clearance.EDGE_MARGIN_M` of its clearance, a value not finite), the whole batch is
handed to the closures, which measure it the plain way.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from . import kernels
from .decision_kernels import _py_max, wrap

Check = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (θ1, θ2, s) → mask of kept points

# combined_verdicts' tip-first parameters, in the order of its ``tip`` array
TIP = ("w20", "w21", "w22", "attitude", "start_x", "start_y", "d_x", "d_y", "clearance", "stretch_m")
# its arm-path parameters, in the order of its ``path`` array
PATH = ("a0", "start_s", "start_h", "clearance", "gripper_length", "sample_m")
# its contact parameters, in the order of its ``contact`` array
CONTACT = (
    "speed", "v_x", "v_y", "start_x", "start_y", "attitude_now", "attitude_goal", "j0", "j1", "clearance",
    "gripper_length", "radius", "half_size", "sample_m", "max_samples", "motion_time_margin", "rate_max",
)  # fmt: skip

_TIP_AT = {name: i for i, name in enumerate(TIP)}
_PATH_AT = {name: i for i, name in enumerate(PATH)}
_CONTACT_AT = {name: i for i, name in enumerate(CONTACT)}
# the entries question_parameters fills in (compile-time constants)
_T_ATT, _T_X, _T_Y, _T_DX, _T_DY = (_TIP_AT[k] for k in ("attitude", "start_x", "start_y", "d_x", "d_y"))
_P_A0, _P_S, _P_H = (_PATH_AT[k] for k in ("a0", "start_s", "start_h"))
_C_SPEED, _C_VX, _C_VY, _C_X, _C_Y, _C_NOW, _C_GOAL, _C_J0, _C_J1 = (
    _CONTACT_AT[k] for k in ("speed", "v_x", "v_y", "start_x", "start_y", "attitude_now", "attitude_goal", "j0", "j1")
)


@njit(cache=True, error_model="numpy")
def question_parameters(
    tip_template: np.ndarray,
    path_template: np.ndarray,
    contact_template: np.ndarray,
    p_x: float,
    p_y: float,
    v_x: float,
    v_y: float,
    attitude: float,
    base_attitude: float,
    j0: float,
    j1: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The templates' copies with one question set's entries: the predicted line (p, v), the attitude to
    capture at (rad), and the measured base attitude and joints, as the checks' closures derive them."""
    tip, path, contact = tip_template.copy(), path_template.copy(), contact_template.copy()
    speed = math.sqrt(v_x * v_x + v_y * v_y)  # = math.sqrt(float(v @ v))
    d_x, d_y = (v_x / speed, v_y / speed) if speed > 0 else (v_x, v_y)
    tip[_T_ATT], tip[_T_X], tip[_T_Y], tip[_T_DX], tip[_T_DY] = attitude, p_x, p_y, d_x, d_y
    path[_P_A0] = attitude - math.atan2(d_y, d_x)  # the base attitude less the path's heading
    path[_P_S], path[_P_H] = p_x * d_x + p_y * d_y, p_y * d_x - p_x * d_y  # the start in the path's frame
    contact[_C_SPEED], contact[_C_VX], contact[_C_VY], contact[_C_X], contact[_C_Y] = speed, v_x, v_y, p_x, p_y
    contact[_C_NOW], contact[_C_GOAL] = base_attitude, base_attitude + wrap(attitude - base_attitude)
    contact[_C_J0], contact[_C_J1] = j0, j1
    return tip, path, contact


@njit(cache=True, error_model="numpy")
def _subset(values: np.ndarray, keep: np.ndarray) -> np.ndarray:
    return values[np.flatnonzero(keep)]


class CheckArguments(NamedTuple):
    """What :func:`combined_verdicts` asks of a question set, beside the points (it takes them as one tuple,
    in this order)."""

    use: np.ndarray  # bool [tip first, arm path, contact]: the checks switched on
    tip: np.ndarray  # the parameters of TIP
    path: np.ndarray  # the parameters of PATH
    path_weights: np.ndarray  # W (3×3) of joint 1, joint 2 and the wrist
    contact: np.ndarray  # the parameters of CONTACT
    outline_weights: np.ndarray  # the contact test's W (3×3) and link lengths (2, m)
    lengths: np.ndarray
    in_limit: bool  # the arm's travel timed along the in-limit joint path (else the short way round)
    edge_margin: float  # m: a distance this near its clearance is handed back


@njit(cache=True, error_model="numpy")
def combined_verdicts(t1: np.ndarray, t2: np.ndarray, s: np.ndarray, checks: tuple) -> tuple[np.ndarray, bool]:
    """(mask of the points every check in ``use`` = [tip first, arm path, contact] keeps; decided).

    ``checks``: the fields of :class:`CheckArguments`, in order.

    The checks in that order, each on the points the earlier ones kept (as ``cpc._all_of``).  The contact
    test's arm travel to (θ1, θ2) is the margin times the larger joint gap over the rate.  Not decided: a
    kernel handed a point back; the caller then asks the checks themselves.
    """
    use, tip, path, path_weights, contact, outline_weights, lengths, in_limit, edge_margin = checks
    keep = np.ones(len(t1), np.bool_)
    if use[0]:
        verdicts, decided = kernels.wrist_path_end_verdicts(
            tip[0], tip[1], tip[2], tip[3], tip[4], tip[5], tip[6], tip[7], t1, t2, s, tip[8], tip[9], edge_margin
        )
        if not decided:
            return keep, False
        keep &= verdicts == 1
    if use[1] and keep.any():
        a1, a2, a3 = _subset(t1, keep), _subset(t2, keep), _subset(s, keep)
        verdicts, unsure = kernels.arm_path_verdicts(
            path_weights, path[0], path[1], path[2], a1, a2, a3, path[3], path[4], path[5], edge_margin
        )
        if unsure:
            return keep, False
        keep[np.flatnonzero(keep)] = verdicts == 1
    if use[2] and keep.any():
        c = contact
        if c[0] <= 0.0:  # contact.contact_free_capture: a target at rest is never reached
            keep[:] = False
            return keep, True
        a1, a2, a3 = _subset(t1, keep), _subset(t2, keep), _subset(s, keep)
        travel = np.empty(len(a1))
        for i in range(len(a1)):
            gap_1, gap_2 = a1[i] - c[7], a2[i] - c[8]
            if in_limit:
                gap = _py_max(abs(gap_1), abs(gap_2))
            else:
                gap = _py_max(abs(wrap(gap_1)), abs(wrap(gap_2)))
            travel[i] = c[15] * gap / c[16]
        verdicts, decided = kernels.contact_verdicts(
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], a1, a2, a3, travel, c[9], c[10], c[11],
            outline_weights, lengths, c[12], c[13], int(c[14]), edge_margin,
        )  # fmt: skip
        if not decided:
            return keep, False
        keep[np.flatnonzero(keep)] = verdicts == 1
    return keep, True


def pack(names: tuple[str, ...], values: dict[str, float]) -> np.ndarray:
    """``values`` as :func:`combined_verdicts` takes them, in the order of ``names`` (each given once)."""
    if set(values) != set(names):
        raise ValueError(f"parameters {', '.join(names)} expected; got {', '.join(values)}")
    return np.array([float(values[key]) for key in names])


class CombinedCheck:
    """The AND of cpc's checks of one question set, asked in one compiled call (see the module's docstring).

    ``plain()`` builds the checks themselves (the closures), asked where the kernels hand a batch back.
    """

    def __init__(self, checks: CheckArguments, plain: Callable[[], Check]) -> None:
        self.checks = tuple(checks)  # as a plain tuple: numba's dispatch types it faster than the NamedTuple
        self._plain_factory = plain
        self._plain: Check | None = None

    def __call__(self, t1: np.ndarray, t2: np.ndarray, s: np.ndarray) -> np.ndarray:
        keep, decided = combined_verdicts(t1, t2, s, self.checks)
        if decided:
            return keep
        if self._plain is None:
            self._plain = self._plain_factory()
        return np.asarray(self._plain(t1, t2, s), dtype=bool)
