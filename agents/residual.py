"""Residual learning on a scripted expert: the learned policy corrects the expert's action.

The env the learner trains on (:class:`ExpertResidualEnv`) and the policy the
evaluator runs (:class:`ResidualPolicy`) share one definition of the two
things that make the agent:

* its observation — the env's observation followed by the expert's action
  for it (:func:`residual_observation`), so the correction can depend on what
  the expert is about to do;
* its action — ``clip(expert + scale · correction, −1, 1)`` with the
  correction in [−1, 1] (:func:`residual_action`), so a zero correction is the
  expert exactly and ``scale`` bounds how far the learner may move away from it.

The expert is stateful (its Kalman filter and plan), so it sees every
observation exactly once, in order, and is reset with the episode.  A saved
residual model says so in its sidecar (``"residual": {"expert": "cpc",
"scale": 0.2}``); :func:`agents.sb3_loading.load_sb3_policy` then wraps it in
a :class:`ResidualPolicy` and the shared evaluator scores it like any policy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

RESIDUAL_EXPERTS = ("cpc",)  # scripted policies that make sense to correct (the floors do not)
DEFAULT_SCALE = 0.2  # measured: cpc + 0.2 × PPO kept cpc's captures on Paper while learning (learning notes)
SCALE_RANGE = (0.01, 1.0)  # above 1 a correction could override any expert action entirely


def check_residual_settings(expert: Any, scale: Any) -> tuple[str, float]:
    """(expert, scale) validated: ``ValueError``/``TypeError`` naming the field and its allowed values."""
    if not isinstance(expert, str):
        raise TypeError(f"residual expert must be a str, one of {list(RESIDUAL_EXPERTS)}, got {type(expert).__name__}")
    if expert not in RESIDUAL_EXPERTS:
        raise ValueError(f"residual expert must be one of {list(RESIDUAL_EXPERTS)}, got {expert!r}")
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.integer, np.floating)):
        raise TypeError(f"residual scale must be a number in [{SCALE_RANGE[0]}, {SCALE_RANGE[1]}], got {scale!r}")
    scale = float(scale)
    if not (math.isfinite(scale) and SCALE_RANGE[0] <= scale <= SCALE_RANGE[1]):
        raise ValueError(f"residual scale must lie in [{SCALE_RANGE[0]}, {SCALE_RANGE[1]}], got {scale!r}")
    return expert, scale


def residual_observation_space(observation_space: gym.spaces.Box, action_space: gym.spaces.Box) -> gym.spaces.Box:
    """The learner's observation space: the env's, then the expert's action (bounded like the env's actions)."""
    if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 1:
        raise ValueError("residual learning needs a flat Box observation (obs_mode 'sensors' or 'estimate')")
    low = np.concatenate([observation_space.low, action_space.low]).astype(np.float32)
    high = np.concatenate([observation_space.high, action_space.high]).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def residual_observation(observation: np.ndarray, expert_action: np.ndarray) -> np.ndarray:
    """The env's observation followed by the expert's action for it (float32)."""
    obs = np.asarray(observation, dtype=np.float32).reshape(-1)
    return np.concatenate([obs, np.asarray(expert_action, dtype=np.float32).reshape(-1)])


def residual_action(expert_action: np.ndarray, correction: np.ndarray, scale: float) -> np.ndarray:
    """``clip(expert + scale · clip(correction, −1, 1), −1, 1)`` as float32."""
    correction = np.clip(np.asarray(correction, dtype=np.float64).reshape(-1), -1.0, 1.0)
    combined = np.asarray(expert_action, dtype=np.float64).reshape(-1) + scale * correction
    return np.clip(combined, -1.0, 1.0).astype(np.float32)


def _make_expert(name: str, env: gym.Env, switches: Mapping[str, bool] | None = None) -> Any:
    from baselines import make_policy

    return make_policy(name, env, **dict(switches or {}))


def check_expert_switches(name: str, switches: Any) -> dict[str, bool]:
    """The expert's addition switches (``make_policy`` keywords) validated: ``TypeError`` naming a bad one."""
    if switches is None:
        return {}
    if not isinstance(switches, Mapping):
        raise TypeError(f"residual switches must be an object of addition → true/false, got {switches!r}")
    from baselines.cpc import check_additions

    check_additions(name, dict(switches))
    return {str(k): bool(v) for k, v in switches.items()}


def recorded_switches(name: str, switches: Any) -> dict[str, bool]:
    """Switches as a model's sidecar recorded them, completed: an addition it does not name is off.

    The recipe records every switch the expert had when the model was trained; an addition missing from the
    record was made later, so the expert the model was trained on did not have it.  (Without this, a later
    addition would take its current default and the model would be scored on an expert it never saw.)
    """
    recorded = check_expert_switches(name, switches)
    from baselines import POLICIES

    return {addition: recorded.get(addition, False) for addition in POLICIES[name].defaults}


def _expert_action(expert: Any, observation: np.ndarray) -> np.ndarray:
    action, _ = expert.predict(observation, deterministic=True)
    return np.asarray(action, dtype=np.float32).reshape(-1)


class ExpertResidualEnv(gym.Wrapper):
    """The learner's env: observation ⊕ expert action in, correction out (see the module docstring).

    ``info`` gains ``expert_action`` and ``residual_correction`` (the clipped
    correction the learner sent), so a user can see how far from the expert
    the agent acts.
    """

    def __init__(
        self,
        env: gym.Env,
        expert: str = "cpc",
        scale: float = DEFAULT_SCALE,
        switches: Mapping[str, bool] | None = None,
    ) -> None:
        super().__init__(env)
        self.expert_name, self.scale = check_residual_settings(expert, scale)
        switches = check_expert_switches(self.expert_name, switches)
        if not isinstance(env.action_space, gym.spaces.Box):
            raise ValueError("residual learning needs a Box action space")
        self.observation_space = residual_observation_space(env.observation_space, env.action_space)
        self.action_space = gym.spaces.Box(-1.0, 1.0, env.action_space.shape, dtype=np.float32)
        self.expert = _make_expert(self.expert_name, env, switches)
        # Every switch as this expert has it: a saved model records them, so a later change of the expert's
        # defaults does not change the expert a model was trained on.
        self.switches: dict[str, bool] = dict(self.expert.additions)
        self._expert_action = np.zeros(env.action_space.shape, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: Mapping[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.expert.reset()
        self._expert_action = _expert_action(self.expert, obs)
        return residual_observation(obs, self._expert_action), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        correction = np.asarray(action, dtype=np.float64).reshape(-1)
        if correction.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {np.shape(action)}")
        if not np.all(np.isfinite(correction)):
            raise ValueError("action must be finite")
        env_action = residual_action(self._expert_action, correction, self.scale)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        info = dict(info)
        info["expert_action"] = self._expert_action.copy()
        info["residual_correction"] = np.clip(correction, -1.0, 1.0).astype(np.float32)
        self._expert_action = _expert_action(self.expert, obs)
        return residual_observation(obs, self._expert_action), reward, terminated, truncated, info


class ResidualPolicy:
    """SB3-style policy: a learned correction (an :class:`agents.sb3_policy.SB3Policy`) on a scripted expert.

    One observation at a time (the expert is a single stateful controller);
    ``reset`` and ``episode_start`` restart the expert and the learned part.
    """

    def __init__(self, learned: Any, expert: Any, expert_name: str, scale: float) -> None:
        self.learned = learned
        self.expert = expert
        self.expert_name, self.scale = check_residual_settings(expert_name, scale)
        self.switches: dict[str, bool] = dict(getattr(expert, "additions", {}))
        self.source = getattr(learned, "source", None)
        self.frame_stack = getattr(learned, "frame_stack", 1)
        self.model = getattr(learned, "model", None)
        size = getattr(learned, "input_size", None)
        n_actions = int(np.prod(self.model.action_space.shape)) if self.model is not None else 0
        self.input_size = None if size is None else size - n_actions  # what the env must give

    def describe(self) -> dict[str, Any]:
        """JSON-ready description: the learned part's, plus the expert and scale."""
        described = dict(self.learned.describe()) if hasattr(self.learned, "describe") else {}
        residual = {"expert": self.expert_name, "scale": self.scale, "switches": self.switches}
        return {**described, "residual": residual}

    def reset(self) -> None:
        """Start a new episode for the expert and the learned part."""
        self.expert.reset()
        if hasattr(self.learned, "reset"):
            self.learned.reset()

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """(expert action + scale · learned correction, the learned part's recurrent state)."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim == 2 and obs.shape[0] == 1:
            obs = obs[0]
        if obs.ndim != 1:
            raise ValueError(f"a residual policy takes one observation of shape (d,), got {np.shape(observation)}")
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[:1].any()):
            self.expert.reset()
        expert_action = _expert_action(self.expert, obs)
        correction, state = self.learned.predict(
            residual_observation(obs, expert_action), state=state, episode_start=episode_start,
            deterministic=deterministic,
        )  # fmt: skip
        action = residual_action(expert_action, correction, self.scale)
        return action.reshape(np.shape(observation)[:-1] + action.shape), state


ResidualSettings = tuple[str, float, dict[str, bool]]  # (expert, scale, the expert's switches)


def read_residual_settings(settings: Any) -> ResidualSettings:
    """(expert, scale, switches) from a model sidecar's ``"residual"`` entry, validated (``ValueError``/``TypeError``).

    ``switches`` pins the expert's additions as they were in training, an addition it does not name off
    (:func:`recorded_switches`); a sidecar without it (models saved before the key existed) gets the
    expert's current defaults.
    """
    if not isinstance(settings, Mapping) or set(settings) - {"expert", "scale", "switches"}:
        raise ValueError(
            f"policy: sidecar 'residual' must be an object with 'expert', 'scale' and 'switches', got {settings!r}"
        )
    expert, scale = check_residual_settings(settings.get("expert"), settings.get("scale", DEFAULT_SCALE))
    switches = settings.get("switches")
    return expert, scale, {} if switches is None else recorded_switches(expert, switches)


def wrap_residual(learned: Any, settings: ResidualSettings, env: gym.Env) -> ResidualPolicy:
    """The loader's step for a residual model: ``learned`` on a fresh expert built for ``env``."""
    expert_name, scale, switches = settings
    return ResidualPolicy(learned, _make_expert(expert_name, env, switches), expert_name, scale)


__all__ = [
    "DEFAULT_SCALE",
    "RESIDUAL_EXPERTS",
    "SCALE_RANGE",
    "ExpertResidualEnv",
    "ResidualPolicy",
    "check_expert_switches",
    "check_residual_settings",
    "read_residual_settings",
    "recorded_switches",
    "residual_action",
    "residual_observation",
    "residual_observation_space",
    "wrap_residual",
]
