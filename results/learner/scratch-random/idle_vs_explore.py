"""Return of idling vs exploring vs the expert on a learner env, per reward term (a diagnostic, not a benchmark metric).

    python results/learner/scratch-random/idle_vs_explore.py SpaceCapture-Random-Learn-v1 --seeds 200 220

Policies: zero action; N(0, 0.37) actions (PPO's initial exploration, log_std −1); cpc.  Training-side
env seeds (default 200–219, far below the evaluation seeds).  Prints the mean undiscounted return and each
reward term's mean sum per episode, and the closest approach (m) of hand to target.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import spacecapture_env  # noqa: F401
from baselines import make_policy

EXPLORATION_STD = float(np.exp(-1.0))  # PPO's log_std_init −1: σ ≈ 0.37


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("env_id")
    parser.add_argument("--seeds", type=int, nargs=2, default=(200, 220))
    args = parser.parse_args()
    env = gym.make(args.env_id)
    for name in ("zero", "gaussian", "cpc"):
        rng = np.random.default_rng(0)
        expert = make_policy("cpc", env) if name == "cpc" else None
        returns, closest, terms, captures = [], [], {}, 0
        for seed in range(*args.seeds):
            obs, info = env.reset(seed=seed)
            if expert is not None:
                expert.reset()
            total, near, done = 0.0, np.inf, False
            while not done:
                if name == "zero":
                    action = np.zeros(3, dtype=np.float32)
                elif name == "gaussian":
                    action = np.clip(rng.normal(0.0, EXPLORATION_STD, 3), -1, 1).astype(np.float32)
                else:
                    action, _ = expert.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, info = env.step(action)
                total += reward
                near = min(near, info["capture_error"])
                for key, value in info.items():
                    if key.startswith("reward_"):
                        terms[key[7:]] = terms.get(key[7:], 0.0) + value
                done = terminated or truncated
            returns.append(total)
            closest.append(near)
            captures += bool(info["is_success"])
        n = len(returns)
        summary = ", ".join(f"{k} {v / n:+.2f}" for k, v in terms.items())
        print(
            f"{name:9s} return {np.mean(returns):+.2f} ± {np.std(returns) / np.sqrt(n):.2f} (s.e.), "
            f"captures {captures}/{n}, "
            f"closest approach median {np.median(closest):.3f} m; terms per episode: {summary}"
        )


if __name__ == "__main__":
    main()
