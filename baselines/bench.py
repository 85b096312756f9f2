"""Time one decision (``predict``) of each scripted policy, re-planning included, beside the env step's cost.

    python -m baselines.bench [--env SpaceCapture-Paper-v1] [--episodes 3] [--batch 8] [--cpc-off ADDITION ...]
        [--json FILE]

Runs whole episodes (evaluation seeds 1 000 000 + i) and reports the median, 95th percentile and
maximum of the wall time of ``predict`` alone and of ``env.step`` alone, timed in the same loop, and
their ratio "decision / env step" (medians).  With ``--batch N`` (default 8; 0: none) cpc also
serves N envs at once, ``predict`` on an (N, 12) batch, and the cost per row of that call is
reported the same way.  The rows are served one after another, so a call's cost per row is the mean
of its rows' decisions: compare it with the single decisions' mean, not their median (a few
expensive decisions, many chord points tested, raise the mean).  ``--cpc-off`` times cpc (single and
batched) with those additions switched off, e.g. ``--cpc-off collision_aware`` for what one addition
costs.  Times are wall time on one core: on a busy machine compare only numbers of the same run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import spacecapture_env  # noqa: F401  (registers the ids)
from spacecapture_env.io import atomic_write_text

from . import ADDITIONS, POLICIES, make_policy

SEED_BASE = 1_000_000
BATCH_POLICY = "cpc"


def decision_times(
    env_id: str, name: str, episodes: int, switches: dict[str, bool] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(seconds per ``predict`` call, seconds per ``env.step`` call) over ``episodes`` whole episodes.

    ``switches``: the policy's addition switches (cpc's), as ``make_policy`` takes them.
    """
    env = gym.make(env_id)
    policy = make_policy(name, env, **(switches or {}))
    predict, step = [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=SEED_BASE + i)
        policy.reset()
        done = False
        while not done:
            start = time.perf_counter()
            action, _ = policy.predict(obs)
            middle = time.perf_counter()
            obs, _, terminated, truncated, _ = env.step(action)
            end = time.perf_counter()
            predict.append(middle - start)
            step.append(end - middle)
            done = terminated or truncated
    env.close()
    return np.array(predict), np.array(step)


def predict_times(env_id: str, name: str, episodes: int) -> np.ndarray:
    """Seconds per ``predict`` call over ``episodes`` episodes."""
    return decision_times(env_id, name, episodes)[0]


def batched_times(
    env_id: str, name: str, num_envs: int, calls: int, switches: dict[str, bool] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(seconds per row of one ``predict`` on a (num_envs, 12) batch, seconds per ``env.step``), ``calls`` calls.

    Each row is its own env (seeds 1 000 000 + i, the next seed on the env's reset); an ended
    episode restarts at once, its row marked in ``episode_start``.
    """
    envs = [gym.make(env_id) for _ in range(num_envs)]
    policy = make_policy(name, envs[0], **(switches or {}))
    next_seed = SEED_BASE
    obs = []
    for env in envs:
        obs.append(env.reset(seed=next_seed)[0])
        next_seed += 1
    starts = np.ones(num_envs, bool)
    per_row, step = [], []
    for _ in range(calls):
        batch = np.stack(obs)
        start = time.perf_counter()
        actions, _ = policy.predict(batch, episode_start=starts)
        per_row.append((time.perf_counter() - start) / num_envs)
        starts = np.zeros(num_envs, bool)
        for i, env in enumerate(envs):
            before = time.perf_counter()
            obs[i], _, terminated, truncated, _ = env.step(actions[i])
            step.append(time.perf_counter() - before)
            if terminated or truncated:
                obs[i] = env.reset(seed=next_seed)[0]
                next_seed += 1
                starts[i] = True
    for env in envs:
        env.close()
    return np.array(per_row), np.array(step)


def _summary(seconds: np.ndarray) -> dict[str, float]:
    ms = seconds * 1e3
    return {
        "median_ms": float(np.median(ms)),
        "mean_ms": float(ms.mean()),
        "p95_ms": float(np.percentile(ms, 95)),
        "max_ms": float(ms.max()),
        "calls": len(ms),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="SpaceCapture-Paper-v1")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--policies", nargs="+", default=["cpc", "gjm", "attitude-hold"], choices=sorted(POLICIES))
    parser.add_argument("--batch", type=int, default=8, help="rows of cpc's batched predict (0: not measured)")
    parser.add_argument("--batch-calls", type=int, default=1000, help="batched predict calls measured")
    parser.add_argument(
        "--cpc-off",
        nargs="+",
        default=[],
        choices=sorted(ADDITIONS),
        metavar="ADDITION",
        help="time cpc with these additions switched off (default: none; cpc as shipped)",
    )
    parser.add_argument("--json", type=Path, help="also write the numbers to this file")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be ≥ 1")
    if args.batch < 0 or args.batch_calls < 1:
        parser.error("--batch must be ≥ 0 and --batch-calls ≥ 1")
    cpc_switches = dict.fromkeys(args.cpc_off, False)
    result: dict = {"env": args.env, "episodes": args.episodes, "cpc_off": args.cpc_off, "policies": {}}
    for name in args.policies:
        predict, step = decision_times(args.env, name, args.episodes, cpc_switches if name == "cpc" else None)
        p, s = _summary(predict), _summary(step)
        ratio = p["median_ms"] / s["median_ms"]
        result["policies"][name] = {"predict": p, "env_step": s, "decision_per_env_step": ratio}
        print(
            f"{name:>14}: median {p['median_ms']:.3f} ms, mean {p['mean_ms']:.3f} ms, p95 {p['p95_ms']:.3f} ms, "
            f"max {p['max_ms']:.3f} ms "
            f"over {p['calls']} calls on {args.env}; env step median {s['median_ms']:.3f} ms, "
            f"p95 {s['p95_ms']:.3f} ms; {name} decision / env step = {ratio:.2f}"
        )
    if args.batch > 0:
        per_row, step = batched_times(args.env, BATCH_POLICY, args.batch, args.batch_calls, cpc_switches)
        row, s = _summary(per_row), _summary(step)
        ratio = row["median_ms"] / s["median_ms"]
        result["batched"] = {
            "policy": BATCH_POLICY,
            "rows": args.batch,
            "per_row": row,
            "env_step": s,
            "decision_per_env_step": ratio,
        }
        label = f"{BATCH_POLICY} ×{args.batch}"
        print(
            f"{label:>14}: per row median {row['median_ms']:.3f} ms, p95 {row['p95_ms']:.3f} ms, "
            f"max {row['max_ms']:.3f} ms over {row['calls']} batched calls; env step median {s['median_ms']:.3f} ms; "
            f"{BATCH_POLICY} decision (batched, per row) / env step = {ratio:.2f}"
        )
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
