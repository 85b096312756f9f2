"""Speed benchmark: this env's steps/s beside Acrobot-v1's, same process, random actions.

    python -m spacecapture_env.bench [--steps 20000] [--env SpaceCapture-Paper-v1] [--json FILE]

Each env is stepped through ``gym.make`` (so the standard wrappers are
included) with random actions drawn by ``action_space.sample()`` *before* the
clock starts — gymnasium's ``Box.sample`` alone costs ~18 µs, more than a third
of our step, and would measure the sampler rather than the env — resetting
when an episode ends.  The best of ``--repeats`` timed runs is kept to damp
noise from other processes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numpy as np

import spacecapture_env  # noqa: F401  (registers the ids)


def steps_per_second(env_id: str, steps: int, seed: int = 0, repeats: int = 3, **kwargs: object) -> float:
    """Best-of-``repeats`` random-action steps per second of ``env_id``."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    best = 0.0
    for r in range(repeats):
        env.reset(seed=seed + r)
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        best = max(best, steps / (time.perf_counter() - start))
    env.close()
    return best


def vector_steps_per_second(env_id: str, num_envs: int, steps: int, seed: int = 0) -> float:
    """Env-steps per second of ``gym.make_vec(env_id, num_envs, vectorization_mode="sync")``."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync")
    envs.action_space.seed(seed)
    envs.reset(seed=seed)
    actions = [envs.action_space.sample() for _ in range(steps // num_envs)]
    start = time.perf_counter()
    for action in actions:
        envs.step(action)
    rate = (steps // num_envs) * num_envs / (time.perf_counter() - start)
    envs.close()
    return rate


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="SpaceCapture-Paper-v1", help="env id to time (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=20000, help="steps per timed run (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs, best kept (default: %(default)s)")
    parser.add_argument("--num-envs", type=int, default=8, help="envs in the sync vector run (default: %(default)s)")
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args(argv)
    if args.steps < 100 or args.repeats < 1 or args.num_envs < 1:
        parser.error("--steps must be ≥ 100, --repeats ≥ 1, --num-envs ≥ 1")
    ours = steps_per_second(args.env, args.steps, repeats=args.repeats)
    acrobot = steps_per_second("Acrobot-v1", args.steps, repeats=args.repeats)
    vec = vector_steps_per_second(args.env, args.num_envs, args.steps)
    result = {
        "env": args.env,
        "steps_per_s": round(ours),
        "acrobot_v1_steps_per_s": round(acrobot),
        "ratio_to_acrobot": round(ours / acrobot, 3),
        f"sync_vector_{args.num_envs}_env_steps_per_s": round(vec),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}",
    }
    for key, value in result.items():
        print(f"{key:>32}: {value}")
    if args.json:
        from .io import atomic_write_text

        atomic_write_text(args.json, json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
