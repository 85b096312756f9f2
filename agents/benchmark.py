"""``spacecapture benchmark``: every policy on every env id, fixed evaluation seeds, one table.

    spacecapture benchmark [--episodes 100] [--policies cpc gjm attitude-hold zero] [--envs ...]
                           [--jobs 2] [--out results/]

Policies are the scripted ones named, plus every shipped learned model
(``agents/pretrained/*.zip``) unless ``--no-pretrained``.  Each (policy, env)
pair is one :func:`agents.evaluate.evaluate` call on the documented evaluation
seeds, so the numbers are those ``spacecapture evaluate`` prints; pairs run in
``--jobs`` worker processes.  Writes ``benchmark.json`` (every episode) and
``benchmark.md`` (the README table), both atomically.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

DEFAULT_ENVS = ("SpaceCapture-CaseA-v0", "SpaceCapture-CaseB-v0", "SpaceCapture-CaseC-v0", "SpaceCapture-Random-v0")
DEFAULT_POLICIES = ("cpc", "gjm", "attitude-hold", "zero")
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"


def pretrained_models() -> list[str]:
    """Paths of the shipped learned models."""
    return sorted(str(p) for p in PRETRAINED_DIR.glob("*.zip"))


def _run_pair(job: tuple[str, str, int, int]) -> dict[str, Any]:
    from .evaluate import evaluate

    env_id, policy, episodes, seed = job
    start = time.perf_counter()
    report = evaluate(env_id, policy, episodes, seed=seed, progress=False)
    report["wall_time_s"] = round(time.perf_counter() - start, 1)
    return report


def _cell(stats: dict[str, Any] | None, scale: float = 1.0, digits: int = 1, interval: bool = True) -> str:
    if not stats or stats.get("mean") is None:
        return "–"
    mean = stats["mean"] * scale
    if not interval or stats.get("ci_low") is None:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{stats['ci_low'] * scale:.{digits}f}, {stats['ci_high'] * scale:.{digits}f}]"


def markdown_table(reports: list[dict[str, Any]]) -> str:
    """The README table: success rate (95 % bootstrap CI), time to capture, base disturbance, peak wheel momentum."""
    lines = [
        "| env | policy | success % [95 % CI] | time to capture (s) | base attitude change (°) "
        "| peak wheel momentum (N·m·s) | collisions |",
        "|---|---|---|---|---|---|---|",
    ]
    for rep in reports:
        agg = rep["aggregate"]
        reasons = agg.get("termination_reasons", {})
        lines.append(
            f"| {rep['env_id']} | {Path(rep['policy']).stem if rep['policy'].endswith('.zip') else rep['policy']} "
            f"| {_cell(agg.get('success_rate'), 100.0, 0)} | {_cell(agg.get('time_to_capture'), interval=False)} "
            f"| {_cell(agg.get('base_attitude_change'), interval=False)} "
            f"| {_cell(agg.get('peak_wheel_momentum'), digits=2, interval=False)} "
            f"| {reasons.get('collision', 0)}/{rep['episodes']} |"
        )
    return "\n".join(lines) + "\n"


def run_benchmark(
    episodes: int,
    policies: list[str],
    envs: list[str],
    out: str | Path,
    jobs: int = 2,
    seed: int = 0,
    command: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Evaluate every policy on every env; write ``benchmark.json`` and ``benchmark.md`` under ``out``."""
    from spacecapture_env.io import atomic_write_text

    from .evaluate import validate_arguments

    for env_id in envs:
        for policy in policies:
            validate_arguments(env_id, policy, episodes, seed, None)
    pairs = [(env_id, policy, episodes, seed) for env_id in envs for policy in policies]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            reports = list(pool.map(_run_pair, pairs))
    else:
        reports = [_run_pair(p) for p in pairs]
    out = Path(out)
    summary = {"command": command, "episodes": episodes, "seed": seed, "reports": reports}
    atomic_write_text(out / "benchmark.json", json.dumps(summary, indent=1, allow_nan=False) + "\n")
    table = markdown_table(reports)
    header = f"Command: `{' '.join(command)}`\n\n" if command else ""
    atomic_write_text(out / "benchmark.md", header + table)
    return reports
