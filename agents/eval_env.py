"""The evaluator's env: one job, a SpaceCapture env from a gymnasium id and keyword arguments.

:func:`make_env` is what the evaluator, training (:mod:`agents.training_env`)
and behaviour cloning build their envs with, so a ``time_limit_s`` in
``env_kwargs`` is the one episode limit everywhere (:mod:`agents.time_limit`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym

import spacecapture_env
from spacecapture_env.env import SpaceCaptureEnv

from .time_limit import with_time_limit


def spacecapture_env_ids() -> list[str]:
    """Registered gymnasium ids served by the SpaceCapture environment class."""
    return sorted(
        env_id for env_id, spec in gym.envs.registry.items() if spec.entry_point == spacecapture_env.ENTRY_POINT
    )


def make_env(
    env_id: str,
    env_kwargs: Mapping[str, Any] | None = None,
    render_mode: str | None = None,
    render_size: tuple[int, int] | None = None,
) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)`` for a SpaceCapture id, with errors as ``ValueError`` naming env_kwargs.

    ``env_kwargs`` may hold ``max_episode_steps`` (and any other ``gym.make``
    keyword); ``time_limit_s`` is the episode length (:mod:`agents.time_limit`).
    """
    kwargs = with_time_limit(env_id, env_kwargs or {})
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    if render_size is not None:
        kwargs["render_size"] = tuple(render_size)
    try:
        env = gym.make(env_id, **kwargs)
    except TypeError as exc:
        raise ValueError(f"env_kwargs: {exc}") from exc
    except ValueError as exc:
        raise ValueError(f"env_kwargs: {exc}") from exc
    if not isinstance(env.unwrapped, SpaceCaptureEnv):
        env.close()
        raise ValueError(f"env_id {env_id!r} is not a SpaceCapture environment (ids: {spacecapture_env_ids()})")
    return env


__all__ = ["make_env", "spacecapture_env_ids"]
