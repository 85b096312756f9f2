"""DAgger after behaviour cloning: the learner drives, the expert labels every state it visits.

    spacecapture train --algo ppo --env SpaceCapture-Paper-Learn-v1 --bc-demos E \\
        --dagger-rounds R [--dagger-episodes K] [--dagger-beta B] ...

Why.  Behaviour cloning fits the actor on the expert's own states only; the
cloned policy drifts off them and meets states it never saw labelled (the
learning diagnosis: BC alone stopped ~0.1 m short of the target, and one round
of expert labels on the learner's own states captured).  DAgger (Ross, Gordon
& Bagnell 2011) labels the states the *learner* visits.

The algorithm, with D₀ the behaviour cloning demonstrations and π̂₀ their fit
(:func:`agents.bc.fit_actor`, on the run's model), for round i = 1 … R:

1. β_i = B^i (B = ``--dagger-beta``, default :data:`DEFAULT_DAGGER_BETA`).
   Behaviour cloning is round 0 with β₀ = 1 (the expert drives), so this is
   Ross et al.'s β_i = p^(i−1) schedule counted from BC: B = 0.5 lets the expert
   take half the decisions of round 1, a quarter of round 2, …, keeping the
   first learner-driven states near the expert's while the cloned policy is
   still poor; B = 0 is pure DAgger (the learner drives from round 1); B = 1
   only adds expert demonstrations.
2. K episodes (``--dagger-episodes``, default :data:`DEFAULT_DAGGER_EPISODES`)
   on the training env id and env seeds :func:`agents.imitation_seeds.dagger_seeds`
   (round i's block, apart from the demonstrations' and below the evaluation
   seeds), through the evaluator's episode loop
   (:func:`agents.rollout.run_episode`).  At each decision the executed action
   is cpc's with probability β_i, else π̂_{i−1}'s deterministic action (served
   by the evaluator's :class:`~agents.sb3_policy.SB3Policy` with a copy of the
   run's current normalization statistics).  The choices come from
   ``numpy.random.default_rng([seed, i])``, so a run is repeatable.
3. The expert runs in shadow (:class:`ShadowExpertMixture`): it is reset at
   each episode start and its ``predict(obs, state, episode_start,
   deterministic=True)`` is called once per decision, in order, on every raw
   observation, so its Kalman filter and plan follow the episode the mixture
   actually plays; its action is the label of that decision's (frame-stacked,
   as ``VecFrameStack`` stacks it) observation whether or not it was executed.
   cpc's memory of its *own* last command (its slew limits) then follows its
   labels, not the executed action: the label is what cpc would command in
   that situation.  With β = 1 the episode is cpc's own and the data are
   exactly behaviour cloning's demonstrations of the same seeds.
4. D_i = D_{i−1} ∪ the round's pairs (every visited decision), and the actor is
   refitted on all of D_i with behaviour cloning's loss and settings
   (``--bc-epochs``, ``--bc-batch-size``, ``--bc-lr``; per-dimension action
   normalization over D_i; observation statistics refitted on D_i), starting
   from π̂_{i−1}'s weights rather than a fresh network: the refit then refines
   the fit instead of repeating it.

Logged per round (stdout and ``RUN/dagger.json``, rewritten atomically after each
round; a summary in ``meta.json``): β_i, the seeds, the visited steps and the
share the expert executed, the round's episodes' success rate and mean final
capture error (m) — of the *executed* mixture of π̂_{i−1} and cpc, not of π̂_i
alone — and the aggregated dataset's size after the round, with the refit's
losses.  RL then starts from π̂_R (checkpoint 0 holds it).

Resume.  DAgger runs only at the start of a fresh session, before checkpoint 0:
``--resume`` of a run with a sound checkpoint loads it and never runs DAgger
again (``dagger.json`` stays as written).  A run killed before checkpoint 0 (during
behaviour cloning or DAgger) has no sound checkpoint; ``train`` into it or
``--resume`` of it starts over, behaviour cloning and DAgger included
(``dagger.json`` is among the files it clears).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .bc import FrameStacker, _DemonstrationRecorder, action_scale, fit_actor
from .eval_seeds import _is_int
from .imitation_seeds import check_dagger_budget, dagger_seeds
from .run_folder import DAGGER_LOG

DEFAULT_DAGGER_EPISODES = 5  # episodes per round: ≈ 1 500–3 000 decisions at 5 Hz, about the BC data of 10 episodes
DEFAULT_DAGGER_BETA = 0.5  # β_i = 0.5^i: the expert executes half of round 1's decisions, a quarter of round 2's …
SEED_SCHEME = "round i, episode k: seed·1000 + 500 + (i − 1)·K + k (agents.imitation_seeds)"


def check_dagger_options(rounds: Any, episodes: Any, beta: Any, bc_demos: Any) -> dict[str, Any] | None:
    """config.yml's ``dagger`` entry (None: no DAgger); ``ValueError`` naming the flag and its range.

    ``rounds`` 0 means no DAgger, and then ``episodes`` and ``beta`` must be
    None (not given).  DAgger refines a behaviour-cloned actor, so it needs
    ``bc_demos`` ≥ 1.
    """
    if not _is_int(rounds) or rounds < 0:
        raise ValueError(f"--dagger-rounds must be an int ≥ 1 (0 or absent: no DAgger), got {rounds!r}")
    if rounds == 0:
        options = (("--dagger-episodes", episodes), ("--dagger-beta", beta))
        given = [flag for flag, value in options if value is not None]
        if given:
            raise ValueError(
                f"{' and '.join(given)} {'needs' if len(given) == 1 else 'need'} --dagger-rounds R (R ≥ 1)"
            )
        return None
    if not _is_int(bc_demos) or bc_demos < 1:
        raise ValueError(
            "--dagger-rounds requires --bc-demos E (E ≥ 1): DAgger starts from the behaviour-cloned actor and "
            "aggregates with its demonstrations"
        )
    episodes = DEFAULT_DAGGER_EPISODES if episodes is None else episodes
    beta = DEFAULT_DAGGER_BETA if beta is None else beta
    check_dagger_budget(rounds, episodes)
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not (math.isfinite(beta) and 0 <= beta <= 1):
        raise ValueError(f"--dagger-beta must be a number in [0, 1], got {beta!r}")
    return {"rounds": int(rounds), "episodes": int(episodes), "beta": float(beta)}


def dagger_betas(rounds: int, beta: float) -> list[float]:
    """β_i = ``beta``^i for rounds i = 1 … ``rounds``: the probability that the expert's action is executed."""
    return [float(beta) ** i for i in range(1, int(rounds) + 1)]


class ShadowExpertMixture:
    """The policy DAgger plays: the learner, or with probability β the expert, while the expert always shadows.

    Both are asked at every decision, in order from the episode start (the
    expert is reset by :meth:`reset` and by ``episode_start``), so the
    expert's filter and plan, and the learner's frame stack, follow the episode
    played.  :attr:`expert_action` is the expert's action at the last decision
    (the label); :attr:`expert_steps` counts the decisions it executed.
    """

    name = "dagger"

    def __init__(self, learner: Any, expert: Any, beta: float, rng: np.random.Generator) -> None:
        if not 0.0 <= float(beta) <= 1.0:
            raise ValueError(f"beta must be in [0, 1], got {beta!r}")
        self.learner = learner
        self.expert = expert
        self.beta = float(beta)
        self.rng = rng
        self.expert_action: np.ndarray | None = None
        self.expert_steps = 0
        self.steps = 0

    def reset(self) -> None:
        """Start an episode: both policies forget the last one."""
        self.learner.reset()
        self.expert.reset()
        self.expert_action = None

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """(executed action, the learner's recurrent state): the expert's with probability β, else the learner's."""
        expert_action, _ = self.expert.predict(observation, None, episode_start, True)
        learner_action, state = self.learner.predict(observation, state, episode_start, True)
        self.expert_action = np.clip(np.asarray(expert_action, dtype=np.float32).reshape(-1), -1.0, 1.0)
        self.steps += 1
        if self.rng.random() < self.beta:  # β = 1: always (random() < 1); β = 0: never
            self.expert_steps += 1
            return np.asarray(expert_action), state
        return np.asarray(learner_action), state


class _ShadowLabelRecorder(_DemonstrationRecorder):
    """Behaviour cloning's recorder, labelling each decision with the shadowing expert's action."""

    def __init__(self, stacker: FrameStacker, mixture: ShadowExpertMixture) -> None:
        super().__init__(stacker)
        self.mixture = mixture

    def label(self, action: Any) -> Any:
        return self.mixture.expert_action


def learner_policy(model: Any, algo: str, frame_stack: int, vecnorm: Any) -> Any:
    """The in-memory ``model`` as the evaluator serves it, with a copy of ``vecnorm``'s observation statistics."""
    from .training_env import in_memory_policy

    return in_memory_policy(model, algo, frame_stack, vecnorm, "<dagger learner>")


def collect_round(
    env: Any, learner: Any, seeds: Sequence[int], beta: float, rng: np.random.Generator, frame_stack: int
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Play ``seeds`` with :class:`ShadowExpertMixture` (fresh cpc, ``learner``, ``beta``); (obs, labels, stats).

    ``obs`` (N, d·frame_stack) float32: every visited decision's raw
    observation stack (as :func:`agents.bc.collect_demonstrations` records
    them); ``labels`` (N, a) float32: cpc's action there, in [−1, 1].
    ``stats``: ``seeds``, ``beta``, ``steps`` (N), ``expert_steps``,
    ``expert_fraction``, ``successes``, ``success_rate``,
    ``mean_final_capture_error_m``, ``mean_return``, ``termination_reasons``
    — of the executed episodes.
    """
    from baselines import make_policy

    from .rollout import run_episode

    mixture = ShadowExpertMixture(learner, make_policy("cpc", env), beta, rng)
    frame_size = int(np.prod(env.observation_space.shape))
    recorder = _ShadowLabelRecorder(FrameStacker(frame_size, int(frame_stack)), mixture)
    results = [run_episode(env, mixture, int(s), observers=[recorder]) for s in seeds]
    reasons: dict[str, int] = {}
    for result in results:
        reasons[result.termination_reason] = reasons.get(result.termination_reason, 0) + 1
    successes = sum(result.success for result in results)
    stats = {
        "seeds": [int(s) for s in seeds],
        "beta": float(beta),
        "steps": len(recorder.observations),
        "expert_steps": mixture.expert_steps,
        "expert_fraction": mixture.expert_steps / max(mixture.steps, 1),
        "successes": int(successes),
        "success_rate": successes / len(results),
        "mean_final_capture_error_m": float(np.mean([result.final_capture_error for result in results])),
        "mean_return": float(np.mean([result.episode_return for result in results])),
        "termination_reasons": reasons,
    }
    return np.asarray(recorder.observations, dtype=np.float32), np.asarray(recorder.actions, dtype=np.float32), stats


def _log_document(settings: Mapping[str, Any], demonstrations: int, rounds: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "rounds_planned": settings["rounds"],
        "episodes_per_round": settings["episodes"],
        "beta": settings["beta"],
        "betas": dagger_betas(settings["rounds"], settings["beta"]),
        "seed_scheme": SEED_SCHEME,
        "demonstration_samples": demonstrations,
        "dataset_size": rounds[-1]["dataset_size"] if rounds else demonstrations,
        "complete": len(rounds) == settings["rounds"],
        "units": {"mean_final_capture_error_m": "m", "wall_s": "s"},
        "note": "success_rate and capture error are of the executed mixture (π̂ of the previous round and cpc at β)",
        "rounds": rounds,
    }


def run_dagger(run: Any, model: Any, vecnorm: Any, obs: np.ndarray, actions: np.ndarray) -> dict[str, Any]:
    """DAgger on ``run`` (an :class:`agents.training_session.Run`) from the BC data; returns ``dagger.json``'s content.

    ``obs`` / ``actions``: the behaviour cloning demonstrations (raw stacks,
    expert actions), the start of the aggregate.  Refits ``model`` (and
    ``vecnorm``'s statistics) in place, writes ``RUN/dagger.json`` after each
    round and sets ``run.meta["dagger"]`` (the caller writes meta.json).
    """
    from spacecapture_env.io import atomic_write_text

    from .eval_env import make_env
    from .run_metadata import _json_text

    settings = run.config["dagger"]
    bc = run.config["bc"]
    seed = int(run.config["seed"])
    demonstrations = len(obs)
    rounds: list[dict[str, Any]] = []
    env = make_env(run.env_id, run.env_kwargs)
    try:
        for i, beta in enumerate(dagger_betas(settings["rounds"], settings["beta"]), start=1):
            start = time.perf_counter()
            learner = learner_policy(model, run.algo, run.frame_stack, vecnorm)
            seeds = dagger_seeds(i, settings["episodes"], seed)
            new_obs, new_labels, stats = collect_round(
                env, learner, seeds, beta, np.random.default_rng([seed, i]), run.frame_stack
            )
            obs = np.concatenate([obs, new_obs])
            actions = np.concatenate([actions, new_labels])
            losses = fit_actor(model, vecnorm, obs, actions, bc, scale_output=False)
            stats = {
                "round": i,
                **stats,
                "dataset_size": len(obs),
                "action_scale": action_scale(actions).tolist(),
                "first_loss": losses[0],
                "final_loss": losses[-1],
                "wall_s": round(time.perf_counter() - start, 1),
            }
            rounds.append(stats)
            print(
                f"dagger round {i}/{settings['rounds']}: β {beta:.3g}, {stats['steps']} steps "
                f"({100 * stats['expert_fraction']:.0f}% expert), success {100 * stats['success_rate']:.0f}% of "
                f"{len(seeds)}, mean capture error {stats['mean_final_capture_error_m']:.4f} m, dataset "
                f"{len(obs)}, loss {losses[0]:.4f} → {losses[-1]:.4f} ({stats['wall_s']:.0f} s)",
                flush=True,
            )
            atomic_write_text(Path(run.dir) / DAGGER_LOG, _json_text(_log_document(settings, demonstrations, rounds)))
    finally:
        env.close()
    document = _log_document(settings, demonstrations, rounds)
    run.meta["dagger"] = {k: v for k, v in document.items() if k not in ("rounds", "units", "note")}
    run.meta["dagger"]["round_success_rates"] = [r["success_rate"] for r in rounds]
    return document


__all__ = [
    "DEFAULT_DAGGER_BETA",
    "DEFAULT_DAGGER_EPISODES",
    "ShadowExpertMixture",
    "check_dagger_options",
    "collect_round",
    "dagger_betas",
    "learner_policy",
    "run_dagger",
]
