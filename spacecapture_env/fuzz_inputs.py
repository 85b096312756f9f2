"""The fuzz's inputs: :class:`FuzzInput` and the hypothesis strategies that draw them per entry point.

:class:`Strategies` has one strategy per entry point (``make``, ``reset``,
``step``), each drawing a :class:`FuzzInput`: what to call, with what, which
field names an error must mention, and whether the input is known to be bad.
Single values (numbers, config fields, scenarios) come from
:class:`spacecapture_env.fuzz_values.ValueStrategies`; the harness that runs
the inputs and judges the outcomes is :mod:`spacecapture_env.fuzz`.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .fuzz_values import HUGE_INT, MUTATIONS_MAX, NEAR_DEFAULT_FRACTION, ValueStrategies, near_interval
from .params import ActuatorLimits, RobotParams, SensorNoise
from .task import RewardWeights

if TYPE_CHECKING:
    from hypothesis.strategies import SearchStrategy

ENTRY_POINTS = ("make", "reset", "step")
ENV_SCALAR_FRACTION = 0.2  # env keyword numbers drawn in default × [0.8, 1.2]
MAX_PIXELS_DRAWN = 1024  # valid render sizes drawn up to this (bigger frames are slow, not more telling)
FAR_OUT_OF_RANGE = 1e6  # above every scalar env keyword's upper limit, in its unit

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


def _env_defaults() -> dict[str, Any]:
    from .env import SpaceCaptureEnv

    params = inspect.signature(SpaceCaptureEnv.__init__).parameters
    return {name: p.default for name, p in params.items() if p.default is not inspect.Parameter.empty}


def _env_ids() -> list[str]:
    from . import ENV_IDS  # re-read: ids may be renamed between versions

    return list(ENV_IDS)


class Strategies(ValueStrategies):
    """The entry points' hypothesis strategies, built once hypothesis is imported; each draws a :class:`FuzzInput`."""

    def __init__(self) -> None:
        super().__init__()
        self.env_defaults = _env_defaults()
        self.env_ids = _env_ids()

    # entry points ---------------------------------------------------------------------------------
    def make(self) -> SearchStrategy:
        """``gym.make`` keyword sets: each keyword valid (near default) or broken."""
        from .env import SCENARIO_MODES
        from .robot import CONTROL_MODES
        from .task import REWARD_MODES

        st, d = self.st, self.env_defaults
        kwarg: dict[str, SearchStrategy] = {}
        for name in ENV_SCALAR_KWARGS:
            lo, hi = near_interval(d[name], None, None, ENV_SCALAR_FRACTION)
            kwarg[name] = st.one_of(
                self.good_number(lo, hi).map(lambda v, n=name: (v, (n,), False)),
                st.one_of(self.bad_type(), self.bad_number(0.0, FAR_OUT_OF_RANGE), st.just(-1.0), st.just([1.0])).map(
                    lambda v, n=name: (v, (n,), True)
                ),
            )
        for name, choices in (("control_mode", CONTROL_MODES), ("reward_mode", REWARD_MODES)):
            kwarg[name] = st.one_of(
                st.sampled_from(choices).map(lambda v, n=name: (v, (n,), False)),
                st.sampled_from(
                    ["", "velocity", choices[0].upper(), None, 1, [choices[0]], np.array([choices[0]])]
                ).map(lambda v, n=name: (v, (n,), True)),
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
            self.scenario(ActuatorLimits()).map(lambda s: ({"scenario": s[0]}, s[1], s[2])),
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
            st.sampled_from(
                [
                    None,
                    "abc",
                    "0.1,0.2,0.3",
                    0.5,
                    {},
                    {0: 0.1, 1: 0.2, 2: 0.3},
                    {0.1, 0.2, 0.3},
                    [[0.1], [0.2, 0.3], 0.4],
                    [None, 0.0, 0.0],
                    ["a", 0.0, 0.0],
                    [HUGE_INT, 0, 0],
                    [1j, 0.0, 0.0],
                    np.array(0.5),
                    np.zeros((1, 3)),
                    np.zeros((3, 1)),
                    BrokenArray(),
                    ArrayLike(np.zeros(4)),
                    ArrayLike([True, False, True]),
                ]
            ),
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


__all__ = [
    "CONFIG_GROUPS",
    "ENTRY_POINTS",
    "ENV_SCALAR_KWARGS",
    "STEP_ENV_KWARGS",
    "ArrayLike",
    "BrokenArray",
    "FuzzInput",
    "Strategies",
]
