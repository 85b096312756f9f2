"""Hyper-parameters of ``spacecapture train``: rl-baselines3-zoo's file format, validated without ``eval``.

Files
-----
``agents/hyperparams/<algo>.yml`` (or ``--hyperparams FILE``) are
rl-baselines3-zoo (``rl_zoo3``) files, loadable by ``python -m rl_zoo3.train
--conf-file FILE`` as they are.  Their top-level keys are env ids or
``default``; as in rl_zoo3, the env's own section is used when the file has
one, else ``default`` (sections are not merged).  Every section is validated,
and must also be one rl_zoo3 can run (:func:`check_zoo_section`): it holds
``n_timesteps`` (rl_zoo3 needs it; ``spacecapture train`` uses it when
``--timesteps`` is not given), writes ``policy_kwargs`` as rl_zoo3's string
(``"dict(net_arch=[256, 256], activation_fn=nn.Tanh)"``), gives TD3's
``noise_std`` with its ``noise_type``, and writes no number as a string (YAML
1.1 reads ``3e-4`` as one; rl_zoo3 would hand it on as is: write ``3.0e-4``
or ``!!float 3e-4``).

Strings that rl_zoo3 would ``eval`` (``policy_kwargs``, ``normalize``) are
read by :func:`agents.zoo_literal.parse_zoo_expression`: literals,
``dict(...)`` and the activation classes ``nn.Tanh`` / ``nn.ReLU`` /
``nn.ELU`` only; anything else is a ``ValueError`` naming the field.  Keys
that make rl_zoo3 import classes (``env_wrapper``, ``callback``, ...) are
refused with a message saying so, and the project's own options
(behaviour cloning: ``--bc-epochs``, ``--bc-batch-size``, ``--bc-lr``) are
command-line flags, never file keys.  ``--set KEY=VALUE`` overrides (values
parsed by the bounded YAML reader; a dotted key such as
``policy_kwargs.net_arch=[64,64]`` reaches into a dict) are validated like
the file, but need not meet rl_zoo3's stricter rules.

The validated form is plain data: ``activation_fn`` is one of
:data:`ACTIVATIONS`, schedules are ``lin_<x>`` strings; :func:`model_kwargs`
maps it to SB3 objects.

Modules
-------
This module reads the files and ``--set`` overrides and builds the SB3
keyword arguments; each algorithm's keys and ranges are
:mod:`agents.algorithm_hyperparams` (the algorithms themselves
:mod:`agents.algorithms`), the checkers of single values
:mod:`agents.hyperparam_checks`.  Names tests and callers import from here
are re-exported.
"""

from __future__ import annotations

import copy
import difflib
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .algorithm_hyperparams import (
    ACTIVATIONS,
    ALGOS,
    OFF_POLICY,
    RUN_KEYS,
    TORCH_ACTIVATIONS,
    check_algo,
    first_update_step,
    hyperparameter_schema,
    run_defaults,
    validate_hyperparams,
)
from .hyperparam_checks import PROJECT_OPTIONS, SCHEDULE_PATTERN, shown, to_float
from .safe_yaml import load_yaml, load_yaml_file

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
DEFAULT_SECTION = "default"


def _registered_ids() -> list[str]:
    import gymnasium as gym

    return sorted(gym.envs.registry)


def default_hyperparams_path(algo: str) -> Path:
    """``agents/hyperparams/<algo>.yml``."""
    check_algo(algo)
    return HYPERPARAMS_DIR / f"{algo}.yml"


def check_zoo_section(raw: Mapping[str, Any], where: str) -> None:
    """``ValueError`` unless rl_zoo3 can run the file section ``raw`` as written (see the module docstring).

    ``raw`` is the section as YAML gave it, before validation; rl_zoo3 reads
    no other form, so these rules hold for files only.
    """
    if "n_timesteps" not in raw:
        raise ValueError(f"{where}: 'n_timesteps' is missing (rl_zoo3 needs it in every section, e.g. !!float 1e5)")
    for key, value in raw.items():
        if isinstance(value, str) and to_float(value) is not None:
            raise ValueError(
                f"{where}: {key!r} is the string {shown(value)} (YAML 1.1 reads 3e-4 as text, and rl_zoo3 hands it "
                "on as is): write it with a decimal point (3.0e-4) or as !!float 3e-4"
            )
    kwargs = raw.get("policy_kwargs")
    if isinstance(kwargs, Mapping) and "activation_fn" in kwargs:
        raise ValueError(
            f"{where}: 'policy_kwargs' sets activation_fn in a YAML mapping, which rl_zoo3 passes to SB3 as a "
            'string: write rl_zoo3\'s form, policy_kwargs: "dict(..., activation_fn=nn.Tanh)"'
        )
    if ("noise_std" in raw) != ("noise_type" in raw):
        raise ValueError(f"{where}: 'noise_std' and 'noise_type' go together (rl_zoo3 reads both or neither)")


def load_hyperparams(path: str | os.PathLike, algo: str, env_id: str) -> dict[str, Any]:
    """The hyper-parameters of ``env_id`` in the rl_zoo3 file ``path``: its own section, else ``default``.

    Every section is validated and checked by :func:`check_zoo_section` (a
    typo anywhere in the file is an error, not only in the section used);
    top-level keys must be ``default`` or a registered gymnasium id.  Raises
    ``ValueError`` naming the file, section and key.
    """
    path = Path(path)
    # Bounded and alias-free: a small file cannot expand into gigabytes (agents.safe_yaml).
    data = load_yaml_file(path, f"hyper-parameter file {str(path)!r}")
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValueError(f"hyper-parameter file {str(path)!r} must map env ids (or 'default') to hyper-parameters")
    known = set(_registered_ids())
    sections: dict[str, dict[str, Any]] = {}
    for key, section in data.items():
        if key != DEFAULT_SECTION and key not in known:
            close = difflib.get_close_matches(str(key), sorted(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"hyper-parameter file {str(path)!r}: top-level key {key!r} is neither {DEFAULT_SECTION!r} "
                f"nor a registered env id{hint}"
            )
        sections[key] = validate_hyperparams(section or {}, algo, f"{path.name} [{key}]")
    # After every section's keys and values: a misspelt key is reported as such, not as a missing n_timesteps.
    for key, section in data.items():
        check_zoo_section(section or {}, f"{path.name} [{key}]")
    if env_id in sections:
        return sections[env_id]
    if DEFAULT_SECTION in sections:
        return sections[DEFAULT_SECTION]
    raise ValueError(f"hyper-parameter file {str(path)!r} has neither a {env_id!r} nor a {DEFAULT_SECTION!r} section")


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["key=value", ...]`` as {key: YAML value}; ``ValueError`` on a missing ``=`` or bad YAML (no aliases)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = str(item).partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE (e.g. learning_rate=1.0e-4), got {item!r}")
        out[key] = load_yaml(text, f"--set {key}: the value")
    return out


def apply_overrides(params: Mapping[str, Any], overrides: Mapping[str, Any], algo: str) -> dict[str, Any]:
    """``params`` with ``overrides`` (dotted keys reach into dicts), validated like the file."""
    out = copy.deepcopy(dict(params))
    for key, value in overrides.items():
        parts = key.split(".")
        if len(parts) == 1:
            out[key] = value
            continue
        node = out
        for part in parts[:-1]:
            child = node.get(part)
            if isinstance(child, bool) and part == "normalize":
                child = {} if child else {"norm_obs": False, "norm_reward": False}
            if child is None:
                child = {}
            if not isinstance(child, dict):
                raise ValueError(f"--set {key}: {part!r} is {child!r}, not a mapping")
            node[part] = child
            node = child
        node[parts[-1]] = value
    return validate_hyperparams(out, algo, "hyper-parameters after --set")


# --------------------------------------------------------------------------- to SB3 objects
def _schedule_value(value: float | str) -> Any:
    if isinstance(value, str):
        from stable_baselines3.common.utils import LinearSchedule

        start = float(SCHEDULE_PATTERN.match(value).group(1))  # type: ignore[union-attr]
        return LinearSchedule(start, 0.0, 1.0)  # progress_remaining 1 → start, 0 → 0
    return float(value)


def model_kwargs(params: Mapping[str, Any], algo: str, action_dim: int) -> dict[str, Any]:
    """SB3 constructor keyword arguments from validated hyper-parameters (run keys removed, strings mapped)."""
    import torch.nn as nn

    kwargs = {k: copy.deepcopy(v) for k, v in params.items() if k not in RUN_KEYS}
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = _schedule_value(kwargs["learning_rate"])
    for key in ("clip_range", "clip_range_vf"):
        if kwargs.get(key) is not None:
            kwargs[key] = _schedule_value(kwargs[key])
    if kwargs.get("replay_buffer_class") == "HerReplayBuffer":
        from stable_baselines3 import HerReplayBuffer

        kwargs["replay_buffer_class"] = HerReplayBuffer
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    policy_kwargs = dict(kwargs.get("policy_kwargs") or {})
    if "activation_fn" in policy_kwargs:
        policy_kwargs["activation_fn"] = getattr(nn, TORCH_ACTIVATIONS[policy_kwargs["activation_fn"]])
    kwargs["policy_kwargs"] = policy_kwargs
    if algo == "td3":
        sigma = float(params.get("noise_std", 0.1))
        if sigma > 0:
            from stable_baselines3.common.noise import NormalActionNoise

            kwargs["action_noise"] = NormalActionNoise(np.zeros(action_dim), sigma * np.ones(action_dim))
    return kwargs


def normalize_kwargs(value: bool | Mapping[str, Any], gamma: float) -> dict[str, Any] | None:
    """``VecNormalize`` kwargs for the ``normalize`` hyper-parameter, or None for no normalization."""
    if value is False:
        return None
    kwargs: dict[str, Any] = {} if value is True else dict(value)  # type: ignore[arg-type]
    kwargs.setdefault("gamma", gamma)  # only used by reward normalization: the discounted return's scale
    return kwargs


__all__ = [
    "ACTIVATIONS",
    "ALGOS",
    "OFF_POLICY",
    "PROJECT_OPTIONS",
    "RUN_KEYS",
    "apply_overrides",
    "check_algo",
    "check_zoo_section",
    "default_hyperparams_path",
    "first_update_step",
    "hyperparameter_schema",
    "load_hyperparams",
    "model_kwargs",
    "normalize_kwargs",
    "parse_overrides",
    "run_defaults",
    "validate_hyperparams",
]
