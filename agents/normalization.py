"""VecNormalize statistics as a plain JSON file, so that loading them runs no code.

``<model>_vecnormalize.json`` beside ``<model>.zip``::

    {"format": "spacecapture-vecnormalize", "version": 1,
     "norm_obs": true, "norm_reward": false, "clip_obs": 10.0, "clip_reward": 10.0,
     "gamma": 0.99, "epsilon": 1e-08,
     "obs_rms": {"mean": [...], "var": [...], "count": 1234.0},
     "ret_rms": {"mean": 0.0, "var": 1.0, "count": 1e-4}}

Python writes floats with ``repr`` (shortest round trip), so the statistics
come back bit for bit.  SB3's own ``VecNormalize.save`` is a pickle: reading one
(the old ``<model>_vecnormalize.pkl``) can run arbitrary code and is done only
by :func:`read_pickled_normalization`, which callers reach with an explicit
``trust_pickle``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "spacecapture-vecnormalize"
VERSION = 1
SUFFIX = "_vecnormalize.json"
PICKLE_SUFFIX = "_vecnormalize.pkl"  # SB3's pickled VecNormalize (the format before this one)
MAX_STATS_BYTES = 16 * 1024 * 1024  # 12·k means and variances are a few kB; a bigger file is not ours
MAX_STATS_SIZE = 1 << 16  # values per statistics vector (observation size × frame stack)
TRUST_HINT = "pass --trust-pickle (trust_pickle=True) only if you trust where the file came from"


def stats_paths(model_path: str | os.PathLike) -> tuple[Path, Path]:
    """(``<model>_vecnormalize.json``, the old ``<model>_vecnormalize.pkl``) beside ``<model>.zip``."""
    path = Path(model_path)
    stem = path.with_suffix("") if path.suffix == ".zip" else path
    return stem.with_name(stem.name + SUFFIX), stem.with_name(stem.name + PICKLE_SUFFIX)


def _rms_state(rms: Any) -> dict[str, Any]:
    mean = np.asarray(rms.mean, dtype=np.float64)
    var = np.asarray(rms.var, dtype=np.float64)
    return {
        "mean": mean.tolist() if mean.ndim else float(mean),
        "var": var.tolist() if var.ndim else float(var),
        "count": float(rms.count),
    }


def normalization_state(vecnorm: Any) -> dict[str, Any]:
    """The JSON-ready state of a ``VecNormalize`` (Box observations only)."""
    if isinstance(vecnorm.obs_rms, dict):
        raise ValueError("VecNormalize of a Dict observation space is not supported (expected a Box)")
    return {
        "format": FORMAT,
        "version": VERSION,
        "norm_obs": bool(vecnorm.norm_obs),
        "norm_reward": bool(vecnorm.norm_reward),
        "clip_obs": float(vecnorm.clip_obs),
        "clip_reward": float(vecnorm.clip_reward),
        "gamma": float(vecnorm.gamma),
        "epsilon": float(vecnorm.epsilon),
        "obs_rms": _rms_state(vecnorm.obs_rms),
        "ret_rms": _rms_state(vecnorm.ret_rms),
    }


def normalization_text(vecnorm: Any) -> str:
    """:func:`normalization_state` as the file's text."""
    return json.dumps(normalization_state(vecnorm), indent=1, allow_nan=False) + "\n"


def _finite_number(value: Any, where: str, positive: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0) or value < 0:
        bound = "> 0" if positive else "≥ 0"
        raise ValueError(f"{where} must be a finite number {bound}")
    return float(value)


def _vector(value: Any, where: str, non_negative: bool = False) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not 1 <= len(value) <= MAX_STATS_SIZE:
        raise ValueError(f"{where} must be a list of 1 to {MAX_STATS_SIZE} numbers")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{where} must hold numbers only")
    array = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(array)) or (non_negative and np.any(array < 0)):
        raise ValueError(f"{where} must be finite{' and ≥ 0' if non_negative else ''}")
    return array


def _rms(state: Any, where: str) -> dict[str, Any]:
    if not isinstance(state, dict) or not {"mean", "var", "count"} <= set(state):
        raise ValueError(f"{where} must be an object with 'mean', 'var' and 'count'")
    mean = _vector(state["mean"], f"{where}.mean")
    var = _vector(state["var"], f"{where}.var", non_negative=True)
    if mean.shape != var.shape:
        raise ValueError(f"{where}: 'mean' has {mean.size} values, 'var' {var.size}")
    return {"mean": mean, "var": var, "count": _finite_number(state["count"], f"{where}.count")}


def parse_normalization(text: str, where: str) -> dict[str, Any]:
    """The checked state in ``text`` (arrays as float64 numpy arrays); ``ValueError`` naming ``where``."""
    try:
        state = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"normalization statistics {where} are not valid JSON ({exc})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"normalization statistics {where}: not a {FORMAT!r} file")
    if state.get("version") != VERSION:
        raise ValueError(f"normalization statistics {where}: version {state.get('version')!r}, expected {VERSION}")
    try:
        out = {key: bool(state[key]) for key in ("norm_obs", "norm_reward") if isinstance(state[key], bool)}
        if len(out) != 2:
            raise ValueError("'norm_obs' and 'norm_reward' must be true or false")
        for key in ("clip_obs", "clip_reward", "epsilon"):
            out[key] = _finite_number(state[key], f"{key!r}", positive=True)
        out["gamma"] = _finite_number(state["gamma"], "'gamma'")
        out["obs_rms"] = _rms(state["obs_rms"], "'obs_rms'")
        out["ret_rms"] = _rms(state["ret_rms"], "'ret_rms'")
    except KeyError as exc:
        raise ValueError(f"normalization statistics {where}: missing {exc}") from None
    except ValueError as exc:
        raise ValueError(f"normalization statistics {where}: {exc}") from None
    return out


def read_normalization(path: str | os.PathLike) -> dict[str, Any]:
    """The checked statistics of the JSON file ``path`` (at most :data:`MAX_STATS_BYTES`)."""
    path = Path(path)
    where = repr(str(path))
    try:
        if path.stat().st_size > MAX_STATS_BYTES:
            raise ValueError(f"normalization statistics {where} are larger than {MAX_STATS_BYTES} bytes")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"normalization statistics {where} cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"normalization statistics {where} are not UTF-8 JSON text") from None
    return parse_normalization(text, where)


def apply_normalization(vecnorm: Any, state: Mapping[str, Any]) -> None:
    """Put ``state`` (from :func:`read_normalization`) into ``vecnorm``; ``ValueError`` if the shapes differ."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    expected = tuple(np.shape(vecnorm.obs_rms.mean))
    got = state["obs_rms"]["mean"].shape
    if int(np.prod(expected)) != int(np.prod(got)):
        raise ValueError(f"normalization statistics hold {int(np.prod(got))} values, the env gives {expected}")
    for name in ("obs_rms", "ret_rms"):
        current = getattr(vecnorm, name)
        shape = tuple(np.shape(current.mean))
        rms = RunningMeanStd(shape=shape)
        rms.mean = state[name]["mean"].reshape(shape)
        rms.var = state[name]["var"].reshape(shape)
        rms.count = state[name]["count"]
        setattr(vecnorm, name, rms)
    for key in ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon"):
        setattr(vecnorm, key, state[key])


def read_pickled_normalization(path: str | os.PathLike, trust_pickle: bool = False) -> dict[str, Any]:
    """The statistics of an old pickled ``VecNormalize``; refused (``ValueError``) unless ``trust_pickle``.

    Unpickling runs whatever code the file names: only for files you made or trust.
    """
    import pickle

    path = Path(path)
    if not trust_pickle:
        raise ValueError(
            f"normalization statistics {str(path)!r} are a pickle, which can run code when loaded; refused. "
            f"Convert it once with 'python -m agents.normalization {path}' or {TRUST_HINT}"
        )
    with path.open("rb") as handle:
        vecnorm = pickle.load(handle)
    return parse_normalization(normalization_text(vecnorm), repr(str(path)))


def convert_pickled_normalization(pkl_path: str | os.PathLike, remove: bool = False) -> Path:
    """Write the JSON statistics beside a trusted ``<model>_vecnormalize.pkl``; returns the JSON path.

    The pickle is read with the (trusted) old loader; ``remove`` deletes it afterwards.
    """
    import pickle

    from spacecapture_env.io import atomic_write_text

    pkl_path = Path(pkl_path)
    if not pkl_path.name.endswith(PICKLE_SUFFIX):
        raise ValueError(f"expected a file named <model>{PICKLE_SUFFIX}, got {str(pkl_path)!r}")
    json_path = pkl_path.with_name(pkl_path.name[: -len(PICKLE_SUFFIX)] + SUFFIX)
    with pkl_path.open("rb") as handle:
        vecnorm = pickle.load(handle)
    text = normalization_text(vecnorm)
    parse_normalization(text, repr(str(json_path)))
    atomic_write_text(json_path, text)
    if remove:
        pkl_path.unlink()
    return json_path


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.normalization FILE_vecnormalize.pkl ... [--remove]``: convert trusted pickles to JSON."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m agents.normalization",
        description="Convert trusted pickled VecNormalize files (<model>_vecnormalize.pkl) to the plain JSON format. "
        "Unpickling runs code: convert only files you made or trust.",
    )
    parser.add_argument("files", nargs="+", help="<model>_vecnormalize.pkl files")
    parser.add_argument("--remove", action="store_true", help="delete each pickle once converted")
    args = parser.parse_args(argv)
    for name in args.files:
        try:
            print(f"wrote {convert_pickled_normalization(name, remove=args.remove)}")
        except (ValueError, OSError) as exc:
            parser.error(str(exc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
