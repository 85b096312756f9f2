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

This module is the harness: it runs each input (:class:`Runner`), judges the
outcome (:func:`judge`), counts (:class:`Tally`) and prints the table.  The
inputs are drawn by :class:`spacecapture_env.fuzz_inputs.Strategies` (one
strategy per entry point) from the value strategies of
:mod:`spacecapture_env.fuzz_values`.  The same strategies drive
``tests/test_fuzz.py``.  Hypothesis is imported lazily: only the fuzz and that
test need it (``pip install hypothesis``, or the ``dev`` extra).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from .config import REPR_MAX_CHARS, short_repr
from .fuzz_inputs import ENTRY_POINTS, ArrayLike, BrokenArray, FuzzInput, Strategies
from .fuzz_values import import_hypothesis

ERROR, SUCCESS, VIOLATION = "clear error", "success", "violation"

STEPS_AFTER_RESET = 2  # steps taken after a successful make/reset, to see the first outputs
VIOLATIONS_SHOWN = 5  # the command prints this many violating inputs

# gym.make appends the kwargs (which hold every field name) to a re-raised error; only the env's own text counts.
GYM_MAKE_SUFFIX = " was raised from the environment creator"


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
        return VIOLATION, f"{type(exc).__name__} naming none of {list(names)}: {message[: 4 * REPR_MAX_CHARS]}"
    except Exception as exc:  # the property under test: nothing but ValueError/TypeError may escape
        return VIOLATION, f"{type(exc).__name__} (not ValueError/TypeError): {str(exc)[: 4 * REPR_MAX_CHARS]}"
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
    hyp = import_hypothesis()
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
    hyp = import_hypothesis()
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


__all__ = [
    "ENTRY_POINTS",
    "ERROR",
    "SUCCESS",
    "VIOLATION",
    "ArrayLike",
    "BrokenArray",
    "FuzzInput",
    "Runner",
    "Strategies",
    "Tally",
    "fuzz",
    "judge",
    "main",
    "markdown_table",
    "non_finite",
]


if __name__ == "__main__":
    with contextlib.suppress(BrokenPipeError):
        raise SystemExit(main())
