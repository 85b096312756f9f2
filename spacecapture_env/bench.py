"""Speed benchmark: this env's steps/s beside Acrobot-v1's, and its vector envs' env-steps/s, in one process.

    python -m spacecapture_env.bench [--steps 20000] [--env SpaceCapture-Paper-v1] [--vector-sizes 8 16]
                                     [--native-only-sizes 64] [--physics-threads 1 2] [--repeats 3]
                                     [--no-async] [--json FILE]

Each env is stepped through ``gym.make`` / ``gym.make_vec`` (so the standard
wrappers are included) with random actions drawn by ``action_space.sample()``
*before* the clock starts — gymnasium's ``Box.sample`` alone costs ~18 µs, more
than a third of our step, and would measure the sampler rather than the env —
resetting when an episode ends (the vector envs autoreset).  Vector envs are
timed in env-steps per second (vector steps × num_envs): the native vector env
(``vectorization_mode="vector_entry_point"``, :mod:`spacecapture_env.vector`)
beside ``make_vec``'s ``sync`` and ``async`` at the same N, and beside
Acrobot-v1 per env-step; the native env once per ``--physics-threads`` count
(its sub-steps in that many threads, :class:`~spacecapture_env.vector.SpaceCaptureVectorEnv`;
every other competitor runs on one core).  The runs are interleaved — each repeat times every
competitor once, in turn — and the best of ``--repeats`` is kept, so load from
other processes on a shared machine hits all of them alike; the 1-minute load
average is printed with the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import spacecapture_env  # noqa: F401  (registers the ids)

from .arguments import PHYSICS_THREADS_MAX

VECTOR_MODES = ("vector_entry_point", "sync", "async")
MODE_LABELS = {"vector_entry_point": "native", "sync": "sync", "async": "async"}


def _single_runner(env_id: str, steps: int, seed: int, **kwargs: object) -> tuple[Callable[[int], float], Callable]:
    """(timed run: repeat index → steps/s, close) for ``gym.make(env_id)`` with pre-drawn random actions."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]

    def run(r: int) -> float:
        env.reset(seed=seed + r)
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - start)

    return run, env.close


def _vector_runner(
    env_id: str, num_envs: int, steps: int, seed: int, mode: str, **kwargs: object
) -> tuple[Callable, Callable]:
    """(timed run → env-steps/s, close) for ``gym.make_vec(env_id, num_envs, vectorization_mode=mode, **kwargs)``."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **kwargs)
    envs.action_space.seed(seed)
    actions = [envs.action_space.sample() for _ in range(max(1, steps // num_envs))]
    envs.reset(seed=seed)

    def run(r: int) -> float:
        start = time.perf_counter()
        for action in actions:
            envs.step(action)
        return len(actions) * num_envs / (time.perf_counter() - start)

    return run, envs.close


def best_of(runners: dict[str, Callable[[int], float]], repeats: int) -> dict[str, float]:
    """Best rate of each runner over ``repeats`` rounds, every runner once per round (interleaved)."""
    best = dict.fromkeys(runners, 0.0)
    for r in range(repeats):
        for name, run in runners.items():
            best[name] = max(best[name], run(r))
    return best


def steps_per_second(env_id: str, steps: int, seed: int = 0, repeats: int = 3, **kwargs: object) -> float:
    """Best-of-``repeats`` random-action steps per second of ``env_id``."""
    run, close = _single_runner(env_id, steps, seed, **kwargs)
    try:
        return best_of({env_id: run}, repeats)[env_id]
    finally:
        close()


def vector_steps_per_second(env_id: str, num_envs: int, steps: int, seed: int = 0, mode: str = "sync") -> float:
    """Env-steps per second of ``gym.make_vec(env_id, num_envs, vectorization_mode=mode)`` (one timed run)."""
    run, close = _vector_runner(env_id, num_envs, steps, seed, mode)
    try:
        return run(0)
    finally:
        close()


def machine_line() -> str:
    """The machine, Python and numpy, and how loaded the machine was (1-minute load average)."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}, load average {load:.2f}"
    )


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="SpaceCapture-Paper-v1", help="env id to time (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=20000, help="(env-)steps per timed run (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds, best kept (default: %(default)s)")
    parser.add_argument("--num-envs", type=int, default=8, help="envs in the sync vector run (default: %(default)s)")
    parser.add_argument(
        "--vector-sizes", type=int, nargs="*", default=[8, 16], help="N of the vector comparisons (default: 8 16)"
    )
    parser.add_argument(
        "--native-only-sizes", type=int, nargs="*", default=[], help="more N for the native vector env alone"
    )
    parser.add_argument(
        "--physics-threads",
        type=int,
        nargs="+",
        default=[1, 2],
        help="the native env's physics threads, each count timed (default: 1 2)",
    )
    parser.add_argument("--no-async", action="store_true", help="skip make_vec async (N processes)")
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args(argv)
    sizes_given = [*args.vector_sizes, *args.native_only_sizes]
    if args.steps < 100 or args.repeats < 1 or args.num_envs < 1 or any(n < 1 for n in sizes_given):
        parser.error("--steps must be ≥ 100, --repeats ≥ 1, --num-envs and --vector-sizes ≥ 1")
    if any(not 1 <= t <= PHYSICS_THREADS_MAX for t in args.physics_threads):
        parser.error(f"--physics-threads must be in [1, {PHYSICS_THREADS_MAX}]")
    threaded = sorted(set(args.physics_threads) - {1})
    runners: dict[str, Callable[[int], float]] = {}
    closers = []
    for name, env_id in (("single", args.env), ("acrobot", "Acrobot-v1")):
        run, close = _single_runner(env_id, args.steps, 0)
        runners[name], closers = run, [*closers, close]
    modes = [m for m in VECTOR_MODES if not (args.no_async and m == "async")]
    sizes = sorted({*args.vector_sizes, args.num_envs})
    for n in sizes:
        for mode in modes if n in args.vector_sizes else ["sync"]:
            run, close = _vector_runner(args.env, n, args.steps, 0, mode)
            runners[f"{MODE_LABELS[mode]}_{n}"], closers = run, [*closers, close]
    for n in sorted(set(args.native_only_sizes) - set(args.vector_sizes)):
        run, close = _vector_runner(args.env, n, args.steps, 0, "vector_entry_point")
        runners[f"native_{n}"], closers = run, [*closers, close]
    for n in sorted({*args.vector_sizes, *args.native_only_sizes}):
        for t in threaded:
            run, close = _vector_runner(args.env, n, args.steps, 0, "vector_entry_point", physics_threads=t)
            runners[f"native_{n}_threads_{t}"], closers = run, [*closers, close]
    try:
        best = best_of(runners, args.repeats)
    finally:
        for close in closers:
            close()
    ours, acrobot = best["single"], best["acrobot"]
    result: dict = {
        "env": args.env,
        "steps_per_s": round(ours),
        "acrobot_v1_steps_per_s": round(acrobot),
        "ratio_to_acrobot": round(ours / acrobot, 3),
        f"sync_vector_{args.num_envs}_env_steps_per_s": round(best[f"sync_{args.num_envs}"]),
    }
    for n in args.vector_sizes:
        native = best[f"native_{n}"]
        result[f"native_vector_{n}_env_steps_per_s"] = round(native)
        result[f"sync_vector_{n}_env_steps_per_s"] = round(best[f"sync_{n}"])
        if "async" in modes:
            result[f"async_vector_{n}_env_steps_per_s"] = round(best[f"async_{n}"])
        result[f"native_{n}_over_sync"] = round(native / best[f"sync_{n}"], 3)
        result[f"native_{n}_over_acrobot_per_env_step"] = round(native / acrobot, 3)
    for n in sorted(set(args.native_only_sizes) - set(args.vector_sizes)):
        result[f"native_vector_{n}_env_steps_per_s"] = round(best[f"native_{n}"])
        result[f"native_{n}_over_acrobot_per_env_step"] = round(best[f"native_{n}"] / acrobot, 3)
    for n in sorted({*args.vector_sizes, *args.native_only_sizes}):
        for t in threaded:
            native = best[f"native_{n}_threads_{t}"]
            result[f"native_vector_{n}_threads_{t}_env_steps_per_s"] = round(native)
            if n in args.vector_sizes:
                result[f"native_{n}_threads_{t}_over_sync"] = round(native / best[f"sync_{n}"], 3)
            result[f"native_{n}_threads_{t}_over_acrobot_per_env_step"] = round(native / acrobot, 3)
    result["repeats"] = args.repeats
    result["machine"] = machine_line()
    for key, value in result.items():
        print(f"{key:>40}: {value}")
    if args.json:
        from .io import atomic_write_text

        atomic_write_text(args.json, json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
