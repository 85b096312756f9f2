"""A run's records: one job, what a run folder says about itself and the files it is written as.

Run directory names (:func:`default_run_dir`), the machine/version/git record
of ``meta.json`` (:func:`run_metadata`, :func:`git_state`), the YAML/JSON text
of ``config.yml``/``meta.json``, and :func:`write_model` — a model with its
statistics and evaluator sidecar, each file written atomically.
"""

from __future__ import annotations

import datetime
import io
import json
import os
import platform
import re
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from spacecapture_env.io import atomic_write_bytes, atomic_write_text


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def env_short_name(env_id: str) -> str:
    """``SpaceCapture-CaseB-v1`` → ``CaseB`` (for run directory names)."""
    name = re.sub(r"-v\d+$", "", re.sub(r"^SpaceCapture-?", "", env_id))
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", name)
    return name or "SpaceCapture"


def default_run_dir(algo: str, env_id: str, seed: int, root: str | os.PathLike = "runs") -> Path:
    """``runs/<algo>-<env short name>-s<seed>-<YYYYmmdd-HHMMSS>`` (a ``-2``, ``-3`` … suffix if taken)."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{algo}-{env_short_name(env_id)}-s{seed}-{stamp}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def git_state(folder: str | os.PathLike | None = None) -> tuple[str | None, bool | None]:
    """(commit of ``git rev-parse HEAD``, whether tracked files differ from it) or (None, None) without git."""
    cwd = Path(folder) if folder is not None else Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None, None
    return (commit or None), bool(dirty)


def run_metadata() -> dict[str, Any]:
    """Versions (package, python, torch, SB3, gymnasium, numpy), git commit, machine and start time."""
    import gymnasium
    import stable_baselines3
    import torch

    import spacecapture_env

    commit, dirty = git_state()
    return {
        "package": "spacecapture",
        "version": spacecapture_env.__version__,
        "git_commit": commit,
        "git_dirty": dirty,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "hostname": platform.node(),
        },
        "start_time": _now(),
    }


def _yaml_text(data: Any) -> str:
    import yaml

    class PlainDumper(yaml.SafeDumper):
        def ignore_aliases(self, data: Any) -> bool:  # no &id001 anchors: the file is read by people too
            return True

    return yaml.dump(data, Dumper=PlainDumper, sort_keys=False, allow_unicode=True)


def _json_text(data: Any) -> str:
    from .eval_report import to_jsonable

    return json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n"


def _model_bytes(model: Any) -> bytes:
    # SB3's save(path) writes the file in place; saving into memory lets atomic_write_bytes rename it whole.
    buffer = io.BytesIO()
    model.save(buffer)
    return buffer.getvalue()


def write_model(model: Any, vecnorm: Any, zip_path: Path, sidecar: Mapping[str, Any]) -> dict[str, str | None]:
    """Write ``<zip>``, ``<zip>_vecnormalize.json`` (if normalizing) and the ``<zip>.json`` sidecar, each atomically.

    The statistics are plain JSON (:mod:`agents.normalization`), never a
    pickle.  Returns the file names written ({"model", "vecnormalize", "sidecar"}).
    """
    from .normalization import normalization_text, stats_paths
    from .sb3_loading import sidecar_paths

    json_path = sidecar_paths(zip_path)[0]
    norm_path, old_pickle = stats_paths(zip_path)
    atomic_write_bytes(zip_path, _model_bytes(model))
    norm_name = None
    if vecnorm is not None:
        atomic_write_text(norm_path, normalization_text(vecnorm))
        norm_name = norm_path.name
    elif norm_path.exists():
        norm_path.unlink()  # a stale one would be applied by the evaluator
    old_pickle.unlink(missing_ok=True)  # an old-format file beside a new model would be refused or misapplied
    atomic_write_text(json_path, _json_text(dict(sidecar)))
    return {"model": zip_path.name, "vecnormalize": norm_name, "sidecar": json_path.name}
