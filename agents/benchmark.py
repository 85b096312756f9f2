"""``spacecapture benchmark``: every policy on every env id, fixed evaluation seeds, one table.

    spacecapture benchmark [--episodes 100] [--policies cpc gjm attitude-hold zero] [--envs ...]
                           [--jobs 2] [--backend {local,ray} [--address ADDR]] [--vec-envs 100]
                           [--out runs/benchmark]

Policies are the ones named in ``--policies``: scripted policies or saved
model zips (each on the envs of its own interface, :func:`serves`).  Each
(policy, env) pair is one :func:`agents.evaluate.evaluate` call on the
documented evaluation seeds, so the numbers are those ``spacecapture
evaluate`` prints; pairs run in ``--jobs`` worker processes (None: one per CPU), or
as Ray tasks with ``--backend ray`` (:mod:`agents.ray_backend`: the same work function, so the same
numbers).  Within a pair a scripted policy's episodes run ``--vec-envs`` at a time on the native
vector env (:mod:`agents.vector_rollout`: each episode the one the single-env loop plays, so the same
numbers; 1 is that loop).  Writes ``benchmark.json`` (every episode) and ``benchmark.md`` (the README
table), both atomically.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from .vector_rollout import DEFAULT_VEC_ENVS

DEFAULT_ENVS = ("SpaceCapture-CaseA-v1", "SpaceCapture-CaseB-v1", "SpaceCapture-CaseC-v1", "SpaceCapture-Random-v1")
DEFAULT_POLICIES = ("cpc", "cpc-paper", "gjm", "attitude-hold", "zero")
# Cost of a pair's cell, in rank, from the full benchmark's cell times (100 episodes, 2026-12-22, e6c6d21:
# cpc ≈ 42 s, gjm 32 — its long episodes —, attitude-hold and cpc-paper 26, zero 23); a model zip,
# unknown here, ranks above cpc.
COST_RANK = {"zero": 0, "cpc-paper": 1, "attitude-hold": 2, "gjm": 3, "cpc": 4}


def is_learner_id(env_id: str) -> bool:
    """A learner's id (``-Learn-v1``: 5 Hz rate commands, 19-entry observation)."""
    return "-Learn-" in env_id


def serves(policy: str, env_id: str) -> bool:
    """Scripted policies serve every env; a model only envs of its own interface (learner's or not).

    A model trained on a learner's id sees the 19-entry estimate observation at 5 Hz, one trained
    on a benchmark id the 12 sensors at 20 Hz: the other interface is not an input it can take.
    """
    if not policy.endswith(".zip"):
        return True
    from .sb3_loading import read_sidecar

    trained_on = read_sidecar(policy).get("env_id")
    return not isinstance(trained_on, str) or is_learner_id(trained_on) == is_learner_id(env_id)


def _one_thread() -> None:
    # Worker processes run side by side: torch's default of one thread per core would oversubscribe.
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def _run_pair(job: tuple[str, str, int, int, int]) -> dict[str, Any]:
    """One (env, policy, episodes, seed, vec_envs) cell: the work function of both backends."""
    from .evaluate import evaluate

    if job[1].endswith(".zip"):
        _one_thread()

    env_id, policy, episodes, seed, vec_envs = job
    start = time.perf_counter()
    # The table scores every policy on every env of its interface by design, a model zip included (its sidecar
    # names one env): the mismatch is allowed and kept in the report.
    report = evaluate(env_id, policy, episodes, seed=seed, progress=False, allow_env_mismatch=True, vec_envs=vec_envs)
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
    jobs: int | None = 2,
    seed: int = 0,
    command: list[str] | None = None,
    backend: str = "local",
    address: str | None = None,
    vec_envs: int = DEFAULT_VEC_ENVS,
) -> list[dict[str, Any]]:
    """Evaluate every policy on every env; write ``benchmark.json`` and ``benchmark.md`` under ``out``.

    ``backend="ray"``: each (policy, env) pair is a Ray task, on a local Ray of ``jobs`` CPUs (None: the
    machine's) or on the cluster at ``address``.  ``vec_envs``: see :func:`agents.evaluate.evaluate`.
    """
    from spacecapture_env.io import atomic_write_text

    from .evaluate import validate_arguments

    for env_id in envs:
        for policy in policies:
            validate_arguments(env_id, policy, episodes, seed, None, vec_envs)
    pairs = [
        (env_id, policy, episodes, seed, vec_envs) for env_id in envs for policy in policies if serves(policy, env_id)
    ]
    # The costliest pairs start first, so no worker is left with a long one at the end; the table keeps its order.
    order = sorted(range(len(pairs)), key=lambda k: -COST_RANK.get(pairs[k][1], len(COST_RANK)))
    if backend == "ray":
        from .ray_backend import ray_map

        done = ray_map(_run_pair, [pairs[k] for k in order], jobs, address, envs)
    elif jobs is None or jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            done = list(pool.map(_run_pair, [pairs[k] for k in order]))
    else:
        done = [_run_pair(pairs[k]) for k in order]
    reports = [report for _, report in sorted(zip(order, done, strict=True))]
    out = Path(out)
    summary = {"command": command, "episodes": episodes, "seed": seed, "reports": reports}
    atomic_write_text(out / "benchmark.json", json.dumps(summary, indent=1, allow_nan=False) + "\n")
    table = markdown_table(reports)
    header = f"Command: `{' '.join(command)}`\n\n" if command else ""
    atomic_write_text(out / "benchmark.md", header + table)
    from .learned import success_plot

    success_plot(reports, out / "success_rates.png")
    return reports


def _evaluate_run(job: tuple[str, str, int]) -> dict[str, Any]:
    from .evaluate import evaluate
    from .learned import run_info

    run, env_id, episodes = job
    _one_thread()
    report = evaluate(env_id, str(Path(run) / "model.zip"), episodes, seed=0, progress=False)
    report["info"] = run_info(Path(run))
    report.pop("per_episode", None)  # the per-seed table needs the aggregate only
    return report


def run_learned(
    runs_root: str | Path,
    episodes: int,
    out: str | Path,
    jobs: int | None = 2,
    ship_to: str | Path | None = None,
    command: list[str] | None = None,
    backend: str = "local",
    address: str | None = None,
) -> dict[str, Any]:
    """Score every finished run under ``runs_root`` beside cpc; write learned.{json,md} and learning_curves.png."""
    from spacecapture_env.io import atomic_write_text

    from .learned import find_runs, learning_curves, profile_plot, run_info, ship_best, trajectory_pair
    from .robust_stats import performance_profile, stratified_bootstrap_iqm

    runs = find_runs(runs_root)
    if not runs:
        raise ValueError(f"no finished runs (model.zip + model.json) under {runs_root!r}")
    jobs_list = [(str(r), run_info(r)["env_id"], episodes) for r in runs]
    env_ids = sorted({env for _, env, _ in jobs_list})
    expert_jobs = [(env_id, "cpc", episodes, 0, DEFAULT_VEC_ENVS) for env_id in env_ids]
    if backend == "ray":
        from .ray_backend import ray_map, ray_session

        with ray_session(address, jobs):
            reports = ray_map(_evaluate_run, jobs_list, env_ids=env_ids)
            experts = ray_map(_run_pair, expert_jobs, env_ids=env_ids)
    elif jobs is None or jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            reports = list(pool.map(_evaluate_run, jobs_list))
            experts = list(pool.map(_run_pair, expert_jobs))
    else:
        reports = [_evaluate_run(j) for j in jobs_list]
        experts = [_run_pair(j) for j in expert_jobs]
    expert_success = {rep["env_id"]: rep["aggregate"]["success_rate"]["mean"] for rep in experts}

    groups: dict[str, dict[str, list[float]]] = {}
    for rep in reports:
        info = rep["info"]
        name = (
            info["algo"]
            + (f"+{info['variant']}" if info["variant"] else "")
            + (f"-fs{info['frame_stack']}" if info["frame_stack"] != 4 else "")
        )
        groups.setdefault(name, {}).setdefault(rep["env_id"], []).append(rep["aggregate"]["success_rate"]["mean"])
    aggregates = {name: stratified_bootstrap_iqm(by_task) for name, by_task in groups.items()}
    profiles = {name: performance_profile(by_task) for name, by_task in groups.items()}

    lines = [
        f"Per run: {episodes} evaluation episodes (seed block 0, the experts' episodes) of the final model.",
        "",
        "| env | agent | runs | success % per seed | mean success % | expert (cpc) success % |",
        "|---|---|---|---|---|---|",
    ]
    for name in sorted(groups):
        for env_id in sorted(groups[name]):
            vals = groups[name][env_id]
            lines.append(
                f"| {env_id} | {name} | {len(vals)} | {', '.join(f'{100 * v:.0f}' for v in vals)} "
                f"| {100 * np.mean(vals):.1f} | {100 * expert_success.get(env_id, float('nan')):.0f} |"
            )
    lines += ["", "| agent | IQM success % over seeds × tasks [95 % stratified bootstrap CI] | runs |", "|---|---|---|"]
    for name, agg in sorted(aggregates.items()):
        lines.append(
            f"| {name} | {100 * agg['iqm']:.1f} [{100 * agg['ci_low']:.1f}, {100 * agg['ci_high']:.1f}] "
            f"| {agg['runs']} |"
        )
    out = Path(out)
    curves = learning_curves(runs, expert_success, out / "learning_curves.png")
    profile_png = profile_plot(profiles, out / "performance_profiles.png")
    lines += ["", f"Performance profiles (fraction of runs above each success rate, rliable): {profile_png.name}"]
    shipped = [str(p) for p in ship_best(reports, ship_to)] if ship_to is not None else []
    # The best learned run overall (success, then return) against the expert on its own env's episode 0.
    best = max(
        reports, key=lambda r: (r["aggregate"]["success_rate"]["mean"], r["aggregate"]["episode_return"]["mean"])
    )
    trajectories = trajectory_pair(best["env_id"], "cpc", str(Path(best["info"]["run"]) / "model.zip"), out)
    summary = {
        "command": command,
        "episodes": episodes,
        "runs": reports,
        "experts": [{k: v for k, v in rep.items() if k != "per_episode"} for rep in experts],
        "iqm": aggregates,
        "performance_profiles": profiles,
        "performance_profiles_plot": str(profile_png),
        "shipped": shipped,
        "learning_curves": str(curves),
        "trajectories": {
            "env_id": best["env_id"],
            "learned": best["info"]["run"],
            "files": [str(p) for p in trajectories],
        },
    }
    atomic_write_text(out / "learned.json", json.dumps(summary, indent=1, allow_nan=False, default=str) + "\n")
    header = f"Command: `{' '.join(command)}`\n\n" if command else ""
    atomic_write_text(out / "learned.md", header + "\n".join(lines) + "\n")
    return summary
