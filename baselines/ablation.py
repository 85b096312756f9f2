"""The ablation of the cpc expert: the paper's method alone, ours, and ours with each addition flipped in turn.

    python -m baselines.ablation --episodes 100 --cases A B C Random --out runs/ablation [--jobs 2]
                                 [--interface benchmark|learner] [--additions NAME ...]

Each cell (case × variant) runs ``--episodes`` episodes through the shared
evaluator's loop (:func:`agents.rollout.run_episode`) and aggregates them with
:func:`agents.eval_stats.summarize` (success rate with its 95 % percentile
bootstrap interval, termination reasons).  Episode ``i`` resets the env with
seed ``ABLATION_SEED_BASE + i`` = 300 000 + i: the training side of the
evaluator's scheme (its evaluation seeds are 1 000 000 and up,
:mod:`agents.eval_seeds`), so nothing the expert is tuned on is an evaluation
episode.  Every variant sees the same episodes.  Writes ``ablation.json``
(every episode's metrics) and ``ablation.md`` (the table) under ``--out``,
both atomically.  ``rate_lead`` acts in rate mode only: on the torque-mode
(benchmark) ids its column would repeat cpc's, so it is left out there.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from .cpc import ADDITIONS, CPC_DEFAULTS

ABLATION_SEED_BASE = 300_000  # training-side seed block of the expert's design measurements (< 1 000 000)
MAX_EPISODES = 1000  # keeps the block within 300 000–300 999
CASE_IDS = {"A": "CaseA", "B": "CaseB", "C": "CaseC", "Random": "Random", "Paper": "Paper"}
INTERFACES = {"benchmark": "v1", "learner": "Learn-v1"}  # torque mode at 20 Hz / rate mode at 5 Hz
RATE_ONLY_ADDITIONS = ("rate_lead",)

Variant = tuple[str, str, dict[str, bool]]  # (label, policy name, switches)


def env_id(case: str, interface: str = "benchmark") -> str:
    """The registered id of ``case`` (A, B, C, Random, Paper) on ``interface`` (benchmark or learner)."""
    if case not in CASE_IDS:
        raise ValueError(f"case must be one of {list(CASE_IDS)}, got {case!r}")
    if interface not in INTERFACES:
        raise ValueError(f"interface must be one of {list(INTERFACES)}, got {interface!r}")
    return f"SpaceCapture-{CASE_IDS[case]}-{INTERFACES[interface]}"


def ablation_seeds(episodes: int) -> list[int]:
    """Env seeds of the ablation's episodes: 300 000 + i, i < ``episodes`` ≤ 1000."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or not 1 <= episodes <= MAX_EPISODES:
        raise ValueError(f"episodes must be an int in [1, {MAX_EPISODES}], got {episodes!r}")
    return [ABLATION_SEED_BASE + i for i in range(episodes)]


def variants(additions: list[str] | None = None, rate_mode: bool = False) -> list[Variant]:
    """cpc-paper, cpc, and cpc with each of ``additions`` (default: all that act in this mode) flipped in turn."""
    names = list(ADDITIONS) if additions is None else additions
    for name in names:
        if name not in ADDITIONS:
            raise ValueError(f"additions: unknown addition {name!r}; known: {', '.join(ADDITIONS)}")
    if not rate_mode and additions is None:
        names = [n for n in names if n not in RATE_ONLY_ADDITIONS]
    # Each addition flipped from its default in cpc: "cpc −x" switches x off, "cpc +x" switches on one that is off.
    flipped = [(f"cpc {'−' if CPC_DEFAULTS[n] else '+'}{n}", "cpc", {n: not CPC_DEFAULTS[n]}) for n in names]
    return [("cpc-paper", "cpc-paper", {}), ("cpc", "cpc", {}), *flipped]


def run_cell(job: tuple[str, Variant, list[int]]) -> dict[str, Any]:
    """One (env id, variant) cell: every episode's metrics and their aggregate."""
    from agents.eval_env import make_env
    from agents.eval_stats import summarize
    from agents.rollout import run_episode

    from . import make_policy

    env_name, (label, policy_name, switches), seeds = job
    start = time.perf_counter()
    env = make_env(env_name)
    try:
        policy = make_policy(policy_name, env, **switches)
        per_episode = [run_episode(env, policy, seed).metrics() for seed in seeds]
    finally:
        env.close()
    return {
        "env_id": env_name,
        "variant": label,
        "policy": policy_name,
        "switches": switches,
        "additions": getattr(policy, "additions", {}),
        "episodes": len(seeds),
        "seeds": seeds,
        "aggregate": summarize(per_episode),
        "per_episode": per_episode,
        "wall_time_s": round(time.perf_counter() - start, 1),
    }


def markdown_table(cells: list[dict[str, Any]]) -> str:
    """Variants as rows, cases as columns: success % [95 % CI], collisions and time-outs per cell."""
    envs = list(dict.fromkeys(c["env_id"] for c in cells))
    labels = list(dict.fromkeys(c["variant"] for c in cells))
    by_key = {(c["env_id"], c["variant"]): c for c in cells}
    lines = [
        "| variant | " + " | ".join(f"{e}: success % [95 % CI], collisions, time-outs" for e in envs) + " |",
        "|---" * (len(envs) + 1) + "|",
    ]
    for label in labels:
        row = [label]
        for e in envs:
            cell = by_key.get((e, label))
            if cell is None:
                row.append("–")
                continue
            agg, n = cell["aggregate"], cell["episodes"]
            rate = agg["success_rate"]
            reasons = agg["termination_reasons"]
            row.append(
                f"{100 * rate['mean']:.0f} [{100 * rate['ci_low']:.0f}, {100 * rate['ci_high']:.0f}], "
                f"{reasons.get('collision', 0)}/{n}, {reasons.get('time limit', 0)}/{n}"
            )
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def run_ablation(
    episodes: int,
    cases: list[str],
    out: str | Path,
    jobs: int = 1,
    interface: str = "benchmark",
    additions: list[str] | None = None,
    command: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Run every (case, variant) cell; write ``ablation.json`` and ``ablation.md`` under ``out``."""
    from spacecapture_env.io import atomic_write_text

    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an int ≥ 1 (worker processes), got {jobs!r}")
    seeds = ablation_seeds(episodes)
    env_names = [env_id(case, interface) for case in cases]
    table = variants(additions, rate_mode=interface == "learner")
    work = [(name, variant, seeds) for name in env_names for variant in table]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            cells = list(pool.map(run_cell, work))
    else:
        cells = [run_cell(job) for job in work]
    out = Path(out)
    summary = {
        "command": command,
        "episodes": episodes,
        "seed_scheme": f"env seed of episode i = {ABLATION_SEED_BASE} + i (training side, < 1 000 000)",
        "interface": interface,
        "additions": ADDITIONS,
        "cells": cells,
    }
    atomic_write_text(out / "ablation.json", json.dumps(summary, indent=1, allow_nan=False) + "\n")
    header = f"Command: `{' '.join(command)}`\n\n" if command else ""
    atomic_write_text(out / "ablation.md", header + markdown_table(cells))
    return cells


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help=f"per cell, 1–{MAX_EPISODES} (seeds 300 000 + i)")
    parser.add_argument("--cases", nargs="+", default=["A", "B", "C", "Random"], choices=list(CASE_IDS))
    parser.add_argument("--interface", default="benchmark", choices=list(INTERFACES))
    parser.add_argument("--additions", nargs="+", choices=list(ADDITIONS), help="ablate only these (default: all)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (one cell each)")
    parser.add_argument("--out", default="runs/ablation")
    args = parser.parse_args(argv)
    if not 1 <= args.episodes <= MAX_EPISODES:
        parser.error(f"--episodes must be in [1, {MAX_EPISODES}]")
    if args.jobs < 1:
        parser.error("--jobs must be ≥ 1")
    command = ["python", "-m", "baselines.ablation", *(sys.argv[1:] if argv is None else argv)]
    cells = run_ablation(args.episodes, args.cases, args.out, args.jobs, args.interface, args.additions, command)
    print(markdown_table(cells), end="")


if __name__ == "__main__":
    main()
