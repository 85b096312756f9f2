"""Learned agents beside the expert: per-seed scores, robust aggregates, learning curves, shipping.

Used by ``spacecapture benchmark --runs DIR``.  A run directory is one made by
``spacecapture train`` (``model.zip``, ``model.json``, ``eval_log.csv``); its
algorithm and env come from ``model.json``.

* Per-seed scores: every run's final model is evaluated by the shared
  evaluator on its own env id with the fixed evaluation seeds (the episodes
  the experts are scored on).
* Aggregate over training seeds (and over tasks, per algorithm): the
  interquartile mean (IQM) of the per-run success rates with a 95 % stratified
  bootstrap interval — runs are resampled with replacement *within* each task —
  and the performance profile (fraction of runs above each success rate),
  both computed by ``rliable`` (:mod:`agents.robust_stats`; Agarwal et al.,
  2021, "Deep RL at the edge of the statistical precipice").
* Learning curves: success rate and return of the periodic evaluations
  (``eval_log.csv``; evaluation seed block 1, disjoint from the reported
  block 0), mean over seeds with the min–max band, the expert's success rate
  on the same env as a dashed line.
* Shipping: the best run per (algorithm, env) — highest success, then return —
  is copied with its sidecars to ``agents/pretrained/<algo>-<Env>.zip``.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def find_runs(root: str | Path) -> list[Path]:
    """Run directories under ``root`` that hold a finished model."""
    return sorted(p.parent for p in Path(root).glob("*/model.json") if (p.parent / "model.zip").exists())


def run_info(run: Path) -> dict[str, Any]:
    """Algorithm, env id, seed and extras of a run (from its ``model.json`` and ``config.yml``)."""
    import yaml

    meta = json.loads((run / "model.json").read_text())
    config = yaml.safe_load((run / "config.yml").read_text()) if (run / "config.yml").exists() else {}
    # Behaviour-cloned runs, and those refined by DAgger, are their own configurations (never pooled with RL alone).
    variant = ("bc+dagger" if _find_key(config, "dagger") else "bc") if _find_key(config, "bc_demos") else ""
    return {
        "run": str(run),
        "algo": meta["algo"],
        "env_id": meta["env_id"],
        "seed": meta.get("seed"),
        "frame_stack": meta.get("frame_stack", 1),
        "variant": variant,
    }


def _find_key(tree: Any, key: str) -> Any:
    """The first value stored under ``key`` anywhere in a nested dict (None if absent)."""
    if isinstance(tree, Mapping):
        if key in tree:
            return tree[key]
        for value in tree.values():
            found = _find_key(value, key)
            if found is not None:
                return found
    return None


def read_eval_log(run: Path) -> dict[str, np.ndarray]:
    """The periodic evaluations of a run: timesteps, success rate, mean return."""
    steps, success, returns = [], [], []
    with open(run / "eval_log.csv", newline="") as handle:
        for row in csv.DictReader(handle):
            steps.append(int(row["timesteps"]))
            success.append(float(row["success_rate"]))
            returns.append(float(row["mean_return"]))
    return {"timesteps": np.array(steps), "success_rate": np.array(success), "mean_return": np.array(returns)}


def learning_curves(
    runs: Iterable[Path], expert_success: Mapping[str, float], path: str | Path, label: str = "cpc (expert)"
) -> Path:
    """One panel per env id: success rate and return vs training steps, mean over seeds and min–max band."""
    from .plots import _figure, save_figure

    groups: dict[str, dict[str, list[dict[str, np.ndarray]]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        info = run_info(run)
        name = (
            info["algo"]
            + (f"+{info['variant']}" if info["variant"] else "")
            + (f" fs{info['frame_stack']}" if info["frame_stack"] != 4 else "")
        )
        groups[info["env_id"]][name].append(read_eval_log(run))
    envs = sorted(groups)
    if not envs:
        raise ValueError("no finished runs to plot")
    fig, axes = _figure((4.2 * len(envs), 6.0), nrows=2, ncols=len(envs), squeeze=False)
    for j, env_id in enumerate(envs):
        for name, logs in sorted(groups[env_id].items()):
            n = min(len(log["timesteps"]) for log in logs)
            steps = logs[0]["timesteps"][:n]
            for row, key in enumerate(("success_rate", "mean_return")):
                values = np.array([log[key][:n] for log in logs]) * (100.0 if key == "success_rate" else 1.0)
                ax = axes[row, j]
                (line,) = ax.plot(steps, values.mean(0), label=f"{name} ({len(logs)} seeds)")
                ax.fill_between(steps, values.min(0), values.max(0), color=line.get_color(), alpha=0.2)
        if env_id in expert_success:
            axes[0, j].axhline(100.0 * expert_success[env_id], ls="--", color="k", label=label)
        axes[0, j].set_title(env_id.replace("SpaceCapture-", ""))
        axes[0, j].set_ylabel("success rate (%)")
        axes[0, j].set_ylim(-5, 105)
        axes[1, j].set_ylabel("mean return")
        axes[1, j].set_xlabel("training steps")
        axes[0, j].legend(fontsize=7)
    return save_figure(fig, path)


def ship_best(reports: Sequence[dict[str, Any]], destination: str | Path) -> list[Path]:
    """Copy the best run per (algo, env) — by success rate, then return — with sidecars to ``destination``."""
    best: dict[tuple[str, str], dict[str, Any]] = {}
    for rep in reports:
        if rep["info"]["variant"] or rep["info"]["frame_stack"] != 4:
            continue  # ship the main configuration only; ablations stay in runs/
        key = (rep["info"]["algo"], rep["info"]["env_id"])
        agg = rep["aggregate"]
        score = (agg["success_rate"]["mean"], agg["episode_return"]["mean"])
        if key not in best or score > best[key]["score"]:
            best[key] = {"score": score, "run": Path(rep["info"]["run"])}
    out = Path(destination)
    out.mkdir(parents=True, exist_ok=True)
    shipped = []
    for (algo, env_id), choice in sorted(best.items()):
        stem = f"{algo}-{env_id.replace('SpaceCapture-', '').replace('-v1', '').replace('-v0', '')}"
        run = choice["run"]
        from spacecapture_env.io import atomic_write_bytes, atomic_write_text

        for suffix, name in (
            (".zip", "model.zip"),
            (".json", "model.json"),
            ("_vecnormalize.json", "model_vecnormalize.json"),  # plain statistics (agents.normalization)
        ):
            source = run / name
            if source.exists():
                atomic_write_bytes(out / f"{stem}{suffix}", source.read_bytes())
        command = (run / "command.txt").read_text() if (run / "command.txt").exists() else ""

        atomic_write_text(out / f"{stem}.command.txt", f"# from {run}\n{command}")
        shipped.append(out / f"{stem}.zip")
    return shipped


def success_plot(reports: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Bar chart: success rate per env id and policy with the 95 % bootstrap interval as error bars."""
    from .plots import _figure, save_figure

    envs = sorted({rep["env_id"] for rep in reports})
    names = list(
        dict.fromkeys(Path(rep["policy"]).stem if rep["policy"].endswith(".zip") else rep["policy"] for rep in reports)
    )
    fig, ax = _figure((max(6.0, 1.6 * len(envs) * max(1, len(names)) / 3), 4.0))
    width = 0.8 / max(1, len(names))
    for k, name in enumerate(names):
        xs, means, lows, highs = [], [], [], []
        for j, env_id in enumerate(envs):
            for rep in reports:
                label = Path(rep["policy"]).stem if rep["policy"].endswith(".zip") else rep["policy"]
                if rep["env_id"] == env_id and label == name:
                    s = rep["aggregate"]["success_rate"]
                    xs.append(j + (k - (len(names) - 1) / 2) * width)
                    means.append(100 * s["mean"])
                    lows.append(100 * (s["mean"] - s["ci_low"]))
                    highs.append(100 * (s["ci_high"] - s["mean"]))
        ax.bar(xs, means, width, yerr=[lows, highs], capsize=2, label=name)
    ax.set_xticks(range(len(envs)), [e.replace("SpaceCapture-", "") for e in envs])
    ax.set_ylabel("success rate (%), 95 % bootstrap CI")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, ncols=min(4, len(names)))
    return save_figure(fig, path)


def profile_plot(profiles: Mapping[str, Mapping[str, Sequence[float]]], path: str | Path) -> Path:
    """Performance profiles (:func:`agents.robust_stats.performance_profile`), one line and 95 % band per agent."""
    from .plots import _figure, save_figure

    if not profiles:
        raise ValueError("no performance profiles to plot")
    fig, ax = _figure((5.5, 4.0))
    for name, prof in sorted(profiles.items()):
        tau = 100.0 * np.asarray(prof["tau"])
        (line,) = ax.plot(tau, prof["fraction"], label=name)
        ax.fill_between(tau, prof["ci_low"], prof["ci_high"], color=line.get_color(), alpha=0.2)
    ax.set_xlabel("success rate τ (%)")
    ax.set_ylabel("fraction of runs with success > τ")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def trajectory_pair(env_id: str, expert: str, learned: str, out: str | Path) -> list[Path]:
    """Fig. 8-style snapshots of evaluation episode 0 of ``env_id`` for the expert and a learned model."""
    from .evaluate import record_episode
    from .plots import fig8_snapshots

    paths = []
    for tag, spec in (("expert", expert), ("learned", learned)):
        episode = record_episode(env_id, spec, seed=0, index=0)
        paths.append(fig8_snapshots(episode.record, Path(out) / f"trajectory_{tag}.png"))
    return paths
