"""Per-episode trace of a cpc episode: its plan, the arm, and how near the target is to each part of the robot.

    python -m baselines.trace --env SpaceCapture-CaseA-v1 --seed 300059 [--every 2] [--set arrive_early=false ...]

One line per ``--every`` seconds and at the episode's end: time, the path's case and ``plan.mode``,
θ0 and θ0_bst, Θ and Θ_bst, the capture point, t_left, the target, the hand-to-target distance and
relative speed, and the target's distance (m, surface to surface) to the base, link 1, link 2 and the
gripper — read from the true physics state after the decision, so a collision names the part that
was hit.  ``--set NAME=true|false`` flips one of cpc's additions (:data:`baselines.ADDITIONS`).
This is how cpc's Case A failures were read (README, "The expert"): use training-side seeds
(the ablation's 300 000 + i), never the evaluation seeds, when choosing a change.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from .cpc import ADDITIONS


def part_distances(world: Any) -> dict[str, float]:
    """Distance (m, surface to surface; negative: overlapping) from the target to each robot part."""
    from spacecapture_env.world import COLLISION_TYPE_GRIPPER

    out: dict[str, float] = {}
    target = world.target.position
    radius = world.target_shape.radius
    for shape in world.space.shapes:
        if shape is world.target_shape:
            continue
        if shape.body is world.base:
            name = "base"
        elif shape.body is world.link1:
            name = "link1"
        else:
            name = "gripper" if shape.collision_type == COLLISION_TYPE_GRIPPER else "link2"
        out[name] = min(out.get(name, math.inf), round(shape.point_query(target).distance - radius, 3))
    return out


def _switches(pairs: list[str]) -> dict[str, bool]:
    switches = {}
    for pair in pairs:
        name, _, value = pair.partition("=")
        if name not in ADDITIONS or value.lower() not in ("true", "false"):
            raise ValueError(f"--set takes NAME=true|false with NAME one of {', '.join(ADDITIONS)}; got {pair!r}")
        switches[name] = value.lower() == "true"
    return switches


def _deg(x: Any) -> Any:
    return None if x is None else np.round(np.degrees(x), 1).tolist()


def trace(env_id: str, seed: int, every_s: float, switches: dict[str, bool]) -> str | None:
    """Print the trace of one episode; returns its termination reason."""
    from agents.eval_env import make_env

    from . import make_policy

    env = make_env(env_id)
    policy = make_policy("cpc", env, **switches)
    obs, _ = env.reset(seed=seed)
    policy.reset()
    world = env.unwrapped.world
    next_t, done, info = 0.0, False, {}
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        if info["t"] + 1e-9 < next_t and not done:
            continue
        next_t += every_s
        plan = policy.plan
        point = None if plan.capture_point is None else np.round(plan.capture_point, 2).tolist()
        t_left = None if plan.t_left is None else round(plan.t_left, 1)
        print(
            f"t {info['t']:6.2f}  case {plan.case} {plan.mode:7s} θ0 {math.degrees(info['base_attitude']):7.1f}"
            f" θ0_bst {None if plan.rendezvous_attitude is None else round(math.degrees(plan.rendezvous_attitude), 1)}"
            f"  Θ {_deg(info['joint_angles'])} Θ_bst {_deg(plan.capture_configuration)} p_bst {point} t_left {t_left}"
            f"  target {np.round(info['target_position'], 2).tolist()} gap {info['capture_error']:.3f} m"
            f" at {info['relative_speed']:.3f} m/s  parts {part_distances(world)}",
            flush=True,
        )
    env.close()
    print(f"end: {info.get('termination_reason') or 'time limit'} at {info.get('t', 0.0):.2f} s")
    return info.get("termination_reason")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="SpaceCapture-CaseA-v1", help="env id (default: %(default)s)")
    parser.add_argument("--seed", type=int, required=True, help="env seed (use the training side, < 1 000 000)")
    parser.add_argument("--every", type=float, default=2.0, help="seconds between lines (default: %(default)s)")
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=BOOL", help="flip cpc's additions")
    args = parser.parse_args(argv)
    if not args.every > 0:
        parser.error("--every must be > 0 s")
    if not 0 <= args.seed < 2**32:
        parser.error("--seed must lie in [0, 2**32)")
    try:
        switches = _switches(args.set)
    except ValueError as exc:
        parser.error(str(exc))
    trace(args.env, args.seed, args.every, switches)


if __name__ == "__main__":
    main()
