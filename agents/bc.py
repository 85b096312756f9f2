"""Behaviour cloning warm start: imitate the scripted CP&C expert before reinforcement learning.

Two steps, used by ``spacecapture train --bc-demos E``:

1. :func:`collect_demonstrations` rolls out the ``"cpc"`` expert
   (:func:`baselines.make_policy`) through the evaluator's episode loop
   (:func:`agents.rollout.play_episode`, with an observer that keeps the
   pairs) for E episodes on the training env id, with training seeds
   ``seed·1000 + i`` (:mod:`agents.imitation_seeds`, the scheme's owner: all
   below the evaluation seeds, and apart from DAgger's), and records each
   decision's observation — frame-stacked exactly as SB3's ``VecFrameStack``
   stacks it (oldest frame first, zeros before the episode's first frame) —
   with the expert's action.  The expert itself sees the raw observation: it
   has its own Kalman filter.
2. :func:`fit_actor` fits the normalization statistics on the observations
   (``VecNormalize``, when the run normalizes) and then :func:`pretrain`
   fits the SB3 model's actor to the actions by supervised learning.
   :mod:`agents.dagger` refits with the same two steps on its aggregated data.

Per-dimension action normalization.  The expert's commands differ in scale by
dimension (torque mode: joint commands ≈ 0.004 of full scale while the wheel
saturates; rate mode at 5 Hz: base-rate std ≈ 0.04 against 0.16 / 0.27 for the
joints), and the error of a plain MSE or of a Gaussian likelihood that starts
with one σ for every dimension is dominated by the largest dimension, so the
small commands — the arm's, which decide a capture — are hardly fitted.  The
SB3 policy's output is the env's action itself (the evaluator loads a plain
SB3 model), so the targets cannot be standardized by changing the network;
instead each dimension's error is divided by the expert actions' standard
deviation s_d (:func:`action_scale`): Σ_d ((â_d − a_d)/s_d)², which is exactly
the MSE of standardized predictions against standardized targets
((â − m)/s − (a − m)/s), the z-scored BC of the learning diagnosis.  Before
the first fit the actor's last layer is rescaled row by row into the expert's
units (:func:`scale_actor_output`), so the standardized output starts where
SB3's initialisation puts an output (without it an SAC or TD3 actor starts
~100 standard deviations off a 0.004-scale dimension, and that error swamps
the others': on a synthetic 0.9 / 0.004 / 0.5-scale fit of 240 Adam steps the
weighting alone left TD3's and SAC's errors at 0.7 / 2.0 / 0.8 of each
dimension's variance, against ≤ 0.05 / 0.34 / 0.05 with the rescaling, and
the plain MSE at ≤ 0.01 / 16–140 / 0.02).  The saved model stays a
plain SB3 policy.  The scale is that of the data the fit sees (for DAgger: the
aggregate at each refit).

Losses, per algorithm (â the deterministic action the evaluator will take):

* PPO: the normalized MSE of the Gaussian's mean plus :data:`PPO_NLL_WEIGHT` ×
  the negative log-likelihood of the expert action under the diagonal Gaussian
  (which fits log σ, the exploration noise PPO starts from), targets clipped
  to ±0.999 — the Gaussian is unbounded, so clipping only keeps saturated
  wheel commands from pulling the mean beyond the action bounds.  The
  likelihood alone is scale-invariant only at its optimum (there its mean
  gradient is weighted by 1/σ_d²), and σ starts equal for every dimension;
* SAC: the normalized MSE of tanh(μ) plus :data:`SAC_NLL_WEIGHT` × the
  negative log-likelihood under the squashed Gaussian, targets clipped to
  ±0.995 — atanh(±1) is infinite and the expert often saturates the wheel;
* TD3: the normalized MSE of the (tanh-squashed) deterministic actor; the
  target actor is then copied from the actor, as TD3 expects them equal at
  the start.

The critics are not trained here: RL starts with the expert-like actor and a
fresh critic.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .imitation_seeds import demonstration_seeds
from .rollout import EpisodeObserver, play_episode

PPO_TARGET_CLIP = 0.999  # PPO: clip expert targets (its Gaussian is unbounded, this is only hygiene)
SAC_TARGET_CLIP = 0.995  # SAC: atanh(0.995) ≈ 3.0, a finite, well-conditioned pre-squash target
SAC_NLL_WEIGHT = 0.1  # SAC: weight of the log-likelihood next to the MSE (the NLL is ~10× larger in size)
PPO_NLL_WEIGHT = 0.1  # PPO: the same weight; the log-likelihood fits log σ, the normalized MSE fits the mean
# Per-dimension action scale: the expert actions' standard deviation, floored at 0.1 % of the action range, so a
# dimension the expert holds (nearly) constant gets a bounded weight (1e6 at most) instead of an infinite one.
ACTION_SCALE_FLOOR = 1.0e-3


def action_scale(actions: np.ndarray) -> np.ndarray:
    """Per-dimension scale of expert ``actions`` (N, a): their standard deviation, at least :data:`ACTION_SCALE_FLOOR`.

    The behaviour-cloning loss divides each dimension's error by it (module
    docstring): the expert's commands differ in size by orders of magnitude
    between dimensions (torque mode: joint commands ≈ 0.004 of scale, the
    wheel saturating), and an unweighted loss would fit the large one only.
    """
    actions = np.asarray(actions, dtype=np.float64)
    if actions.ndim != 2 or actions.shape[0] == 0:
        raise ValueError(f"actions must have shape (N, a) with N ≥ 1, got {actions.shape}")
    return np.maximum(actions.std(axis=0), ACTION_SCALE_FLOOR).astype(np.float32)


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
        self.actions.append(np.clip(np.asarray(self.label(action), dtype=np.float32).reshape(-1), -1.0, 1.0))
        self._stacked = self.stacker.push(obs)
        self.steps = step
        self.episode_return += float(reward)

    def label(self, action: Any) -> Any:
        """The label of a step whose executed action was ``action``: the action itself (the expert played it)."""
        return action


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
    normalize_actions: bool = True,
) -> list[float]:
    """Fit ``model``'s actor to expert ``actions`` on ``obs`` (already normalized); the mean loss of each epoch.

    ``obs``: (N, d) in the model's input space (d = its observation size);
    ``actions``: (N, 3) in [−1, 1].  ``epochs`` passes over shuffled
    minibatches of ``batch_size`` with Adam at learning rate ``lr``.  The loss
    depends on the algorithm (module docstring); each action dimension's error
    is divided by :func:`action_scale` of ``actions`` unless
    ``normalize_actions`` is false (then every scale is 1, the plain MSE, for
    comparison).  Only actor parameters change.  Shuffling is seeded with the
    model's seed, so a run is repeatable.
    """
    import torch as th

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
    scale = action_scale(actions) if normalize_actions else np.ones(actions.shape[1], dtype=np.float32)
    inv_scale = th.as_tensor(1.0 / scale, device=device)

    def normalized_mse(predicted: th.Tensor, target: th.Tensor) -> th.Tensor:
        return (((predicted - target) * inv_scale) ** 2).mean()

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
                    dist = policy.get_distribution(o)
                    nll = -dist.log_prob(a).mean()
                    loss = normalized_mse(dist.distribution.mean, a) + PPO_NLL_WEIGHT * nll
                elif algo == "sac":
                    actor = policy.actor
                    mean_actions, log_std, kwargs = actor.get_action_dist_params(o)
                    dist = actor.action_dist.proba_distribution(mean_actions, log_std, **kwargs)
                    nll = -dist.log_prob(a).mean()
                    loss = normalized_mse(th.tanh(mean_actions), a) + SAC_NLL_WEIGHT * nll
                else:
                    loss = normalized_mse(policy.actor(o), a)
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


def _output_layer(model: Any) -> Any:
    """The actor's last linear layer (PPO: the Gaussian mean's, SAC: μ before tanh, TD3: the one before tanh)."""
    from torch import nn

    algo = _algo_of(model)
    policy = model.policy
    if algo == "ppo":
        return policy.action_net
    if algo == "sac":
        return policy.actor.mu
    return [module for module in policy.actor.mu if isinstance(module, nn.Linear)][-1]


def scale_actor_output(model: Any, actions: np.ndarray) -> None:
    """Put an untrained actor's output in the expert actions' units, dimension by dimension (in place).

    Row d of the last layer's weights is multiplied by s_d (:func:`action_scale`)
    and its bias becomes s_d·b_d + c_d, with c_d the expert's mean action
    (PPO's linear mean) or its atanh (the tanh-squashed SAC and TD3 actors).
    The actor's output in standardized units, (â − m)/s, then starts as SB3
    initialised it, so the normalized loss of :func:`pretrain` is exactly a
    standardized-target fit: without this an actor initialised for O(1)
    outputs starts thousands of standard deviations off a 0.004-scale
    dimension, and that dimension's error swamps the others' for many epochs.
    Called once, before behaviour cloning's first fit; DAgger's refits start
    from the fitted weights.
    """
    import torch as th

    actions = np.asarray(actions, dtype=np.float64)
    scale = action_scale(actions).astype(np.float64)
    mean = actions.mean(axis=0)
    centre = mean if _algo_of(model) == "ppo" else np.arctanh(np.clip(mean, -SAC_TARGET_CLIP, SAC_TARGET_CLIP))
    layer = _output_layer(model)
    with th.no_grad():
        weight_scale = th.as_tensor(scale, dtype=layer.weight.dtype, device=layer.weight.device)
        layer.weight.mul_(weight_scale[:, None])
        layer.bias.mul_(weight_scale).add_(th.as_tensor(centre, dtype=layer.bias.dtype, device=layer.bias.device))
    if _algo_of(model) == "td3":
        model.policy.actor_target.load_state_dict(model.policy.actor.state_dict())


def fit_actor(
    model: Any, vecnorm: Any, obs: np.ndarray, actions: np.ndarray, bc: Mapping[str, Any], scale_output: bool = True
) -> list[float]:
    """Fit the run's observation statistics and then its actor on (raw ``obs``, expert ``actions``); epoch losses.

    With a ``vecnorm`` that normalizes observations, its statistics are
    replaced by those of ``obs`` (the policy is cloned in the normalized space;
    their count, N samples, makes RL's later updates move them only
    gradually), and the actor sees ``vecnorm.normalize_obs(obs)``.  With
    ``scale_output`` (behaviour cloning's first fit) the untrained actor's
    output is first put in the expert's units (:func:`scale_actor_output`);
    DAgger's refits pass False and continue from the fitted weights.  ``bc``:
    config.yml's ``bc`` entry (``epochs``, ``batch_size``, ``lr``).  Behaviour
    cloning and every DAgger refit go through here, so both use one loss.
    """
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    inputs = np.asarray(obs, dtype=np.float32)
    if vecnorm is not None and vecnorm.norm_obs:
        rms = RunningMeanStd(shape=vecnorm.obs_rms.mean.shape)
        rms.update(inputs.astype(np.float64))
        vecnorm.obs_rms = rms
        inputs = vecnorm.normalize_obs(inputs)
    if scale_output:
        scale_actor_output(model, actions)
    return pretrain(model, inputs, actions, int(bc["epochs"]), int(bc["batch_size"]), float(bc["lr"]))


__all__ = [
    "FrameStacker",
    "action_scale",
    "collect_demonstrations",
    "demonstration_seeds",
    "fit_actor",
    "pretrain",
    "scale_actor_output",
]
