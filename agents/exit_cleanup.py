"""Leaving no temporary files behind, whatever ends the process.

:func:`spacecapture_env.io.atomic_write_bytes` writes ``.<name>.<random>.tmp``
beside its target and removes it on any Python exception.  Two exits bypass
that: SIGTERM/SIGHUP, whose default action ends the process without running
Python code, and SIGKILL, which nothing can intercept.

* :func:`terminations_as_interrupts` turns SIGTERM and SIGHUP into
  ``KeyboardInterrupt`` for the duration of a command, so the atomic writers'
  cleanup (and training's interrupt checkpoint) runs as for Ctrl-C.
* :func:`sweep_temp_files` removes leftovers of a killed writer: in a run
  folder held under its lock every ``.*.tmp`` is stale; elsewhere (figure
  folders) only those older than :data:`STALE_TEMP_AGE_S`, so a concurrent
  writer's file in flight is left alone.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType

TEMP_GLOB = ".*.tmp"  # atomic_write_bytes' temporary names: ".<target name>.<random>.tmp"
STALE_TEMP_AGE_S = 60.0  # an atomic write of an in-memory buffer takes well under a second
TERMINATION_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


class TerminatedError(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived; a ``KeyboardInterrupt`` so every interrupt handler treats it alike."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"terminated by signal {signal.Signals(signum).name}")
        self.signum = signum


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise TerminatedError(signum)


@contextlib.contextmanager
def terminations_as_interrupts() -> Iterator[None]:
    """Within the block, SIGTERM/SIGHUP raise :class:`TerminatedError` (main thread only; else a no-op)."""
    previous = {}
    try:
        for signum in TERMINATION_SIGNALS:
            previous[signum] = signal.signal(signum, _raise_terminated)
    except ValueError:  # not the main thread: signal handlers cannot be set, keep the defaults
        pass
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def sweep_temp_files(
    folder: str | os.PathLike,
    recursive: bool = True,
    min_age_s: float = 0.0,
    target_names: tuple[str, ...] | None = None,
) -> list[Path]:
    """Delete ``.*.tmp`` files under ``folder`` older than ``min_age_s``; returns those removed.

    ``target_names`` limits the sweep to the temporaries of those file names
    (``.fig6.png.<random>.tmp`` for ``fig6.png``).
    """
    root = Path(folder)
    if not root.is_dir():
        return []
    pattern = f"**/{TEMP_GLOB}" if recursive else TEMP_GLOB
    now = time.time()
    removed = []
    for path in root.glob(pattern):
        if target_names is not None and not any(path.name.startswith(f".{name}.") for name in target_names):
            continue
        try:
            if path.is_file() and now - path.stat().st_mtime >= min_age_s:
                path.unlink()
                removed.append(path)
        except FileNotFoundError:  # its writer finished (renamed it) meanwhile
            continue
    return removed


__all__ = ["STALE_TEMP_AGE_S", "TerminatedError", "sweep_temp_files", "terminations_as_interrupts"]
