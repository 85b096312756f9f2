"""Training speed of RecurrentPPO with sb3-contrib's MlpLstmPolicy and with agents.lstm_policy.SegmentedLstmPolicy.

    OMP_NUM_THREADS=1 python results/learner/lstm-1M/bench_segmented.py [--updates 2]

Both run the capture recipe's RecurrentPPO settings (8 envs × 256 steps per update, minibatch 256,
10 epochs, 256-unit LSTMs for actor and critic, [256] heads) on SpaceCapture-Paper-Learn-v1, one
torch thread, seed 0: one warm-up update, then ``--updates`` timed updates (rollout and gradient
steps); prints env-steps/s of the timed part for each class.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))  # the repository root, for agents

import gymnasium as gym
import torch
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.vec_env import DummyVecEnv

import spacecapture_env  # noqa: F401  (registers the ids)
from agents.capture_recipe import LOG_STD_INIT, LSTM_HIDDEN, N_ENVS, NET_ARCH, PPO_KWARGS
from agents.lstm_policy import SegmentedLstmPolicy

ENV_ID = "SpaceCapture-Paper-Learn-v1"


def steps_per_second(policy: object, updates: int) -> float:
    env = DummyVecEnv([lambda: gym.make(ENV_ID) for _ in range(N_ENVS)])
    policy_kwargs = {"net_arch": {"pi": NET_ARCH[1:], "vf": NET_ARCH[1:]}, "lstm_hidden_size": LSTM_HIDDEN,
                     "n_lstm_layers": 1, "enable_critic_lstm": True, "activation_fn": torch.nn.Tanh,
                     "log_std_init": LOG_STD_INIT}  # fmt: skip
    model = RecurrentPPO(policy, env, seed=0, device="cpu", policy_kwargs=policy_kwargs, **PPO_KWARGS)
    per_update = model.n_steps * N_ENVS
    model.learn(per_update)  # warm-up: the first rollout and update
    start = time.perf_counter()
    model.learn(updates * per_update, reset_num_timesteps=False)
    seconds = time.perf_counter() - start
    env.close()
    return updates * per_update / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--updates", type=int, default=2, help="timed updates per class (default 2)")
    args = parser.parse_args()
    if args.updates < 1:
        parser.error(f"--updates must be ≥ 1, got {args.updates}")
    torch.set_num_threads(1)
    for name, policy in (("SegmentedLstmPolicy", SegmentedLstmPolicy), ("sb3-contrib MlpLstmPolicy", "MlpLstmPolicy")):
        print(f"{name}: {steps_per_second(policy, args.updates):.0f} env-steps/s", flush=True)


if __name__ == "__main__":
    main()
