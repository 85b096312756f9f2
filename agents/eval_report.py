"""The evaluation report: one job, an evaluation's numbers as a JSON-ready document, JSON text and plain text.

:func:`evaluation_report` assembles the document :func:`agents.evaluate.evaluate`
returns (seed scheme, units and bootstrap method stated in it);
:func:`report_json` is its ``--json`` file; :func:`format_report` the summary
``spacecapture evaluate`` prints; :func:`to_jsonable` turns numpy values,
tuples, paths and dataclasses into JSON types for every file the agents write.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import spacecapture_env

from .eval_seeds import SEED_SCHEME
from .eval_stats import BOOTSTRAP, METRIC_UNITS, summarize


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy scalars/arrays, tuples, paths and dataclasses turned into JSON types."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable({f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, Path):
        return str(value)
    return value


def evaluation_report(
    *,
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    max_episode_steps: int | None,
    policy: str,
    policy_details: Mapping[str, Any],
    env_mismatch: str | None,
    episodes: int,
    seed: int,
    seeds: Sequence[int],
    per_episode: Sequence[Mapping[str, Any]],
    command: Sequence[str] | None,
) -> dict[str, Any]:
    """The JSON-ready report of one evaluation (see :func:`agents.evaluate.evaluate` for its keys)."""
    return {
        "env_id": env_id,
        "env_kwargs": to_jsonable(dict(env_kwargs or {})),
        "max_episode_steps": max_episode_steps,
        "policy": policy,
        "policy_details": policy_details,
        "env_mismatch": env_mismatch,
        "episodes": episodes,
        "seed": seed,
        "seeds": seeds,
        "seed_scheme": SEED_SCHEME,
        "per_episode": per_episode,
        "aggregate": summarize(per_episode),
        "units": dict(METRIC_UNITS),
        "bootstrap": dict(BOOTSTRAP),
        "command": None if command is None else [str(c) for c in command],
        "version": spacecapture_env.__version__,
    }


def report_json(report: Mapping[str, Any]) -> str:
    """The report as the text of its ``--json`` file (indented, no NaN)."""
    return json.dumps(report, indent=2, allow_nan=False) + "\n"


def _fmt(value: float | None, digits: int = 3, scale: float = 1.0) -> str:
    if value is None:
        return "–"
    return f"{value * scale:.{digits}f}"


def format_report(report: dict[str, Any]) -> str:
    """Human-readable summary of an :func:`agents.evaluate.evaluate` report."""
    agg = report["aggregate"]
    seeds = report["seeds"]
    lines = [
        f"{report['policy']} on {report['env_id']}: {report['episodes']} episodes, "
        f"env seeds {seeds[0]}–{seeds[-1]} (spacecapture {report['version']})",
    ]
    if report.get("env_kwargs"):
        lines.append(f"env kwargs: {json.dumps(report['env_kwargs'])}")
    rows = [
        ("success rate", "success_rate", "%", 1, 100.0),
        ("time to capture", "time_to_capture", "s", 2, 1.0),
        ("final capture error", "final_capture_error", "mm", 1, 1000.0),
        ("base attitude change", "base_attitude_change", "deg", 2, 1.0),
        ("peak wheel momentum", "peak_wheel_momentum", "N·m·s", 3, 1.0),
        ("peak wheel momentum", "peak_wheel_momentum_fraction", "% capacity", 1, 100.0),
        ("joint effort", "joint_effort", "N²·m²·s", 3, 1.0),
        ("dexterity at capture", "dexterity_at_capture", "%", 1, 100.0),
        ("episode return", "episode_return", "", 3, 1.0),
    ]
    header = f"  {'metric':<22} {'unit':<11} {'mean':>10}   {'95 % CI':<23} {'n':>4}"
    lines += ["", header, "  " + "-" * (len(header) - 2)]
    for label, key, unit, digits, scale in rows:
        stat = agg[key]
        ci = "–"
        if stat["n"]:
            ci = f"[{_fmt(stat['ci_low'], digits, scale)}, {_fmt(stat['ci_high'], digits, scale)}]"
        lines.append(f"  {label:<22} {unit:<11} {_fmt(stat['mean'], digits, scale):>10}   {ci:<23} {stat['n']:>4}")
    reasons = ", ".join(f"{name} {count}" for name, count in agg["termination_reasons"].items())
    lines += ["", f"termination: {reasons}"]
    cases = ", ".join(
        f"{case} {row['successes']}/{row['episodes']} ({100.0 * row['success_rate']:.0f} %)"
        for case, row in agg["per_case"].items()
    )
    lines.append(f"success per case: {cases}")
    plan = report["per_episode"][0].get("plan")
    if plan:
        lines.append("")
        lines.append(format_plan(plan))
    return "\n".join(lines)


def format_plan(plan: dict[str, Any]) -> str:
    """One line of a scripted policy's final plan (angles in deg, point in m)."""
    attitude = plan.get("rendezvous_attitude")
    config = plan.get("capture_configuration")
    point = plan.get("capture_point")
    # The plan's case is the path's under the base's attitude at the end (a Case C path is Case B once the base
    # has turned), not the env's case at reset (that one is in "success per case").
    parts = [f"path's case under the final base attitude {plan.get('case', '?')}"]
    if plan.get("mode") == "evade":
        parts.append("evading (no capture point reachable before contact)")
    parts.append("rendezvous attitude " + ("–" if attitude is None else f"{math.degrees(attitude):.2f}°"))
    parts.append(
        "capture configuration "
        + ("–" if config is None else "[" + ", ".join(f"{math.degrees(a):.2f}°" for a in config) + "]")
    )
    parts.append("capture point " + ("–" if point is None else "(" + ", ".join(f"{p:.3f}" for p in point) + ") m"))
    if plan.get("dexterity") is not None:
        parts.append(f"dexterity {100.0 * plan['dexterity']:.1f} %")
    return "plan of episode 0 at its end: " + ", ".join(parts)


__all__ = ["evaluation_report", "format_plan", "format_report", "report_json", "to_jsonable"]
