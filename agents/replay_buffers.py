"""Off-policy replay buffers as ``.npz`` arrays: one job, a checkpoint's buffer written and read without pickle.

:func:`replay_buffer_bytes` writes the filled part of SB3's ``ReplayBuffer``,
``DictReplayBuffer`` (an entry ``<field>.<key>`` per observation key) or
``HerReplayBuffer`` (also its episode bookkeeping ``ep_start``,
``ep_length``, ``_current_ep_start``); :func:`load_replay_buffer_npz` reads it
back with ``allow_pickle=False`` into a model's buffer of the same kind,
checking every entry's name, dtype and shape before copying.  HER's
``infos`` are not kept: only ``copy_info_dict`` fills them, which the
hyper-parameters refuse (:mod:`agents.hyperparam_checks`).
"""

from __future__ import annotations

import io
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

REPLAY_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
HER_BUFFER_CLASS = ("HerReplayBuffer", "stable_baselines3.her.her_replay_buffer")  # (class, module) as a zip names it
HER_FIELDS = ("ep_start", "ep_length", "_current_ep_start")  # HerReplayBuffer's episode bookkeeping (int64)
NPY_HEADER_SLACK = 4096  # bytes of .npy header beyond the array data


def _buffer_arrays(buffer: Any) -> dict[str, np.ndarray]:
    """{npz entry name: full array} of an SB3 replay buffer: Dict observations as ``<field>.<key>``, HER's fields."""
    out: dict[str, np.ndarray] = {}
    for name in REPLAY_FIELDS:
        value = getattr(buffer, name, None)
        if isinstance(value, Mapping):
            out.update({f"{name}.{key}": array for key, array in value.items()})
        elif value is not None:
            out[name] = value
    for name in HER_FIELDS if _is_her(buffer) else ():
        out[name] = getattr(buffer, name)
    return out


def _is_her(buffer: Any) -> bool:
    return type(buffer).__name__ == "HerReplayBuffer" and type(buffer).__module__ == HER_BUFFER_CLASS[1]


def replay_buffer_bytes(buffer: Any) -> bytes:
    """The filled part of an SB3 replay buffer as ``.npz`` bytes (arrays, ``pos``, ``full``).

    ``ReplayBuffer``, ``DictReplayBuffer`` (one entry per observation key) and
    ``HerReplayBuffer`` (also its episode starts and lengths; its ``infos``
    are not kept: only ``copy_info_dict`` would fill them, which the
    hyper-parameters refuse).
    """
    filled = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {
        name: np.ascontiguousarray(array if name == "_current_ep_start" else array[:filled])
        for name, array in _buffer_arrays(buffer).items()
    }
    out = io.BytesIO()
    np.savez(out, pos=np.int64(buffer.pos), full=np.bool_(buffer.full), **arrays)
    return out.getvalue()


def load_replay_buffer_npz(model: Any, path: str | os.PathLike) -> None:
    """Fill ``model.replay_buffer`` from :func:`replay_buffer_bytes`' file, read with ``allow_pickle=False``.

    A HerReplayBuffer's episode that the checkpoint cut short is left out of
    sampling (its length stays 0, as SB3 keeps an unfinished episode); the
    resumed run starts a new episode at the buffer's position.
    """
    from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer

    path = Path(path)
    buffer = model.replay_buffer
    if type(buffer) not in (ReplayBuffer, DictReplayBuffer) and not _is_her(buffer):
        raise ValueError(
            f"replay buffer {str(path)!r}: only SB3's ReplayBuffer, DictReplayBuffer and HerReplayBuffer are supported"
        )
    where = f"replay buffer {str(path)!r}"
    targets = _buffer_arrays(buffer)
    try:
        with np.load(path, allow_pickle=False) as archive:
            pos, full = int(archive["pos"]), bool(archive["full"])
            filled = buffer.buffer_size if full else pos
            if not 0 <= pos <= buffer.buffer_size:
                raise ValueError(f"{where}: position {pos} outside [0, {buffer.buffer_size}]")
            extra = sorted(set(archive.files) - set(targets) - {"pos", "full"})
            if extra:
                raise ValueError(f"{where}: entries {extra} do not belong to this model's buffer")
            arrays = {}
            for name, target in targets.items():
                rows = target.shape[0] if name == "_current_ep_start" else filled
                limit = target.dtype.itemsize * int(np.prod(target.shape[1:])) * rows + NPY_HEADER_SLACK
                if archive.zip.getinfo(f"{name}.npy").file_size > limit:
                    raise ValueError(f"{where}: {name!r} is larger than the buffer")
                array = archive[name]
                if array.dtype != target.dtype or array.shape != (rows, *target.shape[1:]):
                    raise ValueError(
                        f"{where}: {name!r} is {array.dtype}{array.shape}, expected {target.dtype}"
                        f"{(rows, *target.shape[1:])}"
                    )
                arrays[name] = array
    except KeyError as exc:
        raise ValueError(f"{where} lacks {exc}") from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{where} is damaged ({exc})") from None
    for name, array in arrays.items():
        if name == "_current_ep_start":
            continue
        targets[name][:filled] = array
    buffer.pos, buffer.full = pos, full
    if _is_her(buffer):
        if np.any(arrays["ep_length"] < 0) or np.any(arrays["ep_length"] > buffer.buffer_size):
            raise ValueError(f"{where}: 'ep_length' outside [0, {buffer.buffer_size}]")
        if np.any(arrays["ep_start"] < 0) or np.any(arrays["ep_start"] >= max(buffer.buffer_size, 1)):
            raise ValueError(f"{where}: 'ep_start' outside [0, {buffer.buffer_size})")
        buffer._current_ep_start[:] = pos  # the resumed envs start new episodes here


__all__ = ["HER_BUFFER_CLASS", "HER_FIELDS", "REPLAY_FIELDS", "load_replay_buffer_npz", "replay_buffer_bytes"]
