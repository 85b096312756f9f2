"""The evaluator's loading of a saved SB3 model and its sidecars, executing nothing from the files by default.

Beside ``<model>.zip``:

* ``<model>.json`` — the sidecar: ``{"algo": "ppo" | "sac" | "td3" | "tqc" |
  "ppo_lstm" | "a2c" | "ddpg", "frame_stack": k, "vecnormalize": true | false,
  "env_id": ...}`` (all optional; :mod:`agents.algorithms`).  Without ``algo``
  the algorithm is read from the zip's plain ``data`` (the policy class's
  module name), else the algorithms ``spacecapture train`` writes are tried.
* ``<model>_vecnormalize.json`` — VecNormalize statistics in the plain format
  of :mod:`agents.normalization`.  The old pickled ``<model>_vecnormalize.pkl``
  is refused unless ``trust_pickle``.  A sidecar with ``"vecnormalize": true``
  and no statistics file is an error: the model would see raw observations.

The zip itself is loaded by :func:`agents.safe_load.load_sb3_model`, with the
spaces rebuilt from the env (its observation space stacked ``frame_stack``
times, as ``VecFrameStack`` does).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from .algorithms import ALGORITHM_NAMES, TRY_ORDER
from .normalization import read_normalization, read_pickled_normalization, stats_paths
from .residual import read_residual_settings, residual_observation_space, wrap_residual
from .safe_load import PickleRefusedError, guess_algo, load_sb3_model, read_model_data, sb3_classes

SB3_ALGORITHMS = ALGORITHM_NAMES  # agents.algorithms: Stable-Baselines3's and sb3-contrib's TQC, RecurrentPPO
SB3_TRY_ORDER = TRY_ORDER  # tried in turn when neither the sidecar nor the zip names the algorithm
MAX_SIDECAR_BYTES = 1 << 20  # the sidecar is a few hundred bytes


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def sidecar_paths(model_path: str | Path) -> tuple[Path, Path]:
    """(``<model>.json``, ``<model>_vecnormalize.json``) beside ``<model>.zip``."""
    path = Path(model_path)
    stem = path.with_suffix("") if path.suffix == ".zip" else path
    return stem.with_name(stem.name + ".json"), stats_paths(path)[0]


def read_sidecar(model_path: str | Path) -> dict[str, Any]:
    """The ``<model>.json`` sidecar as a dict ({} when absent); ``ValueError`` if it is not a JSON object."""
    json_path = sidecar_paths(model_path)[0]
    if not json_path.is_file():
        return {}
    if json_path.stat().st_size > MAX_SIDECAR_BYTES:
        raise ValueError(f"policy: sidecar {str(json_path)!r} is larger than {MAX_SIDECAR_BYTES} bytes")
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"policy: sidecar {str(json_path)!r} is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"policy: sidecar {str(json_path)!r} must hold a JSON object")
    return meta


def _check_dict_frame_stack(space: Any, frame_stack: int) -> bool:
    """Whether ``space`` is a ``Dict`` (the goal observation); ``ValueError`` if one is to be stacked."""
    if not isinstance(space, gym.spaces.Dict):
        return False
    if frame_stack != 1:
        raise ValueError(
            f"policy: the env's observation is a Dict (obs_mode 'goal'), which models take unstacked: "
            f"'frame_stack' must be 1, got {frame_stack}"
        )
    return True


def stacked_observation_space(space: gym.spaces.Box, frame_stack: int) -> gym.spaces.Box:
    """``space`` as ``VecFrameStack(n_stack=frame_stack)`` presents it (``space`` itself for 1)."""
    if _check_dict_frame_stack(space, frame_stack) or frame_stack == 1:
        return space
    from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

    return StackedObservations(1, frame_stack, space).stacked_observation_space


def _stored_size(data: dict[str, Any]) -> int | None:
    shape = data.get("observation_space", {})
    shape = shape.get("_shape") if isinstance(shape, dict) else None
    if isinstance(shape, list) and all(_is_int(s) and s >= 1 for s in shape):
        return int(np.prod(shape))
    return None


def _check_frame_stack(data: dict[str, Any], observation_space: gym.Space, frame_stack: int) -> None:
    if _check_dict_frame_stack(observation_space, frame_stack):
        if _stored_size(data) is not None:
            raise ValueError("policy: the model reads one observation array, the env gives a Dict (obs_mode 'goal')")
        return
    obs_size = int(np.prod(observation_space.shape))
    stored, expected = _stored_size(data), obs_size * frame_stack
    if stored is not None and stored != expected:
        hint = ""
        if stored % obs_size == 0:
            hint = f" (a stack of {stored // obs_size} frames? set 'frame_stack' in the sidecar JSON)"
        raise ValueError(
            f"policy: the model's observation size is {stored}, the env gives {obs_size} × frame_stack "
            f"{frame_stack} = {expected}{hint}"
        )


def _spaces_env(meta: dict[str, Any]) -> gym.Env:
    """An env for the spaces when the caller gave none: the sidecar's env id, else any SpaceCapture id."""
    from .eval_env import make_env, spacecapture_env_ids

    ids = spacecapture_env_ids()
    env_id = meta.get("env_id") if meta.get("env_id") in ids else ids[0]
    kwargs = meta.get("env_kwargs") if isinstance(meta.get("env_kwargs"), dict) else None
    try:
        return make_env(env_id, kwargs)
    except ValueError:
        return make_env(env_id)


def _normalization(path: Path, meta: dict[str, Any], trust_pickle: bool) -> dict[str, Any]:
    json_path, pkl_path = stats_paths(path)
    if json_path.is_file():
        state = read_normalization(json_path)
    elif pkl_path.is_file():
        state = read_pickled_normalization(pkl_path, trust_pickle)
    elif meta.get("vecnormalize") is True:
        raise ValueError(
            f"policy: the sidecar says {str(path)!r} was trained with VecNormalize, but its statistics "
            f"{str(json_path)!r} are missing (without them the model sees unnormalized observations)"
        )
    else:
        return {}
    if not state["norm_obs"]:
        return {}
    return {
        "obs_mean": state["obs_rms"]["mean"],
        "obs_var": state["obs_rms"]["var"],
        "clip_obs": state["clip_obs"],
        "epsilon": state["epsilon"],
    }


def load_sb3_policy(model_path: str | Path, env: gym.Env | None = None, trust_pickle: bool = False) -> Any:
    """Load ``<model>.zip`` and its sidecars as an :class:`agents.sb3_policy.SB3Policy`.

    Nothing in the files is unpickled unless ``trust_pickle`` (see
    :mod:`agents.safe_load`); a refusal is a ``ValueError`` saying so.  With
    ``env`` given, the model's observation and action spaces are checked
    against it (observation size × frame_stack).
    """
    from .sb3_policy import SB3Policy

    path = Path(model_path)
    if not path.is_file():
        raise ValueError(f"policy: no SB3 model file at {str(path)!r}")
    meta = read_sidecar(path)
    json_path = sidecar_paths(path)[0]
    frame_stack = meta.get("frame_stack", 1)
    if not _is_int(frame_stack) or not 1 <= frame_stack <= 1024:
        raise ValueError(
            f"policy: 'frame_stack' in {str(json_path)!r} must be an int in [1, 1024], got {frame_stack!r}"
        )
    algo = meta.get("algo")
    if algo is not None and (not isinstance(algo, str) or algo.lower() not in SB3_ALGORITHMS):
        raise ValueError(f"policy: 'algo' in {str(json_path)!r} must be one of {list(SB3_ALGORITHMS)}, got {algo!r}")
    data = read_model_data(path)
    stats = _normalization(path, meta, trust_pickle)
    spaces_env = env if env is not None else _spaces_env(meta)
    residual = None if meta.get("residual") is None else read_residual_settings(meta["residual"])
    try:
        model_space = spaces_env.observation_space
        if residual is not None:  # a residual model's input: the env's observation, then the expert's action
            model_space = residual_observation_space(model_space, spaces_env.action_space)
        _check_frame_stack(data, model_space, int(frame_stack))
        obs_space = stacked_observation_space(model_space, int(frame_stack))
        act_space = spaces_env.action_space
        policy_env = None if residual is None else spaces_env.unwrapped
    finally:
        if env is None:
            spaces_env.close()
    sb3_classes()
    if algo is not None:
        order = [algo.lower()]
    else:
        guess = guess_algo(data)
        order = [guess] if guess else list(SB3_TRY_ORDER)
    errors = []
    model = None
    for candidate in order:
        try:
            model = load_sb3_model(path, candidate, obs_space, act_space, device="cpu", trust_pickle=trust_pickle)
        except PickleRefusedError:
            if len(order) == 1:
                raise
            errors.append(f"{candidate}: refused")
            continue
        except ValueError as exc:
            if len(order) == 1:
                raise ValueError(f"policy: {exc}") from None
            errors.append(f"{candidate}: {exc}")
            continue
        algo = candidate
        break
    if model is None:
        raise ValueError(f"policy: {str(path)!r} loads with none of {order}: " + "; ".join(errors))
    policy = SB3Policy(model, str(algo), frame_stack=int(frame_stack), source=str(path), **stats)
    if residual is not None:
        policy = wrap_residual(policy, residual, policy_env)
    if env is not None:
        check_spaces(policy, env)
    return policy


def check_spaces(policy: Any, env: gym.Env) -> None:
    """``ValueError`` unless ``policy``'s model fits ``env`` (observation size × frame_stack, action shape)."""
    space = getattr(policy.model, "observation_space", None)
    if isinstance(env.observation_space, gym.spaces.Dict) or isinstance(space, gym.spaces.Dict):
        if not (isinstance(env.observation_space, gym.spaces.Dict) and isinstance(space, gym.spaces.Dict)):
            raise ValueError(
                "policy: one of the model and the env reads a Dict observation (obs_mode 'goal'), the other does not"
            )
        mine = {k: tuple(v.shape) for k, v in space.spaces.items()}
        theirs = {k: tuple(v.shape) for k, v in env.observation_space.spaces.items()}
        if mine != theirs:
            raise ValueError(f"policy: the model's observation {mine} is not the env's {theirs}")
        expected = None
    else:
        obs_size = int(np.prod(env.observation_space.shape))
        expected = obs_size * policy.frame_stack
    if expected is not None and policy.input_size is not None and policy.input_size != expected:
        hint = ""
        if policy.input_size % obs_size == 0:
            hint = f" (a stack of {policy.input_size // obs_size} frames? set 'frame_stack' in the sidecar JSON)"
        raise ValueError(
            f"policy: the model's observation size is {policy.input_size}, the env gives {obs_size} × frame_stack "
            f"{policy.frame_stack} = {expected}{hint}"
        )
    act_space = getattr(policy.model, "action_space", None)
    if act_space is not None and tuple(act_space.shape) != tuple(env.action_space.shape):
        raise ValueError(
            f"policy: the model's action shape {act_space.shape} is not the env's {env.action_space.shape}"
        )


__all__ = ["SB3_ALGORITHMS", "check_spaces", "load_sb3_policy", "read_sidecar", "sidecar_paths"]
