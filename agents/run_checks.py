"""Checks made before an evaluation or benchmark starts, so that a run never fails at its end.

* :func:`check_output_file` / :func:`check_output_dir` — ``--json``,
  ``--plot``, ``--video``, ``--out`` can be written: the path is not of the
  wrong kind and its nearest existing folder is writable.  Nothing is created.
* :func:`check_video_path` — ``.gif`` or ``.mp4``, and for ``.mp4`` an
  installed ffmpeg backend (``imageio-ffmpeg``, in the render extra): never a
  GIF written under an ``.mp4`` name.
* :func:`set_torch_threads` — torch's intra-op threads for evaluation: a
  policy's forward pass on one observation is far too small to gain from
  threads, and torch's default of one per core makes every call pay to
  wake them (see the README's measured speed-up).
* :data:`TRAIN_INSTALL_HINT` — the install command for learned agents, from
  a checkout (the package is not on an index).

Whether a saved model is scored on the env id its sidecar names is checked by
:func:`agents.evaluate.check_model_env`, beside the evaluator's other argument
checks: it reads the model's sidecar, and the model loaders import this module
(for the install hint), so this one must not import them.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

# Words only: which wheel index serves torch's CPU build is the user's to look up (PyTorch's install page).
TRAIN_INSTALL_HINT = (
    "install the train extra from the checkout: first torch's CPU build (pip install torch, with PyTorch's CPU "
    'wheel index as --index-url, see PyTorch\'s install page), then pip install -e ".[train]"'
)
VIDEO_SUFFIXES = (".gif", ".mp4")
MAX_TORCH_THREADS = 1024
DEFAULT_EVAL_TORCH_THREADS = 1


def _nearest_existing(path: Path) -> Path:
    probe = path.absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def _check_writable_under(path: Path, what: str) -> None:
    # The folder the file goes in (an existing file is overwritten by rename, so its folder is what matters).
    base = _nearest_existing(path.parent)
    if not base.is_dir():
        raise ValueError(f"{what} {str(path)!r}: {str(base)!r} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {str(path)!r}: the folder {str(base)!r} is not writable")


def check_output_file(path: Any, what: str) -> Path:
    """``path`` as a ``Path`` if a file can be written there; ``ValueError`` naming ``what`` (e.g. ``--json``)."""
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise TypeError(f"{what} must be a file path, got {path!r}")
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"{what} {str(target)!r} is a folder; give a file name")
    if target.exists() and not os.access(target, os.W_OK):
        raise ValueError(f"{what} {str(target)!r} exists and is not writable")
    _check_writable_under(target, what)
    return target


def check_output_dir(path: Any, what: str) -> Path:
    """``path`` as a ``Path`` if it is (or can be made) a writable folder; ``ValueError`` naming ``what``."""
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise TypeError(f"{what} must be a folder path, got {path!r}")
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise ValueError(f"{what} {str(target)!r} is a file, not a folder")
    if target.is_dir():
        if not os.access(target, os.W_OK | os.X_OK):
            raise ValueError(f"{what} {str(target)!r} is not writable")
        return target
    _check_writable_under(target, what)
    return target


def check_video_path(path: Any) -> Path:
    """``path`` if it ends in .gif, or in .mp4 with an ffmpeg backend installed; ``ValueError`` otherwise."""
    target = check_output_file(path, "--video")
    suffix = target.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"--video must end in one of {list(VIDEO_SUFFIXES)}, got {str(target)!r}")
    if suffix == ".mp4":
        from .plots import ffmpeg_available

        if not ffmpeg_available():
            raise ValueError(
                f"--video {str(target)!r}: writing MP4 needs an ffmpeg backend for imageio: pip install imageio-ffmpeg "
                '(part of the render extra: pip install -e ".[render]"), or write a .gif'
            )
    return target


def set_torch_threads(threads: Any) -> None:
    """``torch.set_num_threads(threads)`` if torch is installed; ``ValueError`` unless 1 ≤ threads ≤ 1024."""
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= MAX_TORCH_THREADS:
        raise ValueError(f"--torch-threads must be an int in [1, {MAX_TORCH_THREADS}], got {threads!r}")
    try:
        import torch
    except ImportError:
        return  # scripted policies only: nothing to set
    torch.set_num_threads(threads)


__all__ = [
    "DEFAULT_EVAL_TORCH_THREADS",
    "TRAIN_INSTALL_HINT",
    "check_output_dir",
    "check_output_file",
    "check_video_path",
    "set_torch_threads",
]
