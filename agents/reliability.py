"""Kill ``spacecapture train`` at random moments of tiny runs and check that every run folder resumes.

    python -m agents.reliability --kills 10 [--seed 0] [--max-delay S] [--workdir DIR] [--json FILE]

A first clean run (not killed) measures how long a tiny run writes its
folder, from taking the folder's lock to its exit.  Each folder then gets two
kills: its fresh ``spacecapture train`` and its ``--resume`` (a fresh
``train`` again if the first kill came before ``config.yml``) are each sent
SIGKILL a random time, uniform over that span (``--max-delay`` overrides it),
after the process took the folder's lock — before that it has written
nothing — so kills land in every writing phase: before the first checkpoint,
during checkpoints and evaluations, in a resume's loading, in the final
writes.  After each kill the folder is checked: every JSON, YAML, model zip,
statistics and replay-buffer file must parse whole (nothing half-written),
and the folder must hold a sound checkpoint or be restartable
(:mod:`agents.run_folder`).  A run that finishes before its kill counts as
completed.  At the end every folder is resumed to completion without a kill
and checked once more: the final model loads with the safe loader, the
evaluation log holds every due evaluation point, and no temporary file is
left.  Prints a markdown table of the counts (:func:`markdown_table`).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .exit_cleanup import TEMP_GLOB
from .run_folder import OWNER_NAME

REPO = Path(__file__).resolve().parents[1]
TINY_ENV = "SpaceCapture-Paper-v1"
TINY_ENV_KWARGS = {"time_limit_s": 5.0}  # 100-decision episodes
TINY_TIMESTEPS = 512
TINY_EVERY = 128  # checkpoint and evaluation period, env steps
TINY_SETTINGS = ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs.net_arch=[32,32]"]
DEFAULT_KILLS = 10
CALIBRATION_MARGIN = 1.1  # kill moments span the measured length of a clean run, and a little beyond
FINISH_TIMEOUT_S = 300.0
POLL_S = 0.01
KILLS_PER_FOLDER = 2  # each tiny run is killed once as a fresh run, then once during its resume


def _env_id() -> str:
    import spacecapture_env

    ids = list(getattr(spacecapture_env, "ENV_IDS", {}))
    return TINY_ENV if TINY_ENV in ids or not ids else next(i for i in ids if "Paper" in i)


def tiny_run_args(run_dir: Path) -> list[str]:
    """``spacecapture train`` arguments of the tiny PPO run killed here (two envs, checkpoints every 128 steps)."""
    return [
        "train", "--algo", "ppo", "--env", _env_id(), "--env-kwargs", json.dumps(TINY_ENV_KWARGS),
        "--timesteps", str(TINY_TIMESTEPS), "--n-envs", "2", "--set", *TINY_SETTINGS, "--run-dir", str(run_dir),
        "--eval-every", str(TINY_EVERY), "--eval-episodes", "1", "--checkpoint-every", str(TINY_EVERY),
        "--no-progress",
    ]  # fmt: skip


def _command(run_dir: Path) -> list[str]:
    args = ["train", "--resume", str(run_dir), "--no-progress"] if (run_dir / "config.yml").is_file() else None
    return [sys.executable, "-m", "agents.cli", *(args or tiny_run_args(run_dir))]


def _start(run_dir: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    return subprocess.Popen(
        _command(run_dir), cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )


def _lock_holder(run_dir: Path) -> int | None:
    """Pid in the folder's ``.owner.json`` (a killed holder's stays behind: compare it with the new pid)."""
    try:
        return int(json.loads((run_dir / OWNER_NAME).read_text(encoding="utf-8"))["pid"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def check_folder(run_dir: Path) -> dict[str, Any]:
    """Every file of ``run_dir`` parsed whole; ``{"files", "damaged": [...], "temp_files", "resumable"}``."""
    import numpy as np

    from .normalization import read_normalization
    from .run_folder import restartable, sound_checkpoints
    from .safe_load import read_model_data
    from .safe_yaml import load_yaml_file

    out: dict[str, Any] = {"files": 0, "damaged": [], "temp_files": 0, "resumable": True}
    if not run_dir.exists():
        return out  # killed before the folder was made: a fresh start
    for path in sorted(p for p in run_dir.rglob("*") if p.is_file()):
        if path.match(TEMP_GLOB):
            out["temp_files"] += 1
            continue
        if "tb" in path.relative_to(run_dir).parts or path.name == ".lock":
            continue  # TensorBoard event files are append-only logs; the lock file is empty by design
        out["files"] += 1
        try:
            if path.name.endswith("_vecnormalize.json"):
                read_normalization(path)
            elif path.suffix == ".json":
                json.loads(path.read_text(encoding="utf-8"))
            elif path.suffix == ".yml":
                load_yaml_file(path, str(path))
            elif path.suffix == ".zip":
                read_model_data(path)
            elif path.suffix == ".npz":
                with np.load(path, allow_pickle=False) as archive:
                    [archive[name] for name in archive.files]
        except (ValueError, OSError) as exc:
            out["damaged"].append(f"{path.relative_to(run_dir)}: {exc}")
    if (run_dir / "config.yml").is_file():
        out["resumable"] = bool(sound_checkpoints(run_dir, True)[0]) or restartable(run_dir, True)
    return out


def _missing_eval_points(run_dir: Path) -> list[int]:
    rows = json.loads((run_dir / "eval_log.json").read_text(encoding="utf-8"))["rows"]
    steps = [row["timesteps"] for row in rows]
    final = json.loads((run_dir / "model.json").read_text(encoding="utf-8"))["timesteps"]
    due = set(range(0, TINY_TIMESTEPS, TINY_EVERY)) | {final}
    return sorted(due - set(steps)) + sorted(s for s in set(steps) if steps.count(s) > 1)


def _finish(run_dir: Path) -> dict[str, Any]:
    """Resume ``run_dir`` to completion and check the result."""
    from .evaluate import load_policy, make_env

    proc = _start(run_dir)
    try:
        _, err = proc.communicate(timeout=FINISH_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    result = {"completed": proc.returncode == 0, "error": "" if proc.returncode == 0 else err[-2000:]}
    if proc.returncode == 0:
        env = make_env(_env_id(), TINY_ENV_KWARGS)
        try:
            load_policy(str(run_dir / "model.zip"), env)  # the safe loader, no trust flag
        finally:
            env.close()
        result["missing_eval_points"] = _missing_eval_points(run_dir)
        result["meta_completed"] = json.loads((run_dir / "meta.json").read_text(encoding="utf-8"))["completed"]
    result["check"] = check_folder(run_dir)
    return result


def _wait_for_lock(proc: subprocess.Popen, run_dir: Path) -> None:
    """Until ``proc`` holds ``run_dir``'s lock (or has ended): before that it has written nothing."""
    give_up = time.monotonic() + FINISH_TIMEOUT_S
    while proc.poll() is None and _lock_holder(run_dir) != proc.pid and time.monotonic() < give_up:
        time.sleep(POLL_S)


def _clean_run_s(root: Path) -> float:
    """Seconds a tiny run writes its folder, from taking the lock to its exit (it must complete)."""
    run_dir = root / "clean"
    proc = _start(run_dir)
    _wait_for_lock(proc, run_dir)
    start = time.monotonic()
    _, err = proc.communicate(timeout=FINISH_TIMEOUT_S)
    if proc.returncode != 0:
        raise RuntimeError(f"the clean reference run failed (exit {proc.returncode}): {err[-2000:]}")
    return time.monotonic() - start


def kill_runs(
    kills: int = DEFAULT_KILLS, seed: int = 0, max_delay_s: float | None = None, workdir: Path | None = None
) -> dict[str, Any]:
    """Kill tiny runs ``kills`` times at random moments, then finish and check every folder; the counts.

    ``max_delay_s`` None: measured by a clean run first (× :data:`CALIBRATION_MARGIN`).
    """
    if not isinstance(kills, int) or isinstance(kills, bool) or kills < 1:
        raise ValueError(f"kills must be an int ≥ 1, got {kills!r}")
    if max_delay_s is not None and (
        not isinstance(max_delay_s, (int, float)) or not 0 < max_delay_s <= FINISH_TIMEOUT_S
    ):
        raise ValueError(f"max_delay_s must be a number in (0, {FINISH_TIMEOUT_S:g}] s, got {max_delay_s!r}")
    rng = random.Random(seed)
    root = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="spacecapture-reliability-"))
    clean_s = None
    if max_delay_s is None:
        clean_s = _clean_run_s(root)
        max_delay_s = CALIBRATION_MARGIN * clean_s
    folders: list[Path] = []
    log = []
    for attempt in range(kills):
        if attempt % KILLS_PER_FOLDER == 0:
            folders.append(root / f"run-{len(folders) + 1}")
        run_dir = folders[-1]
        delay = rng.uniform(0.0, max_delay_s)
        proc = _start(run_dir)
        _wait_for_lock(proc, run_dir)
        deadline = time.monotonic() + delay
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(POLL_S)
        hit = proc.poll() is None
        if hit:
            proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate()
        check = check_folder(run_dir)
        log.append({"attempt": attempt, "delay_s": round(delay, 2), "killed": hit, "rc": proc.returncode, **check})
        if not hit and proc.returncode != 0:
            log[-1]["error"] = err[-2000:]
    finished = [_finish(f) for f in folders]
    return {
        "workdir": str(root),
        "clean_run_s": None if clean_s is None else round(clean_s, 1),
        "max_delay_s": round(max_delay_s, 1),
        "kills": kills,
        "killed_while_running": sum(entry["killed"] for entry in log),
        "completed_before_kill": sum(not entry["killed"] and entry["rc"] == 0 for entry in log),
        "failed_starts": sum(not entry["killed"] and entry["rc"] != 0 for entry in log),
        "folders": len(finished),
        "folders_resumed": sum(r["completed"] and r.get("meta_completed", False) for r in finished),
        "files_checked": sum(entry["files"] for entry in log) + sum(r["check"]["files"] for r in finished),
        "damaged_files": sum(len(entry["damaged"]) for entry in log)
        + sum(len(r["check"]["damaged"]) for r in finished),
        "not_resumable_after_kill": sum(not entry["resumable"] for entry in log),
        "temp_files_left_by_kills": sum(entry["temp_files"] for entry in log),
        "temp_files_after_resume": sum(r["check"]["temp_files"] for r in finished),
        "lost_eval_points": sum(len(r.get("missing_eval_points", [])) for r in finished),
        "log": log,
        "finished": finished,
    }


TABLE_COLUMNS = (
    ("kills", "kills"),
    ("killed_while_running", "killed while running"),
    ("folders", "run folders"),
    ("folders_resumed", "folders resumed to completion"),
    ("files_checked", "files checked"),
    ("damaged_files", "half-written files"),
    ("not_resumable_after_kill", "stranded folders"),
    ("lost_eval_points", "lost evaluation points"),
    ("temp_files_left_by_kills", "temp files left by SIGKILL"),
    ("temp_files_after_resume", "temp files after resume"),
)


def markdown_table(summary: dict[str, Any]) -> str:
    """The counts of :func:`kill_runs` as a one-row markdown table."""
    header = "| " + " | ".join(label for _, label in TABLE_COLUMNS) + " |"
    rule = "|" + "|".join("---:" for _ in TABLE_COLUMNS) + "|"
    row = "| " + " | ".join(str(summary[key]) for key, _ in TABLE_COLUMNS) + " |"
    return "\n".join([header, rule, row])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.reliability``: exit status 0 when every folder survived every kill."""
    parser = argparse.ArgumentParser(prog="python -m agents.reliability", description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=DEFAULT_KILLS, help=f"kills in all (default {DEFAULT_KILLS})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random kill moments (default 0)")
    parser.add_argument(
        "--max-delay", type=float, default=None, help="kill within this many s of a start (default: a clean run's time)"
    )
    parser.add_argument("--workdir", type=Path, default=None, help="where the run folders go (default: a temp dir)")
    parser.add_argument("--json", type=Path, default=None, help="also write the full summary here")
    args = parser.parse_args(argv)
    try:
        summary = kill_runs(args.kills, args.seed, args.max_delay, args.workdir)
    except ValueError as exc:
        parser.error(str(exc))
    print(markdown_table(summary))
    span = f"kill moments uniform in [0, {summary['max_delay_s']}] s after each process took the run's lock"
    if summary["clean_run_s"] is not None:
        span += f" (a clean tiny run held it {summary['clean_run_s']} s)"
    print(f"\n{span}; run folders under {summary['workdir']}")
    if args.json is not None:
        from spacecapture_env.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(summary, indent=1) + "\n")
    bad = (
        summary["damaged_files"]
        + summary["not_resumable_after_kill"]
        + summary["lost_eval_points"]
        + summary["temp_files_after_resume"]
        + summary["failed_starts"]
        + (summary["folders"] - summary["folders_resumed"])
    )
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
