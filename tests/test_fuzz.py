"""Property-based test of every public entry point (strategies shared with ``python -m spacecapture_env.fuzz``).

For any generated ``gym.make`` kwargs, ``reset(seed, options)`` or action:
either the call raises ``ValueError``/``TypeError`` naming the field, or it
works and every number it returns is finite; a known-bad input must raise.
Derandomized, so CI sees the same examples on every run.
"""

import math

import numpy as np
import pytest

pytest.importorskip("hypothesis")

from spacecapture_env import fuzz

# Examples per entry point: about 15 s in all on a 2-core machine (make ≈ 12 ms, reset ≈ 10 ms, step ≈ 3 ms each).
EXAMPLES = {"make": 400, "reset": 400, "step": 800}
MIN_SHARE = 0.1  # each outcome (clear error, success) must be at least this share of the examples


@pytest.mark.parametrize("entry", fuzz.ENTRY_POINTS)
def test_every_input_is_a_clear_error_or_a_finite_result(entry):
    tally = fuzz.fuzz(entry, EXAMPLES[entry], derandomize=True, stop_on_violation=True)
    assert not tally.violations
    # Both kinds of input were really exercised: the strategies are not degenerate.
    assert tally.errors >= MIN_SHARE * tally.tried
    assert tally.successes >= MIN_SHARE * tally.tried


# --- the oracle itself can fail -------------------------------------------------------------------
def _raise(exc):
    def call():
        raise exc

    return call


@pytest.mark.parametrize(
    ("call", "must_fail", "expected"),
    [
        (_raise(ValueError("limits.wheel_torque_max=-1 is outside [0.0001, 100]")), True, fuzz.ERROR),
        (_raise(TypeError("action must be a float array of shape (3,)")), True, fuzz.VIOLATION),  # wrong field
        (_raise(ValueError("high - low < 0")), True, fuzz.VIOLATION),
        (_raise(OverflowError("int too large to convert to float")), True, fuzz.VIOLATION),
        (_raise(IndexError("tuple index out of range")), True, fuzz.VIOLATION),
        (_raise(RuntimeError("could not sample")), False, fuzz.VIOLATION),
        (lambda: [np.zeros(12, dtype=np.float32), 0.0, {"t": 0.05}], False, fuzz.SUCCESS),
        (lambda: [np.zeros(12, dtype=np.float32), 0.0, {"t": 0.05}], True, fuzz.VIOLATION),  # bad input accepted
        (lambda: [np.array([0.0, math.inf]), 0.0], False, fuzz.VIOLATION),
        (lambda: [np.zeros(2), math.nan], False, fuzz.VIOLATION),
        (lambda: [np.zeros(2), {"info": {"x": np.array([np.nan])}}], False, fuzz.VIOLATION),
    ],
    ids=[
        "names-field",
        "names-other-field",
        "numpy-message",
        "overflow",
        "index",
        "runtime",
        "finite",
        "accepted-bad",
        "inf-obs",
        "nan-reward",
        "nan-info",
    ],
)
def test_the_judge_flags_each_kind_of_violation(call, must_fail, expected):
    outcome, _ = fuzz.judge(call, ("wheel_torque_max",), must_fail)
    assert outcome == expected


def test_gym_make_suffix_does_not_count_as_naming_the_field():
    """gym.make appends the kwargs (every field name) to a re-raised error: only the env's own words count."""
    message = "bad thing was raised from the environment creator for X with kwargs ({'wheel_torque_max': 1})"
    outcome, _ = fuzz.judge(_raise(ValueError(message)), ("wheel_torque_max",), True)
    assert outcome == fuzz.VIOLATION


def test_command_prints_the_table(capsys):
    assert fuzz.main(["--examples", "20", "--seed", "3", "--entry", "step"]) == 0
    out = capsys.readouterr().out
    assert "| `step(action)` | 20 |" in out
    assert "| entry point | examples | clear errors | successes | violations | wall time (s) |" in out
