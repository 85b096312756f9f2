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
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .safe_load import MAX_BUFFER_SIZE, MAX_LAYER_WIDTH, MAX_LAYERS, MAX_ROLLOUT_STEPS
from .safe_yaml import load_yaml, load_yaml_file

ALGOS = ("ppo", "sac", "td3")
OFF_POLICY = ("sac", "td3")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
DEFAULT_SECTION = "default"
ACTIVATIONS = ("tanh", "relu", "elu")  # activation_fn names; mapped to torch.nn classes, never evaluated
POLICIES = ("MlpPolicy",)
NOISE_TYPES = ("normal",)  # rl_zoo3's "normal" is SB3's NormalActionNoise, the one this project builds
SCHEDULE_PATTERN = re.compile(r"^lin_([0-9.eE+-]+)$")
# Upper bounds, so that a typo (learning_rate=3e4, n_steps=1e9) is an error naming the key, not a NaN or a
# MemoryError deep inside torch.  Widths, layers, rollout and buffer sizes are shared with agents.safe_load.
MAX_LEARNING_RATE = 1.0  # Adam diverges to NaN long before this
MAX_BATCH_SIZE = 1 << 20
MAX_EPOCHS = 10_000  # PPO n_epochs and behaviour-cloning epochs
MAX_CRITICS = 16
MAX_TIMESTEPS = 10**12  # far beyond any run on this benchmark; bounds a typo such as 1e30
MAX_SHOWN_CHARS = 200  # a bad value is echoed at most this long in an error message
# The project's own settings, which rl_zoo3 would hand to the SB3 constructor (a TypeError there).
PROJECT_OPTIONS = {"bc_epochs": "--bc-epochs", "bc_batch_size": "--bc-batch-size", "bc_lr": "--bc-lr"}
# rl_zoo3 keys that name Python objects to import or build, or settings this project keeps elsewhere.
ZOO_UNSUPPORTED = {
    "env_wrapper": "it imports a wrapper class by name",
    "vec_env_wrapper": "it imports a wrapper class by name",
    "callback": "it imports callback classes by name",
    "replay_buffer_class": "it imports a class by name",
    "replay_buffer_kwargs": "it is evaluated as Python",
    "monitor_kwargs": "it is evaluated as Python",
    "env_kwargs": "pass them with --env-kwargs JSON",
}


def _where(where: str, key: str) -> str:
    return f"{where}: {key!r}"


def _shown(value: Any) -> str:
    """``repr(value)`` cut to :data:`MAX_SHOWN_CHARS`: an error message never prints a huge value."""
    text = repr(value)
    return text if len(text) <= MAX_SHOWN_CHARS else f"{text[:MAX_SHOWN_CHARS]}… ({len(text)} characters)"


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _int(lo: int | None = None, hi: int | None = None, also: tuple[int, ...] = ()) -> Callable[[str, str, Any], int]:
    def check(where: str, key: str, value: Any) -> int:
        if _is_int(value) and (int(value) in also or ((lo is None or value >= lo) and (hi is None or value <= hi))):
            return int(value)
        bounds = f"≥ {lo}" if hi is None else f"in [{lo}, {hi}]"
        extra = f" (or {', '.join(map(str, also))})" if also else ""
        raise ValueError(f"{_where(where, key)} must be an int {bounds}{extra}, got {_shown(value)}")

    return check


def _to_float(value: Any) -> float | None:
    # YAML 1.1 (PyYAML) reads "3e-4" as a string: numeric strings are accepted for float fields.
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _float(
    lo: float | None = None, hi: float | None = None, lo_open: bool = False, hi_open: bool = False
) -> Callable[[str, str, Any], float]:
    def check(where: str, key: str, value: Any) -> float:
        x = _to_float(value)
        ok = x is not None and math.isfinite(x)
        if ok and lo is not None:
            ok = x > lo if lo_open else x >= lo
        if ok and hi is not None:
            ok = x < hi if hi_open else x <= hi
        if not ok:
            parts = []
            if lo is not None:
                parts.append(f"{'>' if lo_open else '≥'} {lo:g}")
            if hi is not None:
                parts.append(f"{'<' if hi_open else '≤'} {hi:g}")
            bounds = (" " + " and ".join(parts)) if parts else ""
            raise ValueError(f"{_where(where, key)} must be a finite number{bounds}, got {_shown(value)}")
        return float(x)  # type: ignore[arg-type]

    return check


def _bool(where: str, key: str, value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{_where(where, key)} must be true or false, got {_shown(value)}")


def _choice(*options: str) -> Callable[[str, str, Any], str]:
    def check(where: str, key: str, value: Any) -> str:
        if isinstance(value, str) and value in options:
            return value
        raise ValueError(f"{_where(where, key)} must be one of {list(options)}, got {_shown(value)}")

    return check


def _schedule(where: str, key: str, value: Any, hi: float | None = None) -> float | str:
    """A number in (0, hi], or ``lin_<x>``: linear decay from x to 0 over the run (rl-zoo's notation)."""

    def ok(x: float | None) -> bool:
        return x is not None and math.isfinite(x) and x > 0 and (hi is None or x <= hi)

    if isinstance(value, str):
        match = SCHEDULE_PATTERN.match(value.strip())
        if match:
            x = _to_float(match.group(1))
            if ok(x):
                return f"lin_{x:g}"
    x = _to_float(value)
    if ok(x):
        return x  # type: ignore[return-value]
    bounds = "> 0" if hi is None else f"in (0, {hi:g}]"
    raise ValueError(
        f"{_where(where, key)} must be a number {bounds} or 'lin_<number>' (linear decay), got {_shown(value)}"
    )


_learning_rate = functools.partial(_schedule, hi=MAX_LEARNING_RATE)


def _optional(check: Callable[[str, str, Any], Any]) -> Callable[[str, str, Any], Any]:
    def inner(where: str, key: str, value: Any) -> Any:
        return None if value is None else check(where, key, value)

    return inner


def _sac_ent_coef(where: str, key: str, value: Any) -> float | str:
    if isinstance(value, str) and (value == "auto" or value.startswith("auto_")):
        if value == "auto":
            return value
        x = _to_float(value[5:])
        if x is not None and math.isfinite(x) and x > 0:
            return value
    x = _to_float(value)
    if x is not None and math.isfinite(x) and x >= 0:
        return x
    raise ValueError(
        f"{_where(where, key)} must be a number ≥ 0, 'auto' or 'auto_<initial value>', got {_shown(value)}"
    )


def _target_entropy(where: str, key: str, value: Any) -> float | str:
    if value == "auto":
        return value
    return _float()(where, key, value)


def _train_freq(where: str, key: str, value: Any) -> int | list[Any]:
    if _is_int(value) and value >= 1:
        return int(value)
    if (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and _is_int(value[0])
        and value[0] >= 1
        and value[1] in ("step", "episode")
    ):
        return [int(value[0]), value[1]]
    raise ValueError(f"{_where(where, key)} must be an int ≥ 1 or [int ≥ 1, 'step' | 'episode'], got {_shown(value)}")


def _layers(where: str, key: str, value: Any) -> list[int]:
    if (
        isinstance(value, (list, tuple))
        and len(value) <= MAX_LAYERS
        and all(_is_int(v) and 1 <= v <= MAX_LAYER_WIDTH for v in value)
    ):
        return [int(v) for v in value]
    raise ValueError(
        f"{_where(where, key)} must be a list of at most {MAX_LAYERS} layer widths (ints in [1, {MAX_LAYER_WIDTH}]), "
        f"got {_shown(value)}"
    )


def _net_arch(heads: tuple[str, ...]) -> Callable[[str, str, Any], Any]:
    def check(where: str, key: str, value: Any) -> Any:
        if isinstance(value, Mapping):
            _reject_unknown(value, heads, f"{where}: {key}")
            return {head: _layers(where, f"{key}.{head}", layers) for head, layers in value.items()}
        return _layers(where, key, value)

    return check


def _mapping(schema: Mapping[str, Callable[[str, str, Any], Any]]) -> Callable[[str, str, Any], dict[str, Any]]:
    def check(where: str, key: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise ValueError(
                f"{_where(where, key)} must be a mapping with keys among {sorted(schema)}, got {_shown(value)}"
            )
        _reject_unknown(value, schema, f"{where}: {key}")
        return {k: schema[k](where, f"{key}.{k}", v) for k, v in value.items()}

    return check


NORMALIZE_SCHEMA = {
    "norm_obs": _bool,
    "norm_reward": _bool,
    "clip_obs": _float(0.0, lo_open=True),
    "clip_reward": _float(0.0, lo_open=True),
    "epsilon": _float(0.0, lo_open=True),
}


def _expression(where: str, key: str, value: Any) -> Any:
    """rl_zoo3's string form (``"dict(...)"``, ``"{'k': v}"``) read as a literal, never evaluated."""
    if isinstance(value, str):
        from .zoo_literal import parse_zoo_expression

        return parse_zoo_expression(value, _where(where, key))
    return value


def _normalize(where: str, key: str, value: Any) -> bool | dict[str, Any]:
    """``true`` (VecNormalize's defaults: observations *and* rewards, as in rl-zoo), ``false``, or its kwargs."""
    value = _expression(where, key, value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    return _mapping(NORMALIZE_SCHEMA)(where, key, value)


def _policy_kwargs(algo: str) -> Callable[[str, str, Any], dict[str, Any]]:
    check = _mapping(_policy_kwargs_schema(algo))
    return lambda where, key, value: check(where, key, _expression(where, key, value))


def _timesteps(where: str, key: str, value: Any) -> int:
    """rl_zoo3's ``n_timesteps``, often written ``!!float 1e5``: an int, or a float with an integral value."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        value = int(value)
    return _int(1, MAX_TIMESTEPS)(where, key, value)


def _policy_kwargs_schema(algo: str) -> dict[str, Callable[[str, str, Any], Any]]:
    schema: dict[str, Callable[[str, str, Any], Any]] = {
        "net_arch": _net_arch(("pi", "vf") if algo == "ppo" else ("pi", "qf")),
        "activation_fn": _choice(*ACTIVATIONS),
    }
    if algo in ("ppo", "sac"):
        schema["log_std_init"] = _float(-20.0, 2.0)
    if algo == "ppo":
        schema["ortho_init"] = _bool
    else:
        schema["n_critics"] = _int(1, MAX_CRITICS)
        schema["share_features_extractor"] = _bool
    return schema


COMMON_SCHEMA: dict[str, Callable[[str, str, Any], Any]] = {
    "n_envs": _int(1, 256),
    "policy": _choice(*POLICIES),
    "frame_stack": _int(1, 64),
    "normalize": _normalize,
    "learning_rate": _learning_rate,
    "batch_size": _int(2, MAX_BATCH_SIZE),
    "gamma": _float(0.0, 1.0, lo_open=True),
    "n_timesteps": _timesteps,  # rl_zoo3's run length; spacecapture train's default for --timesteps
}
ALGO_SCHEMAS: dict[str, dict[str, Callable[[str, str, Any], Any]]] = {
    "ppo": {
        "n_steps": _int(1, MAX_ROLLOUT_STEPS),
        "gae_lambda": _float(0.0, 1.0),
        "ent_coef": _float(0.0),
        "clip_range": _schedule,
        "clip_range_vf": _optional(_schedule),
        "n_epochs": _int(1, MAX_EPOCHS),
        "vf_coef": _float(0.0),
        "max_grad_norm": _float(0.0, lo_open=True),
        "target_kl": _optional(_float(0.0, lo_open=True)),
        "normalize_advantage": _bool,
        "use_sde": _bool,
        "sde_sample_freq": _int(1, also=(-1,)),
    },
    "sac": {
        "buffer_size": _int(1, MAX_BUFFER_SIZE),
        "learning_starts": _int(0),
        "train_freq": _train_freq,
        "gradient_steps": _int(1, also=(-1,)),
        "tau": _float(0.0, 1.0, lo_open=True),
        "ent_coef": _sac_ent_coef,
        "target_update_interval": _int(1),
        "target_entropy": _target_entropy,
        "use_sde": _bool,
        "sde_sample_freq": _int(1, also=(-1,)),
    },
    "td3": {
        "buffer_size": _int(1, MAX_BUFFER_SIZE),
        "learning_starts": _int(0),
        "train_freq": _train_freq,
        "gradient_steps": _int(1, also=(-1,)),
        "tau": _float(0.0, 1.0, lo_open=True),
        "policy_delay": _int(1),
        "target_policy_noise": _float(0.0),
        "target_noise_clip": _float(0.0),
        "noise_type": _choice(*NOISE_TYPES),  # rl_zoo3 makes the noise only when this names it
        "noise_std": _float(0.0),  # σ of the Gaussian exploration noise (NormalActionNoise), action units
    },
}
# Keys that configure the run, not the SB3 constructor.
RUN_KEYS = ("n_envs", "policy", "frame_stack", "normalize", "noise_type", "noise_std", "n_timesteps")
RUN_DEFAULTS: dict[str, Any] = {
    "n_envs": 1,
    "policy": "MlpPolicy",
    "frame_stack": 1,
    "normalize": False,
}


def hyperparameter_schema(algo: str) -> dict[str, Callable[[str, str, Any], Any]]:
    """Allowed top-level hyper-parameters of ``algo`` and their validators."""
    _check_algo(algo)
    schema = dict(COMMON_SCHEMA)
    schema.update(ALGO_SCHEMAS[algo])
    schema["policy_kwargs"] = _policy_kwargs(algo)
    return schema


def _check_algo(algo: Any) -> None:
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")


def _reject_unknown(mapping: Mapping[str, Any], allowed: Any, where: str) -> None:
    for key in mapping:
        if key in PROJECT_OPTIONS and key not in allowed:
            raise ValueError(
                f"{where}: {key!r} is a spacecapture train option, not an rl_zoo3 hyper-parameter (rl_zoo3 would "
                f"pass it to the SB3 constructor): use {PROJECT_OPTIONS[key]} instead"
            )
        if key in ZOO_UNSUPPORTED and key not in allowed:
            raise ValueError(
                f"{where}: {key!r} is an rl_zoo3 key that spacecapture train does not support "
                f"({ZOO_UNSUPPORTED[key]}); train such a file with python -m rl_zoo3.train"
            )
        if not isinstance(key, str) or key not in allowed:
            close = difflib.get_close_matches(str(key), [str(a) for a in allowed], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"{where}: unknown key {key!r}{hint}; allowed: {sorted(allowed)}")


def validate_hyperparams(params: Mapping[str, Any], algo: str, where: str = "hyper-parameters") -> dict[str, Any]:
    """``params`` checked against ``algo``'s schema, with numbers normalized; raises ``ValueError`` naming the key.

    Also checks what only a combination can break: PPO's ``batch_size`` must
    not exceed ``n_steps × n_envs`` (one rollout), and a rollout must hold at
    least 2 steps.
    """
    schema = hyperparameter_schema(algo)
    if not isinstance(params, Mapping):
        raise ValueError(f"{where} must be a mapping of hyper-parameters, got {type(params).__name__}")
    _reject_unknown(params, schema, where)
    out = {key: schema[key](where, key, value) for key, value in params.items()}
    if algo == "ppo":
        n_steps = out.get("n_steps", 2048)
        n_envs = out.get("n_envs", 1)
        batch = out.get("batch_size", 64)
        if not 2 <= n_steps * n_envs <= MAX_ROLLOUT_STEPS:
            raise ValueError(
                f"{where}: 'n_steps' × 'n_envs' must be in [2, {MAX_ROLLOUT_STEPS}], got {n_steps} × {n_envs}"
            )
        if batch > n_steps * n_envs:
            raise ValueError(
                f"{where}: 'batch_size' {batch} exceeds one rollout, 'n_steps' × 'n_envs' = {n_steps * n_envs}"
            )
    return out


def _registered_ids() -> list[str]:
    import gymnasium as gym

    return sorted(gym.envs.registry)


def default_hyperparams_path(algo: str) -> Path:
    """``agents/hyperparams/<algo>.yml``."""
    _check_algo(algo)
    return HYPERPARAMS_DIR / f"{algo}.yml"


def check_zoo_section(raw: Mapping[str, Any], where: str) -> None:
    """``ValueError`` unless rl_zoo3 can run the file section ``raw`` as written (see the module docstring).

    ``raw`` is the section as YAML gave it, before validation; rl_zoo3 reads
    no other form, so these rules hold for files only.
    """
    if "n_timesteps" not in raw:
        raise ValueError(f"{where}: 'n_timesteps' is missing (rl_zoo3 needs it in every section, e.g. !!float 1e5)")
    for key, value in raw.items():
        if isinstance(value, str) and _to_float(value) is not None:
            raise ValueError(
                f"{where}: {key!r} is the string {_shown(value)} (YAML 1.1 reads 3e-4 as text, and rl_zoo3 hands it "
                "on as is): write it with a decimal point (3.0e-4) or as !!float 3e-4"
            )
    kwargs = raw.get("policy_kwargs")
    if isinstance(kwargs, Mapping) and "activation_fn" in kwargs:
        raise ValueError(
            f"{where}: 'policy_kwargs' sets activation_fn in a YAML mapping, which rl_zoo3 passes to SB3 as a "
            "string: write rl_zoo3's form, policy_kwargs: \"dict(..., activation_fn=nn.Tanh)\""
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
    raise ValueError(
        f"hyper-parameter file {str(path)!r} has neither a {env_id!r} nor a {DEFAULT_SECTION!r} section"
    )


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
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    policy_kwargs = dict(kwargs.get("policy_kwargs") or {})
    if "activation_fn" in policy_kwargs:
        policy_kwargs["activation_fn"] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}[
            policy_kwargs["activation_fn"]
        ]
    kwargs["policy_kwargs"] = policy_kwargs
    if algo == "td3":
        sigma = float(params.get("noise_std", 0.1))
        if sigma > 0:
            from stable_baselines3.common.noise import NormalActionNoise

            kwargs["action_noise"] = NormalActionNoise(np.zeros(action_dim), sigma * np.ones(action_dim))
    return kwargs


# SB3's defaults, for a file that leaves them out: PPO's rollout length, SAC/TD3's random steps before updates.
SB3_DEFAULT_N_STEPS = 2048
SB3_DEFAULT_LEARNING_STARTS = 100


def first_update_step(algo: str, params: Mapping[str, Any]) -> int:
    """Env steps after which the policy has first been updated: one PPO rollout, or SAC/TD3's learning_starts."""
    _check_algo(algo)
    if algo == "ppo":
        return int(params.get("n_steps", SB3_DEFAULT_N_STEPS)) * int(params.get("n_envs", 1))
    return int(params.get("learning_starts", SB3_DEFAULT_LEARNING_STARTS))


def normalize_kwargs(value: bool | Mapping[str, Any], gamma: float) -> dict[str, Any] | None:
    """``VecNormalize`` kwargs for the ``normalize`` hyper-parameter, or None for no normalization."""
    if value is False:
        return None
    kwargs: dict[str, Any] = {} if value is True else dict(value)  # type: ignore[arg-type]
    kwargs.setdefault("gamma", gamma)  # only used by reward normalization: the discounted return's scale
    return kwargs


def _algo_class(algo: str) -> Any:
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]


__all__ = [
    "ACTIVATIONS",
    "ALGOS",
    "PROJECT_OPTIONS",
    "apply_overrides",
    "check_zoo_section",
    "default_hyperparams_path",
    "first_update_step",
    "hyperparameter_schema",
    "load_hyperparams",
    "model_kwargs",
    "normalize_kwargs",
    "parse_overrides",
    "validate_hyperparams",
]
