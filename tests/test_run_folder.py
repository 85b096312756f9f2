"""Runs never strand: restarts of checkpoint-less folders, one writer, checkpoint fallback, kills, temp files.

In-process trainings are 256-step PPO runs on 5 s episodes (a few seconds
each); the one test that kills real processes is the reliability smoke run.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from agents.cli import main
from agents.exit_cleanup import TerminatedError, sweep_temp_files, terminations_as_interrupts
from agents.run_folder import RunLock, RunLockedError, checkpoint_candidates, read_latest_checkpoint, restartable
from agents.train import Run

ENV_ID = "SpaceCapture-Paper-v1"
TINY = ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs.net_arch=[32,32]"]
EVERY = 128


def _args(run_dir: Path, timesteps: int = 256) -> list[str]:
    return [
        "train", "--algo", "ppo", "--env", ENV_ID, "--env-kwargs", json.dumps({"time_limit_s": 5.0}),
        "--timesteps", str(timesteps), "--n-envs", "2", "--set", *TINY, "--run-dir", str(run_dir),
        "--eval-every", str(EVERY), "--eval-episodes", "1", "--checkpoint-every", str(EVERY), "--no-progress",
    ]  # fmt: skip


def _eval_steps(run_dir: Path) -> list[int]:
    return [row["timesteps"] for row in json.loads((run_dir / "eval_log.json").read_text())["rows"]]


def _set_total(run_dir: Path, total: int) -> None:
    import yaml

    config = yaml.safe_load((run_dir / "config.yml").read_text())
    config["total_timesteps"] = total
    (run_dir / "config.yml").write_text(yaml.safe_dump(config))


class _Killed(BaseException):
    """Stands for SIGKILL in-process: nothing in the trainer catches it, nothing after it runs."""


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("finished") / "run"
    assert main(_args(run_dir)) == 0
    return run_dir


# --------------------------------------------------------------------------- stranded folders
def test_a_run_that_failed_before_its_first_checkpoint_restarts(tmp_path, monkeypatch, capsys):
    import agents.training_session as train_module  # where the session looks make_training_env up

    run_dir = tmp_path / "stranded"

    def broken(*args, **kwargs):
        raise _Killed

    monkeypatch.setattr(train_module, "make_training_env", broken)
    with pytest.raises(_Killed):
        main(_args(run_dir))
    monkeypatch.undo()
    assert (run_dir / "config.yml").is_file() and not checkpoint_candidates(run_dir)
    assert restartable(run_dir)
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)

    assert main(_args(run_dir)) == 0  # train into it
    assert "starting it over" in capsys.readouterr().out
    assert _eval_steps(run_dir) == [0, 128, 256]

    assert main(["train", "--resume", str(copy), "--no-progress"]) == 0  # or resume it
    assert "starting it over" in capsys.readouterr().out
    meta = json.loads((copy / "meta.json").read_text())
    assert meta["completed"] and len(meta["restarts"]) == 1 and _eval_steps(copy) == [0, 128, 256]


def test_train_still_refuses_a_folder_with_checkpoints_or_foreign_files(finished, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(_args(finished))
    assert "not empty" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SystemExit):
        main(_args(other))
    assert "not empty" in capsys.readouterr().err and (other / "notes.txt").read_text() == "mine"


# --------------------------------------------------------------------------- one writer
def test_one_writer_per_run_folder(tmp_path, finished):
    lock = RunLock(tmp_path / "r").acquire()
    try:
        with pytest.raises(RunLockedError, match=rf"pid {os.getpid()}"):
            RunLock(tmp_path / "r").acquire()
    finally:
        lock.release()
    RunLock(tmp_path / "r").acquire().release()  # free again once released


# --------------------------------------------------------------------------- damaged checkpoints
def test_resume_falls_back_past_a_damaged_latest_checkpoint(finished, tmp_path, capsys):
    run_dir = tmp_path / "damaged"
    shutil.copytree(finished, run_dir)
    _set_total(run_dir, 384)
    latest = run_dir / "checkpoints" / "step_0000000256.zip"
    latest.write_bytes(latest.read_bytes()[:1000])  # torn by a disk error
    (run_dir / "checkpoints" / "latest.json").write_text("{")  # and the pointer too
    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "step_0000000256" in err and "damaged" in err and "resuming from step_0000000128" in err
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["resumes"][-1]["from_timesteps"] == 128
    assert meta["resumes"][-1]["skipped_checkpoints"] == ["step_0000000256"]
    assert _eval_steps(run_dir) == [0, 128, 256, 384] and read_latest_checkpoint(run_dir)["timesteps"] == 384


def test_an_old_run_with_pickled_statistics_resumes_only_when_trusted(finished, tmp_path, capsys):
    import pickle

    from agents.normalization import apply_normalization, read_normalization
    from agents.train import make_training_env

    run_dir = tmp_path / "old"
    shutil.copytree(finished, run_dir)
    _set_total(run_dir, 384)
    venv, vecnorm = make_training_env(ENV_ID, {"time_limit_s": 5.0}, 2, 0, 4, {"norm_obs": True, "norm_reward": False})
    for stats in (run_dir / "checkpoints").glob("*_vecnormalize.json"):  # the format before this one
        apply_normalization(vecnorm, read_normalization(stats))
        stats.with_suffix(".pkl").write_bytes(pickle.dumps(vecnorm))
        stats.unlink()
    venv.close()
    before = {name: (run_dir / name).read_text() for name in ("meta.json", "command.txt")}
    with pytest.raises(SystemExit) as exc:
        main(["train", "--resume", str(run_dir), "--no-progress"])
    assert exc.value.code == 2 and "--trust-pickle" in capsys.readouterr().err
    assert {name: (run_dir / name).read_text() for name in before} == before  # refused before writing
    assert main(["train", "--resume", str(run_dir), "--no-progress", "--trust-pickle"]) == 0
    assert read_latest_checkpoint(run_dir)["vecnormalize"] == "step_0000000384_vecnormalize.json"


# --------------------------------------------------------------------------- evaluation points
def test_a_kill_right_after_a_checkpoint_loses_no_evaluation_point(tmp_path, monkeypatch):
    run_dir = tmp_path / "eval"
    original = Run.save_checkpoint

    def save_then_die(self, model, vecnorm):
        pointer = original(self, model, vecnorm)
        if pointer["timesteps"] == EVERY:
            raise _Killed  # the process dies the instant checkpoint 128 is complete
        return pointer

    monkeypatch.setattr(Run, "save_checkpoint", save_then_die)
    with pytest.raises(_Killed):
        main(_args(run_dir))
    monkeypatch.undo()
    assert read_latest_checkpoint(run_dir)["timesteps"] == EVERY
    assert _eval_steps(run_dir) == [0, 128]  # the evaluation of step 128 was written before its checkpoint
    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    assert _eval_steps(run_dir) == [0, 128, 256]


# --------------------------------------------------------------------------- temporary files
def test_leftover_temp_files_are_swept_at_the_next_start(finished, tmp_path):
    run_dir = tmp_path / "tmpfiles"
    shutil.copytree(finished, run_dir)
    _set_total(run_dir, 384)
    leftovers = [run_dir / ".meta.json.abc123.tmp", run_dir / "checkpoints" / ".step_0000000384.zip.x1.tmp"]
    for path in leftovers:
        path.write_bytes(b"half")
    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    assert not list(run_dir.rglob(".*.tmp"))


def test_figure_writes_sweep_stale_temp_files_only(tmp_path):
    from agents import plots

    stale, fresh, other = tmp_path / ".fig6.png.old.tmp", tmp_path / ".fig6.png.new.tmp", tmp_path / ".x.png.o.tmp"
    for path in (stale, fresh, other):
        path.write_bytes(b"half")
    old = time.time() - 600
    os.utime(stale, (old, old))
    os.utime(other, (old, old))
    fig, ax = plots._figure((2, 2))
    ax.plot([0, 1], [0, 1])
    plots.save_figure(fig, tmp_path / "fig6.png")
    assert not stale.exists() and fresh.exists() and other.exists()  # a writer in flight is left alone
    assert sorted(sweep_temp_files(tmp_path)) == sorted([fresh, other])  # with no age limit (a locked run folder)


def test_sigterm_becomes_an_interrupt_that_cleans_up():
    with terminations_as_interrupts():
        with pytest.raises(TerminatedError) as exc:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises first
    assert isinstance(exc.value, KeyboardInterrupt) and exc.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


# --------------------------------------------------------------------------- real kills
def test_reliability_kills_leave_every_folder_resumable(tmp_path):
    from agents.reliability import kill_runs, markdown_table

    summary = kill_runs(kills=1, seed=3, max_delay_s=6.0, workdir=tmp_path)
    assert summary["killed_while_running"] + summary["completed_before_kill"] == 1
    assert summary["failed_starts"] == 0 and summary["damaged_files"] == 0
    assert summary["not_resumable_after_kill"] == 0 and summary["lost_eval_points"] == 0
    assert summary["temp_files_after_resume"] == 0
    assert summary["folders"] >= 1 and summary["folders_resumed"] == summary["folders"]
    assert summary["files_checked"] > 0
    table = markdown_table(summary).splitlines()
    assert len(table) == 3 and table[0].startswith("| kills |") and table[2].startswith("| 1 |")
