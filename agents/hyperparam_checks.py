"""Checkers of single hyper-parameter values: one job, each value's type and range, or a ``ValueError`` naming it.

A checker is called ``check(where, key, value)`` (``where``: the file and
section or ``--set``; ``key``: the dotted field name) and returns the value
normalized to plain data (``int``, ``float``, ``lin_<x>`` schedule strings,
activation names), or raises ``ValueError`` naming the field, its allowed
range and the value (cut to :data:`MAX_SHOWN_CHARS`).  They know no
algorithm: :mod:`agents.algorithm_hyperparams` assembles them into each
algorithm's schema.  rl_zoo3's strings that it would ``eval``
(``policy_kwargs``, ``normalize``) are read by
:func:`agents.zoo_literal.parse_zoo_expression`, never evaluated.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .safe_load import MAX_LAYER_WIDTH, MAX_LAYERS

Checker = Callable[[str, str, Any], Any]
SCHEDULE_PATTERN = re.compile(r"^lin_([0-9.eE+-]+)$")
MAX_LEARNING_RATE = 1.0  # Adam diverges to NaN long before this
MAX_TIMESTEPS = 10**12  # far beyond any run on this benchmark; bounds a typo such as 1e30
MAX_SHOWN_CHARS = 200  # a bad value is echoed at most this long in an error message
# The project's own settings, which rl_zoo3 would hand to the SB3 constructor (a TypeError there).
PROJECT_OPTIONS = {"bc_epochs": "--bc-epochs", "bc_batch_size": "--bc-batch-size", "bc_lr": "--bc-lr"}
# rl_zoo3 keys that name Python objects to import or build, or settings this project keeps elsewhere.
ZOO_UNSUPPORTED = {
    "env_wrapper": "it imports a wrapper class by name",
    "vec_env_wrapper": "it imports a wrapper class by name",
    "callback": "it imports callback classes by name",
    "replay_buffer_class": "it imports a class by name; SAC and TQC take replay_buffer_class: HerReplayBuffer",
    "replay_buffer_kwargs": "it is evaluated as Python; SAC and TQC take HerReplayBuffer's",
    "monitor_kwargs": "it is evaluated as Python",
    "env_kwargs": "pass them with --env-kwargs JSON",
}


def where_key(where: str, key: str) -> str:
    """``"<where>: '<key>'"``, the prefix of every error message."""
    return f"{where}: {key!r}"


def shown(value: Any) -> str:
    """``repr(value)`` cut to :data:`MAX_SHOWN_CHARS`: an error message never prints a huge value."""
    text = repr(value)
    return text if len(text) <= MAX_SHOWN_CHARS else f"{text[:MAX_SHOWN_CHARS]}… ({len(text)} characters)"


def is_int(value: Any) -> bool:
    """An int or numpy integer, not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def int_in(lo: int | None = None, hi: int | None = None, also: tuple[int, ...] = ()) -> Checker:
    """An int in [lo, hi] (either bound may be None), or one of the special values ``also`` (e.g. −1)."""

    def check(where: str, key: str, value: Any) -> int:
        if is_int(value) and (int(value) in also or ((lo is None or value >= lo) and (hi is None or value <= hi))):
            return int(value)
        bounds = f"≥ {lo}" if hi is None else f"in [{lo}, {hi}]"
        extra = f" (or {', '.join(map(str, also))})" if also else ""
        raise ValueError(f"{where_key(where, key)} must be an int {bounds}{extra}, got {shown(value)}")

    return check


def to_float(value: Any) -> float | None:
    """``value`` as a float, or None if it is not a number (bools are not)."""
    # YAML 1.1 (PyYAML) reads "3e-4" as a string: numeric strings are accepted for float fields.
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def float_in(lo: float | None = None, hi: float | None = None, lo_open: bool = False, hi_open: bool = False) -> Checker:
    """A finite number between ``lo`` and ``hi`` (open or closed at each end; None: unbounded)."""

    def check(where: str, key: str, value: Any) -> float:
        x = to_float(value)
        ok = x is not None and math.isfinite(x)
        if ok and lo is not None:
            ok = x > lo if lo_open else x >= lo
        if ok and hi is not None:
            ok = x < hi if hi_open else x <= hi
        if not ok:
            parts = []
            if lo is not None:
                parts.append(f"{'>' if lo_open else '≥'} {lo:g}")
            if hi is not None:
                parts.append(f"{'<' if hi_open else '≤'} {hi:g}")
            bounds = (" " + " and ".join(parts)) if parts else ""
            raise ValueError(f"{where_key(where, key)} must be a finite number{bounds}, got {shown(value)}")
        return float(x)  # type: ignore[arg-type]

    return check


def boolean(where: str, key: str, value: Any) -> bool:
    """``true`` or ``false``."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{where_key(where, key)} must be true or false, got {shown(value)}")


def choice(*options: str) -> Checker:
    """One of the strings ``options``."""

    def check(where: str, key: str, value: Any) -> str:
        if isinstance(value, str) and value in options:
            return value
        raise ValueError(f"{where_key(where, key)} must be one of {list(options)}, got {shown(value)}")

    return check


def schedule(where: str, key: str, value: Any, hi: float | None = None) -> float | str:
    """A number in (0, hi], or ``lin_<x>``: linear decay from x to 0 over the run (rl-zoo's notation)."""

    def ok(x: float | None) -> bool:
        return x is not None and math.isfinite(x) and x > 0 and (hi is None or x <= hi)

    if isinstance(value, str):
        match = SCHEDULE_PATTERN.match(value.strip())
        if match:
            x = to_float(match.group(1))
            if ok(x):
                return f"lin_{x:g}"
    x = to_float(value)
    if ok(x):
        return x  # type: ignore[return-value]
    bounds = "> 0" if hi is None else f"in (0, {hi:g}]"
    raise ValueError(
        f"{where_key(where, key)} must be a number {bounds} or 'lin_<number>' (linear decay), got {shown(value)}"
    )


learning_rate = functools.partial(schedule, hi=MAX_LEARNING_RATE)


def optional(check: Checker) -> Checker:
    """``check``, or None (SB3's "off", e.g. ``target_kl``)."""

    def inner(where: str, key: str, value: Any) -> Any:
        return None if value is None else check(where, key, value)

    return inner


def entropy_coefficient(where: str, key: str, value: Any) -> float | str:
    """SAC/TQC's ``ent_coef``: a number ≥ 0, ``auto``, or ``auto_<initial value>`` (tuned from there)."""
    if isinstance(value, str) and (value == "auto" or value.startswith("auto_")):
        if value == "auto":
            return value
        x = to_float(value[5:])
        if x is not None and math.isfinite(x) and x > 0:
            return value
    x = to_float(value)
    if x is not None and math.isfinite(x) and x >= 0:
        return x
    raise ValueError(
        f"{where_key(where, key)} must be a number ≥ 0, 'auto' or 'auto_<initial value>', got {shown(value)}"
    )


def target_entropy(where: str, key: str, value: Any) -> float | str:
    """``auto`` (−dim action) or a number."""
    if value == "auto":
        return value
    return float_in()(where, key, value)


def train_freq(where: str, key: str, value: Any) -> int | list[Any]:
    """An int ≥ 1 (steps), or ``[n, "step" | "episode"]``."""
    if is_int(value) and value >= 1:
        return int(value)
    if (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and is_int(value[0])
        and value[0] >= 1
        and value[1] in ("step", "episode")
    ):
        return [int(value[0]), value[1]]
    raise ValueError(f"{where_key(where, key)} must be an int ≥ 1 or [int ≥ 1, 'step' | 'episode'], got {shown(value)}")


def layers(where: str, key: str, value: Any) -> list[int]:
    """At most :data:`MAX_LAYERS` hidden layer widths in [1, :data:`MAX_LAYER_WIDTH`] (an empty list: none)."""
    if (
        isinstance(value, (list, tuple))
        and len(value) <= MAX_LAYERS
        and all(is_int(v) and 1 <= v <= MAX_LAYER_WIDTH for v in value)
    ):
        return [int(v) for v in value]
    raise ValueError(
        f"{where_key(where, key)} must be a list of at most {MAX_LAYERS} layer widths (ints in "
        f"[1, {MAX_LAYER_WIDTH}]), got {shown(value)}"
    )


def net_arch(heads: tuple[str, ...]) -> Checker:
    """One list of layers for every head, or a mapping from the heads ``heads`` (pi/vf, pi/qf) to layers."""

    def check(where: str, key: str, value: Any) -> Any:
        if isinstance(value, Mapping):
            reject_unknown(value, heads, f"{where}: {key}")
            return {head: layers(where, f"{key}.{head}", widths) for head, widths in value.items()}
        return layers(where, key, value)

    return check


def mapping(schema: Mapping[str, Checker]) -> Checker:
    """A mapping whose keys are among ``schema``'s, each value checked by its checker."""

    def check(where: str, key: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise ValueError(
                f"{where_key(where, key)} must be a mapping with keys among {sorted(schema)}, got {shown(value)}"
            )
        reject_unknown(value, schema, f"{where}: {key}")
        return {k: schema[k](where, f"{key}.{k}", v) for k, v in value.items()}

    return check


NORMALIZE_SCHEMA: dict[str, Checker] = {
    "norm_obs": boolean,
    "norm_reward": boolean,
    "clip_obs": float_in(0.0, lo_open=True),
    "clip_reward": float_in(0.0, lo_open=True),
    "epsilon": float_in(0.0, lo_open=True),
}


# Hindsight experience replay (SB3's HerReplayBuffer), rl_zoo3's keys replay_buffer_class / replay_buffer_kwargs.
HER_BUFFER_CLASSES = ("HerReplayBuffer",)  # the one class the name may give (rl_zoo3 evaluates it; this maps it)
GOAL_SELECTION_STRATEGIES = ("future", "final", "episode")
MAX_SAMPLED_GOALS = 64  # virtual transitions per real one; the HER paper uses 4, beyond ~16 real ones vanish
HER_KWARGS_SCHEMA: dict[str, Checker] = {
    "n_sampled_goal": int_in(1, MAX_SAMPLED_GOALS),
    "goal_selection_strategy": choice(*GOAL_SELECTION_STRATEGIES),
}


def replay_buffer_kwargs(where: str, key: str, value: Any) -> dict[str, Any]:
    """HerReplayBuffer's ``n_sampled_goal`` and ``goal_selection_strategy`` (rl_zoo3's ``"dict(...)"`` string)."""
    value = zoo_expression(where, key, value)
    if isinstance(value, Mapping) and "copy_info_dict" in value:
        raise ValueError(
            f"{where_key(where, key)}: 'copy_info_dict' is not supported (the env's compute_reward does not read "
            "info, and info dicts cannot be checkpointed without pickle)"
        )
    return mapping(HER_KWARGS_SCHEMA)(where, key, value)


def zoo_expression(where: str, key: str, value: Any) -> Any:
    """rl_zoo3's string form (``"dict(...)"``, ``"{'k': v}"``) read as a literal, never evaluated."""
    if isinstance(value, str):
        from .zoo_literal import parse_zoo_expression

        return parse_zoo_expression(value, where_key(where, key))
    return value


def normalize(where: str, key: str, value: Any) -> bool | dict[str, Any]:
    """``true`` (VecNormalize's defaults: observations *and* rewards, as in rl-zoo), ``false``, or its kwargs."""
    value = zoo_expression(where, key, value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    return mapping(NORMALIZE_SCHEMA)(where, key, value)


def timesteps(where: str, key: str, value: Any) -> int:
    """rl_zoo3's ``n_timesteps``, often written ``!!float 1e5``: an int, or a float with an integral value."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        value = int(value)
    return int_in(1, MAX_TIMESTEPS)(where, key, value)


def reject_unknown(keys: Mapping[str, Any], allowed: Any, where: str) -> None:
    """``ValueError`` for the first key of ``keys`` not in ``allowed``, with a hint (a close name, the flag)."""
    for key in keys:
        if key in PROJECT_OPTIONS and key not in allowed:
            raise ValueError(
                f"{where}: {key!r} is a spacecapture train option, not an rl_zoo3 hyper-parameter (rl_zoo3 would "
                f"pass it to the SB3 constructor): use {PROJECT_OPTIONS[key]} instead"
            )
        if key in ZOO_UNSUPPORTED and key not in allowed:
            raise ValueError(
                f"{where}: {key!r} is an rl_zoo3 key that spacecapture train does not support "
                f"({ZOO_UNSUPPORTED[key]}); train such a file with python -m rl_zoo3.train"
            )
        if not isinstance(key, str) or key not in allowed:
            close = difflib.get_close_matches(str(key), [str(a) for a in allowed], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"{where}: unknown key {key!r}{hint}; allowed: {sorted(allowed)}")


__all__ = [
    "GOAL_SELECTION_STRATEGIES",
    "HER_BUFFER_CLASSES",
    "HER_KWARGS_SCHEMA",
    "NORMALIZE_SCHEMA",
    "PROJECT_OPTIONS",
    "SCHEDULE_PATTERN",
    "ZOO_UNSUPPORTED",
    "Checker",
    "boolean",
    "choice",
    "entropy_coefficient",
    "float_in",
    "int_in",
    "is_int",
    "layers",
    "learning_rate",
    "mapping",
    "net_arch",
    "normalize",
    "optional",
    "reject_unknown",
    "replay_buffer_kwargs",
    "schedule",
    "shown",
    "target_entropy",
    "timesteps",
    "to_float",
    "train_freq",
    "where_key",
    "zoo_expression",
]
