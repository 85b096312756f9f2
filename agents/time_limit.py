"""One owner of the episode length: the env's own ``time_limit_s``.

The env truncates itself at ``t ≥ time_limit_s``.  A registration that also
sets ``max_episode_steps`` adds gymnasium's ``TimeLimit``, which would cut a
longer ``time_limit_s`` short (``gym.make("SpaceCapture-v1",
time_limit_s=200)`` stopped at 120 s); :func:`with_time_limit` then passes a
matching ``max_episode_steps``, and does nothing for ids registered without
one.  :func:`episode_steps` reads the length from the env, never from
``env.spec`` alone, so code that needs it works with either registration.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym

ROUND_OFF = 1e-6  # ⌈120.0000000001 × 20⌉ must stay 2400 decisions


def with_time_limit(env_id: Any, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` plus ``max_episode_steps`` = ⌈time_limit_s × decision_rate_hz⌉ where the id needs it.

    Needed only when ``env_kwargs`` sets ``time_limit_s`` but not
    ``max_episode_steps`` and the registration adds a ``TimeLimit``;
    ``ValueError`` naming the fields if they are not numbers.
    """
    from spacecapture_env import DECISION_RATE_HZ

    kwargs = dict(env_kwargs)
    spec = gym.envs.registry.get(env_id) if isinstance(env_id, str) else None
    if spec is None or spec.max_episode_steps is None or "time_limit_s" not in kwargs or "max_episode_steps" in kwargs:
        return kwargs
    rate = {**spec.kwargs, **kwargs}.get("decision_rate_hz", DECISION_RATE_HZ)  # a -Learn id registers 5 Hz
    try:
        kwargs["max_episode_steps"] = max(1, math.ceil(float(kwargs["time_limit_s"]) * float(rate) - ROUND_OFF))
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"env_kwargs: time_limit_s and decision_rate_hz must be numbers ({exc})") from exc
    return kwargs


def episode_steps(env: gym.Env) -> int:
    """Decisions in a full episode of ``env``: its ``time_limit_s`` × decision rate, or a shorter ``TimeLimit``."""
    own = env.unwrapped
    steps = max(1, math.ceil(float(own.time_limit_s) * float(own.decision_rate) - ROUND_OFF))
    limit = env.spec.max_episode_steps if env.spec is not None else None
    return min(steps, int(limit)) if limit else steps


__all__ = ["episode_steps", "with_time_limit"]
