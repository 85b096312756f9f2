"""Value-level hypothesis strategies of the fuzz: numbers, config fields and scenarios, good or bad.

Each strategy draws a value together with whether it is known to be bad
(``(value, is_bad)``, or ``(value, names, is_bad)`` where an error must name
one of ``names``).  :class:`ValueStrategies` is the base of
:class:`spacecapture_env.fuzz_inputs.Strategies`, which assembles these into
whole inputs of ``gym.make``, ``reset`` and ``step``; the harness that runs
them is :mod:`spacecapture_env.fuzz`.

Physical parameters are drawn near their defaults (within a factor
``1 ± NEAR_DEFAULT_FRACTION``): the accepted box's corners are the business of
``python -m spacecapture_env.soundness``.  Hypothesis is imported lazily
(:func:`import_hypothesis`): only the fuzz and its test need it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .params import ActuatorLimits

if TYPE_CHECKING:
    from hypothesis.strategies import SearchStrategy

NEAR_DEFAULT_FRACTION = 0.5  # physical parameters drawn in default × [0.5, 1.5] (clipped to the range)
ZERO_DEFAULT_SPAN = 0.01  # a zero default is drawn in its lowest 1 % of the range instead
MUTATIONS_MAX = 3  # fields changed per example
HUGE_INT = 10**400  # beyond the float range: float() would raise OverflowError


def import_hypothesis() -> Any:
    """The ``hypothesis`` module; ``SystemExit`` with the install command when it is missing."""
    try:
        import hypothesis
    except ImportError as exc:
        raise SystemExit(
            "spacecapture_env.fuzz needs hypothesis: pip install hypothesis (or pip install -e '.[dev]')"
        ) from exc
    return hypothesis


def near_interval(default: float, lo: float | None, hi: float | None, fraction: float) -> tuple[float, float]:
    """The interval default × [1 − fraction, 1 + fraction] clipped to [lo, hi] (a zero default: the range's low end)."""
    lo_ = -math.inf if lo is None else lo
    hi_ = math.inf if hi is None else hi
    if default == 0.0:
        return lo_, lo_ + ZERO_DEFAULT_SPAN * (hi_ - lo_)
    spread = abs(default) * fraction
    return max(lo_, default - spread), min(hi_, default + spread)


class ValueStrategies:
    """Strategies for single values, built once hypothesis is imported."""

    def __init__(self) -> None:
        self.hyp = import_hypothesis()
        self.st = self.hyp.strategies

    # numbers and config fields ---------------------------------------------------------------------
    def bad_type(self) -> SearchStrategy:
        """Values that are no real number at all (each must be refused by any numeric field)."""
        st = self.st
        return st.sampled_from(
            [None, True, False, "1.0", "", b"1", 1j, {}, set(), object(), np.bool_(True), np.array(0.5)]
        )

    def bad_number(self, lo: float | None, hi: float | None) -> SearchStrategy:
        """Numbers no field with range [lo, hi] may take: NaN, ±inf, huge ints, beyond either end."""
        st = self.st
        options = [st.sampled_from([math.nan, math.inf, -math.inf, HUGE_INT, -HUGE_INT, np.float64(math.nan)])]
        if lo is not None:
            options.append(st.floats(max_value=lo, exclude_max=True, allow_nan=False, allow_infinity=False))
            options.append(st.integers(max_value=math.ceil(lo) - 1))
        if hi is not None:
            options.append(st.floats(min_value=hi, exclude_min=True, allow_nan=False, allow_infinity=False))
            options.append(st.integers(min_value=math.floor(hi) + 1))
        return st.one_of(options)

    def good_number(self, lo: float, hi: float) -> SearchStrategy:
        """A number in [lo, hi], as a float, an end point, np.float64, or a Python int when integral."""
        st = self.st
        floats = st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False)
        return st.one_of(
            floats,
            st.sampled_from([lo, hi]),
            floats.map(np.float64),
            st.integers(min_value=math.ceil(lo), max_value=math.floor(hi))
            if math.ceil(lo) <= math.floor(hi)
            else floats,
        )

    def field_value(self, default: Any, lo: float | None, hi: float | None, near: float | None) -> SearchStrategy:
        """``(value, is_bad)`` for a spec field shaped like ``default`` (a number or a tuple of numbers)."""
        st = self.st

        def good_scalar(d: float) -> SearchStrategy:
            if near is None:
                return self.good_number(lo if lo is not None else d, hi if hi is not None else d)
            return self.good_number(*near_interval(d, lo, hi, near))

        bad_scalar = st.one_of(self.bad_type(), self.bad_number(lo, hi))
        if not isinstance(default, tuple):
            good = good_scalar(default).map(lambda v: (v, False))
            bad = st.one_of(bad_scalar, st.just([default]), st.just((default, default))).map(lambda v: (v, True))
            return st.one_of(good, bad)
        n = len(default)
        entries = st.tuples(*[good_scalar(d) for d in default])
        good = st.one_of(entries.map(list), entries, entries.map(np.array)).map(lambda v: (v, False))
        one_bad = st.tuples(entries, st.integers(0, n - 1), bad_scalar).map(
            lambda t: [*t[0][: t[1]], t[2], *t[0][t[1] + 1 :]]
        )
        wrong_length = st.lists(good_scalar(default[0]), max_size=n + 2).filter(lambda v: len(v) != n)
        bad = st.one_of(
            one_bad,
            wrong_length,
            good_scalar(default[0]),  # a scalar where a pair is expected
            entries.map(lambda v: [list(v)]),  # nested one level too deep
            entries.map(lambda v: np.array([v, v])),  # 2-D
            st.sampled_from(["ab", None, {}, {"0": default[0], "1": default[1]}]),
        ).map(lambda v: (v, True))
        return st.one_of(good, bad)

    def group(self, owner: str, cls: type, physical: bool) -> SearchStrategy:
        """``(mapping, names, is_bad)`` for a config keyword such as ``robot=``."""
        st = self.st
        fields = [f for f in dataclasses.fields(cls) if "lo" in f.metadata]
        near = NEAR_DEFAULT_FRACTION if physical else None

        @st.composite
        def mapping(draw: Any) -> tuple[Any, tuple[str, ...], bool]:
            chosen = draw(st.lists(st.sampled_from(fields), min_size=1, max_size=MUTATIONS_MAX, unique=True))
            values, bad_names = {}, []
            for f in chosen:
                value, bad = draw(self.field_value(f.default, f.metadata["lo"], f.metadata["hi"], near))
                values[f.name] = value
                if bad:
                    bad_names.append(f.name)
            names = tuple(bad_names) if bad_names else tuple(f.name for f in chosen)
            return values, names, bool(bad_names)

        field_names = [f.name for f in fields]
        unknown = st.from_regex(r"[a-z][a-z_]{0,15}", fullmatch=True).filter(lambda k: k not in field_names)
        return st.one_of(
            mapping(),
            unknown.map(lambda k: ({k: 1.0}, (k,), True)),
            st.sampled_from([5, "robot", [1.0], (1.0, 2.0)]).map(lambda v: (v, (owner,), True)),
        )

    def scenario(self, limits: ActuatorLimits, shrink: float = 1.0, beyond_limits: bool = True) -> SearchStrategy:
        """``(scenario dict, names, is_bad)``: a valid scenario for ``limits``, possibly with one key broken.

        Valid joint angles and rates are drawn within ``shrink`` × the limits, so
        that they stay valid under limits drawn near their defaults;
        ``beyond_limits`` adds joint angles just beyond ``limits`` as a mutation.
        """
        from .scenario import (
            ACCEL_STD_LIMIT,
            BASE_ATTITUDE_LIMIT_DEG,
            POSITION_LIMIT_M,
            RATE_LIMIT_DEG_S,
            SPEED_LIMIT_M_S,
            TURN_RATE_LIMIT_DEG_S,
        )

        st = self.st

        def real(lo: float, hi: float) -> SearchStrategy:
            return st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False)

        def pair(lo: float, hi: float) -> SearchStrategy:
            return st.lists(real(lo, hi), min_size=2, max_size=2)

        joint_min_deg, joint_max_deg = limits.joint_angle_min_deg, limits.joint_angle_max_deg
        joints = st.tuples(*[real(shrink * joint_min_deg[i], shrink * joint_max_deg[i]) for i in range(2)])
        base_rate_top = shrink * math.degrees(limits.base_rate_max)
        joint_rates = st.tuples(*[real(-r, r) for r in (shrink * math.degrees(v) for v in limits.joint_rate_max)])
        line = st.fixed_dictionaries(
            {"kind": st.just("line"), "start": pair(-POSITION_LIMIT_M, POSITION_LIMIT_M),
             "velocity": pair(-SPEED_LIMIT_M_S, SPEED_LIMIT_M_S)},
            optional={"accel_std_m_s2": real(0.0, ACCEL_STD_LIMIT)},
        )  # fmt: skip
        arc = st.fixed_dictionaries(
            {"kind": st.just("arc"), "start": pair(-POSITION_LIMIT_M, POSITION_LIMIT_M),
             "velocity": pair(-SPEED_LIMIT_M_S, SPEED_LIMIT_M_S),
             "turn_rate_deg_s": real(-TURN_RATE_LIMIT_DEG_S, TURN_RATE_LIMIT_DEG_S)},
            optional={"accel_std_m_s2": real(0.0, ACCEL_STD_LIMIT)},
        )  # fmt: skip
        valid = st.fixed_dictionaries(
            {"base_attitude_deg": real(-BASE_ATTITUDE_LIMIT_DEG, BASE_ATTITUDE_LIMIT_DEG),
             "joint_angles_deg": joints.map(list), "target": st.one_of(line, arc)},
            optional={"base_rate_deg_s": real(-base_rate_top, base_rate_top),
                      "joint_rates_deg_s": joint_rates.map(list)},
        )  # fmt: skip
        scalar_keys = {
            "base_attitude_deg": (-BASE_ATTITUDE_LIMIT_DEG, BASE_ATTITUDE_LIMIT_DEG),
            "base_rate_deg_s": (-RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S),
        }
        pair_keys = {"joint_angles_deg": (-180.0, 180.0), "joint_rates_deg_s": (-RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S)}
        target_scalars = {
            "turn_rate_deg_s": (-TURN_RATE_LIMIT_DEG_S, TURN_RATE_LIMIT_DEG_S),
            "accel_std_m_s2": (0.0, ACCEL_STD_LIMIT),
        }
        target_pairs = {"start": (-POSITION_LIMIT_M, POSITION_LIMIT_M), "velocity": (-SPEED_LIMIT_M_S, SPEED_LIMIT_M_S)}

        mutations = ["scalar", "pair", "target scalar", "target pair", "missing", "unknown", "target", "kind",
                     "turn on line"] + (["beyond joint limit"] if beyond_limits else [])  # fmt: skip

        @st.composite
        def broken(draw: Any) -> tuple[dict[str, Any], tuple[str, ...], bool]:
            spec = draw(valid)
            how = draw(st.sampled_from(mutations))
            if how == "scalar":
                key = draw(st.sampled_from(sorted(scalar_keys)))
                lo, hi = scalar_keys[key]
                spec[key] = draw(self.field_value(0.0, lo, hi, None).filter(lambda vb: vb[1]))[0]
            elif how == "pair":
                key = draw(st.sampled_from(sorted(pair_keys)))
                lo, hi = pair_keys[key]
                spec[key] = draw(self.field_value((0.0, 0.0), lo, hi, None).filter(lambda vb: vb[1]))[0]
            elif how == "target scalar":
                key = draw(st.sampled_from(sorted(target_scalars)))
                lo, hi = target_scalars[key]
                spec["target"]["kind"] = "arc"  # so a turn rate is allowed at all
                spec["target"][key] = draw(self.field_value(0.0, lo, hi, None).filter(lambda vb: vb[1]))[0]
            elif how == "target pair":
                key = draw(st.sampled_from(sorted(target_pairs)))
                lo, hi = target_pairs[key]
                spec["target"][key] = draw(self.field_value((0.0, 0.0), lo, hi, None).filter(lambda vb: vb[1]))[0]
            elif how == "missing":
                key = draw(st.sampled_from(["base_attitude_deg", "joint_angles_deg", "target", "start", "velocity"]))
                (spec["target"] if key in target_pairs else spec).pop(key)
            elif how == "unknown":
                key = draw(st.sampled_from(["base_attitude", "joint_angle_deg", "targets", "rate", "x"]))
                spec[key] = 0.0
            elif how == "target":
                key = "target"
                spec["target"] = draw(st.sampled_from([None, "line", [0.0, 1.0], 5.0]))
            elif how == "kind":
                key = "kind"
                spec["target"]["kind"] = draw(st.sampled_from(["spiral", "", None, 1, ["line"], np.array(["line"])]))
            elif how == "beyond joint limit":
                key = "joint_angles_deg"
                i = draw(st.integers(0, 1))
                lo, hi = joint_min_deg[i], joint_max_deg[i]
                spec[key][i] = draw(st.one_of(real(-180.0, lo).filter(lambda v: v < lo),
                                              real(hi, 180.0).filter(lambda v: v > hi)))  # fmt: skip
            else:
                key = "turn_rate_deg_s"
                spec["target"] = {**spec["target"], "kind": "line", "turn_rate_deg_s": draw(real(0.1, 1.0))}
            return spec, (key,), True

        # A valid scenario may still meet limits it breaks: every scenario message starts "scenario".
        return st.one_of(valid.map(lambda s: (s, ("scenario",), False)), broken())


__all__ = [
    "HUGE_INT",
    "MUTATIONS_MAX",
    "NEAR_DEFAULT_FRACTION",
    "ValueStrategies",
    "import_hypothesis",
    "near_interval",
]
