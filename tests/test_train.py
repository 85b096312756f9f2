"""``spacecapture train``: runs, checkpoints, resume, hyper-parameter validation and behaviour cloning (fast).

Every training here is a few hundred steps on 5 s episodes of the paper scenario
(100 decisions) with small networks; the whole file takes well under a minute.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from agents.algorithms import ALGORITHMS, BEHAVIOUR_CLONING, OFF_POLICY, algorithm_class
from agents.bc import collect_demonstrations, demonstration_seeds, pretrain
from agents.cli import main
from agents.evaluate import EVALUATION_SEED_BASE, evaluate, load_policy, make_env
from agents.train import (
    ALGOS,
    apply_overrides,
    check_training_seed,
    default_hyperparams_path,
    load_hyperparams,
    make_training_env,
    model_kwargs,
    parse_overrides,
    read_latest_checkpoint,
    validate_hyperparams,
    write_model,
)

REPO = Path(__file__).resolve().parents[1]
ENV_ID = "SpaceCapture-Paper-v1"
SHORT = {"time_limit_s": 5.0}  # 100 decisions at 20 Hz; the evaluator sets max_episode_steps from it
SHORT_JSON = json.dumps(SHORT)
TINY = {
    "ppo": ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs.net_arch=[32,32]"],
    "sac": ["learning_starts=64", "batch_size=32", "buffer_size=2000", "policy_kwargs.net_arch=[32,32]"],
    "td3": ["learning_starts=64", "batch_size=32", "buffer_size=2000", "policy_kwargs.net_arch=[32,32]"],
    "tqc": ["learning_starts=64", "batch_size=32", "buffer_size=2000", "policy_kwargs.net_arch=[32,32]",
            "policy_kwargs.n_quantiles=5", "top_quantiles_to_drop_per_net=1"],
    "ppo_lstm": ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs.net_arch=[32,32]",
                 "policy_kwargs.lstm_hidden_size=16"],
}  # fmt: skip
CONTRIB = tuple(algo for algo in ALGOS if ALGORITHMS[algo].package == "sb3_contrib")  # tqc, ppo_lstm
RUN_FILES = ("config.yml", "command.txt", "meta.json", "eval_log.csv", "eval_log.json", "model.zip", "model.json")


def _train_args(algo: str, run_dir: Path, timesteps: int = 256, *extra: str) -> list[str]:
    return [
        "train", "--algo", algo, "--env", ENV_ID, "--env-kwargs", SHORT_JSON, "--timesteps", str(timesteps),
        "--n-envs", "2" if algo == "ppo" else "1", "--set", *TINY[algo], "--run-dir", str(run_dir),
        "--eval-every", "128", "--eval-episodes", "1", "--checkpoint-every", "128", "--no-progress", *extra,
    ]  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One finished 256-step run per algorithm, through the CLI entry point."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for algo in ALGOS:
        run_dir = root / algo
        assert main(_train_args(algo, run_dir)) == 0
        out[algo] = run_dir
    return out


# --------------------------------------------------------------------------- smoke runs
@pytest.mark.parametrize("algo", ALGOS)
def test_smoke_run_writes_the_run_directory(runs, algo):
    run_dir = runs[algo]
    defaults = load_hyperparams(default_hyperparams_path(algo), algo, ENV_ID)
    for name in RUN_FILES:
        assert (run_dir / name).is_file(), name
    # The defaults normalize observations on-policy only (rl_zoo3 cannot stack normalized frames off-policy).
    normalized = defaults["normalize"] is not False
    assert (run_dir / "model_vecnormalize.json").is_file() == normalized == (algo not in OFF_POLICY)
    assert not list(run_dir.rglob("*.pkl"))  # nothing a run writes is a pickle
    assert any((run_dir / "tb").rglob("events.out.tfevents.*"))
    sidecar = json.loads((run_dir / "model.json").read_text())
    assert sidecar["algo"] == algo and sidecar["env_id"] == ENV_ID
    assert sidecar["frame_stack"] == defaults.get("frame_stack", 1) == (1 if ALGORITHMS[algo].recurrent else 4)
    assert sidecar["timesteps"] >= 256 and sidecar["seed"] == 0 and sidecar["command"][:2] == ["spacecapture", "train"]

    pointer = read_latest_checkpoint(run_dir)
    assert pointer["timesteps"] == sidecar["timesteps"]
    steps = sorted(int(p.stem.split("_")[1]) for p in (run_dir / "checkpoints").glob("step_*.zip"))
    assert steps[0] == 0 and 128 in steps and steps[-1] == pointer["timesteps"]
    assert (pointer["replay_buffer"] is not None) == (algo in OFF_POLICY)
    assert len(list((run_dir / "checkpoints").glob("*_replay_buffer.npz"))) == (1 if algo in OFF_POLICY else 0)
    assert not list(run_dir.rglob("*.tmp"))  # every atomic write finished

    meta = json.loads((run_dir / "meta.json").read_text())
    for key in ("version", "git_commit", "python", "torch", "stable_baselines3", "machine", "start_time"):
        assert key in meta
    assert meta["machine"]["cpu_count"] >= 1 and meta["completed"] is True and meta["bc_demos"] == 0

    import yaml

    config = yaml.safe_load((run_dir / "config.yml").read_text())
    assert config["algo"] == algo and config["total_timesteps"] == 256 and config["cli_args"]["env"] == ENV_ID
    assert config["hyperparams"]["policy_kwargs"]["net_arch"] == [32, 32]
    assert "--algo" in (run_dir / "command.txt").read_text()

    lines = (run_dir / "eval_log.csv").read_text().splitlines()
    assert lines[0].startswith("timesteps,time,episodes,success_rate,mean_return,mean_time_to_capture_s")
    assert [int(line.split(",")[0]) for line in lines[1:]] == [0, 128, sidecar["timesteps"]]


def test_learned_model_and_expert_share_the_evaluator(runs):
    learned = evaluate(ENV_ID, str(runs["ppo"] / "model.zip"), 1, seed=1, env_kwargs=SHORT, progress=False)
    expert = evaluate(ENV_ID, "cpc", 1, seed=1, env_kwargs=SHORT, progress=False)
    assert learned["aggregate"].keys() == expert["aggregate"].keys()
    assert learned["per_episode"][0].keys() == expert["per_episode"][0].keys()
    assert learned["seeds"] == expert["seeds"]
    assert learned["policy_details"]["kind"] == "sb3" and learned["policy_details"]["vecnormalize"]
    # The last in-training evaluation (seed block 1, 1 episode, in-memory model) is the evaluator's own result.
    row = json.loads((runs["ppo"] / "eval_log.json").read_text())["rows"][-1]
    assert row["success_rate"] == learned["aggregate"]["success_rate"]["mean"]
    assert row["mean_return"] == pytest.approx(learned["aggregate"]["episode_return"]["mean"], rel=0, abs=1e-12)


# --------------------------------------------------------------------------- save / load
@pytest.mark.parametrize("algo", ALGOS)
def test_save_load_round_trip_gives_the_same_actions(tmp_path, algo):
    cls = algorithm_class(algo)
    params = load_hyperparams(default_hyperparams_path(algo), algo, ENV_ID)
    params = apply_overrides(params, parse_overrides(TINY[algo]), algo)
    frame_stack = 3
    venv, vecnorm = make_training_env(ENV_ID, SHORT, 1, 7, frame_stack, {"norm_obs": True, "norm_reward": False})
    model = cls(params["policy"], venv, seed=7, device="cpu", **model_kwargs(params, algo, 3))
    model.learn(128)  # moves the weights and the normalization statistics away from their start
    path = tmp_path / "model.zip"
    write_model(model, vecnorm, path, {"algo": algo, "frame_stack": frame_stack})

    vecnorm.training = False
    env = make_env(ENV_ID, SHORT)
    loaded = load_policy(str(path), env)
    env.close()
    assert loaded.frame_stack == frame_stack and loaded.normalized
    obs = venv.reset()
    starts = np.ones(1, dtype=bool)
    state = loaded_state = None  # a recurrent model's LSTM state, carried on both sides
    for _ in range(30):
        raw_frame = vecnorm.get_original_obs()[0, -12:]  # the newest unnormalized frame of env 0
        expected, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        prepared = loaded.prepare(raw_frame, starts)  # the adapter's own stacking and normalization
        np.testing.assert_allclose(prepared, obs[0], rtol=0, atol=1e-6)
        got, loaded_state = loaded.model.predict(prepared, state=loaded_state, episode_start=starts, deterministic=True)
        np.testing.assert_allclose(got, expected[0], rtol=0, atol=1e-6)
        obs, _, dones, _ = venv.step(expected)
        starts = dones.copy()
    venv.close()


# --------------------------------------------------------------------------- hyper-parameters
def test_default_hyperparameters_load_and_match_the_brief():
    ppo = load_hyperparams(default_hyperparams_path("ppo"), "ppo", "SpaceCapture-CaseB-v1")
    assert (ppo["n_envs"], ppo["n_steps"], ppo["batch_size"], ppo["learning_rate"]) == (4, 1024, 256, 3e-4)
    assert ppo["ent_coef"] == 0.0 and ppo["policy_kwargs"]["log_std_init"] == -1.0 and ppo["frame_stack"] == 4
    assert ppo["normalize"] == {"norm_obs": True, "norm_reward": False} and 0.995 <= ppo["gamma"] <= 0.999
    sac = load_hyperparams(default_hyperparams_path("sac"), "sac", "SpaceCapture-CaseB-v1")
    assert (sac["buffer_size"], sac["batch_size"], sac["learning_starts"]) == (300_000, 256, 5000)
    assert (sac["train_freq"], sac["gradient_steps"], sac["learning_rate"]) == (1, 1, 3e-4)
    td3 = load_hyperparams(default_hyperparams_path("td3"), "td3", "SpaceCapture-CaseB-v1")
    assert td3["noise_std"] == 0.1
    kwargs = model_kwargs(td3, "td3", 3)
    assert "noise_std" not in kwargs and type(kwargs["action_noise"]).__name__ == "NormalActionNoise"
    import torch.nn as nn

    assert model_kwargs(ppo, "ppo", 3)["policy_kwargs"]["activation_fn"] is nn.Tanh


def test_yaml_with_a_misspelt_key_is_rejected(tmp_path, capsys):
    bad = tmp_path / "bad.yml"
    bad.write_text("default:\n  n_envs: 1\nSpaceCapture-Paper-v1:\n  learning_rat: 1.0e-4\n")
    with pytest.raises(ValueError, match=r"'learning_rat'.*did you mean 'learning_rate'.*allowed"):
        load_hyperparams(bad, "ppo", ENV_ID)
    with pytest.raises(SystemExit) as exc:
        main(
            ["train", "--algo", "ppo", "--timesteps", "64", "--hyperparams", str(bad), "--run-dir", str(tmp_path / "r")]
        )
    assert exc.value.code == 2 and "learning_rat" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # nothing is written before validation passes

    nested = tmp_path / "nested.yml"
    nested.write_text("default:\n  policy_kwargs: {net_arch: [64, 64], activation: relu}\n")
    with pytest.raises(ValueError, match="'activation'"):
        load_hyperparams(nested, "sac", ENV_ID)
    section = tmp_path / "section.yml"
    section.write_text("SpaceCapture-CaseZ-v0:\n  gamma: 0.99\n")
    with pytest.raises(ValueError, match="CaseZ"):
        load_hyperparams(section, "sac", ENV_ID)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"gamma": 1.5}, "'gamma'"),
        ({"n_envs": 2.5}, "'n_envs'"),
        ({"frame_stack": True}, "'frame_stack'"),
        ({"policy_kwargs": {"activation_fn": "__import__('os')"}}, "activation_fn"),
        ({"learning_rate": "lin_-1"}, "'learning_rate'"),
        ({"normalize": {"norm_obs": "yes"}}, "norm_obs"),
        ({"n_steps": 8, "n_envs": 1, "batch_size": 64}, "exceeds one rollout"),
    ],
)
def test_bad_values_are_rejected(params, match):
    with pytest.raises(ValueError, match=match):
        validate_hyperparams(params, "ppo")


def test_yaml_numbers_and_schedules_are_normalized():
    out = validate_hyperparams({"learning_rate": "3e-4", "clip_range": "lin_0.2", "gamma": 1}, "ppo")
    assert out == {"learning_rate": 3e-4, "clip_range": "lin_0.2", "gamma": 1.0}
    schedule = model_kwargs(out, "ppo", 3)["clip_range"]
    assert schedule(1.0) == pytest.approx(0.2) and schedule(0.0) == pytest.approx(0.0)


@pytest.mark.parametrize(
    ("item", "match"),
    [("gamma", "KEY=VALUE"), ("n_stepz=64", "n_stepz"), ("gamma=2", "gamma"), ("batch_size=[1", "not valid YAML")],
)
def test_bad_set_overrides_are_rejected(tmp_path, capsys, item, match):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--timesteps", "64", "--set", item, "--run-dir", str(tmp_path / "r")])
    assert exc.value.code == 2 and match in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_set_reaches_into_dicts():
    params = load_hyperparams(default_hyperparams_path("ppo"), "ppo", ENV_ID)
    out = apply_overrides(params, parse_overrides(["normalize.clip_obs=5.0", "policy_kwargs.log_std_init=-2"]), "ppo")
    assert out["normalize"] == {"norm_obs": True, "norm_reward": False, "clip_obs": 5.0}
    assert out["policy_kwargs"]["log_std_init"] == -2.0 and params["policy_kwargs"]["log_std_init"] == -1.0


# --------------------------------------------------------------------------- seeds
def test_training_seeds_at_or_above_the_evaluation_seeds_are_rejected(tmp_path, capsys):
    assert check_training_seed(EVALUATION_SEED_BASE - 1) == EVALUATION_SEED_BASE - 1
    for seed, n_envs in ((EVALUATION_SEED_BASE, 1), (EVALUATION_SEED_BASE - 1, 2)):
        with pytest.raises(ValueError, match=str(EVALUATION_SEED_BASE)):
            check_training_seed(seed, n_envs)
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "sac", "--timesteps", "64", "--seed", "1000000", "--run-dir", str(tmp_path / "r")])
    assert exc.value.code == 2 and "1000000" in capsys.readouterr().err
    assert demonstration_seeds(3, 999) == [999_000, 999_001, 999_002]
    with pytest.raises(ValueError, match="evaluation"):
        demonstration_seeds(1, 1000)
    with pytest.raises(SystemExit):
        main(
            ["train", "--algo", "td3", "--timesteps", "64", "--seed", "1000", "--bc-demos", "--run-dir", str(tmp_path)]
        )


# --------------------------------------------------------------------------- kill and resume
def test_killed_run_leaves_a_loadable_checkpoint_and_resumes(tmp_path, capsys):
    run_dir = tmp_path / "killed"
    total = 3072
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    args = _train_args("ppo", run_dir, total)
    args[args.index("--eval-every") + 1] = "512"
    proc = subprocess.Popen(
        [sys.executable, "-m", "agents.cli", *args],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    pointer_path = run_dir / "checkpoints" / "latest.json"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if pointer_path.is_file() and json.loads(pointer_path.read_text())["timesteps"] > 0:
                break
            time.sleep(0.02)
        assert proc.poll() is None, f"training ended before it could be killed: {proc.stderr.read()}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL

    pointer = read_latest_checkpoint(run_dir)
    assert 0 < pointer["timesteps"] < total
    check_env = make_env(ENV_ID, SHORT)
    policy = load_policy(pointer["model_path"], check_env)
    obs, _ = check_env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    check_env.close()
    assert action.shape == (3,) and policy.normalized and policy.frame_stack == 4
    assert not (run_dir / "model.zip").exists()

    with pytest.raises(SystemExit):  # --resume takes its settings from the run
        main(["train", "--resume", str(run_dir), "--seed", "3"])
    assert "config.yml" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a new total must lie beyond the checkpoint
        main(["train", "--resume", str(run_dir), "--timesteps", str(pointer["timesteps"])])
    assert f"above the checkpoint's {pointer['timesteps']} steps" in capsys.readouterr().err

    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    sidecar = json.loads((run_dir / "model.json").read_text())
    assert sidecar["timesteps"] >= total
    rows = json.loads((run_dir / "eval_log.json").read_text())["rows"]
    steps = [row["timesteps"] for row in rows]
    assert steps == sorted(set(steps)) and steps[0] == 0 and steps[-1] == sidecar["timesteps"]
    assert any(s > pointer["timesteps"] for s in steps) and 512 * (total // 512) in steps
    meta = json.loads((run_dir / "meta.json").read_text())
    assert (
        meta["completed"] and len(meta["resumes"]) == 1 and meta["resumes"][0]["from_timesteps"] == pointer["timesteps"]
    )
    assert len((run_dir / "command.txt").read_text().splitlines()) == 2
    assert len(list((run_dir / "tb").iterdir())) == 1  # TensorBoard continues in the same folder


# --------------------------------------------------------------------------- behaviour cloning
def test_collect_demonstrations_shapes_and_stacking():
    obs, actions, stats = collect_demonstrations(ENV_ID, 2, seed=3, frame_stack=3, env_kwargs={"time_limit_s": 2.0})
    assert stats["seeds"] == [3000, 3001] and stats["episodes"] == 2
    assert obs.dtype == np.float32 and actions.dtype == np.float32
    assert obs.shape == (stats["steps"], 36) and actions.shape == (stats["steps"], 3)
    assert stats["steps"] == sum(stats["episode_steps"]) == 80  # 2 s at 20 Hz, twice
    assert np.all(np.abs(actions) <= 1.0) and 0.0 <= stats["success_rate"] <= 1.0
    first = obs[0]
    assert np.all(first[:24] == 0.0) and np.any(first[24:] != 0.0)  # zero padding before the first frame
    np.testing.assert_array_equal(obs[1][12:24], obs[0][24:])  # frames shift left, oldest first
    np.testing.assert_array_equal(obs[40][:24], 0.0)  # the second episode starts a fresh stack


@pytest.mark.parametrize("algo", BEHAVIOUR_CLONING)
def test_pretrain_reduces_the_loss(algo):
    obs, actions, _ = collect_demonstrations(ENV_ID, 1, seed=5, frame_stack=2, env_kwargs={"time_limit_s": 3.0})
    venv, _ = make_training_env(ENV_ID, SHORT, 1, 5, 2, None)
    cls = algorithm_class(algo)
    extra = {"n_steps": 64, "batch_size": 32} if algo == "ppo" else {"buffer_size": 100}
    model = cls("MlpPolicy", venv, seed=5, device="cpu", policy_kwargs={"net_arch": [32, 32]}, **extra)

    def action_error() -> float:
        predicted, _ = model.predict(obs, deterministic=True)
        return float(np.mean((predicted - actions) ** 2))

    before = action_error()
    losses = pretrain(model, obs, actions, epochs=30, batch_size=32, lr=3e-3)
    assert len(losses) == 30 and all(np.isfinite(losses))
    assert losses[-1] < losses[0]
    assert action_error() < before
    if algo == "td3":
        for a, b in zip(model.policy.actor.parameters(), model.policy.actor_target.parameters(), strict=True):
            assert np.array_equal(a.detach().numpy(), b.detach().numpy())
    venv.close()


def test_resume_of_an_off_policy_run_keeps_its_replay_buffer(runs, tmp_path):
    import yaml

    run_dir = tmp_path / "sac"
    shutil.copytree(runs["sac"], run_dir)
    # --timesteps: a longer run than the one that finished at 256 goes on from its last checkpoint
    assert main(["train", "--resume", str(run_dir), "--timesteps", "384", "--no-progress"]) == 0
    pointer = read_latest_checkpoint(run_dir)
    assert pointer["timesteps"] == 384
    assert yaml.safe_load((run_dir / "config.yml").read_text())["total_timesteps"] == 384
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["completed"] and meta["total_timesteps"] == 384
    assert [(r["from_timesteps"], r["total_timesteps"]) for r in meta["resumes"]] == [(256, [256, 384])]
    with np.load(pointer["replay_buffer_path"], allow_pickle=False) as buffer:
        assert int(buffer["pos"]) == 384  # 256 transitions loaded from the checkpoint + 128 new ones
        assert buffer["observations"].shape[0] == 384
    assert not (run_dir / ".owner.json").exists()  # the lock is released (its file stays, as flock needs)


def test_resume_refuses_a_run_that_is_still_training(runs, tmp_path, capsys):
    run_dir = tmp_path / "busy"
    shutil.copytree(runs["ppo"], run_dir)
    # Another process holds the run's lock, as a training process does (filelock, an OS lock on RUN/.lock).
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from agents.run_folder import RunLock; "
         "lock = RunLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(30)", str(run_dir)],
        cwd=REPO, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        before = (run_dir / "meta.json").read_text()
        with pytest.raises(SystemExit) as exc:
            main(["train", "--resume", str(run_dir), "--no-progress"])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert "still training" in err and f"pid {holder.pid}" in err
        assert (run_dir / "meta.json").read_text() == before  # the refused resume wrote nothing
        with pytest.raises(SystemExit):  # nor may a new run be started in it
            main(_train_args("ppo", run_dir))
        assert "another process" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()
    # The holder died without releasing anything: the kernel dropped its lock, so the run resumes.
    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0


# --------------------------------------------------------------------------- rl_zoo3 files: project options, defaults
def test_behaviour_cloning_settings_are_flags_not_file_keys(tmp_path, capsys):
    from agents.train import TrainOptions, prepare_training

    config = prepare_training(
        TrainOptions(algo="ppo", timesteps=64, bc_epochs=3, bc_batch_size=16, bc_lr=1e-4, run_dir=str(tmp_path / "r"))
    )
    assert config["bc"] == {"epochs": 3, "batch_size": 16, "lr": 1e-4}
    assert not any(key.startswith("bc_") for key in config["hyperparams"])
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--timesteps", "64", "--set", "bc_epochs=5", "--run-dir", str(tmp_path / "s")])
    assert exc.value.code == 2 and "use --bc-epochs" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"--bc-lr must be a finite number in \(0, 1\]"):
        prepare_training(TrainOptions(algo="ppo", timesteps=64, bc_lr=2.0, run_dir=str(tmp_path / "t")))
    with pytest.raises(SystemExit) as exc:
        main(["train", "--resume", str(tmp_path / "r"), "--bc-epochs", "2"])
    assert exc.value.code == 2 and "--bc-epochs" in capsys.readouterr().err


def test_timesteps_default_to_the_files_n_timesteps(tmp_path):
    from agents.train import TrainOptions, prepare_training

    config = prepare_training(TrainOptions(algo="sac", timesteps=None, run_dir=str(tmp_path / "r")))
    expected = load_hyperparams(default_hyperparams_path("sac"), "sac", "SpaceCapture-CaseB-v1")["n_timesteps"]
    assert config["total_timesteps"] == expected == 100_000
    assert "n_timesteps" not in model_kwargs(config["hyperparams"], "sac", 3)  # a run key, not an SB3 argument


def test_an_old_run_with_bc_keys_among_its_hyperparameters_still_resumes(runs, tmp_path):
    import yaml

    from agents.train import prepare_resume

    run_dir = tmp_path / "old"
    shutil.copytree(runs["ppo"], run_dir)
    config = yaml.safe_load((run_dir / "config.yml").read_text())
    config.pop("bc")
    config["hyperparams"].update({"bc_epochs": 7, "bc_batch_size": 64, "bc_lr": 0.002})  # the format before v1
    (run_dir / "config.yml").write_text(yaml.safe_dump(config))
    read, _ = prepare_resume(run_dir)
    assert read["bc"] == {"epochs": 7, "batch_size": 64, "lr": 0.002}
    assert not any(key.startswith("bc_") for key in read["hyperparams"])


def test_default_schedule_evaluates_only_after_the_first_update(tmp_path):
    # One 128-step PPO rollout is the whole run: the default schedule (10 % of the run) must not evaluate the
    # initial policy 10 times; the one evaluation is of the updated model at the end.
    run_dir = tmp_path / "tiny"
    args = _train_args("ppo", run_dir, 128)
    i = args.index("--eval-every")
    del args[i : i + 2]
    args[args.index("--n-envs") + 1] = "1"
    args[args.index("n_steps=64")] = "n_steps=128"
    assert main(args) == 0
    rows = json.loads((run_dir / "eval_log.json").read_text())["rows"]
    assert [row["timesteps"] for row in rows] == [128]
    import yaml

    config = yaml.safe_load((run_dir / "config.yml").read_text())
    assert config["eval_after"] == 128 and config["eval_every"] == 13


# --------------------------------------------------------------------------- sb3-contrib: TQC and RecurrentPPO
@pytest.mark.parametrize("algo", CONTRIB)
def test_a_contrib_run_resumes_and_the_evaluator_scores_it(runs, tmp_path, algo):
    import yaml

    run_dir = tmp_path / algo
    shutil.copytree(runs[algo], run_dir)
    config = yaml.safe_load((run_dir / "config.yml").read_text())
    config["total_timesteps"] = 384  # a longer run than the one that finished at 256
    (run_dir / "config.yml").write_text(yaml.safe_dump(config))
    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    pointer = read_latest_checkpoint(run_dir)
    assert pointer["timesteps"] == 384
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["completed"] and [r["from_timesteps"] for r in meta["resumes"]] == [256]
    if algo in OFF_POLICY:  # TQC's replay buffer is checkpointed and reloaded like SAC's
        with np.load(pointer["replay_buffer_path"], allow_pickle=False) as buffer:
            assert int(buffer["pos"]) == 384
    # The saved model, loaded without unpickling, scores what the in-memory model scored at its last evaluation.
    row = json.loads((run_dir / "eval_log.json").read_text())["rows"][-1]
    assert row["timesteps"] == 384
    report = evaluate(ENV_ID, str(run_dir / "model.zip"), 1, seed=1, env_kwargs=SHORT, progress=False)
    assert report["policy_details"]["algo"] == algo
    assert row["mean_return"] == pytest.approx(report["aggregate"]["episode_return"]["mean"], rel=0, abs=1e-12)


class _CallLog:
    """A policy that forwards to ``policy`` and keeps each ``predict`` call's state in and out."""

    def __init__(self, policy):
        self.policy = policy
        self.calls = []

    def reset(self):
        self.policy.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        action, new_state = self.policy.predict(observation, state, episode_start, deterministic)
        self.calls.append({"obs": observation, "state": state, "start": episode_start, "new": new_state})
        return action, new_state


def test_the_evaluator_carries_the_lstm_state_through_an_episode_and_resets_it(runs):
    from agents.rollout import EpisodeObserver, run_episode

    class Actions(EpisodeObserver):
        def __init__(self):
            self.actions = []

        def on_step(self, step, action, obs, reward, info, done):
            self.actions.append(np.array(action, copy=True))

    env = make_env(ENV_ID, SHORT)
    policy = _CallLog(load_policy(str(runs["ppo_lstm"] / "model.zip"), env))
    episodes = []
    try:
        for seed in (1_000_001, 1_000_002, 1_000_001):
            policy.calls.clear()
            observer = Actions()
            run_episode(env, policy, seed, observers=[observer])
            episodes.append((observer.actions, list(policy.calls)))
    finally:
        env.close()
    for _, calls in episodes:
        assert calls[0]["state"] is None and calls[0]["start"].tolist() == [True]  # each episode starts afresh
        for before, call in itertools.pairwise(calls):
            assert call["state"] is before["new"] and call["start"].tolist() == [False]  # carried, not reset
    # The same seed twice gives the same actions: nothing of the episode between leaks into the next.
    first, _, again = (actions for actions, _ in episodes)
    np.testing.assert_array_equal(np.asarray(first), np.asarray(again))
    # And the state matters: without it (a fresh state every decision) the actions differ.
    calls = episodes[0][1]
    stateless = [policy.policy.predict(c["obs"], None, np.ones(1, dtype=bool))[0] for c in calls]
    assert not np.allclose(np.asarray(stateless), np.asarray(first), rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    ("algo", "params", "match"),
    [
        ("tqc", {"top_quantiles_to_drop_per_net": 5, "policy_kwargs": {"n_quantiles": 5}},
         r"'top_quantiles_to_drop_per_net' must be in \[0, 4\]"),
        ("tqc", {"top_quantiles_to_drop_per_net": 25}, r"\[0, 24\].*n_quantiles = 25"),  # sb3-contrib's default
        ("tqc", {"policy_kwargs": {"n_quantiles": 0}}, r"'policy_kwargs.n_quantiles' must be an int in \[1, 4096\]"),
        ("tqc", {"policy_kwargs": {"n_critics": 100}}, r"'policy_kwargs.n_critics' must be an int in \[1, 16\]"),
        ("tqc", {"noise_std": 0.1}, "unknown key 'noise_std'"),
        ("tqc", {"policy": "MlpLstmPolicy"}, r"'policy' must be one of \['MlpPolicy', 'MultiInputPolicy'\]"),
        ("ppo_lstm", {"policy": "MlpPolicy"}, r"'policy' must be one of \['MlpLstmPolicy'\]"),
        ("ppo_lstm", {"policy_kwargs": {"lstm_hidden_size": 10**6}},
         r"'policy_kwargs.lstm_hidden_size' must be an int in \[1, 4096\]"),
        ("ppo_lstm", {"policy_kwargs": {"n_lstm_layers": 0}},
         r"'policy_kwargs.n_lstm_layers' must be an int in \[1, 16\]"),
        ("ppo_lstm", {"policy_kwargs": {"enable_critic_lstm": "yes"}}, "enable_critic_lstm' must be true or false"),
        ("ppo_lstm", {"policy_kwargs": {"shared_lstm": True}},
         "shared_lstm' true needs 'policy_kwargs.enable_critic_lstm' false"),
        ("ppo_lstm", {"n_steps": 16, "batch_size": 64}, "'batch_size' 64 exceeds one rollout"),
        ("ppo_lstm", {"n_steps": 64}, "'batch_size' 128 exceeds one rollout"),  # RecurrentPPO's default batch
    ],
)  # fmt: skip
def test_bad_contrib_hyperparameters_name_the_field_and_range(algo, params, match):
    with pytest.raises(ValueError, match=match):
        validate_hyperparams(params, algo)


def test_contrib_hyperparameters_reach_the_model():
    params = {"top_quantiles_to_drop_per_net": 3, "policy_kwargs": "dict(n_quantiles=7, n_critics=3, net_arch=[8])"}
    tqc = validate_hyperparams(params, "tqc")
    assert model_kwargs(tqc, "tqc", 3)["policy_kwargs"] == {"n_quantiles": 7, "n_critics": 3, "net_arch": [8]}
    lstm = validate_hyperparams(
        {"policy_kwargs": {"lstm_hidden_size": 8, "shared_lstm": True, "enable_critic_lstm": False}}, "ppo_lstm"
    )
    assert lstm["policy_kwargs"] == {"lstm_hidden_size": 8, "shared_lstm": True, "enable_critic_lstm": False}


def test_behaviour_cloning_of_an_algorithm_it_does_not_know_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "tqc", "--timesteps", "64", "--bc-demos", "2", "--run-dir", str(tmp_path / "r")])
    assert exc.value.code == 2 and "--bc-demos" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
