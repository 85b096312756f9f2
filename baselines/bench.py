"""Time one ``predict`` call of each scripted policy, re-planning included.

    python -m baselines.bench [--env SpaceCapture-Paper-v1] [--episodes 3]

Runs whole episodes (evaluation seeds 1 000 000 + i) and reports the median,
95th percentile and maximum of the wall time of ``predict`` alone, on one core.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import spacecapture_env  # noqa: F401  (registers the ids)

from . import POLICIES, make_policy

SEED_BASE = 1_000_000


def predict_times(env_id: str, name: str, episodes: int) -> np.ndarray:
    """Seconds per ``predict`` call over ``episodes`` episodes."""
    env = gym.make(env_id)
    policy = make_policy(name, env)
    times = []
    for i in range(episodes):
        obs, _ = env.reset(seed=SEED_BASE + i)
        policy.reset()
        done = False
        while not done:
            start = time.perf_counter()
            action, _ = policy.predict(obs)
            times.append(time.perf_counter() - start)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    env.close()
    return np.array(times)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="SpaceCapture-Paper-v1")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--policies", nargs="+", default=["cpc", "gjm", "attitude-hold"], choices=sorted(POLICIES))
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be ≥ 1")
    for name in args.policies:
        t = predict_times(args.env, name, args.episodes) * 1e3
        print(
            f"{name:>14}: median {np.median(t):.3f} ms, p95 {np.percentile(t, 95):.3f} ms, max {t.max():.3f} ms "
            f"over {len(t)} calls on {args.env}"
        )


if __name__ == "__main__":
    main()
