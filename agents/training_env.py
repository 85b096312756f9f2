"""Training envs and evaluation during training: one job, the envs a run learns on and is scored on.

* :func:`make_training_env` — ``make_vec_env`` of :func:`agents.evaluate.make_env`
  (``DummyVecEnv`` or ``SubprocVecEnv``), or the native vector env behind SB3's
  ``VecEnv`` API (``--vec native``, :mod:`agents.native_vec`) → ``VecFrameStack`` →
  ``VecNormalize``;
* the training seed scheme: :func:`check_training_seed` (env seeds below the
  evaluation seeds) and :func:`resume_seed` (the k-th resume's seeds);
* :func:`evaluate_model` / :func:`eval_row` — the in-memory model scored by the
  evaluator's own code on fixed evaluation seeds, and its ``eval_log`` row
  (columns :data:`EVAL_LOG_COLUMNS`).

Imports no training library at module level (the ``train`` CLI is built without them).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from .eval_seeds import EVALUATION_SEED_BASE
from .hyperparam_checks import is_int as _is_int
from .run_metadata import _now

VEC_KINDS = ("dummy", "subproc", "native")
MONITOR_INFO_KEYWORDS = ("is_success",)  # copied into info["episode"] at each episode's end
EVAL_LOG_COLUMNS = (
    "timesteps",
    "time",
    "episodes",
    "success_rate",
    "mean_return",
    "mean_time_to_capture_s",
    "mean_final_capture_error_m",
    "collisions",
    "eval_wall_s",
)


# =========================================================================== environments and seeds
def check_training_seed(seed: Any, n_envs: int = 1) -> int:
    """``seed`` if env seeds ``seed .. seed + n_envs − 1`` are all below 1 000 000 (the evaluation seeds)."""
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"--seed must be an int ≥ 0, got {seed!r}")
    if seed + n_envs - 1 >= EVALUATION_SEED_BASE:
        raise ValueError(
            f"--seed {seed}: training env seeds seed + rank (rank < n_envs = {n_envs}) must stay below "
            f"{EVALUATION_SEED_BASE}, where the evaluation seeds begin (agents.evaluate.EVALUATION_SEED_BASE)"
        )
    return int(seed)


def check_vec_options(vec: Any, curriculum: Any, settable_test: bool, env_id: str, physics_threads: Any = 1) -> None:
    """``--vec``, ``--curriculum`` and ``--physics-threads`` together (errors name the option)."""
    if vec not in VEC_KINDS:
        raise ValueError(f"--vec must be one of {list(VEC_KINDS)}, got {vec!r}")
    check_curriculum(curriculum, vec, settable_test, env_id)
    check_training_physics_threads(physics_threads, vec)


def check_curriculum(curriculum: Any, vec: str, settable_test: bool, env_id: str) -> None:
    """``--curriculum`` needs one process (a schedule shared by every env) and an env whose capture test can be set."""
    if not isinstance(curriculum, bool):
        raise TypeError(f"curriculum must be a bool, got {curriculum!r}")
    if curriculum and (vec != "dummy" or not settable_test):
        raise ValueError(
            "--curriculum needs --vec dummy (one schedule shared by every training env) and a SpaceCapture env "
            f"(one with set_capture_test); got --vec {vec} on {env_id}"
        )


def check_training_physics_threads(physics_threads: Any, vec: str) -> None:
    """``--physics-threads``: the native vector env's own range, and other than 1 only with ``--vec native``."""
    from spacecapture_env.arguments import check_physics_threads

    check_physics_threads(physics_threads)
    if physics_threads != 1 and vec != "native":
        raise ValueError(f"--physics-threads {physics_threads} needs --vec native; got --vec {vec}")


def resume_seed(seed: int, resumes: int, n_envs: int) -> int:
    """Env seed base of the ``resumes``-th resume: ``seed + resumes·n_envs``, wrapped below 1 000 000 − n_envs."""
    return (int(seed) + int(resumes) * int(n_envs)) % (EVALUATION_SEED_BASE - int(n_envs) + 1)


def make_training_env(
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    n_envs: int,
    seed: int,
    frame_stack: int,
    normalize: Mapping[str, Any] | None,
    vec: str = "dummy",
    curriculum: Any = None,
    physics_threads: int = 1,
) -> tuple[Any, Any]:
    """(vec env to train on, its ``VecNormalize`` or None): make_vec_env → VecFrameStack → VecNormalize.

    ``curriculum``: a :class:`spacecapture_env.curriculum.CurriculumSchedule` that every env (``vec`` "dummy"
    only: one process, so one schedule) follows through a :class:`~spacecapture_env.curriculum.ToleranceCurriculum`.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecFrameStack, VecNormalize

    from .eval_env import make_env

    check_training_seed(seed, n_envs)
    # The env side is ToleranceCurriculum's own check (a TypeError naming set_capture_test).
    check_vec_options(vec, curriculum is not None, True, env_id, physics_threads)
    if vec == "native":  # one process, N robots in one physics space; the same episodes as "dummy"
        from .native_vec import NativeVecEnv, make_native_vector_env

        native = make_native_vector_env(env_id, env_kwargs, n_envs, physics_threads)
        venv = NativeVecEnv(native, info_keywords=MONITOR_INFO_KEYWORDS)
        venv.seed(seed)  # as make_vec_env: env i's first reset gets seed + i
    else:
        factory = functools.partial(make_env, env_id, dict(env_kwargs) if env_kwargs else None)
        if curriculum is not None:
            factory = functools.partial(_under_curriculum, factory, curriculum)
        venv = make_vec_env(
            factory,
            n_envs=n_envs,
            seed=seed,
            vec_env_cls=SubprocVecEnv if vec == "subproc" else DummyVecEnv,
            monitor_kwargs={"info_keywords": MONITOR_INFO_KEYWORDS},
        )
    if frame_stack > 1:
        venv = VecFrameStack(venv, n_stack=frame_stack)
    vecnorm = None
    if normalize is not None:
        vecnorm = VecNormalize(venv, training=True, **normalize)
        venv = vecnorm
    return venv, vecnorm


def _under_curriculum(factory: Any, schedule: Any) -> Any:
    from spacecapture_env.curriculum import ToleranceCurriculum

    return ToleranceCurriculum(factory(), schedule)


# =========================================================================== evaluation during training
def in_memory_policy(model: Any, algo: str, frame_stack: int, vecnorm: Any, source: str) -> Any:
    """The in-memory ``model`` as the evaluator serves a saved one (:class:`agents.sb3_policy.SB3Policy`),
    with copies of ``vecnorm``'s observation statistics, so serving it never updates them."""
    from .sb3_policy import SB3Policy

    stats: dict[str, Any] = {}
    if vecnorm is not None and vecnorm.norm_obs:
        stats = {
            "obs_mean": np.array(vecnorm.obs_rms.mean, copy=True),
            "obs_var": np.array(vecnorm.obs_rms.var, copy=True),
            "clip_obs": vecnorm.clip_obs,
            "epsilon": vecnorm.epsilon,
        }
    return SB3Policy(model, algo, frame_stack=frame_stack, source=source, **stats)


def evaluate_model(
    model: Any,
    algo: str,
    frame_stack: int,
    vecnorm: Any,
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    episodes: int,
    seed: int,
) -> dict[str, Any]:
    """Evaluate the in-memory ``model`` as :func:`agents.evaluate.evaluate` evaluates a saved one.

    The model is served by :class:`agents.sb3_policy.SB3Policy` with copies of
    ``vecnorm``'s observation statistics (evaluation never updates them) and
    ``frame_stack``, on a fresh env, episodes on the seeds
    ``evaluation_seeds(episodes, seed)``, deterministically.  Returns
    ``{"seeds", "per_episode", "aggregate"}`` (aggregate as in the report).
    """
    from .eval_env import make_env
    from .eval_seeds import evaluation_seeds
    from .eval_stats import summarize
    from .rollout import run_episode

    seeds = evaluation_seeds(episodes, seed)
    policy = in_memory_policy(model, algo, frame_stack, vecnorm, "<in-memory>")
    env = make_env(env_id, env_kwargs)
    try:
        per_episode = [run_episode(env, policy, s).metrics() for s in seeds]
    finally:
        env.close()
    return {"seeds": seeds, "per_episode": per_episode, "aggregate": summarize(per_episode)}


def eval_row(timesteps: int, result: Mapping[str, Any], wall_s: float) -> dict[str, Any]:
    """One ``eval_log`` row (units: s, m) from :func:`evaluate_model`'s result."""
    agg = result["aggregate"]
    return {
        "timesteps": int(timesteps),
        "time": _now(),
        "episodes": len(result["per_episode"]),
        "success_rate": agg["success_rate"]["mean"],
        "mean_return": agg["episode_return"]["mean"],
        "mean_time_to_capture_s": agg["time_to_capture"]["mean"],
        "mean_final_capture_error_m": agg["final_capture_error"]["mean"],
        "collisions": agg["termination_reasons"].get("collision", 0),
        "eval_wall_s": round(wall_s, 2),
    }
