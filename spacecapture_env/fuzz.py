"""Property-based fuzzing of the public entry points: ``gym.make`` kwargs, ``reset(seed, options)``, ``step``.

    python -m spacecapture_env.fuzz [--examples 5000] [--seed S]

For every generated input the property is: either the call raises
``ValueError`` or ``TypeError`` whose message names the offending field (its
allowed range or type is in the message by construction of
:mod:`spacecapture_env.config`), or it works and everything it returns —
observation, reward, every number in ``info``, a rendered frame — is finite.
Inputs known to be bad (wrong type, shape, out of range, NaN, huge ints, ...)
must raise; accepting one is a violation.  Anything else — another exception
type, a message that does not name the field, inf/NaN out — is a violation.

Physical parameters are drawn near their defaults (within a factor
``1 ± NEAR_DEFAULT_FRACTION``): the accepted box's corners are the business of
``python -m spacecapture_env.soundness``; errors its rules raise for drawn
values are fine as long as they name a field the example changed.

The same strategies drive ``tests/test_fuzz.py``.  Hypothesis is imported
lazily: only this module and that test need it (``pip install hypothesis``, or
the ``dev`` extra).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import inspect
import math
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .config import REPR_MAX_CHARS, short_repr
from .params import ActuatorLimits, RobotParams, SensorNoise
from .task import RewardWeights

if TYPE_CHECKING:
    from hypothesis.strategies import SearchStrategy

ENTRY_POINTS = ("make", "reset", "step")
ERROR, SUCCESS, VIOLATION = "clear error", "success", "violation"

NEAR_DEFAULT_FRACTION = 0.5  # physical parameters drawn in default × [0.5, 1.5] (clipped to the range)
ZERO_DEFAULT_SPAN = 0.01  # a zero default is drawn in its lowest 1 % of the range instead
ENV_SCALAR_FRACTION = 0.2  # env keyword numbers drawn in default × [0.8, 1.2]
MUTATIONS_MAX = 3  # fields changed per example
STEPS_AFTER_RESET = 2  # steps taken after a successful make/reset, to see the first outputs
MAX_PIXELS_DRAWN = 1024  # valid render sizes drawn up to this (bigger frames are slow, not more telling)
FAR_OUT_OF_RANGE = 1e6  # above every scalar env keyword's upper limit, in its unit
HUGE_INT = 10**400  # beyond the float range: float() would raise OverflowError
VIOLATIONS_SHOWN = 5  # the command prints this many violating inputs

# gym.make appends the kwargs (which hold every field name) to a re-raised error; only the env's own text counts.
GYM_MAKE_SUFFIX = " was raised from the environment creator"

# Config records reachable through gym.make keywords, and whether their values are physical (drawn near defaults).
CONFIG_GROUPS: dict[str, tuple[type, bool]] = {
    "robot": (RobotParams, True),
    "limits": (ActuatorLimits, True),
    "sensor_noise": (SensorNoise, False),
    "reward_weights": (RewardWeights, False),
}
ENV_SCALAR_KWARGS = (
    "decision_rate_hz",
    "physics_substep_s",
    "time_limit_s",
    "capture_tolerance_m",
    "capture_speed_max_m_s",
    "target_radius_m",
)
STEP_ENV_KWARGS = ({}, {"control_mode": "rate"})  # the step fuzz runs on the default env in both control modes


@dataclasses.dataclass(frozen=True)
class FuzzInput:
    """One generated input: what to call, with what, and what an error must name."""

    entry: str  # one of ENTRY_POINTS
    env_id: str
    value: Any  # make: kwargs dict; reset: (seed, options); step: the action
    names: tuple[str, ...]  # an error's message must contain one of these
    must_fail: bool  # a known-bad input: working is a violation
    env_kwargs: tuple[tuple[str, Any], ...] = ()  # step: kwargs of the env stepped

    def __repr__(self) -> str:
        return f"{self.entry}({self.env_id}, {self.value!r}, names={self.names}, must_fail={self.must_fail})"


@dataclasses.dataclass
class Tally:
    """Outcomes of one entry point's examples."""

    entry: str
    tried: int = 0
    errors: int = 0
    successes: int = 0
    violations: list[tuple[FuzzInput, str]] = dataclasses.field(default_factory=list)
    wall_s: float = 0.0

    def add(self, case: FuzzInput, outcome: str, detail: str) -> None:
        self.tried += 1
        if outcome == ERROR:
            self.errors += 1
        elif outcome == SUCCESS:
            self.successes += 1
        else:
            self.violations.append((case, detail))


class ArrayLike:
    """A torch-like object: not a sequence, but convertible through ``__array__``."""

    def __init__(self, data: Any) -> None:
        self._data = data

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return np.asarray(self._data, dtype=dtype)

    def __repr__(self) -> str:
        return f"ArrayLike({self._data!r})"


class BrokenArray:
    """An object whose ``__array__`` fails, as a CUDA tensor's does."""

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        raise TypeError("can't convert cuda:0 device type tensor to numpy")

    def __repr__(self) -> str:
        return "BrokenArray()"


def _hypothesis() -> Any:
    try:
        import hypothesis
    except ImportError as exc:
        raise SystemExit(
            "spacecapture_env.fuzz needs hypothesis: pip install hypothesis (or pip install -e '.[dev]')"
        ) from exc
    return hypothesis


# --- judging one call ------------------------------------------------------------------------------
def non_finite(produced: Any, where: str = "output") -> str | None:
    """Where in ``produced`` (nested dicts, tuples, arrays, numbers) a NaN or inf sits, or None."""
    if isinstance(produced, dict):
        for key, value in produced.items():
            found = non_finite(value, f"{where}[{key!r}]")
            if found:
                return found
        return None
    if isinstance(produced, (tuple, list)):
        for i, value in enumerate(produced):
            found = non_finite(value, f"{where}[{i}]")
            if found:
                return found
        return None
    if isinstance(produced, np.ndarray) and produced.dtype.kind in "fiuc":
        return None if np.isfinite(produced).all() else f"{where} = {short_repr(produced)}"
    if isinstance(produced, (float, np.floating)) and not math.isfinite(produced):
        return f"{where} = {produced!r}"
    return None


def judge(call: Callable[[], Any], names: Sequence[str], must_fail: bool) -> tuple[str, str]:
    """Run ``call`` and classify it as ``ERROR``, ``SUCCESS`` or ``VIOLATION`` (with a detail)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # gymnasium's checker warns on odd inputs; the outcome is what counts
            produced = call()
    except (ValueError, TypeError) as exc:
        message = str(exc).split(GYM_MAKE_SUFFIX)[0]
        if any(name in message for name in names):
            return ERROR, message
        return VIOLATION, f"{type(exc).__name__} naming none of {list(names)}: {message[:4 * REPR_MAX_CHARS]}"
    except Exception as exc:  # the property under test: nothing but ValueError/TypeError may escape
        return VIOLATION, f"{type(exc).__name__} (not ValueError/TypeError): {str(exc)[:4 * REPR_MAX_CHARS]}"
    if must_fail:
        return VIOLATION, "a bad input was accepted"
    problem = non_finite(produced)
    return (VIOLATION, f"non-finite {problem}") if problem else (SUCCESS, "")


class Runner:
    """Makes and caches the envs the entry points are called on, and calls them."""

    def __init__(self) -> None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rgb_array rendering only, but never open a window
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        self._envs: dict[Any, Any] = {}

    def _env(self, env_id: str, kwargs: tuple[tuple[str, Any], ...] = ()) -> Any:
        import gymnasium as gym

        key = (env_id, kwargs)
        if key not in self._envs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._envs[key] = gym.make(env_id, **dict(kwargs))
                self._envs[key].reset(seed=0)
        return self._envs[key]

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()

    @staticmethod
    def _steps(env: Any, count: int) -> list[Any]:
        zero = np.zeros(3, dtype=np.float32)
        return [env.step(zero) for _ in range(count)]

    def make(self, case: FuzzInput) -> list[Any]:
        import gymnasium as gym

        env = gym.make(case.env_id, **case.value)
        try:
            produced: list[Any] = [env.reset(seed=0)]
            produced += self._steps(env, STEPS_AFTER_RESET)
            if case.value.get("render_mode") == "rgb_array":
                frame = env.render()
                width, height = env.unwrapped.render_size
                if frame.shape != (height, width, 3):
                    raise AssertionError(f"frame of shape {frame.shape} for render_size {(width, height)}")
                produced.append(frame)
            return produced
        finally:
            env.close()

    def reset(self, case: FuzzInput) -> list[Any]:
        env = self._env(case.env_id)
        seed, options = case.value
        return [env.reset(seed=seed, options=options), *self._steps(env, STEPS_AFTER_RESET)]

    def step(self, case: FuzzInput) -> list[Any]:
        env = self._env(case.env_id, case.env_kwargs)
        outcome = env.step(case.value)
        if outcome[2] or outcome[3]:
            env.reset()
        return [outcome]

    def run(self, case: FuzzInput) -> tuple[str, str]:
        return judge(lambda: getattr(self, case.entry)(case), case.names, case.must_fail)


# --- strategies -----------------------------------------------------------------------------------
def _env_defaults() -> dict[str, Any]:
    from .env import SpaceCaptureEnv

    params = inspect.signature(SpaceCaptureEnv.__init__).parameters
    return {name: p.default for name, p in params.items() if p.default is not inspect.Parameter.empty}


def _env_ids() -> list[str]:
    from . import ENV_IDS  # re-read: ids may be renamed between versions

    return list(ENV_IDS)


def _near(default: float, lo: float | None, hi: float | None, fraction: float) -> tuple[float, float]:
    """The interval default × [1 − fraction, 1 + fraction] clipped to [lo, hi] (a zero default: the range's low end)."""
    lo_ = -math.inf if lo is None else lo
    hi_ = math.inf if hi is None else hi
    if default == 0.0:
        return lo_, lo_ + ZERO_DEFAULT_SPAN * (hi_ - lo_)
    spread = abs(default) * fraction
    return max(lo_, default - spread), min(hi_, default + spread)


class Strategies:
    """The hypothesis strategies, built once hypothesis is imported.  Each draws a :class:`FuzzInput`."""

    def __init__(self) -> None:
        self.hyp = _hypothesis()
        self.st = self.hyp.strategies
        self.env_defaults = _env_defaults()
        self.env_ids = _env_ids()

    # values ---------------------------------------------------------------------------------------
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
            st.integers(min_value=math.ceil(lo), max_value=math.floor(hi)) if math.ceil(lo) <= math.floor(hi)
            else floats,
        )

    def field_value(self, default: Any, lo: float | None, hi: float | None, near: float | None) -> SearchStrategy:
        """``(value, is_bad)`` for a spec field shaped like ``default`` (a number or a tuple of numbers)."""
        st = self.st

        def good_scalar(d: float) -> SearchStrategy:
            if near is None:
                return self.good_number(lo if lo is not None else d, hi if hi is not None else d)
            return self.good_number(*_near(d, lo, hi, near))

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

    # entry points ---------------------------------------------------------------------------------
    def make(self) -> SearchStrategy:
        """``gym.make`` keyword sets: each keyword valid (near default) or broken."""
        from .env import SCENARIO_MODES
        from .robot import CONTROL_MODES
        from .task import REWARD_MODES

        st, d = self.st, self.env_defaults
        kwarg: dict[str, SearchStrategy] = {}
        for name in ENV_SCALAR_KWARGS:
            lo, hi = _near(d[name], None, None, ENV_SCALAR_FRACTION)
            kwarg[name] = st.one_of(
                self.good_number(lo, hi).map(lambda v, n=name: (v, (n,), False)),
                st.one_of(self.bad_type(), self.bad_number(0.0, FAR_OUT_OF_RANGE), st.just(-1.0), st.just([1.0]))
                .map(lambda v, n=name: (v, (n,), True)),
            )
        for name, choices in (("control_mode", CONTROL_MODES), ("reward_mode", REWARD_MODES)):
            kwarg[name] = st.one_of(
                st.sampled_from(choices).map(lambda v, n=name: (v, (n,), False)),
                st.sampled_from(["", "velocity", choices[0].upper(), None, 1, [choices[0]], np.array([choices[0]])])
                .map(lambda v, n=name: (v, (n,), True)),
            )
        kwarg["render_mode"] = st.one_of(
            st.sampled_from([None, "rgb_array"]).map(lambda v: (v, ("render_mode",), False)),
            # Strings only: gym.make itself calls render_mode.endswith() on a mode the env does not list.
            st.sampled_from(["ascii", "RGB_ARRAY", "", "rgb"]).map(lambda v: (v, ("render_mode",), True)),
        )
        side = st.integers(64, MAX_PIXELS_DRAWN)
        kwarg["render_size"] = st.one_of(
            st.tuples(side, side).map(lambda v: ((v[0], v[1]), ("render_size",), False)),
            st.one_of(
                st.tuples(st.integers(max_value=63) | st.integers(min_value=4097), side),
                st.tuples(side, st.integers(max_value=63) | st.integers(min_value=4097)),
                st.sampled_from([(100000, 100000), (600.0, 600.0), 600, (600,), (600, 600, 3), "600x600",
                                 (True, 600), None, (HUGE_INT, 600)]),
            ).map(lambda v: (v, ("render_size",), True)),
        )  # fmt: skip
        kwarg["scenario"] = st.one_of(
            st.sampled_from(SCENARIO_MODES).map(lambda v: (v, ("scenario",), False)),
            # Limits may be drawn too (near defaults): keep the scenario's valid values well inside them.
            self.scenario(ActuatorLimits(), shrink=1.0 - NEAR_DEFAULT_FRACTION, beyond_limits=False),
            st.sampled_from(["E", "paper ", "", 5, None, ["paper"]]).map(lambda v: (v, ("scenario",), True)),
        )
        for owner, (cls, physical) in CONFIG_GROUPS.items():
            kwarg[owner] = self.group(owner, cls, physical)

        @st.composite
        def draw_case(draw: Any) -> FuzzInput:
            env_id = draw(st.sampled_from(self.env_ids))
            chosen = draw(st.lists(st.sampled_from(sorted(kwarg)), max_size=MUTATIONS_MAX, unique=True))
            kwargs, bad_names, all_names = {}, [], []
            for name in chosen:
                value, names, bad = draw(kwarg[name])
                kwargs[name] = value
                all_names += names
                if bad:
                    bad_names += names
            if draw(st.integers(0, 19)) == 0:  # now and then a keyword the env does not have
                kwargs["time_limit"] = 100.0
                bad_names.append("time_limit")
            return FuzzInput("make", env_id, kwargs, tuple(bad_names or all_names), bool(bad_names))

        return draw_case()

    def reset(self) -> SearchStrategy:
        """``reset(seed=..., options=...)``: valid seeds, scenario options valid or broken, options not a dict."""
        st = self.st
        seeds = st.one_of(st.none(), st.integers(0, 2**32), st.integers(min_value=0), st.just(HUGE_INT))
        options = st.one_of(
            st.sampled_from([None, {}]).map(lambda o: (o, ("options",), False)),
            self.scenario(ActuatorLimits()).map(
                lambda s: ({"scenario": s[0]}, s[1], s[2])
            ),
            st.sampled_from(["scenario", 5, [("scenario", None)], ("scenario",)]).map(
                lambda o: (o, ("options",), True)
            ),
            st.sampled_from(["paper", None, 5, [1.0]]).map(lambda s: ({"scenario": s}, ("scenario",), True)),
            st.sampled_from(["scenaro", "seed", "Scenario"]).map(lambda k: ({k: {}}, (k,), True)),
        )

        @st.composite
        def draw_case(draw: Any) -> FuzzInput:
            env_id = draw(st.sampled_from(self.env_ids))
            seed = draw(seeds)
            opts, names, bad = draw(options)
            return FuzzInput("reset", env_id, (seed, opts), names, bad)

        return draw_case()

    def step(self) -> SearchStrategy:
        """Actions of every kind: lists, tuples, arrays of many dtypes and shapes, array-likes, junk."""
        from hypothesis.extra import numpy as hnp

        st = self.st
        finite = st.floats(allow_nan=False, allow_infinity=False)
        real_dtypes = st.sampled_from([np.float16, np.float32, np.float64, np.int8, np.int32, np.int64, np.uint8])
        good = st.one_of(
            st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=3),
            st.lists(finite, min_size=3, max_size=3),  # huge finite values are clipped
            st.tuples(st.integers(-3, 3), st.integers(-3, 3), st.integers(-3, 3)),
            hnp.arrays(real_dtypes, 3, elements={"allow_nan": False, "allow_infinity": False}),
            hnp.arrays(np.float32, 3, elements=st.floats(-1, 1, width=32)).map(ArrayLike),
            st.lists(st.floats(-1, 1, width=32).map(np.float32), min_size=3, max_size=3),
        )
        bad = st.one_of(
            st.lists(st.floats(-1, 1), max_size=6).filter(lambda v: len(v) != 3),
            st.lists(finite, min_size=3, max_size=3).map(lambda v: [v]),
            st.sampled_from([None, "abc", "0.1,0.2,0.3", 0.5, {}, {0: 0.1, 1: 0.2, 2: 0.3}, {0.1, 0.2, 0.3},
                             [[0.1], [0.2, 0.3], 0.4], [None, 0.0, 0.0], ["a", 0.0, 0.0], [HUGE_INT, 0, 0],
                             [1j, 0.0, 0.0], np.array(0.5), np.zeros((1, 3)), np.zeros((3, 1)), BrokenArray(),
                             ArrayLike(np.zeros(4)), ArrayLike([True, False, True])]),
            hnp.arrays(st.sampled_from([np.bool_, np.complex64, np.complex128, "U3", "S3", "M8[s]", "m8[s]"]), 3),
            st.lists(finite, min_size=3, max_size=3).map(lambda v: np.array(v, dtype=object)),
            st.tuples(
                st.lists(st.floats(-1, 1), min_size=3, max_size=3),
                st.integers(0, 2),
                st.sampled_from([math.nan, math.inf, -math.inf]),
                st.sampled_from([np.float16, np.float32, np.float64, float]),
            ).map(lambda t: np.array([*t[0][: t[1]], t[2], *t[0][t[1] + 1 :]], dtype=t[3])),
        )
        good_or_bad = st.one_of(good.map(lambda a: (a, False)), bad.map(lambda a: (a, True)))

        @st.composite
        def draw_case(draw: Any) -> FuzzInput:
            env_kwargs = draw(st.sampled_from(STEP_ENV_KWARGS))
            action, is_bad = draw(good_or_bad)
            return FuzzInput("step", self.env_ids[-1], action, ("action",), is_bad, tuple(env_kwargs.items()))

        return draw_case()


# --- running --------------------------------------------------------------------------------------
def fuzz(
    entry: str,
    examples: int,
    seed: int | None = None,
    derandomize: bool = False,
    stop_on_violation: bool = False,
    runner: Runner | None = None,
) -> Tally:
    """Try ``examples`` generated inputs on ``entry``; with ``stop_on_violation`` the first one raises.

    ``stop_on_violation`` lets hypothesis shrink a violating input to a small
    one and raise ``AssertionError`` with it (the test's mode); otherwise all
    outcomes are counted (the command's mode).
    """
    if entry not in ENTRY_POINTS:
        raise ValueError(f"entry must be one of {ENTRY_POINTS}, got {entry!r}")
    hyp = _hypothesis()
    phases = [hyp.Phase.generate, hyp.Phase.shrink] if stop_on_violation else [hyp.Phase.generate]
    tally = Tally(entry)
    own_runner = runner is None
    runner = runner or Runner()
    strategy = getattr(Strategies(), entry)()

    @hyp.settings(
        max_examples=examples,
        deadline=None,
        derandomize=derandomize,
        database=None,
        phases=phases,
        suppress_health_check=list(hyp.HealthCheck),
        print_blob=False,
    )
    @hyp.given(strategy)
    def probe(case: FuzzInput) -> None:
        outcome, detail = runner.run(case)
        tally.add(case, outcome, detail)
        if outcome == VIOLATION and stop_on_violation:
            raise AssertionError(f"{detail}\n  input: {case!r}")

    if seed is not None and not derandomize:
        probe = hyp.seed(seed)(probe)
    start = time.perf_counter()
    try:
        probe()
    finally:
        tally.wall_s = time.perf_counter() - start
        if own_runner:
            runner.close()
    return tally


def markdown_table(tallies: Iterable[Tally]) -> str:
    """The README's reliability table: examples, clear errors, successes, violations, wall time per entry point."""
    lines = [
        "| entry point | examples | clear errors | successes | violations | wall time (s) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    labels = {"make": "`gym.make(id, **kwargs)`", "reset": "`reset(seed=, options=)`", "step": "`step(action)`"}
    total = Tally("all")
    for t in tallies:
        lines.append(
            f"| {labels[t.entry]} | {t.tried} | {t.errors} | {t.successes} | {len(t.violations)} | {t.wall_s:.1f} |"
        )
        total.tried += t.tried
        total.errors += t.errors
        total.successes += t.successes
        total.violations += t.violations
        total.wall_s += t.wall_s
    lines.append(
        f"| **all** | {total.tried} | {total.errors} | {total.successes} | {len(total.violations)} "
        f"| {total.wall_s:.1f} |"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=5000, help="examples per entry point (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=None, help="hypothesis seed, for a repeatable run")
    parser.add_argument("--entry", choices=ENTRY_POINTS, action="append", help="entry point(s) (default: all)")
    args = parser.parse_args(argv)
    if args.examples < 1:
        parser.error(f"--examples must be ≥ 1, got {args.examples}")
    hyp = _hypothesis()
    runner = Runner()
    try:
        tallies = [fuzz(entry, args.examples, args.seed, runner=runner) for entry in args.entry or ENTRY_POINTS]
    finally:
        runner.close()
    print(markdown_table(tallies))
    print(
        f"\nseed {args.seed if args.seed is not None else 'random'}, hypothesis {hyp.__version__}, numpy "
        f"{np.__version__}, {platform.python_implementation()} {platform.python_version()}, {os.cpu_count()} cores"
    )
    violations = [v for t in tallies for v in t.violations]
    for case, detail in violations[:VIOLATIONS_SHOWN]:
        print(f"\nVIOLATION: {detail}\n  input: {case!r}")
    return 1 if violations else 0


if __name__ == "__main__":
    with contextlib.suppress(BrokenPipeError):
        raise SystemExit(main())
