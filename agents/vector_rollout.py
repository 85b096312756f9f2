"""The evaluation's episodes on the native vector env: one job, M episodes played N at a time, each as alone.

:func:`play_episodes` plays the evaluation episodes of one (policy, env) pair in one
:class:`spacecapture_env.vector.SpaceCaptureVectorEnv` of ``N`` rows.  Row ``r`` plays one
episode at a time: when it ends, the row is reset at once (``reset(seed=…,
options={"reset_mask": …})``: the chosen rows with the chosen seeds, before NEXT_STEP's own
autoreset would draw one) with the seed of the next episode not yet started, and its own policy
object is reset, so each episode is the one :func:`agents.rollout.run_episode` plays for that seed:

* a sub-env of the vector env is the single env for its seed, bit for bit
  (``tests/test_vector_env.py``);
* each row has its own policy object, reset (``reset()``, then ``episode_start``) as the single
  loop resets its one, so a policy whose episodes do not depend on the ones before
  (:func:`serves_vectorized`) acts the same whichever row plays the episode;
* the metrics are :mod:`agents.rollout`'s own observer and result (``_Metrics``, ``_result``),
  fed each row's ``info`` read from the vector info (:class:`RowInfo`).

The per-episode results are therefore identical to the single-env loop's
(``tests/test_vector_rollout.py``), in the order of ``seeds``.  A row with no episode left is
parked (:meth:`SpaceCaptureVectorEnv.park`): it leaves the physics instead of playing an episode
nobody reads.  Saved SB3 models keep the single loop, and so does a recorded episode 0
(``--plot``/``--video``: :func:`agents.evaluate.evaluate_recorded` runs the others here).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import spacecapture_env
from baselines import RobotKnowledge
from spacecapture_env.vector import SpaceCaptureVectorEnv

from .eval_seeds import SEED_BLOCK, _is_int
from .rollout import EpisodeResult, _Metrics, _result, joint_torque_squares, policy_plan
from .time_limit import with_time_limit

DEFAULT_VEC_ENVS = 100  # the benchmark's 100 episodes at once: one vector step per decision of the longest one
# "random" draws from one stream across episodes: episode i depends on those before it on the same object.
CARRIES_MEMORY_ACROSS_EPISODES = frozenset({"random"})


def check_vec_envs(vec_envs: Any) -> int:
    """``vec_envs`` as an int in [1, :data:`SEED_BLOCK`], else ``ValueError`` naming the field and range.

    1 is the single-env loop; more rows than an evaluation's most episodes would never be used.
    """
    if not _is_int(vec_envs) or not 1 <= vec_envs <= SEED_BLOCK:
        raise ValueError(f"vec_envs must be an int in [1, {SEED_BLOCK}] (1: the single-env loop), got {vec_envs!r}")
    return int(vec_envs)


def serves_vectorized(env_id: str, policy_spec: str) -> bool:
    """Whether :func:`play_episodes` plays ``policy_spec`` on ``env_id`` exactly as the single loop does.

    A scripted policy (not one carrying memory across episodes) on an id with the native vector env.
    Saved SB3 models keep the single loop: a batched forward pass need not equal the row's own bit for bit.
    """
    from baselines import POLICIES

    spec = gym.envs.registry.get(env_id)
    native = spec is not None and spec.vector_entry_point == spacecapture_env.VECTOR_ENTRY_POINT
    return native and policy_spec in POLICIES and policy_spec not in CARRIES_MEMORY_ACROSS_EPISODES


def make_native_vector_env(
    env_id: str, env_kwargs: Mapping[str, Any] | None, n_envs: int, physics_threads: int = 1
) -> SpaceCaptureVectorEnv:
    """``gym.make_vec(env_id, n_envs, vectorization_mode="vector_entry_point", physics_threads=…, **env_kwargs)``.

    Errors name ``env_kwargs``; ``time_limit_s`` is applied as :func:`agents.eval_env.make_env` applies it.
    """
    spec = gym.envs.registry.get(env_id)
    if spec is None or spec.vector_entry_point != spacecapture_env.VECTOR_ENTRY_POINT:
        raise ValueError(f"env_id {env_id!r} has no SpaceCapture native vector env")
    kwargs = with_time_limit(env_id, env_kwargs or {})
    try:
        venv = gym.make_vec(
            env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", physics_threads=physics_threads, **kwargs
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"env_kwargs: {exc}") from exc
    return venv.unwrapped


def vector_rows(env_id: str, policy_spec: str, vec_envs: int, episodes: int) -> int:
    """Rows the evaluator's vector env gets for ``episodes`` episodes: 1 means the single-env loop.

    ``min(vec_envs, episodes)`` where :func:`serves_vectorized`, else 1.
    """
    rows = min(check_vec_envs(vec_envs), episodes)
    return rows if rows > 1 and serves_vectorized(env_id, policy_spec) else 1


def evaluate_episodes(
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    make_policy: Callable[[], Any],
    knowledge: RobotKnowledge,
    seeds: Sequence[int],
    rows: int,
    on_result: Callable[[int, EpisodeResult], None] | None = None,
    physics_threads: int = 1,
) -> list[EpisodeResult]:
    """:func:`play_episodes` of ``seeds`` on a fresh vector env of ``rows`` rows, one ``make_policy()`` per row.

    ``physics_threads``: the vector env's (its physics in that many threads; the same episodes).
    """
    venv = make_native_vector_env(env_id, env_kwargs, rows, physics_threads)
    try:
        return play_episodes(venv, [make_policy() for _ in range(rows)], knowledge, seeds, on_result)
    finally:
        venv.close()


class RowInfo(Mapping):
    """Row ``row`` of a gymnasium vector info (dict of arrays, ``_key`` masks) as the single env's ``info``.

    Read lazily: the metrics look at a few keys per step, not at every key of every row.
    """

    def __init__(self, infos: Mapping[str, Any], row: int) -> None:
        self._infos = infos
        self._row = row

    def __getitem__(self, key: str) -> Any:
        mask = self._infos.get("_" + key)
        if key.startswith("_") or mask is None or not mask[self._row]:
            raise KeyError(key)
        return self._infos[key][self._row]

    def __iter__(self) -> Iterator[str]:
        return (key for key in self._infos if not key.startswith("_") and self._infos["_" + key][self._row])

    def __len__(self) -> int:
        return sum(1 for _ in self)


def _row(obs: Any, r: int) -> Any:
    if isinstance(obs, dict):
        return {key: value[r] for key, value in obs.items()}
    return obs[r]


def play_episodes(
    venv: SpaceCaptureVectorEnv,
    policies: Sequence[Any],
    knowledge: RobotKnowledge,
    seeds: Sequence[int],
    on_result: Callable[[int, EpisodeResult], None] | None = None,
) -> list[EpisodeResult]:
    """The episodes of ``seeds`` on ``venv``, row ``r`` acted by ``policies[r]``; results in the order of ``seeds``.

    ``len(policies) == venv.num_envs <= len(seeds)``.  ``on_result(index, result)`` is called as each
    episode ends (in the order they end).  Each result equals ``run_episode(env, policy, seeds[index])``
    on a single env and a policy of the same spec (module docstring).
    """
    n = venv.num_envs
    if len(policies) != n or not 1 <= n <= len(seeds):
        raise ValueError(
            f"play_episodes: need num_envs={n} policies and at least as many seeds, got "
            f"{len(policies)} policies, {len(seeds)} seeds"
        )
    results: list[EpisodeResult | None] = [None] * len(seeds)
    episode = list(range(n))  # the episode index each row plays
    upcoming = n
    metrics = [_Metrics(knowledge) for _ in range(n)]
    states: list[Any] = [None] * n
    starts = [True] * n
    first, later = np.ones(1, dtype=bool), np.zeros(1, dtype=bool)  # episode_start as the single loop passes it
    for policy in policies:
        policy.reset()
    obs, infos = venv.reset(seed=[int(seeds[i]) for i in episode])
    for r in range(n):
        metrics[r].on_reset(_row(obs, r), RowInfo(infos, r))
    actions = np.zeros(venv.action_space.shape, dtype=np.float32)
    torque_mode, tau_max = metrics[0].torque_mode, metrics[0].tau_max
    zeros = [0.0] * n
    rows = list(range(n))  # the rows playing an episode
    while rows:
        for r in rows:
            start = first if starts[r] else later
            action, states[r] = policies[r].predict(
                _row(obs, r), state=states[r], episode_start=start, deterministic=True
            )
            actions[r] = action
            starts[r] = False
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        done, reward = (terminated | truncated).tolist(), rewards.tolist()
        # _Metrics.on_step's numbers for every row at once (a row playing an episode reports every key).
        attitude, momentum = infos["base_attitude"].tolist(), infos["wheel_momentum"].tolist()
        torque_sq = joint_torque_squares(actions, tau_max).tolist() if torque_mode else zeros
        resets, ended = [], []
        for r in rows:
            metrics[r].add(metrics[r].steps + 1, reward[r], attitude[r], momentum[r], torque_sq[r])
            if not done[r]:
                continue
            info = RowInfo(infos, r)
            index = episode[r]
            plan = policy_plan(policies[r])
            results[index] = _result(knowledge, metrics[r], int(seeds[index]), info, bool(terminated[r]), plan)
            if on_result is not None:
                on_result(index, results[index])
            if upcoming < len(seeds):
                episode[r], upcoming = upcoming, upcoming + 1
                resets.append(r)
            else:
                ended.append(r)
        if resets:
            obs, infos = _start(venv, policies, metrics, knowledge, states, starts, episode, seeds, resets)
        if ended:  # no episode left for these rows: out of the physics
            mask = np.zeros(n, dtype=bool)
            mask[ended] = True
            venv.park(mask)
            rows = [r for r in rows if not mask[r]]
    assert all(result is not None for result in results)
    return results  # type: ignore[return-value]


def _start(
    venv: SpaceCaptureVectorEnv,
    policies: Sequence[Any],
    metrics: list[_Metrics],
    knowledge: RobotKnowledge,
    states: list[Any],
    starts: list[bool],
    episode: list[int],
    seeds: Sequence[int],
    rows: list[int],
) -> tuple[Any, Mapping[str, Any]]:
    """Rows ``rows`` start their next episode: policy reset, then the row reset with its episode's seed."""
    mask = np.zeros(venv.num_envs, dtype=bool)
    mask[rows] = True
    row_seeds: list[int | None] = [None] * venv.num_envs
    for r in rows:
        policies[r].reset()
        row_seeds[r] = int(seeds[episode[r]])
        metrics[r] = _Metrics(knowledge)
        states[r] = None
        starts[r] = True
    obs, infos = venv.reset(seed=row_seeds, options={"reset_mask": mask})
    for r in rows:
        metrics[r].on_reset(_row(obs, r), RowInfo(infos, r))
    return obs, infos


__all__ = [
    "CARRIES_MEMORY_ACROSS_EPISODES",
    "DEFAULT_VEC_ENVS",
    "RowInfo",
    "check_vec_envs",
    "evaluate_episodes",
    "make_native_vector_env",
    "play_episodes",
    "serves_vectorized",
    "vector_rows",
]
