"""The capture recipe's run folder: checkpoints, selection log, resume, residual sidecar, bad options."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from agents import capture_recipe
from agents.cli import main as cli_main
from baselines.cpc import CPC_DEFAULTS

ENV_ID = "SpaceCapture-Paper-Learn-v1"
ONE_UPDATE = capture_recipe.N_ENVS * capture_recipe.PPO_KWARGS["n_steps"]  # the smallest run that learns


def _rows(run_dir) -> list[dict[str, str]]:
    with open(run_dir / "selection.csv", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("residual, algo", [(False, "ppo"), (True, "ppo"), (False, "ppo_lstm")])
def test_run_folder_resume_and_evaluator(tmp_path, residual: bool, algo: str) -> None:
    from agents.residual import ResidualPolicy
    from agents.sb3_loading import load_sb3_policy

    run_dir = tmp_path / "run"
    args = ["recipe", "--env", ENV_ID, "--seed", "1", "--timesteps", str(ONE_UPDATE), "--select-every",
            str(ONE_UPDATE), "--select-episodes", "1", "--run-dir", str(run_dir), "--algo", algo]  # fmt: skip
    if residual:
        args += ["--residual-on", "cpc", "--residual-scale", "0.3"]
    assert cli_main(args) == 0
    for name in ("best", "latest"):
        for suffix in (".zip", ".json", "_vecnormalize.json"):
            assert (run_dir / f"{name}{suffix}").is_file()
    assert [int(r["timesteps"]) for r in _rows(run_dir)] == [ONE_UPDATE]
    sidecar = json.loads((run_dir / "best.json").read_text())
    assert sidecar["env_id"] == ENV_ID and sidecar["command"][:2] == ["spacecapture", "recipe"]
    assert sidecar["algo"] == algo
    pinned = {"expert": "cpc", "scale": 0.3, "switches": CPC_DEFAULTS}  # the expert as trained, every switch
    assert sidecar.get("residual") == (pinned if residual else None)

    with pytest.raises(SystemExit) as exc:  # a folder holding a run is never overwritten silently
        cli_main(args)
    assert exc.value.code == 2
    resumed = [*args, "--timesteps", str(2 * ONE_UPDATE), "--resume"]  # the last --timesteps wins
    assert cli_main(resumed) == 0
    assert [int(r["timesteps"]) for r in _rows(run_dir)] == [ONE_UPDATE, 2 * ONE_UPDATE]
    assert json.loads((run_dir / "state.json").read_text())["timesteps"] == 2 * ONE_UPDATE

    import gymnasium as gym

    env = gym.make(ENV_ID)
    policy = load_sb3_policy(run_dir / "best.zip", env)
    assert isinstance(policy, ResidualPolicy) == residual
    assert type(policy.model).__name__ == {"ppo": "PPO", "ppo_lstm": "RecurrentPPO"}[algo]
    obs, _ = env.reset(seed=7)
    _, state = policy.predict(obs, state=None, episode_start=np.ones(1, dtype=bool), deterministic=True)
    assert (state is not None) == (algo == "ppo_lstm")  # the evaluator carries a recurrent model's memory


@pytest.mark.parametrize(
    "bad",
    [["--seed", "-1"], ["--seed", "50"], ["--timesteps", "0"], ["--select-episodes", "0"],
     ["--residual-on", "cpc", "--residual-scale", "2"], ["--residual-on", "zero"], ["--env", "SpaceCapture-Paper-v1"]],
)  # fmt: skip
def test_bad_options_exit_2_naming_the_option(tmp_path, capsys, bad: list[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli_main(["recipe", "--run-dir", str(tmp_path / "run"), *bad])
    assert exc.value.code == 2
    assert bad[-2].lstrip("-").split("-")[0] in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_resume_without_a_run_is_refused(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        cli_main(["recipe", "--run-dir", str(tmp_path / "run"), "--resume"])
    assert exc.value.code == 2
    assert "state.json" in capsys.readouterr().err


def test_a_seed_reproduces_its_run(tmp_path) -> None:
    """The same command twice gives the same weights and selection log (what "reproduce a shipped model" rests on)."""
    import zipfile

    logs, weights = [], []
    for k in range(2):
        run_dir = tmp_path / f"run{k}"
        args = ["recipe", "--env", ENV_ID, "--seed", "3", "--timesteps", str(ONE_UPDATE), "--select-every",
                str(ONE_UPDATE), "--select-episodes", "1", "--run-dir", str(run_dir)]  # fmt: skip
        assert cli_main(args) == 0
        logs.append([{k: v for k, v in row.items() if k != "wall_s"} for row in _rows(run_dir)])
        with zipfile.ZipFile(run_dir / "latest.zip") as archive:
            weights.append(archive.read("policy.pth"))
    assert logs[0] == logs[1]
    assert weights[0] == weights[1]


def test_path_curriculum_and_body_observation_are_kept_on_resume(tmp_path, capsys) -> None:
    import gymnasium as gym

    from agents.sb3_loading import load_sb3_policy
    from spacecapture_env.curriculum import PATH_STAGES

    run_dir = tmp_path / "run"
    random_learn = "SpaceCapture-Random-Learn-v1"
    args = ["recipe", "--env", random_learn, "--seed", "2", "--timesteps", str(ONE_UPDATE),
            "--select-every", str(ONE_UPDATE), "--select-episodes", "1", "--run-dir", str(run_dir)]  # fmt: skip
    assert cli_main([*args, "--path-curriculum", "--obs-mode", "estimate_body"]) == 0
    saved = json.loads((run_dir / "state.json").read_text())["curriculum"]["stages"]
    assert [tuple(stage) for stage in saved] == list(PATH_STAGES)
    # Resumed without the flags: the run's own curriculum and observation, not the defaults.
    assert cli_main([*args, "--timesteps", str(2 * ONE_UPDATE), "--resume"]) == 0
    assert json.loads((run_dir / "state.json").read_text())["curriculum"]["stages"] == saved
    assert json.loads((run_dir / "latest.json").read_text())["obs_mode"] == "estimate_body"
    env = gym.make(random_learn, obs_mode="estimate_body")
    policy = load_sb3_policy(run_dir / "best.zip", env)  # the evaluator's loader, on the env it was trained in
    obs, _ = env.reset(seed=7)
    action, _ = policy.predict(obs, state=None, episode_start=np.ones(1, dtype=bool), deterministic=True)
    assert env.action_space.contains(np.asarray(action, dtype=np.float32).reshape(3))
    with pytest.raises(ValueError):  # the 19-entry estimate is not what it reads
        load_sb3_policy(run_dir / "best.zip", gym.make(random_learn))
    for bad in (["--env", ENV_ID], ["--residual-on", "cpc"]):  # Paper has no other paths; a residual has no curriculum
        with pytest.raises(SystemExit) as exc:
            cli_main([*args, "--run-dir", str(tmp_path / "other"), "--path-curriculum", *bad])
        assert exc.value.code == 2
        assert "--path-curriculum" in capsys.readouterr().err
