"""The SB3-style policy interface every scripted policy answers, and the two floors (zero, random).

Every policy sees only the environment's observation plus the robot's own
known parameters (:class:`~baselines.robot_model.RobotKnowledge`).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from spacecapture_env.estimation import ESTIMATE_NAMES
from spacecapture_env.sensors import OBSERVATION_SIZE

from .robot_model import RobotKnowledge

ESTIMATE_OBSERVATION_SIZE = OBSERVATION_SIZE + len(ESTIMATE_NAMES)  # scripted policies use only the sensors


class Policy:
    """SB3-style policy: ``predict(obs, state, episode_start, deterministic) -> (action, state)``.

    Scripted policies keep per-episode memory inside the object; a batch of
    observations (n, 12) is served by n independent copies, and
    ``episode_start[i]`` resets copy i (as SB3's recurrent policies do).
    """

    name = "policy"

    def __init__(self, knowledge: RobotKnowledge) -> None:
        self.knowledge = knowledge
        self._copies: list[Policy] = []

    def reset(self) -> None:
        """Forget the episode (call at every env reset)."""

    def spawned(self, index: int) -> None:
        """Called on the copy that serves batch row ``index`` (e.g. to give it its own random stream)."""

    def act(self, obs: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        if isinstance(observation, dict):  # obs_mode="goal": the sensors lead its "observation" entry
            observation = np.asarray(observation.get("observation"), dtype=np.float64)[..., :OBSERVATION_SIZE]
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim >= 1 and obs.shape[-1] == ESTIMATE_OBSERVATION_SIZE:
            obs = obs[..., :OBSERVATION_SIZE]  # obs_mode="estimate": the sensors, then the env's own estimate
        if obs.ndim == 1:
            if obs.shape != (12,):
                raise ValueError(f"observation must have shape (12,) or (n, 12), got {obs.shape}")
            if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
                self.reset()
            return self.act(obs).astype(np.float32), state
        if obs.ndim != 2 or obs.shape[1] != 12:
            raise ValueError(f"observation must have shape (12,) or (n, 12), got {obs.shape}")
        while len(self._copies) < obs.shape[0]:
            clone = copy.deepcopy(self)
            clone._copies = []
            clone.spawned(len(self._copies))
            clone.reset()
            self._copies.append(clone)
        starts = np.zeros(obs.shape[0], bool) if episode_start is None else np.asarray(episode_start, bool)
        actions = []
        for i, row in enumerate(obs):
            if starts[i]:
                self._copies[i].reset()
            actions.append(self._copies[i].act(row))
        return np.array(actions, dtype=np.float32), state


class ZeroPolicy(Policy):
    """All actuators off: the robot drifts."""

    name = "zero"

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(3)


class RandomPolicy(Policy):
    """Uniform random actions in [−1, 1]³ from its own seeded generator."""

    name = "random"

    def __init__(self, knowledge: RobotKnowledge, seed: int = 0) -> None:
        super().__init__(knowledge)
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass  # the stream continues across episodes, like a vector env's sampler

    def spawned(self, index: int) -> None:
        self.rng = np.random.default_rng([self.seed, index])

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, 3)
