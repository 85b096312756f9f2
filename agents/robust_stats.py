"""Aggregates over training runs with ``rliable`` (Agarwal et al., 2021, "Deep RL at the edge of the statistical
precipice"): interquartile mean, stratified bootstrap intervals and performance profiles.

Scores come as ``{task: [score of each run]}``; tasks may have different
numbers of runs.  Each task's runs are one ``(runs, 1)`` array given to
``rliable.library.get_interval_estimates`` as a list, so its stratified
bootstrap resamples runs with replacement *within* each task
(``StratifiedIndependentBootstrap``), and the aggregate is taken over every
(task, run) score pooled:

* :func:`iqm` — ``rliable.metrics.aggregate_iqm``: the 25 % trimmed mean
  (``scipy.stats.trim_mean``; ⌊n/4⌋ scores cut at each end).
* :func:`stratified_bootstrap_iqm` — the IQM with its 95 % percentile interval.
* :func:`performance_profile` — the fraction of scores above each threshold
  τ (rliable's score distribution), with its 95 % interval per τ.

rliable 1.2 draws its resamples from numpy's *global* generator (its
``random_state`` argument is not used by the resampling), so every call here
seeds that generator with :data:`BOOTSTRAP_SEED` and restores the caller's
state afterwards: the same scores give the same intervals, and the rest of
the program's random stream is left untouched.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95
PROFILE_POINTS = 101  # default thresholds: 0, 0.01, ..., 1 (success rates)


def _import_rliable() -> tuple[Any, Any]:
    try:
        from rliable import library, metrics
    except ImportError as exc:
        raise ImportError(
            'robust aggregates need rliable: install the train extra from the checkout, pip install -e ".[train]"'
        ) from exc
    return library, metrics


@contextlib.contextmanager
def _seeded_global_rng(seed: int) -> Iterator[None]:
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _tasks(scores_by_task: Any) -> list[np.ndarray]:
    """Each task's scores as a ``(runs, 1)`` float array; ``TypeError``/``ValueError`` naming the bad entry."""
    if not isinstance(scores_by_task, Mapping):
        raise TypeError(f"scores_by_task must map task names to score lists, got {type(scores_by_task).__name__}")
    out = []
    for task, values in scores_by_task.items():
        try:
            x = np.asarray(values, dtype=float).ravel()
        except (TypeError, ValueError):
            raise TypeError(f"scores_by_task[{task!r}] must be a sequence of numbers, got {values!r}") from None
        if not np.all(np.isfinite(x)):
            raise ValueError(f"scores_by_task[{task!r}] must hold finite numbers, got {x.tolist()}")
        if x.size:
            out.append(x.reshape(-1, 1))
    return out


def _check_options(reps: Any, confidence: Any) -> None:
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 1:
        raise ValueError(f"reps must be an int ≥ 1 (bootstrap resamples), got {reps!r}")
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be a number in (0, 1), got {confidence!r}")


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean (rliable's ``aggregate_iqm``: the 25 % trimmed mean); NaN for no values."""
    x = np.asarray(values, dtype=float).ravel()
    if x.size == 0:
        return float("nan")
    _, metrics = _import_rliable()
    return float(metrics.aggregate_iqm(x))


def _interval(
    tasks: list[np.ndarray], func: Callable[..., np.ndarray], reps: int, confidence: float
) -> tuple[np.ndarray, np.ndarray]:
    library, _ = _import_rliable()
    with _seeded_global_rng(BOOTSTRAP_SEED):
        points, intervals = library.get_interval_estimates(
            {"scores": tasks}, func, method="percentile", reps=reps, confidence_interval_size=confidence
        )
    return np.asarray(points["scores"], dtype=float), np.asarray(intervals["scores"], dtype=float)


def stratified_bootstrap_iqm(
    scores_by_task: Mapping[str, Sequence[float]], reps: int = BOOTSTRAP_RESAMPLES, confidence: float = CONFIDENCE
) -> dict[str, float]:
    """IQM over all (task, run) scores and its stratified-bootstrap interval: {"iqm", "ci_low", "ci_high", "runs"}."""
    _check_options(reps, confidence)
    tasks = _tasks(scores_by_task)
    if not tasks:
        return {"iqm": float("nan"), "ci_low": float("nan"), "ci_high": float("nan"), "runs": 0}
    _, metrics = _import_rliable()

    def pooled_iqm(*arrays: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(np.concatenate(arrays))])

    point, interval = _interval(tasks, pooled_iqm, reps, confidence)
    return {
        "iqm": float(point[0]),
        "ci_low": float(interval[0, 0]),
        "ci_high": float(interval[1, 0]),
        "runs": int(sum(len(t) for t in tasks)),
    }


def performance_profile(
    scores_by_task: Mapping[str, Sequence[float]],
    thresholds: Sequence[float] | np.ndarray | None = None,
    reps: int = BOOTSTRAP_RESAMPLES,
    confidence: float = CONFIDENCE,
) -> dict[str, list[float]]:
    """Fraction of (task, run) scores above each threshold τ, with its stratified-bootstrap interval.

    ``thresholds`` default to 0, 0.01, …, 1 (success rates).  Returns
    ``{"tau", "fraction", "ci_low", "ci_high"}``, lists of equal length
    (empty fractions for no scores: NaN).
    """
    _check_options(reps, confidence)
    tau = np.linspace(0.0, 1.0, PROFILE_POINTS) if thresholds is None else np.asarray(thresholds, dtype=float).ravel()
    if tau.size == 0 or not np.all(np.isfinite(tau)):
        raise ValueError(f"thresholds must be a non-empty sequence of finite numbers, got {thresholds!r}")
    tasks = _tasks(scores_by_task)
    if not tasks:
        nan = [math.nan] * tau.size
        return {"tau": tau.tolist(), "fraction": nan, "ci_low": nan, "ci_high": nan}
    library, _ = _import_rliable()

    def profile(*arrays: np.ndarray) -> np.ndarray:
        # rliable's own score distribution: the mean of (score > τ) over the pooled scores.
        return np.asarray(library.score_distributions(np.concatenate(arrays), tau), dtype=float)

    point, interval = _interval(tasks, profile, reps, confidence)
    return {
        "tau": tau.tolist(),
        "fraction": point.tolist(),
        "ci_low": interval[0].tolist(),
        "ci_high": interval[1].tolist(),
    }


__all__ = ["BOOTSTRAP_RESAMPLES", "BOOTSTRAP_SEED", "iqm", "performance_profile", "stratified_bootstrap_iqm"]
