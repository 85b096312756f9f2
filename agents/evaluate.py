"""The benchmark's one evaluator: scripted experts and saved SB3 models run through the same code.

This module checks the arguments (an env-id mismatch of a saved model
included: :func:`check_model_env`), loads the policy (:func:`load_policy`) and
runs the evaluation (:func:`evaluate`; :func:`evaluate_recorded` also records
episode 0 as it runs, for ``--plot``/``--video``) or one recorded episode alone
(:func:`record_episode`).  The parts it is made of, each one job:

* :mod:`agents.eval_seeds` — the seed scheme: episode ``i`` under ``--seed s``
  is reset with ``1 000 000 + 1000·s + i``, so training (seeds below
  1 000 000) and evaluation never share an episode;
* :mod:`agents.eval_env` — :func:`make_env`;
* :mod:`agents.sb3_policy`, :mod:`agents.sb3_loading` — saved SB3 models as policies;
* :mod:`agents.rollout` — :func:`run_episode`, the one episode loop (with observers);
* :mod:`agents.vector_rollout` — the same episodes ``vec_envs`` at a time on the native vector
  env (scripted policies; the default, identical per episode), ``vec_envs=1`` the single loop;
* :mod:`agents.eval_stats` — the metrics declared once (units, aggregation) and :func:`summarize`;
* :mod:`agents.eval_report` — the report document, its JSON and its text.

Metrics of one episode (:class:`EpisodeResult`; units in :data:`METRIC_UNITS`)
---------------------------------------------------------------------------
``success`` (captured), ``termination_reason`` ("captured", "collision" or
"time limit"), ``time_to_capture`` (s; None if not captured),
``final_capture_error`` (m, end effector to target at the last step),
``final_relative_speed`` (m/s), ``base_attitude_change`` (deg, the largest
|θ0(t) − θ0(0)| over the episode, on the unwrapped attitude),
``peak_wheel_momentum`` (N·m·s, largest |h_w|) and
``peak_wheel_momentum_fraction`` (of the wheel's capacity), ``joint_effort``
(N²·m²·s, Σ (τ1² + τ2²)·Δt with τ = clip(action[1:])·joint_torque_max; None in
rate mode, where actions are not torques), ``dexterity_at_capture`` (D =
1/cond(Ĵ_m2) in [0, 1] at the capture step; None if not captured), ``case``
(capture case A–D at reset), ``episode_return``, ``steps``, ``duration`` (s of
simulated time), ``seed`` and the policy's final ``plan`` (scripted experts
only: angles in rad, points in m, times in s; None otherwise).

Aggregates (:func:`summarize`)
------------------------------
For each numeric metric: mean, standard deviation and a 95 % percentile
bootstrap confidence interval of the mean (2000 resamples, generator seeded
with 0, so the numbers are deterministic).  The success rate is the mean of
the 0/1 successes; ``time_to_capture`` and ``dexterity_at_capture`` are over
the captured episodes only.  Also counts of termination reasons and
per-case success rates.

The names of those modules that callers import from here are re-exported.
"""

from __future__ import annotations

import difflib
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from baselines import RobotKnowledge
from spacecapture_env.arguments import check_physics_threads

from .eval_env import make_env, spacecapture_env_ids
from .eval_report import evaluation_report, to_jsonable
from .eval_seeds import (
    EVALUATION_SEED_BASE,
    SEED_BLOCK,
    check_episodes,
    check_index,
    check_seed,
    evaluation_seed,
    evaluation_seeds,
)
from .eval_stats import (
    AGGREGATED_METRICS,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_RNG_SEED,
    CONFIDENCE,
    METRIC_UNITS,
    TERMINATION_REASONS,
    bootstrap_ci,
    describe_values,
    summarize,
)
from .rollout import (
    SNAPSHOT_EVERY_STEPS,
    EpisodeObserver,
    EpisodeRecord,
    EpisodeResult,
    check_recording,
    policy_plan,
    run_episode,
)
from .sb3_loading import SB3_ALGORITHMS, load_sb3_policy, read_sidecar, sidecar_paths
from .sb3_policy import SB3Policy
from .time_limit import episode_steps
from .vector_rollout import DEFAULT_VEC_ENVS, check_vec_envs, evaluate_episodes, vector_rows

_VERSION_SUFFIX = re.compile(r"-v(\d+)$")


# --------------------------------------------------------------------------- arguments
def validate_arguments(
    env_id: Any,
    policy_spec: Any,
    episodes: Any = 1,
    seed: Any = 0,
    env_kwargs: Any = None,
    vec_envs: Any = DEFAULT_VEC_ENVS,
    physics_threads: Any = 1,
) -> None:
    """``ValueError`` (``TypeError``: a non-int physics_threads) naming the first bad argument; nothing is built."""
    if not isinstance(env_id, str) or env_id not in gym.envs.registry:
        known = spacecapture_env_ids()
        close = difflib.get_close_matches(str(env_id), known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"env_id {env_id!r} is not a registered gymnasium id{hint} SpaceCapture ids: {known}")
    check_policy_spec(policy_spec)
    check_episodes(episodes)
    check_seed(seed)
    check_vec_envs(vec_envs)
    check_physics_threads(physics_threads)
    if env_kwargs is not None:
        if not isinstance(env_kwargs, Mapping):
            raise ValueError(f"env_kwargs must be a dict or None, got {type(env_kwargs).__name__}")
        for key in env_kwargs:
            if not isinstance(key, str):
                raise ValueError(f"env_kwargs keys must be strings, got {key!r}")
        if "render_mode" in env_kwargs:
            raise ValueError("env_kwargs must not set render_mode: the evaluator decides when to render")


def scripted_policy_names() -> list[str]:
    """Names accepted by :func:`load_policy` for the scripted policies of :mod:`baselines`."""
    from baselines import POLICIES

    return sorted(POLICIES)


def _looks_like_path(spec: str) -> bool:
    return spec.endswith(".zip") or "/" in spec or "\\" in spec or Path(spec).exists()


def check_policy_spec(spec: Any) -> None:
    """``ValueError`` unless ``spec`` is a scripted policy name or the path of an existing SB3 model ``.zip``."""
    names = scripted_policy_names()
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"policy must be a scripted policy name {names} or a model .zip path, got {spec!r}")
    if spec in names:
        return
    if _looks_like_path(spec):
        path = _model_path(spec)
        if not path.is_file():
            raise ValueError(f"policy: no SB3 model file at {str(path)!r}")
        return
    close = difflib.get_close_matches(spec, names, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"policy: unknown policy {spec!r}{hint} Valid names: {names}, or a path to a saved SB3 model .zip")


def _model_path(spec: str) -> Path:
    path = Path(spec)
    if path.suffix != ".zip" and not path.is_file() and path.with_name(path.name + ".zip").is_file():
        return path.with_name(path.name + ".zip")
    return path


def _registered(env_id: str) -> bool:
    return env_id in gym.envs.registry


def _current_version(env_id: str) -> str | None:
    """The registered id with the same name and the highest version, if any (``…-v0`` → ``…-v1``)."""
    base = _VERSION_SUFFIX.sub("", env_id)
    versions = []
    for other in gym.envs.registry:
        match = _VERSION_SUFFIX.search(other)
        if match and _VERSION_SUFFIX.sub("", other) == base:
            versions.append((int(match.group(1)), other))
    return max(versions)[1] if versions else None


def check_model_env(policy_spec: Any, env_id: str, allow_mismatch: bool = False) -> str | None:
    """``ValueError`` if the model ``policy_spec`` was trained on another env id than ``env_id``.

    Scripted policies and models without a sidecar ``env_id`` pass.  With
    ``allow_mismatch`` a mismatch is allowed and described by the returned
    note (None when the ids agree).  The error names both ids and, for an id
    this version no longer registers (a model trained on ``-v0``), says why and
    what to pass.
    """
    if not isinstance(allow_mismatch, bool):
        raise TypeError(f"allow_env_mismatch must be True or False, got {allow_mismatch!r}")
    if not isinstance(policy_spec, str) or not policy_spec.endswith(".zip"):
        return None
    trained_on = read_sidecar(policy_spec).get("env_id")
    if not isinstance(trained_on, str) or trained_on == env_id:
        return None
    note = f"model {policy_spec!r} was trained on {trained_on}, evaluated on {env_id}"
    if allow_mismatch:
        return note
    if _registered(trained_on):
        hint = f"evaluate it on --env {trained_on}, or pass --allow-env-mismatch to score it on {env_id}"
    else:
        current = _current_version(trained_on)
        newer = f" (its current version is {current})" if current else ""
        hint = (
            f"{trained_on} is no longer registered{newer}: the v1 ids changed the dynamics (speed-governed motors, "
            f"soft joint stops; README, Version history), so the model acts on a robot it never saw; pass "
            f"--allow-env-mismatch to score it on {env_id} anyway"
        )
    raise ValueError(f"{note}: {hint}")


# --------------------------------------------------------------------------- policies
def load_policy(spec: str, env: gym.Env, trust_pickle: bool = False) -> Any:
    """A policy with ``predict(obs, state, episode_start, deterministic)`` and ``reset()`` from ``spec``.

    ``spec`` is a scripted policy name (``baselines.POLICIES``: "cpc", "gjm",
    "attitude-hold", "zero", "random") or the path of a saved SB3 model
    ``.zip``, returned as an :class:`SB3Policy` (see :func:`load_sb3_policy`).
    Unknown names raise ``ValueError`` listing the valid ones.  A model whose
    loading would unpickle anything is refused unless ``trust_pickle``.
    """
    check_policy_spec(spec)
    if spec in scripted_policy_names():
        from baselines import make_policy

        return make_policy(spec, env)
    return load_sb3_policy(_model_path(spec), env, trust_pickle=trust_pickle)


def describe_policy(policy: Any, spec: str) -> dict[str, Any]:
    """JSON-ready description of a loaded policy."""
    if isinstance(policy, SB3Policy):
        return policy.describe()
    return {"kind": "scripted", "name": getattr(policy, "name", spec), "class": type(policy).__name__}


# --------------------------------------------------------------------------- evaluation
def _progress_bar(total: int, enabled: bool, desc: str) -> Any:
    if not enabled or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is an optional dependency
        return None
    return tqdm(total=total, desc=desc, unit="ep", leave=False)


def evaluate(
    env_id: str,
    policy_spec: str,
    episodes: int,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    progress: bool = True,
    command: Sequence[str] | None = None,
    trust_pickle: bool = False,
    allow_env_mismatch: bool = False,
    vec_envs: int = DEFAULT_VEC_ENVS,
    physics_threads: int = 1,
) -> dict[str, Any]:
    """Evaluate ``policy_spec`` on ``env_id`` over ``episodes`` fixed-seed episodes; a JSON-ready report.

    ``policy_spec``: a scripted policy name or an SB3 model ``.zip`` path (see
    :func:`load_policy`).  ``env_kwargs`` go to ``gym.make`` (``max_episode_steps``
    included, see :func:`make_env`).  Episode ``i`` uses the env seed
    :func:`evaluation_seed` (i, ``seed``).  Same arguments → identical numbers.

    Returns ``{"env_id", "env_kwargs", "max_episode_steps", "policy",
    "policy_details", "episodes", "seed", "seeds", "seed_scheme", "per_episode",
    "aggregate", "units", "bootstrap", "command", "version"}``; ``command`` is
    what the caller passes (the CLI passes its argv), else None.
    ``trust_pickle``: see :func:`load_policy`.  A model trained on another env id (its sidecar's) is a
    ``ValueError`` unless ``allow_env_mismatch``; the report's ``env_mismatch`` then says so.
    ``vec_envs`` (int in [1, 1000]): a scripted policy's episodes run that many at a time on the native
    vector env (:mod:`agents.vector_rollout`), each the episode the single loop (``vec_envs=1``, and always
    for saved models) plays: the report is the same.  ``physics_threads``: that vector env's physics in
    this many threads (its ``physics_threads``; the same report, faster where a core is free).
    """
    report, _ = _evaluate(
        env_id,
        policy_spec,
        episodes,
        seed,
        env_kwargs,
        progress,
        command,
        trust_pickle,
        allow_env_mismatch,
        None,
        vec_envs,
        physics_threads,
    )
    return report


def evaluate_recorded(
    env_id: str,
    policy_spec: str,
    episodes: int,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    progress: bool = True,
    command: Sequence[str] | None = None,
    trust_pickle: bool = False,
    allow_env_mismatch: bool = False,
    frame_stride: int | None = None,
    frame_size: tuple[int, int] | None = None,
    snapshot_every: int = SNAPSHOT_EVERY_STEPS,
    vec_envs: int = DEFAULT_VEC_ENVS,
    physics_threads: int = 1,
) -> tuple[dict[str, Any], EpisodeResult]:
    """:func:`evaluate`, with evaluation episode 0 recorded while it runs: (report, episode 0).

    Episode 0's result carries its :class:`EpisodeRecord` (snapshots every
    ``snapshot_every`` decisions) and, with ``frame_stride``, every
    ``frame_stride``-th frame drawn at ``frame_size`` pixels (default: the env's
    ``render_size``).  Only that episode is drawn; the env never renders.  The
    report is the one :func:`evaluate` returns for the same arguments: recording
    reads the state and does not change it, and no episode runs twice.  Episode 0 runs on the single env;
    the others as ``vec_envs`` says (:func:`evaluate`).
    """
    report, first = _evaluate(
        env_id,
        policy_spec,
        episodes,
        seed,
        env_kwargs,
        progress,
        command,
        trust_pickle,
        allow_env_mismatch,
        {"record": True, "snapshot_every": snapshot_every, "frame_stride": frame_stride, "frame_size": frame_size},
        vec_envs,
        physics_threads,
    )
    assert first is not None
    return report, first


def _evaluate(
    env_id: str,
    policy_spec: str,
    episodes: int,
    seed: int,
    env_kwargs: Mapping[str, Any] | None,
    progress: bool,
    command: Sequence[str] | None,
    trust_pickle: bool,
    allow_env_mismatch: bool,
    recording: Mapping[str, Any] | None,
    vec_envs: int = DEFAULT_VEC_ENVS,
    physics_threads: int = 1,
) -> tuple[dict[str, Any], EpisodeResult | None]:
    """The evaluation loop; ``recording`` (keywords of :func:`run_episode`) applies to episode 0 only."""
    validate_arguments(env_id, policy_spec, episodes, seed, env_kwargs, vec_envs, physics_threads)
    if recording is not None:  # before any episode: a bad argument must not cost a whole evaluation
        check_recording(recording["snapshot_every"], recording["frame_stride"], recording["frame_size"])
    mismatch = check_model_env(policy_spec, env_id, allow_env_mismatch)
    seeds = evaluation_seeds(episodes, seed)
    env = make_env(env_id, env_kwargs)
    bar = None
    first = None
    try:
        policy = load_policy(policy_spec, env, trust_pickle=trust_pickle)
        bar = _progress_bar(episodes, progress, f"{policy_spec} on {env_id}")
        per_episode: list[dict[str, Any]] = [{}] * episodes
        finished = []

        def keep(i: int, result: EpisodeResult) -> None:
            per_episode[i] = result.metrics()
            finished.append(bool(result.success))
            if bar is not None:
                bar.update(1)
                bar.set_postfix(success=f"{sum(finished)}/{len(finished)}")

        start = 0
        if recording is not None:  # the recorded episode 0 on the single env, as it draws and snapshots it
            first = run_episode(env, policy, seeds[0], **recording)
            keep(0, first)
            start = 1
        rows = vector_rows(env_id, policy_spec, vec_envs, episodes - start)
        if rows > 1:
            knowledge = RobotKnowledge.from_env(env)
            evaluate_episodes(
                env_id,
                env_kwargs,
                lambda: load_policy(policy_spec, env, trust_pickle=trust_pickle),
                knowledge,
                seeds[start:],
                rows,
                lambda j, result: keep(start + j, result),
                physics_threads,
            )
        else:
            for i in range(start, episodes):
                keep(i, run_episode(env, policy, seeds[i]))
        max_steps = episode_steps(env)
        details = describe_policy(policy, policy_spec)
    finally:
        if bar is not None:
            bar.close()
        env.close()
    report = evaluation_report(
        env_id=env_id,
        env_kwargs=env_kwargs,
        max_episode_steps=max_steps,
        policy=policy_spec,
        policy_details=details,
        env_mismatch=mismatch,
        episodes=episodes,
        seed=seed,
        seeds=seeds,
        per_episode=per_episode,
        command=command,
    )
    return report, first


def record_episode(
    env_id: str,
    policy_spec: str,
    seed: int = 0,
    index: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    render: bool = False,
    frame_stride: int = 1,
    render_size: tuple[int, int] | None = None,
    snapshot_every: int = SNAPSHOT_EVERY_STEPS,
    trust_pickle: bool = False,
    allow_env_mismatch: bool = False,
) -> EpisodeResult:
    """Run evaluation episode ``index`` (env seed :func:`evaluation_seed` (index, seed)) alone, with a record.

    For one episode's figures without an evaluation (an evaluation records its
    own episode 0: :func:`evaluate_recorded`).  A fresh env and policy are
    built, as :func:`evaluate` does, so the metrics equal that evaluation's
    episode ``index`` for ``index`` = 0 (for later indices too, unless the
    policy carries memory across episodes, like "random").  With
    ``render=True`` every ``frame_stride``-th frame, drawn at ``render_size``
    pixels (default: the env's), is kept in ``result.frames``.
    """
    validate_arguments(env_id, policy_spec, 1, seed, env_kwargs)
    check_model_env(policy_spec, env_id, allow_env_mismatch)
    check_index(index)
    env = make_env(env_id, env_kwargs)
    try:
        policy = load_policy(policy_spec, env, trust_pickle=trust_pickle)
        return run_episode(
            env,
            policy,
            evaluation_seed(index, seed),
            record=True,
            snapshot_every=snapshot_every,
            frame_stride=frame_stride if render else None,
            frame_size=render_size if render else None,
        )
    finally:
        env.close()


__all__ = [
    "AGGREGATED_METRICS",
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_RNG_SEED",
    "CONFIDENCE",
    "DEFAULT_VEC_ENVS",
    "EVALUATION_SEED_BASE",
    "METRIC_UNITS",
    "SB3_ALGORITHMS",
    "SEED_BLOCK",
    "SNAPSHOT_EVERY_STEPS",
    "TERMINATION_REASONS",
    "EpisodeObserver",
    "EpisodeRecord",
    "EpisodeResult",
    "SB3Policy",
    "bootstrap_ci",
    "check_model_env",
    "check_policy_spec",
    "describe_policy",
    "describe_values",
    "evaluate",
    "evaluate_recorded",
    "evaluation_seed",
    "evaluation_seeds",
    "load_policy",
    "load_sb3_policy",
    "make_env",
    "policy_plan",
    "record_episode",
    "run_episode",
    "scripted_policy_names",
    "sidecar_paths",
    "spacecapture_env_ids",
    "summarize",
    "to_jsonable",
    "validate_arguments",
]
