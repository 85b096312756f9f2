"""Behaviour cloning warm start: imitate the scripted CP&C expert before reinforcement learning.

Two steps, used by ``spacecapture train --bc-demos E``:

1. :func:`collect_demonstrations` rolls out the ``"cpc"`` expert
   (:func:`baselines.make_policy`) through the evaluator's episode loop
   (:func:`agents.rollout.play_episode`, with an observer that keeps the
   pairs) for E episodes on the training env id, with
   training seeds ``seed·1000 + i`` (all below the evaluation seeds,
   :data:`agents.evaluate.EVALUATION_SEED_BASE`), and records each decision's
   observation — frame-stacked exactly as SB3's ``VecFrameStack`` stacks it
   (oldest frame first, zeros before the episode's first frame) — with the
   expert's action.  The expert itself sees the raw 12-D observation: it has
   its own Kalman filter.
2. :func:`pretrain` fits the SB3 model's actor to those actions by supervised
   learning.  It takes observations already in the model's input space, so
   the caller normalizes them first (``VecNormalize.normalize_obs``, after
   fitting the statistics on the demonstrations).

Losses, per algorithm:

* PPO: negative log-likelihood of the expert action under the diagonal
  Gaussian (``policy.evaluate_actions``), targets clipped to ±0.999 — the
  Gaussian is unbounded, so clipping only keeps saturated wheel commands
  from pulling the mean beyond the action bounds;
* SAC: mean squared error of the deterministic action tanh(μ) plus
  :data:`SAC_NLL_WEIGHT` × the negative log-likelihood under the squashed
  Gaussian, targets clipped to ±0.995 — atanh(±1) is infinite and the expert
  often saturates the wheel at ±1;
* TD3: mean squared error of the (tanh-squashed) deterministic actor; the
  target actor is then copied from the actor, as TD3 expects them equal at
  the start.

The critics are not trained here: RL starts with the expert-like actor and a
fresh critic.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .evaluate import EVALUATION_SEED_BASE
from .rollout import EpisodeObserver, play_episode

DEMO_SEED_STRIDE = 1000  # demonstration episode i of training seed s uses env seed s·1000 + i
MAX_DEMO_EPISODES = DEMO_SEED_STRIDE  # beyond it seeds of neighbouring training seeds would overlap
PPO_TARGET_CLIP = 0.999  # PPO: clip expert targets (its Gaussian is unbounded, this is only hygiene)
SAC_TARGET_CLIP = 0.995  # SAC: atanh(0.995) ≈ 3.0, a finite, well-conditioned pre-squash target
SAC_NLL_WEIGHT = 0.1  # SAC: weight of the log-likelihood next to the MSE (the NLL is ~10× larger in size)


def demonstration_seeds(episodes: int, seed: int) -> list[int]:
    """Env seeds of the demonstration episodes of training seed ``seed``: ``seed·1000 + i``, all < 1 000 000.

    Raises ``ValueError`` if ``episodes`` is not in [1, 1000] or a seed would
    reach the evaluation seeds (so ``seed`` ≤ 999 for any demonstrations).
    """
    if (
        isinstance(episodes, bool)
        or not isinstance(episodes, (int, np.integer))
        or not 1 <= episodes <= MAX_DEMO_EPISODES
    ):
        raise ValueError(f"demonstration episodes must be an int in [1, {MAX_DEMO_EPISODES}], got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int ≥ 0, got {seed!r}")
    last = DEMO_SEED_STRIDE * int(seed) + int(episodes) - 1
    if last >= EVALUATION_SEED_BASE:
        raise ValueError(
            f"demonstration seeds seed·{DEMO_SEED_STRIDE} + i reach {last} ≥ {EVALUATION_SEED_BASE} (the evaluation "
            f"seeds) with seed {seed}: behaviour cloning needs a training seed ≤ "
            f"{(EVALUATION_SEED_BASE - episodes) // DEMO_SEED_STRIDE}"
        )
    return [DEMO_SEED_STRIDE * int(seed) + i for i in range(int(episodes))]


class FrameStacker:
    """One env's frame stack, as SB3's ``VecFrameStack`` builds it (last axis, oldest first, zero padded)."""

    def __init__(self, frame_size: int, frame_stack: int) -> None:
        if frame_stack < 1:
            raise ValueError(f"frame_stack must be ≥ 1, got {frame_stack}")
        self.frame_size = int(frame_size)
        self.frame_stack = int(frame_stack)
        self.stack = np.zeros(self.frame_size * self.frame_stack, dtype=np.float32)

    def reset(self, obs: np.ndarray) -> np.ndarray:
        """Start an episode with its first observation; returns a copy of the stack."""
        self.stack[:] = 0.0
        self.stack[-self.frame_size :] = obs
        return self.stack.copy()

    def push(self, obs: np.ndarray) -> np.ndarray:
        """Append the next observation (dropping the oldest); returns a copy of the stack."""
        self.stack = np.roll(self.stack, -self.frame_size)
        self.stack[-self.frame_size :] = obs
        return self.stack.copy()


class _DemonstrationRecorder(EpisodeObserver):
    """Each decision's (frame-stacked observation, expert action) pair, plus the episode's steps and return.

    The pair is the observation the action was chosen on (stacked as SB3's
    ``VecFrameStack`` would) and the action clipped to [−1, 1] in float32; the
    env clips the same way, so the episode is the one the expert plays.
    """

    def __init__(self, stacker: FrameStacker) -> None:
        self.stacker = stacker
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self._stacked = np.zeros(0, dtype=np.float32)
        self.steps = 0
        self.episode_return = 0.0

    def on_reset(self, obs: Any, info: Mapping[str, Any]) -> None:
        self._stacked = self.stacker.reset(obs)
        self.steps = 0
        self.episode_return = 0.0

    def on_step(self, step: int, action: Any, obs: Any, reward: float, info: Mapping[str, Any], done: bool) -> None:
        self.observations.append(self._stacked)  # the stack before this step: what the expert acted on
        self.actions.append(np.clip(np.asarray(action, dtype=np.float32).reshape(-1), -1.0, 1.0))
        self._stacked = self.stacker.push(obs)
        self.steps = step
        self.episode_return += float(reward)


def collect_demonstrations(
    env_id: str,
    episodes: int,
    seed: int,
    frame_stack: int,
    env_kwargs: Mapping[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Roll out the ``"cpc"`` expert for ``episodes`` episodes; (observations, actions, statistics).

    Episode i is reset with env seed ``seed·1000 + i`` (:func:`demonstration_seeds`).
    Returns ``obs`` of shape (N, 12·frame_stack) float32 — raw (unnormalized)
    stacks of the last ``frame_stack`` observations, as the training
    ``VecFrameStack`` gives them — and ``actions`` of shape (N, 3) float32 in
    [−1, 1], the expert's action at each of the N decisions.  ``stats``:
    ``episodes``, ``seeds``, ``steps`` (N), ``episode_steps``, ``successes``,
    ``success_rate``, ``mean_return`` and ``mean_time_to_capture`` (s, over
    the captured episodes; None if none).
    """
    from baselines import make_policy

    from .evaluate import make_env

    if isinstance(frame_stack, bool) or not isinstance(frame_stack, (int, np.integer)) or frame_stack < 1:
        raise ValueError(f"frame_stack must be an int ≥ 1, got {frame_stack!r}")
    seeds = demonstration_seeds(episodes, seed)
    env = make_env(env_id, env_kwargs)
    episode_steps: list[int] = []
    returns: list[float] = []
    capture_times: list[float] = []
    successes = 0
    try:
        expert = make_policy("cpc", env)
        frame_size = int(np.prod(env.observation_space.shape))
        recorder = _DemonstrationRecorder(FrameStacker(frame_size, int(frame_stack)))
        for episode_seed in seeds:
            # The one episode loop (as the evaluator's): the recorder only watches it.
            info, _ = play_episode(env, expert, episode_seed, [recorder])
            episode_steps.append(recorder.steps)
            returns.append(recorder.episode_return)
            if info.get("is_success", False):
                successes += 1
                capture_times.append(float(info["t"]))
    finally:
        env.close()
    observations, actions = recorder.observations, recorder.actions
    stats: dict[str, Any] = {
        "episodes": len(seeds),
        "seeds": seeds,
        "steps": int(sum(episode_steps)),
        "episode_steps": episode_steps,
        "successes": successes,
        "success_rate": successes / len(seeds),
        "mean_return": float(np.mean(returns)),
        "mean_time_to_capture": float(np.mean(capture_times)) if capture_times else None,
    }
    return np.asarray(observations, dtype=np.float32), np.asarray(actions, dtype=np.float32), stats


def _algo_of(model: Any) -> str:
    from stable_baselines3 import PPO, SAC, TD3

    for name, cls in (("ppo", PPO), ("sac", SAC), ("td3", TD3)):
        if isinstance(model, cls):
            return name
    raise ValueError(f"pretrain supports PPO, SAC and TD3 models, got {type(model).__name__}")


def pretrain(
    model: Any,
    obs: np.ndarray,
    actions: np.ndarray,
    epochs: int = 10,
    batch_size: int = 256,
    lr: float = 1e-3,
) -> list[float]:
    """Fit ``model``'s actor to expert ``actions`` on ``obs`` (already normalized); the mean loss of each epoch.

    ``obs``: (N, d) in the model's input space (d = its observation size);
    ``actions``: (N, 3) in [−1, 1].  ``epochs`` passes over shuffled
    minibatches of ``batch_size`` with Adam at learning rate ``lr``.  The loss
    depends on the algorithm (module docstring); only actor parameters change.
    Shuffling is seeded with the model's seed, so a run is repeatable.
    """
    import torch as th
    from torch.nn import functional

    algo = _algo_of(model)
    obs = np.asarray(obs, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    if obs.ndim != 2 or actions.ndim != 2 or obs.shape[0] != actions.shape[0] or obs.shape[0] == 0:
        raise ValueError(
            f"obs (N, d) and actions (N, a) must be non-empty and of equal length, got {obs.shape} and {actions.shape}"
        )
    expected = int(np.prod(model.observation_space.shape))
    if obs.shape[1] != expected:
        raise ValueError(f"obs have size {obs.shape[1]}, the model expects {expected} (frame stack?)")
    if isinstance(epochs, bool) or not isinstance(epochs, int) or epochs < 1:
        raise ValueError(f"epochs must be an int ≥ 1, got {epochs!r}")
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an int ≥ 1, got {batch_size!r}")
    if not lr > 0:
        raise ValueError(f"lr must be > 0, got {lr!r}")

    policy = model.policy
    device = model.device
    if algo == "ppo":
        # Everything but the value head: the critic is fitted by PPO itself from the first rollout.
        params = [p for name, p in policy.named_parameters() if "value_net" not in name]
        clip = PPO_TARGET_CLIP
    else:
        params = list(policy.actor.parameters())
        clip = SAC_TARGET_CLIP if algo == "sac" else 1.0
    optimizer = th.optim.Adam(params, lr=lr)
    obs_t = th.as_tensor(obs, device=device)
    act_t = th.as_tensor(np.clip(actions, -clip, clip), device=device)
    generator = th.Generator().manual_seed(int(model.seed or 0))
    n = obs_t.shape[0]
    losses: list[float] = []
    policy.set_training_mode(True)
    try:
        for _ in range(epochs):
            order = th.randperm(n, generator=generator).to(device)
            total = 0.0
            for start in range(0, n, batch_size):
                idx = order[start : start + batch_size]
                o, a = obs_t[idx], act_t[idx]
                if algo == "ppo":
                    _, log_prob, _ = policy.evaluate_actions(o, a)
                    loss = -log_prob.mean()
                elif algo == "sac":
                    actor = policy.actor
                    mean_actions, log_std, kwargs = actor.get_action_dist_params(o)
                    dist = actor.action_dist.proba_distribution(mean_actions, log_std, **kwargs)
                    nll = -dist.log_prob(a).mean()
                    loss = functional.mse_loss(th.tanh(mean_actions), a) + SAC_NLL_WEIGHT * nll
                else:
                    loss = functional.mse_loss(policy.actor(o), a)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                total += float(loss.detach()) * o.shape[0]
            losses.append(total / n)
    finally:
        policy.set_training_mode(False)
    if algo == "td3":
        policy.actor_target.load_state_dict(policy.actor.state_dict())
    return losses


__all__ = ["FrameStacker", "collect_demonstrations", "demonstration_seeds", "pretrain"]
