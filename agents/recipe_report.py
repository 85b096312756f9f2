"""Report of :mod:`agents.capture_recipe` runs beside the expert: table, IQM over seeds, sample efficiency.

    python -m agents.recipe_report --runs runs/recipe-ppo-Paper-s0 runs/recipe-ppo-Paper-s1 ... \\
        --evals results/learner/ppo-recipe-Paper-s0.json ... --expert results/learner/cpc-Paper-Learn.json \\
        --out results/learner

Inputs: each run folder's ``selection.csv`` (deterministic strict evaluations
on training-side seeds, every 25 k steps) and the shared evaluator's JSON
reports (``spacecapture evaluate --json``) of each run's ``best.zip`` and of
the expert on the same evaluation episodes.  Writes ``report.md`` and
``sample_efficiency.png`` (strict success of the selection evaluations vs
environment steps, one line per seed, the expert as a horizontal line).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

from spacecapture_env.io import atomic_write_text

TARGET_SUCCESS = 0.8  # the bar: steps to reach 80 % strict success


def read_selection(run_dir: Path) -> list[dict[str, float]]:
    """The rows of ``selection.csv`` as numbers; ``ValueError`` if the file is missing or malformed."""
    path = run_dir / "selection.csv"
    if not path.is_file():
        raise ValueError(f"--runs: {str(run_dir)!r} has no selection.csv (not a capture_recipe run folder)")
    with path.open(encoding="utf-8") as handle:
        try:
            return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"--runs: {str(path)!r} is malformed ({exc})") from None


def read_report(path: Path) -> dict[str, Any]:
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"evaluation report {str(path)!r} cannot be read ({exc})") from None
    if not isinstance(report, dict) or "aggregate" not in report or "per_episode" not in report:
        raise ValueError(f"evaluation report {str(path)!r} is not a `spacecapture evaluate --json` report")
    return report


def run_kind(run_dir: Path) -> str:
    """The run's kind ("PPO recipe" / "RecurrentPPO recipe" from scratch, or "… residual on <expert> ..."), from
    its best.json."""
    path = run_dir / "best.json"
    try:
        sidecar = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
    except ValueError:
        raise ValueError(f"--runs: {str(path)!r} is not valid JSON") from None
    residual = sidecar.get("residual") if isinstance(sidecar, dict) else None
    algo = sidecar.get("algo", "ppo") if isinstance(sidecar, dict) else "ppo"
    from .algorithms import ALGORITHMS

    name = ALGORITHMS[algo].class_name if algo in ALGORITHMS else str(algo)  # "PPO", "RecurrentPPO"
    if isinstance(residual, dict):
        return f"{name} residual on {residual.get('expert')} (scale {residual.get('scale')})"
    return f"{name} recipe"


def steps_to_target(rows: list[dict[str, float]]) -> float | None:
    """First selection evaluation whose strict success reaches :data:`TARGET_SUCCESS` (steps), or None."""
    for row in rows:
        if row["strict_successes"] / row["episodes"] >= TARGET_SUCCESS:
            return row["timesteps"]
    return None


def _rate(report: dict[str, Any]) -> tuple[float, float, float, int]:
    s = report["aggregate"]["success_rate"]
    return 100 * s["mean"], 100 * s["ci_low"], 100 * s["ci_high"], int(s["n"])


def _outcomes(report: dict[str, Any]) -> str:
    counts: dict[str, int] = {}
    for episode in report["per_episode"]:
        reason = episode.get("termination_reason") or "time limit"
        counts[reason] = counts.get(reason, 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True)
    parser.add_argument("--evals", type=Path, nargs="+", required=True, help="one report per run, same order")
    parser.add_argument("--expert", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if len(args.runs) != len(args.evals):
        parser.error("--runs and --evals must name the same number of items (one report per run)")
    from agents.robust_stats import stratified_bootstrap_iqm

    selections = [read_selection(r) for r in args.runs]
    reports = [read_report(p) for p in args.evals]
    expert = read_report(args.expert)
    env_ids = {r["env_id"] for r in [*reports, expert]}
    if len(env_ids) != 1 or len({tuple(r["seeds"]) for r in [*reports, expert]}) != 1:
        parser.error("every report must score the same env on the same evaluation seeds")
    lines = [
        f"Env `{env_ids.pop()}`, {reports[0]['episodes']} evaluation episodes (seeds {reports[0]['seeds'][0]}–"
        f"{reports[0]['seeds'][-1]}), the strict 10 mm / 0.02 m/s test, deterministic policies.",
        "",
        "| policy | training steps (best checkpoint) | success % [95 % CI] | outcomes | time to capture (s) "
        "| first selection at ≥ 80 % (steps) |",
        "|---|---|---|---|---|---|",
    ]
    for run_dir, rows, report in zip(args.runs, selections, reports, strict=True):
        mean, lo, hi, _ = _rate(report)
        best = next((r for r in reversed(rows) if r["best"]), None)
        ttc = report["aggregate"]["time_to_capture"]["mean"]
        reach = steps_to_target(rows)
        lines.append(
            f"| {run_kind(run_dir)}, {run_dir.name} | {int(best['timesteps']) if best else '–'} "
            f"of {int(rows[-1]['timesteps'])} "
            f"| {mean:.0f} [{lo:.0f}, {hi:.0f}] | {_outcomes(report)} | {'–' if ttc is None else f'{ttc:.1f}'} | "
            f"{int(reach) if reach is not None else 'not reached'} |"
        )
    mean, lo, hi, _ = _rate(expert)
    lines.append(
        f"| cpc (expert) | – | {mean:.0f} [{lo:.0f}, {hi:.0f}] | {_outcomes(expert)} | "
        f"{expert['aggregate']['time_to_capture']['mean']:.1f} | – |"
    )
    by_kind: dict[str, list[float]] = {}  # one aggregate per kind of agent: never pool scratch with residual
    for run_dir, report in zip(args.runs, reports, strict=True):
        by_kind.setdefault(run_kind(run_dir), []).append(float(report["aggregate"]["success_rate"]["mean"]))
    lines.append("")
    for kind, per_seed in by_kind.items():
        stats = stratified_bootstrap_iqm({"success": per_seed})
        lines.append(
            f"{kind}: IQM of the per-seed success rates over {len(per_seed)} seed(s): {100 * stats['iqm']:.0f} % "
            f"[{100 * stats['ci_low']:.0f}, {100 * stats['ci_high']:.0f}] (stratified bootstrap, rliable)."
        )
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "report.md", "\n".join(lines) + "\n")
    _plot(args.runs, selections, float(expert["aggregate"]["success_rate"]["mean"]), args.out / "sample_efficiency.png")
    print("\n".join(lines))
    return 0


def _plot(runs: list[Path], selections: list[list[dict[str, float]]], expert_rate: float, path: Path) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from spacecapture_env.io import atomic_write_bytes

    fig, ax = plt.subplots(figsize=(7, 4))
    for run_dir, rows in zip(runs, selections, strict=True):
        style = ":" if "residual" in run_kind(run_dir) else "-"  # dotted: expert-guided
        episodes = int(rows[0]["episodes"]) if rows else 0
        ax.plot([r["timesteps"] for r in rows], [100 * r["strict_successes"] / r["episodes"] for r in rows],
                style, marker="o", markersize=3, label=f"{run_dir.name} ({episodes} ep.)")  # fmt: skip
    ax.axhline(100 * expert_rate, color="k", linestyle="--", label="cpc (expert), 100 evaluation episodes")
    ax.set_xlabel("environment steps (5 Hz decisions)")
    ax.set_ylabel("strict success, selection evaluation (%)")
    ax.set_title("strict selection evaluations on training-side seeds (solid: from scratch, dotted: residual)",
                 fontsize=9)  # fmt: skip
    ax.legend(fontsize=8)
    buffer = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


if __name__ == "__main__":
    raise SystemExit(main())
