"""Validated configuration records.

Every configurable number lives in a frozen dataclass whose fields carry their
unit and allowed range in ``metadata``.  :func:`from_mapping` builds one from a
plain dict (keyword arguments, YAML, ``reset(options=...)``) and rejects
misspelt keys and out-of-range values with an error that names both, so a typo
can never be silently ignored.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


def spec(default: Any, lo: float | None = None, hi: float | None = None, unit: str = "", doc: str = "") -> Any:
    """A dataclass field with an allowed closed range ``[lo, hi]`` and a unit."""
    return dataclasses.field(default=default, metadata={"lo": lo, "hi": hi, "unit": unit, "doc": doc})


def check_range(owner: str, name: str, value: Any, lo: float | None, hi: float | None, unit: str = "") -> None:
    """Raise ``ValueError`` naming ``owner.name`` unless every entry of value is finite and in range."""
    values = value if isinstance(value, (tuple, list)) else (value,)
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{owner}.{name} must be a number, got {v!r}")
        if not math.isfinite(v):
            raise ValueError(f"{owner}.{name} must be finite, got {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
            raise ValueError(f"{owner}.{name}={v!r} is outside the allowed range {rng} {unit}".rstrip())


def validate_fields(obj: Any) -> None:
    """Check every ranged field of a config dataclass instance (call from ``__post_init__``)."""
    owner = type(obj).__name__
    for f in dataclasses.fields(obj):
        if f.metadata.get("lo") is None and f.metadata.get("hi") is None:
            continue
        check_range(owner, f.name, getattr(obj, f.name), f.metadata["lo"], f.metadata["hi"], f.metadata.get("unit", ""))


def reject_unknown_keys(owner: str, mapping: Mapping[str, Any], allowed: list[str] | tuple[str, ...]) -> None:
    """Raise ``ValueError`` for a key not in ``allowed``, suggesting the closest valid one."""
    if not isinstance(mapping, Mapping):
        raise ValueError(f"{owner} must be a mapping (dict), got {type(mapping).__name__}")
    for key in mapping:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"unknown key {key!r} in {owner}{hint} Allowed keys: {sorted(allowed)}")


def from_mapping(cls: type[T], mapping: Mapping[str, Any] | T | None, owner: str | None = None) -> T:
    """Build dataclass ``cls`` from a dict, rejecting unknown keys; an instance passes through."""
    if mapping is None:
        return cls()
    if isinstance(mapping, cls):
        return mapping
    owner = owner or cls.__name__
    names = [f.name for f in dataclasses.fields(cls)]
    reject_unknown_keys(owner, mapping, names)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in mapping:
            value = mapping[f.name]
            if isinstance(f.default, tuple) and isinstance(value, list):
                value = tuple(value)
            kwargs[f.name] = value
    return cls(**kwargs)


def describe(cls: type) -> str:
    """One line per field: name, default, unit, range — used to keep docs in sync with defaults."""
    lines = []
    for f in dataclasses.fields(cls):
        lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
        rng = "" if lo is None and hi is None else f" in [{lo}, {hi}]"
        lines.append(f"{f.name} = {f.default!r} {f.metadata.get('unit', '')}{rng} — {f.metadata.get('doc', '')}")
    return "\n".join(lines)
