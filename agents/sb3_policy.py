"""The SB3 policy adapter: one job, serving a Stable-Baselines3 model one raw observation at a time.

:class:`SB3Policy` redoes what the training VecEnv wrappers did to
observations (``VecNormalize`` statistics, ``VecFrameStack``), without a
VecEnv, so a saved model (:func:`agents.sb3_loading.load_sb3_policy`) and an
in-memory one (evaluation during training) are run by the same episode loop
as the scripted experts.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .eval_seeds import _is_int


class SB3Policy:
    """Adapter that serves a Stable-Baselines3 model one (or n) raw observations at a time, without a VecEnv.

    It reproduces what the training VecEnv wrappers did to observations:

    * ``VecNormalize`` statistics (``obs_mean``, ``obs_var``, ``clip_obs``,
      ``epsilon``): obs ← clip((obs − mean)/√(var + ε), ±clip_obs), as float32;
    * ``VecFrameStack`` with ``frame_stack`` = k: the last k observations,
      oldest first, concatenated on the last axis, zero-padded at an episode
      start (the frame stack is cleared by :meth:`reset` and by
      ``episode_start``).

    When both are used the order follows the statistics' size: stats of one
    frame mean normalize-then-stack (rl-zoo's order), stats of k frames mean
    stack-then-normalize.  A ``Dict`` observation (``obs_mode="goal"``, a
    ``MultiInputPolicy`` model) is passed through as float32 arrays: such
    models use neither.
    """

    def __init__(
        self,
        model: Any,
        algo: str,
        frame_stack: int = 1,
        obs_mean: np.ndarray | None = None,
        obs_var: np.ndarray | None = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        source: str | None = None,
    ) -> None:
        if not _is_int(frame_stack) or frame_stack < 1:
            raise ValueError(f"frame_stack must be an int ≥ 1, got {frame_stack!r}")
        if (obs_mean is None) != (obs_var is None):
            raise ValueError("obs_mean and obs_var must be given together")
        self.model = model
        self.algo = algo
        self.frame_stack = int(frame_stack)
        self.source = source
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64).reshape(-1)
        self.obs_var = None if obs_var is None else np.asarray(obs_var, dtype=np.float64).reshape(-1)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self._stack: np.ndarray | None = None
        space = getattr(model, "observation_space", None)
        self.input_size = int(np.prod(space.shape)) if space is not None and space.shape else None

    @property
    def normalized(self) -> bool:
        """Whether VecNormalize statistics are applied."""
        return self.obs_mean is not None

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (algorithm, source path, frame stack, normalization)."""
        return {
            "kind": "sb3",
            "algo": self.algo,
            "path": self.source,
            "frame_stack": self.frame_stack,
            "vecnormalize": self.normalized,
        }

    def reset(self) -> None:
        """Forget the episode: the frame stack restarts from zeros."""
        self._stack = None

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        assert self.obs_mean is not None and self.obs_var is not None
        out = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(out, -self.clip_obs, self.clip_obs).astype(np.float32)

    def _prepare_dict(self, observation: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """A ``Dict`` observation (``obs_mode="goal"``) as the model's input: its arrays as float32, as they are.

        A goal-conditioned model is trained on one frame without VecNormalize
        (HER's hyper-parameters require both), so there is nothing to redo.
        """
        if self.frame_stack != 1 or self.normalized:
            raise ValueError(
                "a Dict observation is passed to the model as it is: frame_stack must be 1 and no VecNormalize "
                f"statistics given (got frame_stack {self.frame_stack}, normalized {self.normalized})"
            )
        space = getattr(self.model, "observation_space", None)
        expected = getattr(space, "spaces", None)
        if expected is not None and set(expected) != set(observation):
            raise ValueError(f"the model expects the observation keys {sorted(expected)}, got {sorted(observation)}")
        return {key: np.asarray(value, dtype=np.float32) for key, value in observation.items()}

    def prepare(self, observation: Any, episode_start: np.ndarray | None = None) -> Any:
        """The model input for raw ``observation`` (shape (d,) or (n, d), or a Dict), updating the frame stack."""
        if isinstance(observation, Mapping):
            return self._prepare_dict(observation)
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim not in (1, 2):
            raise ValueError(f"observation must have shape (d,) or (n, d), got {obs.shape}")
        d = obs.shape[-1]
        k = self.frame_stack
        if self.normalized and self.obs_mean.size not in (d, k * d):  # type: ignore[union-attr]
            raise ValueError(
                f"VecNormalize statistics have size {self.obs_mean.size}, "  # type: ignore[union-attr]
                f"expected {d} (one frame) or {k * d} (the stack of {k})"
            )
        normalize_first = self.normalized and self.obs_mean.size == d and k > 1  # type: ignore[union-attr]
        if normalize_first or (self.normalized and k == 1):
            obs = self._normalize(obs)
        if k > 1:
            shape = (*obs.shape[:-1], k * d)
            if self._stack is None or self._stack.shape != shape:
                self._stack = np.zeros(shape, dtype=np.float32)
            if episode_start is not None:
                starts = np.asarray(episode_start, dtype=bool).reshape(-1)
                if obs.ndim == 1:
                    if starts.size and starts[0]:
                        self._stack[...] = 0.0
                else:
                    if starts.size == 1:
                        starts = np.repeat(starts, obs.shape[0])
                    self._stack[starts[: obs.shape[0]]] = 0.0
            self._stack = np.roll(self._stack, -d, axis=-1)
            self._stack[..., -d:] = obs
            obs = self._stack.copy()
            if self.normalized and not normalize_first:
                obs = self._normalize(obs)
        if self.input_size is not None and obs.shape[-1] != self.input_size:
            raise ValueError(
                f"the model expects observations of size {self.input_size}, the adapter made {obs.shape[-1]}: "
                f"set 'frame_stack' in the model's sidecar JSON (now {k})"
            )
        return obs

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's ``predict`` on the prepared observation: (action, recurrent state).

        A recurrent model (``ppo_lstm``, RecurrentPPO) needs the ``state`` this
        returned at the previous decision, and ``episode_start`` true at an
        episode's first decision, which resets its LSTM state (as
        :func:`agents.rollout.play_episode` passes them); other models ignore both.
        """
        obs = self.prepare(observation, episode_start)
        action, state = self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        return np.asarray(action), state


__all__ = ["SB3Policy"]
