"""The run folder's safety rules: one writer at a time, sound checkpoints, and no folder left stranded.

* **One writer.** :class:`RunLock` holds an OS file lock (``filelock``, an
  ``flock`` on ``RUN/.lock``) for as long as a process writes the folder; the
  kernel drops it when the process dies, however it dies, so a killed run
  never blocks its own resume.  A second ``train``/``--resume`` of a held
  folder gets :class:`RunLockedError` (a ``ValueError``) naming the holder
  (pid and host from ``RUN/.owner.json``).
* **Sound checkpoints.** :func:`checkpoint_candidates` lists every checkpoint
  in ``checkpoints/`` (``latest.json``'s and each ``step_<N>.zip``), newest
  first; :func:`check_checkpoint` says whether one is whole (zip CRC, JSON
  sidecar, statistics, replay buffer), so a resume falls back past a damaged
  one.
* **Never stranded.** A folder with no sound checkpoint and nothing but run
  files (:data:`RESTARTABLE_ENTRIES`) — a run killed or failed before its
  first checkpoint — is :func:`restartable`: ``train`` into it and
  ``--resume`` of it start the run over (:func:`clear_for_restart`).
"""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .exit_cleanup import TEMP_GLOB

LOCK_NAME = ".lock"
OWNER_NAME = ".owner.json"  # who holds the lock (the lock file itself is truncated by every acquire attempt)
CHECKPOINTS = "checkpoints"
POINTER_NAME = "latest.json"
STEP_PATTERN = re.compile(r"^step_(\d+)\.zip$")
DAGGER_LOG = "dagger.json"  # agents.dagger's per-round record, written before checkpoint 0
# What a run writes before its first checkpoint: a folder holding only these may be started over.
RESTARTABLE_ENTRIES = (
    "config.yml", "command.txt", "meta.json", "eval_log.csv", "eval_log.json", "tb", CHECKPOINTS, DAGGER_LOG,
)  # fmt: skip
LOCK_ENTRIES = (LOCK_NAME, OWNER_NAME)
NORMALIZATION_SUFFIXES = ("_vecnormalize.json", "_vecnormalize.pkl")  # plain first: the loader prefers it
REPLAY_SUFFIXES = ("_replay_buffer.npz", "_replay_buffer.pkl")


class RunLockedError(ValueError):
    """Another live process holds the run folder's lock."""


class RunLock:
    """The run folder's write lock (a context manager); :meth:`acquire` never waits."""

    def __init__(self, run_dir: str | os.PathLike) -> None:
        from filelock import FileLock

        self.dir = Path(run_dir)
        self._lock = FileLock(str(self.dir / LOCK_NAME), timeout=0)
        self._owner = False

    def _holder(self) -> str:
        try:
            owner = json.loads((self.dir / OWNER_NAME).read_text(encoding="utf-8"))
            return f" (pid {int(owner['pid'])} on {owner['host']}, since {owner['time']})"
        except (OSError, ValueError, KeyError, TypeError):
            return ""

    def acquire(self, record_owner: bool = True) -> RunLock:
        """Take the lock or raise :class:`RunLockedError` at once; ``record_owner`` writes ``.owner.json``."""
        from filelock import Timeout

        from spacecapture_env.io import atomic_write_text

        self.dir.mkdir(parents=True, exist_ok=True)
        try:
            self._lock.acquire()
        except Timeout:
            raise RunLockedError(
                f"run folder {str(self.dir)!r} is being written by another process{self._holder()}: "
                "one writer per run folder; wait for it to end or stop it"
            ) from None
        self._owner = record_owner
        if record_owner:
            import datetime

            now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
            owner = {"pid": os.getpid(), "host": platform.node(), "time": now}
            atomic_write_text(self.dir / OWNER_NAME, json.dumps(owner))
        return self

    def release(self) -> None:
        if self._lock.is_locked:
            if self._owner:
                (self.dir / OWNER_NAME).unlink(missing_ok=True)
            self._lock.release()

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def locked_by_other(run_dir: str | os.PathLike) -> bool:
    """Whether another process holds ``run_dir``'s lock now (probes it without keeping it)."""
    if not (Path(run_dir) / LOCK_NAME).exists():
        return False
    lock = RunLock(run_dir)
    try:
        lock.acquire(record_owner=False)  # a probe: the holder's .owner.json stays as it is
    except RunLockedError:
        return True
    lock.release()
    return False


def check_free_for_train(run_dir: Path, normalizes: bool, probe_lock: bool = True) -> None:
    """``ValueError`` unless ``train`` may write ``run_dir``: absent, empty, or a run stranded before a checkpoint."""
    if not run_dir.exists():
        return
    if not run_dir.is_dir():
        raise ValueError(f"--run-dir {str(run_dir)!r} exists and is not a folder")
    if probe_lock and locked_by_other(run_dir):
        raise RunLockedError(f"--run-dir {str(run_dir)!r} is being written by another process (one writer per run)")
    if any(run_dir.iterdir()) and not restartable(run_dir, normalizes):
        raise ValueError(f"--run-dir {str(run_dir)!r} exists and is not empty (continue it with --resume)")


# --------------------------------------------------------------------------- checkpoints
def _existing(folder: Path, stem: str, suffixes: tuple[str, ...]) -> Path | None:
    for suffix in suffixes:
        if (folder / f"{stem}{suffix}").is_file():
            return folder / f"{stem}{suffix}"
    return None


def _candidate(folder: Path, stem: str, timesteps: int) -> dict[str, Any]:
    return {
        "timesteps": timesteps,
        "stem": stem,
        "model_path": str(folder / f"{stem}.zip"),
        "sidecar_path": str(folder / f"{stem}.json"),
        "vecnormalize_path": None if (p := _existing(folder, stem, NORMALIZATION_SUFFIXES)) is None else str(p),
        "replay_buffer_path": None if (p := _existing(folder, stem, REPLAY_SUFFIXES)) is None else str(p),
    }


def checkpoint_candidates(run_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """Every checkpoint of ``run_dir`` (``step_<N>.zip`` files), newest first, sound or not.

    Each: ``{"timesteps", "stem", "model_path", "sidecar_path",
    "vecnormalize_path", "replay_buffer_path"}`` (the last two None when absent).
    """
    folder = Path(run_dir) / CHECKPOINTS
    if not folder.is_dir():
        return []
    found = []
    for path in folder.iterdir():
        match = STEP_PATTERN.match(path.name)
        if match and path.is_file():
            found.append(_candidate(folder, path.stem, int(match.group(1))))
    return sorted(found, key=lambda c: c["timesteps"], reverse=True)


def check_checkpoint(candidate: dict[str, Any], normalizes: bool) -> None:
    """``ValueError`` saying what is wrong unless ``candidate``'s files are whole (nothing is unpickled)."""
    import numpy as np

    from .normalization import read_normalization
    from .safe_load import read_model_data

    read_model_data(candidate["model_path"])
    try:
        sidecar = json.loads(Path(candidate["sidecar_path"]).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"sidecar {candidate['sidecar_path']!r} is missing or not JSON ({exc})") from None
    if not isinstance(sidecar, dict):
        raise ValueError(f"sidecar {candidate['sidecar_path']!r} is not a JSON object")
    stats = candidate["vecnormalize_path"]
    if normalizes and stats is None:
        raise ValueError(f"checkpoint {candidate['stem']!r} has no normalization statistics")
    if stats is not None and stats.endswith(".json"):
        read_normalization(stats)
    buffer = candidate["replay_buffer_path"]
    if buffer is not None and buffer.endswith(".npz"):
        try:
            with zipfile.ZipFile(buffer) as archive:
                bad = archive.testzip()
            if bad is not None:
                raise ValueError(f"entry {bad!r} fails its CRC check")
            with np.load(buffer, allow_pickle=False) as archive:
                int(archive["pos"])
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
            raise ValueError(f"replay buffer {buffer!r} is damaged ({exc})") from None


def sound_checkpoints(
    run_dir: str | os.PathLike, normalizes: bool, first_only: bool = False
) -> tuple[list[dict[str, Any]], list[str]]:
    """(sound checkpoints newest first, one line per damaged one newer than them) of ``run_dir``.

    ``first_only`` stops at the newest sound one (a resume needs no more; each check reads a whole zip).
    """
    sound, damaged = [], []
    for candidate in checkpoint_candidates(run_dir):
        try:
            check_checkpoint(candidate, normalizes)
        except ValueError as exc:
            damaged.append(f"{candidate['stem']}: {exc}")
            continue
        sound.append(candidate)
        if first_only:
            break
    return sound, damaged


def read_latest_checkpoint(run_dir: str | os.PathLike) -> dict[str, Any]:
    """``checkpoints/latest.json`` of ``run_dir`` with paths resolved; ``ValueError`` if missing or incomplete."""
    folder = Path(run_dir) / CHECKPOINTS
    pointer_path = folder / POINTER_NAME
    if not pointer_path.is_file():
        raise ValueError(f"{str(run_dir)!r} has no checkpoint yet ({str(pointer_path)!r} is missing)")
    try:
        pointer = json.loads(pointer_path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ValueError(f"{str(pointer_path)!r} is not valid JSON ({exc})") from None
    for key in ("model", "vecnormalize", "replay_buffer", "sidecar"):
        name = pointer.get(key)
        if name is not None:
            if not (folder / name).is_file():
                raise ValueError(f"checkpoint file {str(folder / name)!r} named by latest.json is missing")
            pointer[key + "_path"] = str(folder / name)
    return pointer


def _warn(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def load_newest_sound_checkpoint(
    run_dir: str | os.PathLike,
    algo: str,
    venv: Any,
    vecnorm: Any,
    device: str,
    training: dict[str, Any],
    trust_pickle: bool = False,
    warn: Callable[[str], None] = _warn,
    replay_buffer: bool = False,
    **load_kwargs: Any,
) -> tuple[Any, Any, dict[str, Any], list[str]]:
    """(model, env to train on, checkpoint used, stems skipped): the newest checkpoint of ``run_dir`` that loads.

    A damaged checkpoint is skipped with a warning naming it; a file that
    would need unpickling stops the search (``PickleRefusedError``) unless
    ``trust_pickle``, since falling back would hide the refusal.  ``vecnorm``
    (or None) receives the checkpoint's statistics; ``training`` holds the
    run's SB3 objects for :func:`agents.safe_load.load_sb3_model`.  With
    ``replay_buffer`` (SAC/TD3) a checkpoint with its buffer comes first: one
    without was cut short before its buffer and ``latest.json`` were written,
    and only the newest buffer is kept; without any buffer, the newest loads.
    """
    from .normalization import apply_normalization, read_normalization
    from .safe_load import TRUST_HINT, PickleRefusedError, load_replay_buffer, load_sb3_model

    candidates = checkpoint_candidates(run_dir)
    if not candidates:
        raise ValueError(f"{str(run_dir)!r} has no checkpoint yet")
    if replay_buffer:
        with_buffer = [c for c in candidates if c["replay_buffer_path"] is not None]
        candidates = with_buffer + [c for c in candidates if c["replay_buffer_path"] is None]
    skipped: list[str] = []
    for candidate in candidates:
        stem = candidate["stem"]
        try:
            check_checkpoint(candidate, vecnorm is not None)
            env = venv
            if vecnorm is not None:
                stats = candidate["vecnormalize_path"]
                if stats.endswith(".pkl"):
                    if not trust_pickle:
                        raise PickleRefusedError(f"statistics {stats!r} are a pickle (old format); {TRUST_HINT}")
                    from stable_baselines3.common.vec_env import VecNormalize

                    env = VecNormalize.load(stats, vecnorm.venv)
                    env.training = True
                else:
                    apply_normalization(vecnorm, read_normalization(stats))
                    env = vecnorm
            model = load_sb3_model(
                candidate["model_path"],
                algo,
                env.observation_space,
                env.action_space,
                env=env,
                device=device,
                training=training,
                trust_pickle=trust_pickle,
                **load_kwargs,
            )
            if getattr(model, "replay_buffer", None) is not None:
                if candidate["replay_buffer_path"] is not None:
                    load_replay_buffer(model, candidate["replay_buffer_path"], trust_pickle)
                else:
                    warn(f"warning: checkpoint {stem} has no replay buffer (only the newest is kept): it starts empty")
        except PickleRefusedError:
            raise
        except ValueError as exc:
            warn(f"warning: checkpoint {stem} of {str(run_dir)!r} is incomplete or damaged ({exc}); trying another")
            skipped.append(stem)
            continue
        if skipped:
            warn(f"warning: resuming from {stem}, the newest sound checkpoint (skipped {', '.join(skipped)})")
        return model, env, candidate, skipped
    raise ValueError(f"{str(run_dir)!r}: every checkpoint is damaged ({', '.join(skipped)})")


# --------------------------------------------------------------------------- restarting
def _entries(run_dir: Path) -> list[str]:
    return [p.name for p in run_dir.iterdir() if p.name not in LOCK_ENTRIES and not p.match(TEMP_GLOB)]


def restartable(run_dir: str | os.PathLike, normalizes: bool | None = None) -> bool:
    """Whether ``run_dir`` holds only what a run writes before its first sound checkpoint.

    ``normalizes`` (None: unknown) decides whether a checkpoint without statistics counts as sound.
    """
    folder = Path(run_dir)
    if not folder.is_dir() or any(name not in RESTARTABLE_ENTRIES for name in _entries(folder)):
        return False
    return not sound_checkpoints(folder, bool(normalizes), first_only=True)[0]


def clear_for_restart(run_dir: str | os.PathLike, keep: tuple[str, ...] = ()) -> list[str]:
    """Remove what a stranded run wrote (all :data:`RESTARTABLE_ENTRIES` but ``keep``); the names removed.

    Call with the folder's :class:`RunLock` held and after :func:`restartable` said yes.
    """
    folder = Path(run_dir)
    removed = []
    for name in _entries(folder):
        if name in keep or name not in RESTARTABLE_ENTRIES:
            continue
        path = folder / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
        removed.append(name)
    return removed


__all__ = [
    "DAGGER_LOG",
    "LOCK_NAME",
    "RunLock",
    "RunLockedError",
    "check_checkpoint",
    "check_free_for_train",
    "checkpoint_candidates",
    "clear_for_restart",
    "load_newest_sound_checkpoint",
    "locked_by_other",
    "read_latest_checkpoint",
    "restartable",
    "sound_checkpoints",
]
