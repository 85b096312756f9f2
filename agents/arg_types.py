"""Argument types of the ``spacecapture`` command line: each turns one option's text into a checked value.

The one owner of these parsers: :mod:`agents.cli` (evaluate, benchmark) and
:mod:`agents.train` (train) both import them from here, so neither imports the other
for them (no import circle).  Each raises :class:`argparse.ArgumentTypeError`, which
argparse reports as a usage error naming the option.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

__all__ = ["json_object", "non_negative_int", "positive_float", "positive_int"]


def positive_int(text: str) -> int:
    """An integer ≥ 1 (``--episodes``, ``--seeds``, ...)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 1, got {value}")
    return value


def non_negative_int(text: str) -> int:
    """An integer ≥ 0 (seeds, counts that may be zero)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 0, got {value}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, rates)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def json_object(text: str) -> dict[str, Any]:
    """A JSON object (``--env-kwargs '{"time_limit_s": 60}'``)."""
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object like '{{\"time_limit_s\": 60}}', got {text!r}")
    return value
