"""Evaluation statistics: one job, the metrics of an episode declared once, and their aggregation.

:data:`METRICS` is the one declaration of the per-episode metrics: each with
its unit and, if aggregated, its name in the aggregate and whether it is taken
over the captured episodes only.  :data:`METRIC_UNITS` and
:data:`AGGREGATED_METRICS` are read from it, and
:class:`agents.rollout.EpisodeResult` has exactly these fields.

Aggregates (:func:`summarize`): for each numeric metric, mean, standard
deviation and a 95 % percentile bootstrap confidence interval of the mean
(2000 resamples, generator seeded with 0, so the numbers are deterministic).
The success rate is the mean of the 0/1 successes; ``time_to_capture`` and
``dexterity_at_capture`` are over the captured episodes only.  Also counts of
termination reasons and per-case success rates.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_RNG_SEED = 0
CONFIDENCE = 0.95
TERMINATION_REASONS = ("captured", "collision", "time limit")


@dataclasses.dataclass(frozen=True)
class Metric:
    """One per-episode metric: its key, unit, and aggregate name (None: not aggregated)."""

    key: str
    unit: str
    aggregate: str | None = None
    captured_only: bool = False  # aggregated over the captured episodes only


METRICS: tuple[Metric, ...] = (
    Metric("success", "bool", "success_rate"),
    Metric("termination_reason", ""),
    Metric("time_to_capture", "s", "time_to_capture", captured_only=True),
    Metric("final_capture_error", "m", "final_capture_error"),
    Metric("final_relative_speed", "m/s", "final_relative_speed"),
    Metric("base_attitude_change", "deg", "base_attitude_change"),
    Metric("peak_wheel_momentum", "N·m·s", "peak_wheel_momentum"),
    Metric("peak_wheel_momentum_fraction", "1", "peak_wheel_momentum_fraction"),
    Metric("joint_effort", "N²·m²·s", "joint_effort"),
    Metric("dexterity_at_capture", "1", "dexterity_at_capture", captured_only=True),
    Metric("case", ""),
    Metric("episode_return", "", "episode_return"),
    Metric("steps", "decisions", "steps"),
    Metric("duration", "s"),
    Metric("seed", ""),
    Metric("plan", "rad, m, s"),
)

METRIC_UNITS: dict[str, str] = {m.key: m.unit for m in METRICS}

# Aggregated metrics: (name in the aggregate, per-episode key, over captured episodes only).
AGGREGATED_METRICS: tuple[tuple[str, str, bool], ...] = tuple(
    (m.aggregate, m.key, m.captured_only) for m in METRICS if m.aggregate is not None
)

BOOTSTRAP = {
    "method": "percentile",
    "resamples": BOOTSTRAP_RESAMPLES,
    "confidence": CONFIDENCE,
    "rng_seed": BOOTSTRAP_RNG_SEED,
}  # how the confidence intervals are computed, as the report states it


def bootstrap_ci(
    values: Sequence[float],
    resamples: int = BOOTSTRAP_RESAMPLES,
    confidence: float = CONFIDENCE,
    rng_seed: int = BOOTSTRAP_RNG_SEED,
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of ``values`` (deterministic: fixed rng seed)."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("bootstrap_ci needs at least one value")
    if x.size == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(rng_seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return float(low), float(high)


def describe_values(values: Sequence[float]) -> dict[str, Any]:
    """{"mean", "std", "ci_low", "ci_high", "n"} of ``values`` (None entries when there are none)."""
    x = np.asarray([v for v in values if v is not None], dtype=np.float64)
    if x.size == 0:
        return {"mean": None, "std": None, "ci_low": None, "ci_high": None, "n": 0}
    low, high = bootstrap_ci(x)
    return {"mean": float(x.mean()), "std": float(x.std()), "ci_low": low, "ci_high": high, "n": int(x.size)}


def summarize(per_episode: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Aggregate per-episode metric dicts: mean, std and 95 % bootstrap CI per metric, reasons, per-case rates."""
    if not per_episode:
        raise ValueError("summarize needs at least one episode")
    aggregate: dict[str, Any] = {}
    for name, key, captured_only in AGGREGATED_METRICS:
        rows = [ep for ep in per_episode if ep["success"]] if captured_only else list(per_episode)
        values = [float(ep[key]) if ep[key] is not None else None for ep in rows]
        aggregate[name] = describe_values(values)
    reasons = dict.fromkeys(TERMINATION_REASONS, 0)
    for ep in per_episode:
        reasons[ep["termination_reason"]] = reasons.get(ep["termination_reason"], 0) + 1
    aggregate["termination_reasons"] = reasons
    per_case: dict[str, Any] = {}
    for case in sorted({ep["case"] for ep in per_episode}):
        rows = [ep for ep in per_episode if ep["case"] == case]
        successes = sum(1 for ep in rows if ep["success"])
        per_case[case] = {"episodes": len(rows), "successes": successes, "success_rate": successes / len(rows)}
    aggregate["per_case"] = per_case
    return aggregate


__all__ = [
    "AGGREGATED_METRICS",
    "BOOTSTRAP",
    "METRICS",
    "METRIC_UNITS",
    "TERMINATION_REASONS",
    "Metric",
    "bootstrap_ci",
    "describe_values",
    "summarize",
]
