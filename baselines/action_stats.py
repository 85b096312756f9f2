"""How large the expert's actions are: the statistics behind the behaviour-cloning note in the README.

    python -m baselines.action_stats [--env SpaceCapture-CaseB-v1] [--episodes 10] [--policy cpc]

Runs ``--episodes`` episodes (training-side seeds 300 000 + i, as the ablation) through the
shared evaluator's loop and prints, per action entry (wheel, joint 1, joint 2), the median and
99th percentile of |action| — the normalized command, a fraction of the actuator's full scale.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from .ablation import ablation_seeds

ACTION_NAMES = ("wheel", "joint 1", "joint 2")
PERCENTILE = 99.0


def action_magnitudes(env_id: str, episodes: int, policy_name: str = "cpc") -> np.ndarray:
    """|action| of every decision of ``episodes`` episodes, shape (decisions, 3)."""
    from agents.eval_env import make_env
    from agents.rollout import EpisodeObserver, run_episode

    from . import make_policy

    class Actions(EpisodeObserver):
        def __init__(self) -> None:
            self.rows: list[np.ndarray] = []

        def on_step(self, step: int, action: Any, obs: Any, reward: float, info: Any, done: bool) -> None:
            self.rows.append(np.abs(np.asarray(action, dtype=np.float64).reshape(-1)))

    seen = Actions()
    env = make_env(env_id)
    try:
        policy = make_policy(policy_name, env)
        for seed in ablation_seeds(episodes):
            run_episode(env, policy, seed, observers=[seen])
    finally:
        env.close()
    return np.array(seen.rows)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="SpaceCapture-CaseB-v1")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--policy", default="cpc")
    args = parser.parse_args(argv)
    magnitudes = action_magnitudes(args.env, args.episodes, args.policy)
    print(f"{args.policy} on {args.env}, {args.episodes} episodes, {len(magnitudes)} decisions (|action|, scale 1):")
    for i, name in enumerate(ACTION_NAMES):
        column = magnitudes[:, i]
        top = np.percentile(column, PERCENTILE)
        print(f"  {name:<8} median {np.median(column):.4f}, {PERCENTILE:.0f}th percentile {top:.4f}")


if __name__ == "__main__":
    main()
