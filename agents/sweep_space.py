"""The sweep's search spaces and override values: parsed as data, never evaluated as code.

* :func:`parse_space_item` — ``KEY=DIST(ARGS)`` from the command line,
  :func:`load_space_file` — a YAML mapping of KEY to such a string or to a list
  (a choice).  ``DIST``: ``uniform(LOW,HIGH)``, ``loguniform(LOW,HIGH)`` (0 < LOW),
  ``randint(LOW,HIGH)`` (an int in [LOW, HIGH], both included) and
  ``choice(V1,V2,...)`` (each value YAML).  Arguments are read by the bounded
  YAML reader (:mod:`agents.safe_yaml`) and numbers by ``float``.
* :func:`tune_space` — the dimensions as Ray Tune domains;
  :func:`candidate_points` — every bound and choice, to check before a search;
* :func:`yaml_literal`, :func:`override_items` — values as ``--set KEY=VALUE``
  items that the train command parses back to the same values.
"""

from __future__ import annotations

import json
import math
import numbers
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

DISTRIBUTIONS = ("uniform", "loguniform", "randint", "choice")
_SPACE_ITEM = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_.]*)\s*=\s*([a-z]+)\s*\((.*)\)\s*$", re.DOTALL)
_SPACE_VALUE = re.compile(r"^\s*([a-z]+)\s*\((.*)\)\s*$", re.DOTALL)


def yaml_literal(value: Any) -> str:
    """``value`` as YAML text that ``--set`` parses back to the same value (floats keep their dot: 1.0e-05)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f"not a finite number: {number!r}")
        text = repr(number)
        if "e" in text and "." not in text.split("e")[0]:
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"  # PyYAML reads 1e-05 as a string, 1.0e-05 as a float
        return text
    if value is None:
        return "null"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))}: {yaml_literal(v)}" for k, v in value.items()) + "}"
    return json.dumps(str(value))  # a JSON string is a YAML string


def _number(text: Any, where: str, integer: bool = False) -> float | int:
    if isinstance(text, bool):
        raise ValueError(f"{where}: expected a number, got {text!r}")
    try:
        number = float(text)  # float("1e-5") parses the number; nothing is evaluated
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected a number, got {text!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{where}: expected a finite number, got {text!r}")
    if integer:
        if number != int(number):
            raise ValueError(f"{where}: expected an int, got {text!r}")
        return int(number)
    return number


def parse_distribution(key: str, name: str, args_text: str, where: str) -> dict[str, Any]:
    """One search dimension ``{"key", "dist", "args"}`` from ``DIST(ARGS)``; ``ValueError`` naming ``where``."""
    from .safe_yaml import load_yaml

    if name not in DISTRIBUTIONS:
        raise ValueError(f"{where}: unknown distribution {name!r}; one of {', '.join(DISTRIBUTIONS)}")
    values = load_yaml(f"[{args_text}]", f"{where}: the arguments")
    if not isinstance(values, list):
        raise ValueError(f"{where}: the arguments must be a comma-separated list")
    if name == "choice":
        if not values:
            raise ValueError(f"{where}: choice needs at least one value")
        return {"key": key, "dist": name, "args": values}
    if len(values) != 2:
        raise ValueError(f"{where}: {name} takes two bounds (LOW, HIGH), got {len(values)}")
    low, high = (_number(v, where, integer=name == "randint") for v in values)
    if not low < high and not (name == "randint" and low == high):
        raise ValueError(f"{where}: {name} needs LOW < HIGH, got {low!r}, {high!r}")
    if name == "loguniform" and low <= 0:
        raise ValueError(f"{where}: loguniform needs 0 < LOW, got {low!r}")
    return {"key": key, "dist": name, "args": [low, high]}


def parse_space_item(item: str) -> dict[str, Any]:
    """``KEY=DIST(ARGS)`` as a search dimension."""
    match = _SPACE_ITEM.match(str(item))
    if not match:
        raise ValueError(f"--space expects KEY=DIST(ARGS), e.g. 'learning_rate=loguniform(1e-5,1e-3)', got {item!r}")
    key, name, args_text = match.groups()
    return parse_distribution(key, name, args_text, f"--space {key}")


def load_space_file(path: str | Path) -> list[dict[str, Any]]:
    """A YAML mapping of KEY to ``DIST(ARGS)`` or to a list (a choice), as search dimensions."""
    from .safe_yaml import load_yaml_file

    doc = load_yaml_file(Path(path), f"--space-file {str(path)!r}")
    if not isinstance(doc, dict) or not doc:
        raise ValueError(f"--space-file {str(path)!r}: expected a mapping of KEY to DIST(ARGS) or to a list")
    dims = []
    for key, spec in doc.items():
        where = f"--space-file {str(path)!r}: {key}"
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", key):
            raise ValueError(f"{where}: not a hyper-parameter key")
        if isinstance(spec, list):
            if not spec:
                raise ValueError(f"{where}: an empty choice")
            dims.append({"key": key, "dist": "choice", "args": spec})
            continue
        match = _SPACE_VALUE.match(spec) if isinstance(spec, str) else None
        if not match:
            raise ValueError(f"{where}: expected DIST(ARGS) or a list, got {spec!r}")
        dims.append(parse_distribution(key, *match.groups(), where))
    return dims


def check_space(dims: Sequence[Mapping[str, Any]]) -> None:
    """``ValueError`` if a key is given twice."""
    keys = [d["key"] for d in dims]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ValueError(f"--space: {', '.join(twice)} given more than once")


def tune_space(dims: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Tune's search space; a choice's values are their YAML text (Optuna's categories must be scalars)."""
    from ray import tune

    space: dict[str, Any] = {}
    for dim in dims:
        low_high = dim["args"]
        if dim["dist"] == "uniform":
            space[dim["key"]] = tune.uniform(*low_high)
        elif dim["dist"] == "loguniform":
            space[dim["key"]] = tune.loguniform(*low_high)
        elif dim["dist"] == "randint":
            space[dim["key"]] = tune.randint(low_high[0], low_high[1] + 1)  # Tune's upper bound is excluded
        else:
            space[dim["key"]] = tune.choice([yaml_literal(v) for v in dim["args"]])
    return space


def candidate_points(dims: Sequence[Mapping[str, Any]]) -> list[dict[str, str]]:
    """Overrides to check before the sweep: every bound and choice of each dimension, the others at their first."""
    first = {d["key"]: yaml_literal(d["args"][0]) for d in dims}
    points = [first]
    for dim in dims:
        for value in dim["args"][1:]:
            points.append({**first, dim["key"]: yaml_literal(value)})
    return points


def override_items(sampled: Mapping[str, Any]) -> list[str]:
    """``--set`` items of sampled values (a choice's value already is YAML text)."""
    return [f"{k}={v if isinstance(v, str) else yaml_literal(v)}" for k, v in sorted(sampled.items())]


__all__ = [
    "DISTRIBUTIONS",
    "candidate_points",
    "check_space",
    "load_space_file",
    "override_items",
    "parse_distribution",
    "parse_space_item",
    "tune_space",
    "yaml_literal",
]
