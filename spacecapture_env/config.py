"""Validated configuration records.

Every configurable number lives in a frozen dataclass whose fields carry their
unit and allowed range in ``metadata``.  :func:`from_mapping` builds one from a
plain dict (keyword arguments, YAML, ``reset(options=...)``) and rejects
misspelt keys and out-of-range values with an error that names both, so a typo
can never be silently ignored.

A field's *shape* comes from its default: a tuple default takes a sequence of
exactly that many numbers, a number default takes one number (never a
sequence).  Values are stored as Python floats (tuples of floats), whatever
real-number type they came in as.  A wrong type or shape raises
:class:`InputTypeError`, a wrong value (non-finite, out of range, too large
for a float) raises ``ValueError``; both name the field and what it allows.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

REPR_MAX_CHARS = 60  # a 400-digit int or a huge array is cut to this in messages
SEQUENCE_TYPES = (list, tuple, np.ndarray)  # what a tuple-valued field accepts


class InputTypeError(TypeError, ValueError):
    """A value of the wrong type or shape for a field.

    A ``TypeError`` — and also a ``ValueError``, because every bad input raised
    ``ValueError`` before types were checked apart, and callers catch that.
    """


def short_repr(value: Any) -> str:
    """``repr(value)``, cut to ``REPR_MAX_CHARS`` so a huge input does not flood the message."""
    text = repr(value)
    return text if len(text) <= REPR_MAX_CHARS else text[: REPR_MAX_CHARS - 3] + "..."


def spec(default: Any, lo: float | None = None, hi: float | None = None, unit: str = "", doc: str = "") -> Any:
    """A dataclass field with an allowed closed range ``[lo, hi]`` and a unit."""
    return dataclasses.field(default=default, metadata={"lo": lo, "hi": hi, "unit": unit, "doc": doc})


def range_text(lo: float | None, hi: float | None, unit: str = "") -> str:
    """``[lo, hi] unit`` as the error messages write it (open ends as ±inf)."""
    return f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}] {unit}".rstrip()


def _real(owner: str, name: str, v: Any, lo: float | None, hi: float | None, unit: str) -> float:
    """One entry as a finite float in ``[lo, hi]``, or an error naming ``owner.name``."""
    # bool is an int subclass (and np.bool_ is not a number at all): True is never a meant magnitude.
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        raise InputTypeError(
            f"{owner}.{name} must be a real number in {range_text(lo, hi, unit)}, "
            f"got {type(v).__name__} {short_repr(v)}"
        )
    try:
        x = float(v)
    except OverflowError:  # an int (or Fraction) beyond the float range: surely out of any range here
        raise ValueError(
            f"{owner}.{name}={short_repr(v)} is too large; allowed range {range_text(lo, hi, unit)}"
        ) from None
    if not math.isfinite(x):
        raise ValueError(f"{owner}.{name} must be finite, got {v!r}; allowed range {range_text(lo, hi, unit)}")
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise ValueError(f"{owner}.{name}={v!r} is outside the allowed range {range_text(lo, hi, unit)}")
    return x


def check_range(
    owner: str,
    name: str,
    value: Any,
    lo: float | None,
    hi: float | None,
    unit: str = "",
    length: int | None = None,
) -> Any:
    """``value`` as a float — or, with ``length``, a tuple of ``length`` floats — each finite and in range.

    Raises :class:`InputTypeError` for a non-number, a sequence where one number
    is expected (``length=None``) or a non-sequence where ``length`` numbers are,
    and ``ValueError`` for a wrong length, a non-finite or out-of-range entry;
    every message names ``owner.name`` and the allowed range.
    """
    if length is None:
        if isinstance(value, (*SEQUENCE_TYPES, Mapping, set)):  # a str is refused below, as not a number
            raise InputTypeError(
                f"{owner}.{name} must be a single number in {range_text(lo, hi, unit)}, "
                f"got {type(value).__name__} {short_repr(value)}"
            )
        return _real(owner, name, value, lo, hi, unit)
    if not isinstance(value, SEQUENCE_TYPES) or (isinstance(value, np.ndarray) and value.ndim != 1):
        raise InputTypeError(
            f"{owner}.{name} must be a list of {length} numbers, each in {range_text(lo, hi, unit)}, "
            f"got {type(value).__name__} {short_repr(value)}"
        )
    if len(value) != length:
        raise ValueError(
            f"{owner}.{name} must have exactly {length} entries, each in {range_text(lo, hi, unit)}, "
            f"got {len(value)}: {short_repr(value)}"
        )
    return tuple(_real(owner, f"{name}[{i}]", v, lo, hi, unit) for i, v in enumerate(value))


def validate_fields(obj: Any) -> None:
    """Check and normalize every ``spec`` field of a config dataclass instance (call from ``__post_init__``).

    Each field must have its default's shape (one number, or a tuple of as many
    numbers) and lie in its range; it is stored back as float / tuple of floats
    so equal configurations compare and hash equal whatever types they came in.
    """
    owner = type(obj).__name__
    for f in dataclasses.fields(obj):
        if "lo" not in f.metadata:  # not a spec() field
            continue
        length = len(f.default) if isinstance(f.default, tuple) else None
        meta = f.metadata
        value = check_range(owner, f.name, getattr(obj, f.name), meta["lo"], meta["hi"], meta["unit"], length)
        object.__setattr__(obj, f.name, value)  # frozen dataclass: the documented way to normalize in __post_init__


def reject_unknown_keys(owner: str, mapping: Mapping[str, Any], allowed: list[str] | tuple[str, ...]) -> None:
    """Raise ``ValueError`` for a key not in ``allowed``, suggesting the closest valid one.

    A ``mapping`` that is not a mapping at all raises :class:`InputTypeError`.
    """
    if not isinstance(mapping, Mapping):
        raise InputTypeError(
            f"{owner} must be a mapping (dict) with keys among {sorted(allowed)}, "
            f"got {type(mapping).__name__} {short_repr(mapping)}"
        )
    for key in mapping:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"unknown key {short_repr(key)} in {owner}{hint} Allowed keys: {sorted(allowed)}")


def check_choice(owner: str, name: str, value: Any, choices: tuple[Any, ...]) -> Any:
    """``value`` if it is one of ``choices`` (compared by type, then equality), else an error naming the field.

    Types are compared first so that an array or other object with a loose
    ``==`` (``np.array(["torque"]) == "torque"``) can never slip through.
    """
    for choice in choices:
        if isinstance(value, type(choice)) and value == choice:
            return value
    error = ValueError if any(isinstance(value, type(c)) for c in choices) else InputTypeError
    raise error(f"{owner}.{name} must be one of {choices}, got {short_repr(value)}")


def from_mapping(cls: type[T], mapping: Mapping[str, Any] | T | None, owner: str | None = None) -> T:
    """Build dataclass ``cls`` from a dict, rejecting unknown keys; an instance passes through."""
    if mapping is None:
        return cls()
    if isinstance(mapping, cls):
        return mapping
    owner = owner or cls.__name__
    names = [f.name for f in dataclasses.fields(cls)]
    reject_unknown_keys(owner, mapping, names)
    kwargs = {f.name: mapping[f.name] for f in dataclasses.fields(cls) if f.name in mapping}
    return cls(**kwargs)  # __post_init__ -> validate_fields checks shapes and ranges and normalizes
