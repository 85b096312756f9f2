"""Loading Stable-Baselines3 model zips and replay buffers without unpickling anything.

What SB3's ``load`` would deserialize (``stable_baselines3/common/save_util.py``):

* the ``data`` JSON's fields that hold ``{":serialized:": <base64 cloudpickle>}``
  (``json_to_data`` → ``cloudpickle.loads``): ``policy_class``,
  ``policy_kwargs`` (when it holds a class such as ``activation_fn``),
  ``observation_space``, ``action_space``, ``lr_schedule``, ``clip_range``,
  ``_last_obs``, ``ep_info_buffer``, ``rollout_buffer_class``, ``train_freq``,
  ``action_noise``, ...;
* every ``*.pth`` entry (``policy.pth``, ``*.optimizer.pth``,
  ``pytorch_variables.pth``) through ``torch.load``.

:func:`load_sb3_model` hands SB3 a ``custom_objects`` entry for *every*
serialized field, so ``json_to_data`` never reaches ``cloudpickle.loads``: the
spaces come from the caller's env, schedules and training objects from the
caller's hyper-parameters (or the plain numbers beside the pickle), classes
from a fixed table of SB3/torch classes chosen by name.  A field it cannot
rebuild is refused.  Each ``.pth`` is first loaded here with
``torch.load(weights_only=True)`` (tensors and plain containers only), so the
bytes SB3 loads afterwards hold nothing else, whatever SB3 version is
installed.  ``trust_pickle=True`` restores SB3's plain ``load``.

The algorithms, their classes and the policy classes rebuilt by name are
:mod:`agents.algorithms`' (Stable-Baselines3's, and sb3-contrib's TQC and
RecurrentPPO, whose zips have the same layout).

Replay buffers (off-policy ``--resume``: SAC, TD3, TQC, HER's included) are
written as ``.npz`` of their arrays and read with ``allow_pickle=False``
(:mod:`agents.replay_buffers`, re-exported here); SB3's own pickled ``.pkl``
buffers need ``trust_pickle``.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .algorithms import (
    ALGORITHM_NAMES,
    ALGORITHMS,
    SB3,
    algorithm,
    algorithm_class,
    algorithm_of_policy_module,
    fast_policy_class,
)
from .replay_buffers import HER_BUFFER_CLASS, load_replay_buffer_npz, replay_buffer_bytes

MAX_ARCHIVE_BYTES = 1 << 30  # uncompressed size of a model zip: our largest (SAC 256×256) is under 4 MB
MAX_DATA_BYTES = 16 << 20  # the zip's ``data`` JSON (a few kB, most of it the pickles' readable copies)
MAX_LAYER_WIDTH = 4096  # units per hidden layer, here and in the hyper-parameter schema
MAX_LAYERS = 16  # hidden layers per network
MAX_ROLLOUT_STEPS = 1 << 22  # n_steps × n_envs of a PPO/A2C rollout buffer (4 M transitions)
MAX_BUFFER_SIZE = 10_000_000  # replay buffer transitions
MAX_CRITICS = 16  # Q-networks of SAC/TD3/TQC, here and in the hyper-parameter schema
MAX_QUANTILES = MAX_LAYER_WIDTH  # quantiles per TQC critic: the width of its output layer
TRUST_HINT = "pass --trust-pickle (trust_pickle=True) only if you trust where the file came from"
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Identity")
# policy_kwargs keys whose values are plain JSON in every SB3 MlpPolicy; anything else needs the pickle.
PLAIN_POLICY_KWARGS = (
    "net_arch", "log_std_init", "ortho_init", "use_sde", "full_std", "use_expln", "squash_output",
    "n_critics", "share_features_extractor", "normalize_images", "clip_mean",
    "n_quantiles", "lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm",  # TQC, RecurrentPPO
)  # fmt: skip
# policy_kwargs that size networks at load time: (upper bound, what it counts), checked before any allocation.
SIZED_POLICY_KWARGS = {
    "n_critics": (MAX_CRITICS, "critics"),
    "n_quantiles": (MAX_QUANTILES, "quantiles per critic"),
    "lstm_hidden_size": (MAX_LAYER_WIDTH, "LSTM units"),
    "n_lstm_layers": (MAX_LAYERS, "LSTM layers"),
}
# Serialized fields set to None: SB3 recreates them (a reset of the env, fresh deques, the default buffer class).
RECREATED_FIELDS = ("_last_obs", "_last_episode_starts", "_last_original_obs", "ep_info_buffer", "ep_success_buffer")
DEFAULT_BUFFER_CLASSES = {
    "rollout_buffer_class": ("RolloutBuffer", "DictRolloutBuffer"),
    "replay_buffer_class": ("ReplayBuffer", "DictReplayBuffer"),
}
_SCHEDULE_NUMBER = r"([-+0-9.eE]+|inf|nan)"


class PickleRefusedError(ValueError):
    """A file would need unpickling (which can run code) and ``trust_pickle`` was not given."""


def sb3_classes() -> dict[str, Any]:
    """{algorithm name: class} of the installed libraries; ``ValueError`` without stable-baselines3.

    sb3-contrib's algorithms are included when it is installed; loading one
    without it is :func:`~agents.algorithms.algorithm_class`'s error.
    """
    classes = {}
    for name in ALGORITHM_NAMES:
        try:
            classes[name] = algorithm_class(name)
        except ValueError:
            if ALGORITHMS[name].package == SB3:
                raise
    return classes


def _damaged(path: Path, reason: str) -> ValueError:
    return ValueError(f"model {str(path)!r} is damaged or not a Stable-Baselines3 model zip ({reason})")


# --------------------------------------------------------------------------- the archive
def read_model_data(path: str | os.PathLike) -> dict[str, Any]:
    """The zip's ``data`` as plain JSON (nothing deserialized), after checking the archive is whole.

    ``ValueError`` when the file is not a zip, fails its CRC check, is larger
    than :data:`MAX_ARCHIVE_BYTES` unpacked, or has no readable ``data`` and ``policy.pth``.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            if sum(info.file_size for info in infos) > MAX_ARCHIVE_BYTES:
                raise _damaged(path, f"more than {MAX_ARCHIVE_BYTES} bytes unpacked")
            names = {info.filename for info in infos}
            missing = [name for name in ("data", "policy.pth") if name not in names]
            if missing:
                raise _damaged(path, f"no {', '.join(missing)} entry")
            if archive.getinfo("data").file_size > MAX_DATA_BYTES:
                raise _damaged(path, f"its 'data' entry is over {MAX_DATA_BYTES} bytes")
            bad = archive.testzip()
            if bad is not None:
                raise _damaged(path, f"entry {bad!r} fails its CRC check")
            data = json.loads(archive.read("data").decode("utf-8"))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError) as exc:
        raise _damaged(path, str(exc) or type(exc).__name__) from None
    except OSError as exc:
        raise ValueError(f"model {str(path)!r} cannot be read ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _damaged(path, f"its 'data' entry is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise _damaged(path, "its 'data' entry is not a JSON object")
    return data


def check_tensor_entries(path: str | os.PathLike) -> None:
    """Load every ``.pth`` entry with ``torch.load(weights_only=True)``: tensors and plain containers only."""
    import pickle

    import torch

    path = Path(path)
    with zipfile.ZipFile(path) as archive:
        for name in archive.namelist():
            if os.path.splitext(name)[1] != ".pth":
                continue
            try:
                torch.load(io.BytesIO(archive.read(name)), map_location="cpu", weights_only=True)
            except pickle.UnpicklingError as exc:
                raise PickleRefusedError(
                    f"model {str(path)!r}: entry {name!r} holds pickled objects other than tensors "
                    f"({str(exc).splitlines()[0][:200]}); refused, {TRUST_HINT}"
                ) from None
            except Exception as exc:  # torch raises RuntimeError, EOFError, ... on truncated data
                raise _damaged(path, f"entry {name!r} cannot be read as tensors: {type(exc).__name__}") from None


def serialized_fields(data: Mapping[str, Any]) -> list[str]:
    """Keys of ``data`` whose values SB3 would unpickle."""
    return [key for key, value in data.items() if isinstance(value, dict) and ":serialized:" in value]


def _readable(data: Mapping[str, Any], key: str) -> dict[str, Any]:
    """The plain copy SB3 stores beside a pickle (first-level attributes, non-JSON ones as ``str``)."""
    value = data.get(key)
    return {k: v for k, v in value.items() if k != ":serialized:"} if isinstance(value, dict) else {}


def guess_algo(data: Mapping[str, Any]) -> str | None:
    """The algorithm from the policy class's module name in ``data`` (None if unknown); nothing unpickled."""
    module = str(_readable(data, "policy_class").get("__module__", ""))
    return algorithm_of_policy_module(module, data)


# --------------------------------------------------------------------------- rebuilding the serialized fields
def _class_name(readable: Mapping[str, Any]) -> str | None:
    """The class's name from its own functions' reprs (``__init__``'s first; None unless they agree)."""
    match = re.match(r"<function (\w+)\.__init__ at ", str(readable.get("__init__", "")))
    if match:
        return match.group(1)
    names = {m.group(1) for value in readable.values() for m in re.finditer(r"<function (\w+)\.\w+ at ", str(value))}
    return names.pop() if len(names) == 1 else None


def _policy_class(cls: Any, data: Mapping[str, Any], policies: tuple[str, ...], fast: Any = None) -> Any:
    """The class of one of the policy aliases ``policies`` of ``cls`` that ``data`` names, else refused.

    ``fast`` (the algorithm's :attr:`~agents.algorithms.Algorithm.fast_policy`
    class, computing the same numbers) is accepted too, and returned in place
    of the default alias's class.
    """
    readable = _readable(data, "policy_class")

    def named(expected: Any) -> bool:
        return readable.get("__module__") == expected.__module__ and _class_name(readable) == expected.__name__

    for alias in policies:
        if named(cls.policy_aliases[alias]):
            return fast if fast is not None and alias == policies[0] else cls.policy_aliases[alias]
    if fast is not None and named(fast):
        return fast
    allowed = ", ".join(f"{a} ({cls.policy_aliases[a].__module__}.{cls.policy_aliases[a].__name__})" for a in policies)
    raise PickleRefusedError(
        f"the policy class is {readable.get('__module__')}.{_class_name(readable)}, not {cls.__name__}'s "
        f"{allowed}: loading it needs unpickling"
    )


def _check_net_arch(value: Any) -> None:
    layers = list(value.values()) if isinstance(value, dict) else [value]
    for widths in layers:
        ok = isinstance(widths, list) and len(widths) <= MAX_LAYERS
        ok = ok and all(isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_LAYER_WIDTH for w in widths)
        if not ok:
            raise ValueError(
                f"policy_kwargs.net_arch must list at most {MAX_LAYERS} layer widths in [1, {MAX_LAYER_WIDTH}], "
                f"got {str(value)[:200]}"
            )


def _policy_kwargs(data: Mapping[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    value = data.get("policy_kwargs") or {}
    serialized = isinstance(value, dict) and ":serialized:" in value
    items = _readable(data, "policy_kwargs") if serialized else dict(value)
    out: dict[str, Any] = {}
    for key, item in items.items():
        if key == ":type:":
            continue
        if key == "activation_fn":
            match = re.match(r"^<class 'torch\.nn\.modules\.activation\.(\w+)'>$", str(item))
            if not match or match.group(1) not in ACTIVATIONS:
                raise PickleRefusedError(f"policy_kwargs.activation_fn {str(item)[:100]!r} is not a torch activation")
            out[key] = getattr(nn, match.group(1))
        elif key in PLAIN_POLICY_KWARGS and not (serialized and isinstance(item, str)):
            out[key] = item  # a str here would be the readable copy of a non-JSON value
        else:
            raise PickleRefusedError(f"policy_kwargs.{key} ({str(item)[:100]}) can only be restored by unpickling")
    if "net_arch" in out:
        _check_net_arch(out["net_arch"])
    for key, (high, what) in SIZED_POLICY_KWARGS.items():
        value = out.get(key, 1)
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= high:
            raise ValueError(f"policy_kwargs.{key} ({what}) must be an int in [1, {high}], got {str(value)[:50]}")
    return out


def _number(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _schedule(data: Mapping[str, Any], key: str) -> Any:
    """A schedule from the plain numbers beside the pickle: a constant, or SB3's LinearSchedule."""
    from stable_baselines3.common.utils import LinearSchedule

    readable = _readable(data, key)
    parts = [readable.get(name) for name in ("start", "end", "end_fraction")]
    if all(isinstance(p, (int, float)) and not isinstance(p, bool) for p in parts):
        return LinearSchedule(*(float(p) for p in parts))  # type: ignore[arg-type]
    text = str(readable.get("value_schedule", ""))
    match = re.fullmatch(rf"ConstantSchedule\(val={_SCHEDULE_NUMBER}\)", text)
    if match and _number(match.group(1)) is not None:
        return _number(match.group(1))
    match = re.fullmatch(
        rf"LinearSchedule\(start={_SCHEDULE_NUMBER}, end={_SCHEDULE_NUMBER}, end_fraction={_SCHEDULE_NUMBER}\)", text
    )
    if match and all(_number(g) is not None for g in match.groups()):
        return LinearSchedule(*(_number(g) for g in match.groups()))  # type: ignore[arg-type]
    raise PickleRefusedError(f"the schedule {key!r} ({text[:100] or readable.get(':type:')}) needs unpickling")


def _float_schedule(value: Any) -> Any:
    from stable_baselines3.common.utils import FloatSchedule

    return FloatSchedule(value)


def _check_space(space: Any, data: Mapping[str, Any], key: str) -> None:
    readable = _readable(data, key) if key in serialized_fields(data) else {}
    stored = readable.get("_shape")
    if isinstance(stored, list) and tuple(stored) != tuple(space.shape):
        what = "observation" if key == "observation_space" else "action"
        raise ValueError(f"the model's {what} shape is {tuple(stored)}, the env gives {tuple(space.shape)}")


def _check_sizes(data: Mapping[str, Any]) -> None:
    """Plain numbers that size allocations at load time (a rollout or replay buffer) stay bounded."""

    def positive_int(key: str, default: int, high: int) -> int:
        value = data.get(key, default)
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= high:
            raise ValueError(f"the model's {key!r} must be an int in [1, {high}], got {str(value)[:50]}")
        return value

    n_envs = positive_int("n_envs", 1, MAX_ROLLOUT_STEPS)
    if "n_steps" in data and positive_int("n_steps", 1, MAX_ROLLOUT_STEPS) * n_envs > MAX_ROLLOUT_STEPS:
        raise ValueError(f"the model's n_steps × n_envs exceeds {MAX_ROLLOUT_STEPS}")
    if "buffer_size" in data:
        positive_int("buffer_size", 1, MAX_BUFFER_SIZE)


def replacements(
    cls: Any,
    data: Mapping[str, Any],
    observation_space: Any,
    action_space: Any,
    training: Mapping[str, Any] | None = None,
    policies: tuple[str, ...] = ("MlpPolicy",),
    fast_policy: Any = None,
) -> dict[str, Any]:
    """``custom_objects`` for SB3's ``load``: a replacement for every serialized field of ``data``.

    ``training`` holds the run's own SB3 keyword values (learning_rate,
    clip_range, train_freq, action_noise, ...), used before anything read
    from the file; ``policies`` are the policy aliases of ``cls`` accepted,
    and ``fast_policy`` the default alias's faster equivalent, if any.
    ``PickleRefusedError`` names a field that cannot be rebuilt.
    """
    training = dict(training or {})
    _check_sizes(data)
    out: dict[str, Any] = {
        "policy_class": _policy_class(cls, data, policies, fast_policy),
        "observation_space": observation_space,
        "action_space": action_space,
        "policy_kwargs": _policy_kwargs(data),
    }
    _check_space(observation_space, data, "observation_space")
    _check_space(action_space, data, "action_space")
    refused = []
    for key in serialized_fields(data):
        if key in out:
            continue
        if key in training:
            out[key] = training[key]
        elif key in RECREATED_FIELDS:
            out[key] = None
        elif key in DEFAULT_BUFFER_CLASSES:
            readable = _readable(data, key)
            name, module = _class_name(readable), readable.get("__module__")
            if (name, module) == HER_BUFFER_CLASS and key == "replay_buffer_class":
                # An evaluation (no training objects) never samples: SB3's plain DictReplayBuffer stands in,
                # without HER's kwargs (HerReplayBuffer needs the training env).
                out["replay_buffer_kwargs"] = {}
            elif name not in DEFAULT_BUFFER_CLASSES[key] or module != "stable_baselines3.common.buffers":
                refused.append(key)
            out[key] = None  # SB3 picks its default buffer for the observation space (Box or Dict)
        elif key in ("learning_rate", "clip_range", "clip_range_vf"):
            out[key] = _schedule(data, key)
        elif key == "lr_schedule":
            continue  # set below from learning_rate
        elif key == "train_freq":
            out[key] = 1  # only used by learn(); an evaluation never trains (a resume passes its own)
        elif key == "action_noise":
            out[key] = None  # exploration noise of learn() only (a resume passes its own)
        elif key == "target_entropy":
            # TQC keeps the numpy value it computed from "auto" (a number given is stored as a plain float):
            # "auto" means −dim(action), rebuilt here (TQC's own "auto" needs an env, which an evaluation lacks).
            out[key] = -float(np.prod(action_space.shape))
        else:
            refused.append(key)
    if refused:
        raise PickleRefusedError(f"fields {refused} of the model can only be restored by unpickling")
    if "lr_schedule" in serialized_fields(data):
        rate = out.get("learning_rate", data.get("learning_rate"))
        if isinstance(rate, dict):  # a schedule the loop above could not rebuild would have been refused
            raise PickleRefusedError("the learning rate can only be restored by unpickling")
        out["lr_schedule"] = training.get("lr_schedule", _float_schedule(rate if rate is not None else 0.0))
    return out


# --------------------------------------------------------------------------- the loader
def load_sb3_model(
    path: str | os.PathLike,
    algo: str,
    observation_space: Any,
    action_space: Any,
    env: Any = None,
    device: str = "cpu",
    training: Mapping[str, Any] | None = None,
    trust_pickle: bool = False,
    **kwargs: Any,
) -> Any:
    """SB3's ``<cls>.load`` of the zip ``path`` with nothing unpickled unless ``trust_pickle``.

    ``observation_space``/``action_space`` are the model's (with frame
    stacking); ``env`` (a VecEnv, for training) and ``kwargs`` go to ``load``.
    Raises ``ValueError`` for a damaged file, a mismatch with the spaces, or
    (``PickleRefusedError``) anything that would need unpickling.
    """
    spec = algorithm(algo)
    cls = algorithm_class(algo)
    path = Path(path)
    data = read_model_data(path)
    custom: dict[str, Any] | None = None
    if not trust_pickle:
        try:
            fast = fast_policy_class(spec.name)
            custom = replacements(cls, data, observation_space, action_space, training, spec.policies, fast)
        except PickleRefusedError as exc:
            raise PickleRefusedError(f"model {str(path)!r}: {exc}; refused, {TRUST_HINT}") from None
        except ValueError as exc:
            raise ValueError(f"model {str(path)!r}: {exc}") from None
        check_tensor_entries(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SB3 warns about pickles it cannot read; ours are all replaced
            return cls.load(str(path), env=env, device=device, custom_objects=custom, **kwargs)
    except Exception as exc:  # shape mismatches (RuntimeError), missing keys, ...: not this model
        raise ValueError(f"model {str(path)!r} cannot be loaded as {algo}: {type(exc).__name__}: {exc}") from None


def refuse_pickled_checkpoint(checkpoint: Mapping[str, Any]) -> None:
    """``PickleRefusedError`` if ``checkpoint`` keeps statistics or a replay buffer in the old pickled formats."""
    files = (checkpoint["vecnormalize_path"], checkpoint["replay_buffer_path"])
    pickled = [p for p in files if p and p.endswith(".pkl")]
    if pickled:
        raise PickleRefusedError(
            f"checkpoint {checkpoint['stem']} keeps {', '.join(Path(p).name for p in pickled)} as pickles (an older "
            f"version's format), which can run code when loaded; refused, {TRUST_HINT}"
        )


# --------------------------------------------------------------------------- replay buffers
def load_replay_buffer(model: Any, path: str | os.PathLike, trust_pickle: bool = False) -> None:
    """Fill ``model.replay_buffer`` from :func:`replay_buffer_bytes`' ``.npz`` (or, trusted, SB3's pickle)."""
    if Path(path).suffix == ".pkl":
        if not trust_pickle:
            raise PickleRefusedError(
                f"replay buffer {str(path)!r} is a pickle, which can run code; refused, {TRUST_HINT}"
            )
        model.load_replay_buffer(str(path))
        return
    load_replay_buffer_npz(model, path)


__all__ = [
    "MAX_CRITICS",
    "MAX_LAYERS",
    "MAX_LAYER_WIDTH",
    "MAX_QUANTILES",
    "PickleRefusedError",
    "check_tensor_entries",
    "guess_algo",
    "load_replay_buffer",
    "load_sb3_model",
    "read_model_data",
    "refuse_pickled_checkpoint",
    "replacements",
    "replay_buffer_bytes",
    "sb3_classes",
]
