"""SB3's ``VecEnv`` over the native vector env: ``spacecapture train --vec native``.

SB3 cannot take a gymnasium ``VectorEnv``: it wants its own ``VecEnv`` API —
``step`` resets a finished env at once and puts its last observation in
``infos[i]["terminal_observation"]``, ``infos`` is a list of dicts, ``dones``
one array — and ``make_vec_env`` wraps each env in a ``Monitor`` whose
``info["episode"] = {"r", "l", "t"}`` at an episode's end feeds SB3's logger.
:class:`NativeVecEnv` gives exactly what ``make_vec_env(..., DummyVecEnv)`` over
single envs gives for the same seeds (``tests/test_vector_env.py``): it steps
:class:`spacecapture_env.vector.SpaceCaptureVectorEnv` once, resets the envs that
finished in the same call (``options={"reset_mask": dones}``), splits the vector
infos per env and adds ``"TimeLimit.truncated"`` and the ``Monitor`` statistics
itself (with ``info_keywords``).  The time limit stays the env's own
``time_limit_s`` (:mod:`agents.time_limit`): ``with_time_limit`` builds the
kwargs as for the single env, so both paths truncate at the same step.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from spacecapture_env.vector import SpaceCaptureVectorEnv

from .vector_rollout import make_native_vector_env  # its one owner (the evaluator builds it too, without SB3)

MONITOR_DIGITS = 6  # Monitor rounds episode return and time to 6 digits


class NativeVecEnv(VecEnv):
    """SB3 ``VecEnv`` of a :class:`SpaceCaptureVectorEnv`, with ``Monitor``'s episode statistics (module docstring)."""

    def __init__(self, venv: SpaceCaptureVectorEnv, info_keywords: Iterable[str] = ()) -> None:
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self.render_mode = venv.render_mode
        self.metadata = dict(venv.metadata)
        self.info_keywords = tuple(info_keywords)
        self._actions: np.ndarray | None = None
        self._t_start = time.time()
        self._rewards: list[list[float]] = [[] for _ in range(self.num_envs)]
        self.episode_returns: list[float] = []
        self.episode_lengths: list[int] = []
        self.episode_times: list[float] = []

    # --- SB3 VecEnv API ---------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options else {}
        if any(o != options for o in self._options):
            raise ValueError("NativeVecEnv.reset: per-env reset options differ; the native vector env takes one set")
        obs, infos = self.venv.reset(seed=seeds, options=dict(options) or None)
        self.reset_infos = self._split(infos, np.arange(self.num_envs))
        self._rewards = [[] for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, vector_infos = self.venv.step(self._actions)
        dones = terminated | truncated
        infos = self._split(vector_infos, np.arange(self.num_envs))
        now = time.time()
        for i, (reward, info) in enumerate(zip(rewards.tolist(), infos, strict=True)):
            self._rewards[i].append(reward)
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if dones[i]:
                info["terminal_observation"] = self._row(obs, i)
                info["episode"] = self._episode(i, info, now)
        if dones.any():
            reset_obs, reset_infos = self.venv.reset(options={"reset_mask": dones.copy()})
            done_rows = np.flatnonzero(dones)
            for i, info in zip(done_rows.tolist(), self._split(reset_infos, done_rows), strict=True):
                self.reset_infos[i] = info
            obs = reset_obs
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.venv.sub_env(i), attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._get_indices(indices):
            setattr(self.venv.sub_env(i), attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any) -> list:
        sub_env = self.venv.sub_env
        return [getattr(sub_env(i), method_name)(*method_args, **kwargs) for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """True for ``Monitor``: this adapter gives its episode statistics (evaluate_policy asks)."""
        return [issubclass(Monitor, wrapper_class)] * len(self._get_indices(indices))

    # --- helpers ----------------------------------------------------------------------
    def _episode(self, i: int, info: dict[str, Any], now: float) -> dict[str, Any]:
        """``Monitor``'s ``info["episode"]`` for env ``i``'s finished episode."""
        rewards = self._rewards[i]
        total = sum(rewards)
        episode = {
            "r": round(total, MONITOR_DIGITS),
            "l": len(rewards),
            "t": round(now - self._t_start, MONITOR_DIGITS),
        }
        for key in self.info_keywords:
            episode[key] = info[key]
        self.episode_returns.append(total)
        self.episode_lengths.append(episode["l"])
        self.episode_times.append(now - self._t_start)
        self._rewards[i] = []
        return episode

    @staticmethod
    def _row(obs: Any, i: int) -> Any:
        if isinstance(obs, dict):
            return {key: value[i].copy() for key, value in obs.items()}
        return obs[i].copy()

    @staticmethod
    def _split(vector_infos: dict[str, Any], rows: np.ndarray) -> list[dict[str, Any]]:
        """Gymnasium's dict of arrays (``_key`` masks) as one dict per env in ``rows``, scalars as Python values."""
        columns = []
        for key, value in vector_infos.items():
            if key.startswith("_"):
                continue
            mask = vector_infos.get("_" + key)
            picked = value[rows]
            columns.append((key, picked.tolist() if picked.ndim == 1 else list(picked), mask[rows].tolist()))
        out: list[dict[str, Any]] = [{} for _ in range(len(rows))]
        for key, values, present in columns:
            for info, value, here in zip(out, values, present, strict=True):
                if here:
                    info[key] = value
        return out


__all__ = ["NativeVecEnv", "make_native_vector_env"]
