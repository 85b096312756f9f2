"""Friction fixes (issue 8, item 5): one owner of the time limit, env-id mismatches, torch threads, install hints,
video formats, output paths checked up front, untracked defaults."""

import json
import shutil
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env
from agents import plots
from agents.cli import DEFAULT_BENCHMARK_OUT, build_parser, main
from agents.evaluate import check_model_env, evaluate, make_env
from agents.run_checks import (
    TRAIN_INSTALL_HINT,
    check_output_dir,
    check_output_file,
    check_video_path,
    set_torch_threads,
)
from agents.time_limit import episode_steps, with_time_limit

REPO = Path(__file__).resolve().parents[1]
RECIPE = REPO / "agents" / "pretrained" / "ppo-recipe-Paper-Learn.zip"  # the shipped model
UNREGISTERED_LIMIT_ID = "SpaceCapture-TestOwnLimit-v1"
LONGER_S = 130.0  # beyond SpaceCapture-v1's registered 120 s
RATE_HZ = spacecapture_env.DECISION_RATE_HZ


def _run_to_end(env) -> tuple[int, dict]:
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        steps += 1
        if terminated or truncated:
            return steps, info


# --------------------------------------------------------------------------- (a) one owner of the time limit
def test_the_evaluators_env_runs_to_its_own_time_limit():
    env = make_env("SpaceCapture-v1", {"time_limit_s": LONGER_S})
    try:
        steps, info = _run_to_end(env)
        assert steps == episode_steps(env) == round(LONGER_S * RATE_HZ) and info["t"] == pytest.approx(LONGER_S)
    finally:
        env.close()


@pytest.fixture
def id_without_registered_limit():
    """A SpaceCapture id registered as the fix proposes: no max_episode_steps, the env's time_limit_s owns it."""
    gym.register(UNREGISTERED_LIMIT_ID, entry_point=spacecapture_env.ENTRY_POINT, kwargs={"time_limit_s": 120.0})
    yield UNREGISTERED_LIMIT_ID
    del gym.envs.registry[UNREGISTERED_LIMIT_ID]


def test_without_a_registered_limit_time_limit_s_is_the_one_owner(id_without_registered_limit):
    env = gym.make(id_without_registered_limit, time_limit_s=LONGER_S)
    try:
        assert env.spec.max_episode_steps is None
        steps, info = _run_to_end(env)
        assert steps == round(LONGER_S * RATE_HZ) and info["t"] == pytest.approx(LONGER_S)
    finally:
        env.close()
    # The agents' code reads the length from the env, not the spec: the evaluator, its report and SB3 all work.
    env = make_env(id_without_registered_limit, {"time_limit_s": 2.0})
    assert env.spec.max_episode_steps is None and episode_steps(env) == round(2.0 * RATE_HZ)
    env.close()
    report = evaluate(id_without_registered_limit, "zero", 1, env_kwargs={"time_limit_s": 2.0}, progress=False)
    assert report["max_episode_steps"] == report["per_episode"][0]["steps"] == round(2.0 * RATE_HZ)


LIMITED_ID = "SpaceCaptureTest-RegisteredLimit-v1"


def test_with_time_limit_matches_a_registered_limit_to_time_limit_s_and_names_bad_fields():
    # The project's ids register no TimeLimit: nothing to add.
    assert "max_episode_steps" not in with_time_limit("SpaceCapture-v1", {"time_limit_s": 10.0})
    # A user's registration with one gets a matching limit at the id's own decision rate.
    if LIMITED_ID not in gym.envs.registry:
        gym.register(
            LIMITED_ID,
            entry_point=spacecapture_env.ENTRY_POINT,
            kwargs={"time_limit_s": 120.0, "decision_rate_hz": 5.0},
            max_episode_steps=600,
        )
    assert with_time_limit(LIMITED_ID, {"time_limit_s": 10.0})["max_episode_steps"] == 50
    assert with_time_limit(LIMITED_ID, {"time_limit_s": 10.0, "decision_rate_hz": 20.0})["max_episode_steps"] == 200
    assert with_time_limit(LIMITED_ID, {"time_limit_s": 10.0, "max_episode_steps": 7})["max_episode_steps"] == 7
    with pytest.raises(ValueError, match="time_limit_s and decision_rate_hz must be numbers"):
        with_time_limit(LIMITED_ID, {"time_limit_s": "ten"})


# --------------------------------------------------------------------------- (b) env mismatch
def _model_trained_on(folder: Path, env_id: str) -> str:
    """The shipped model copied under ``folder`` with a sidecar naming ``env_id`` (a v0 id: as if trained on v0)."""
    model = folder / "old.zip"
    shutil.copyfile(RECIPE, model)
    shutil.copyfile(RECIPE.with_name(RECIPE.stem + "_vecnormalize.json"), folder / "old_vecnormalize.json")
    sidecar = json.loads(RECIPE.with_suffix(".json").read_text())
    model.with_suffix(".json").write_text(json.dumps({**sidecar, "env_id": env_id}))
    return str(model)


def test_a_v0_model_on_a_v1_env_needs_allow_env_mismatch(tmp_path, capsys):
    old = _model_trained_on(tmp_path, "SpaceCapture-Paper-Learn-v0")
    with pytest.raises(ValueError, match=r"no longer registered \(its current version is .*-v1\).*--allow-env-mis"):
        check_model_env(old, "SpaceCapture-Paper-Learn-v1")
    assert "trained on" in check_model_env(old, "SpaceCapture-Paper-Learn-v1", allow_mismatch=True)
    assert check_model_env("cpc", "SpaceCapture-Paper-v1") is None
    with pytest.raises(TypeError, match="allow_env_mismatch"):
        check_model_env(old, "SpaceCapture-Paper-Learn-v1", allow_mismatch="yes")
    args = ["evaluate", "--policy", old, "--env", "SpaceCapture-Paper-Learn-v1", "--episodes", "1",
            "--env-kwargs", '{"time_limit_s": 1.0}', "--no-progress"]  # fmt: skip
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2 and "--allow-env-mismatch" in capsys.readouterr().err
    assert main([*args, "--allow-env-mismatch"]) == 0
    assert "note: model" in capsys.readouterr().err


def test_a_model_on_another_registered_env_names_both(tmp_path):
    model = tmp_path / "m.zip"
    model.write_bytes(b"")
    model.with_suffix(".json").write_text(json.dumps({"algo": "ppo", "env_id": "SpaceCapture-CaseA-v1"}))
    with pytest.raises(ValueError, match="trained on SpaceCapture-CaseA-v1, evaluated on SpaceCapture-CaseB-v1"):
        check_model_env(str(model), "SpaceCapture-CaseB-v1")
    assert check_model_env(str(model), "SpaceCapture-CaseA-v1") is None


# --------------------------------------------------------------------------- (c) torch threads
def test_torch_threads_are_set_for_evaluation(capsys):
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    try:
        set_torch_threads(1)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    for bad in (0, 2.5, True, 10**6):
        with pytest.raises(ValueError, match="--torch-threads"):
            set_torch_threads(bad)
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--torch-threads", "0"])
    assert exc.value.code == 2 and "--torch-threads" in capsys.readouterr().err


# --------------------------------------------------------------------------- (d) install hints
def test_install_hints_name_commands_that_work(monkeypatch, capsys, tmp_path):
    import agents.train_cli as train_module

    assert 'pip install -e ".[train]"' in TRAIN_INSTALL_HINT and "spacecapture[" not in TRAIN_INSTALL_HINT
    assert "CPU" in TRAIN_INSTALL_HINT and "://" not in TRAIN_INSTALL_HINT  # described in words, no index address
    monkeypatch.setattr(train_module, "TRAIN_MODULES", ("yaml", "no_such_module_for_this_test"))
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--timesteps", "64", "--run-dir", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "no_such_module_for_this_test" in err and 'pip install -e ".[train]"' in err
    assert "Traceback" not in err and not (tmp_path / "r").exists()


# --------------------------------------------------------------------------- (e) video formats
def test_video_suffixes_and_mp4_backend_are_checked_up_front(tmp_path, monkeypatch):
    assert check_video_path(tmp_path / "a.gif") == tmp_path / "a.gif"
    with pytest.raises(ValueError, match=r"\.gif"):
        check_video_path(tmp_path / "a.avi")
    monkeypatch.setattr(plots, "ffmpeg_available", lambda: False)
    with pytest.raises(ValueError, match="imageio-ffmpeg"):
        check_video_path(tmp_path / "a.mp4")


# --------------------------------------------------------------------------- (f) output paths
def test_output_paths_are_checked_before_the_run(tmp_path, capsys):
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        check_output_file(a_file / "report.json", "--json")
    with pytest.raises(ValueError, match="is a folder"):
        check_output_file(tmp_path, "--json")
    with pytest.raises(ValueError, match=r"--plot.*is a file"):
        check_output_dir(a_file, "--plot")
    with pytest.raises(TypeError, match="--out"):
        check_output_dir(None, "--out")
    assert check_output_dir(tmp_path / "new" / "deeper", "--plot") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    # An existing report is overwritten (atomically, by the writer), not refused: re-running a command must work.
    assert check_output_file(a_file, "--json") == a_file
    # The CLI refuses before any episode: a 100-episode run would otherwise fail only at its end.
    for extra in (["--json", str(a_file / "r.json")], ["--plot", str(a_file)], ["--video", str(a_file / "v.gif")]):
        with pytest.raises(SystemExit) as exc:
            main(["evaluate", "--policy", "zero", "--episodes", "1000", "--no-progress", *extra])
        assert exc.value.code == 2 and str(a_file) in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["benchmark", "--episodes", "1", "--out", str(a_file)])
    assert exc.value.code == 2 and "--out" in capsys.readouterr().err


def test_an_unwritable_folder_is_refused(tmp_path, monkeypatch):
    import agents.run_checks as run_checks

    # Simulated: these tests may run as root, for whom every folder is writable.
    monkeypatch.setattr(run_checks.os, "access", lambda path, mode: False)
    with pytest.raises(ValueError, match="not writable"):
        check_output_file(tmp_path / "r.json", "--json")
    with pytest.raises(ValueError, match="not writable"):
        check_output_dir(tmp_path, "--plot")


# --------------------------------------------------------------------------- (g) untracked defaults
def test_benchmark_writes_outside_tracked_files_by_default():
    _, subparsers = build_parser()
    out = subparsers["benchmark"].parse_args([]).out
    assert out == DEFAULT_BENCHMARK_OUT and not Path(out).is_relative_to("results")
    ignored = subprocess.run(["git", "check-ignore", "-q", f"{out}/benchmark.json"], cwd=REPO, check=False)
    if ignored.returncode == 128:
        pytest.skip("not a git checkout")
    assert ignored.returncode == 0  # git-ignored: a default run never overwrites a tracked file
