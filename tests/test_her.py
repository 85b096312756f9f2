"""SAC / TQC with hindsight experience replay on the goal observation: agents/hyperparams/her.yml, its checks,
a tiny run through ``spacecapture train`` (checkpoint, replay buffer, resume) and the evaluator on its model."""

from pathlib import Path

import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from agents.hyperparam_schema import HYPERPARAMS_DIR, apply_overrides, load_hyperparams, model_kwargs
from agents.safe_yaml import load_yaml_file

ENV_ID = "SpaceCapture-Paper-Learn-v1"
HER_FILE = HYPERPARAMS_DIR / "her.yml"
SHORT = {"obs_mode": "goal", "time_limit_s": 6.0}  # 30 decisions at 5 Hz: HER needs whole episodes
TINY = [
    "learning_starts=40",
    "batch_size=16",
    "buffer_size=500",
    "policy_kwargs={net_arch: [16, 16]}",
]


@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_the_her_file_builds_her_for_sac_and_tqc(algo):
    from stable_baselines3 import HerReplayBuffer

    hp = load_hyperparams(HER_FILE, algo, ENV_ID)
    assert hp["policy"] == "MultiInputPolicy" and hp["frame_stack"] == 1 and hp["normalize"] is False
    kwargs = model_kwargs(hp, algo, 3)
    assert kwargs["replay_buffer_class"] is HerReplayBuffer
    assert kwargs["replay_buffer_kwargs"] == {"n_sampled_goal": 4, "goal_selection_strategy": "future"}


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"replay_buffer_class": "ReplayBuffer"}, "'replay_buffer_class' must be one of"),
        ({"replay_buffer_kwargs": "dict(n_sampled_goal=0)"}, "replay_buffer_kwargs.n_sampled_goal"),
        ({"replay_buffer_kwargs": "dict(n_sampled_goal=1000)"}, "replay_buffer_kwargs.n_sampled_goal"),
        ({"replay_buffer_kwargs": "dict(goal_selection_strategy='random')"}, "goal_selection_strategy"),
        ({"replay_buffer_kwargs": "dict(copy_info_dict=True)"}, "copy_info_dict"),
        ({"replay_buffer_kwargs": "dict(env=__import__('os'))"}, "replay_buffer_kwargs"),
        ({"replay_buffer_kwargs": "dict(online_sampling=True)"}, "unknown key 'online_sampling'"),
        ({"policy": "MlpPolicy"}, "needs 'policy: MultiInputPolicy'"),
        ({"frame_stack": 4}, "'frame_stack' must be 1"),
        ({"normalize": True}, "'normalize' must be false"),
    ],
)
def test_bad_her_settings_are_refused_naming_the_key(override, match):
    hp = load_hyperparams(HER_FILE, "sac", ENV_ID)
    with pytest.raises(ValueError, match=match):
        apply_overrides(hp, override, "sac")


def test_her_keys_need_their_class_and_an_algorithm_that_takes_them():
    with pytest.raises(ValueError, match="needs 'replay_buffer_class: HerReplayBuffer'"):
        apply_overrides({"policy": "MultiInputPolicy"}, {"replay_buffer_kwargs": "dict(n_sampled_goal=4)"}, "tqc")
    with pytest.raises(ValueError, match="does not support"):
        apply_overrides({}, {"replay_buffer_class": "HerReplayBuffer"}, "td3")


def test_the_policy_must_fit_the_observation(tmp_path):
    from agents.train import TrainOptions, prepare_training

    with pytest.raises(ValueError, match="MultiInputPolicy"):  # sac.yml's MlpPolicy on the Dict observation
        prepare_training(TrainOptions("sac", 64, ENV_ID, env_kwargs=SHORT, run_dir=str(tmp_path / "a")))
    with pytest.raises(ValueError, match="reads a Dict observation"):  # and her.yml's policy on the array one
        prepare_training(TrainOptions("sac", 64, ENV_ID, hyperparams=str(HER_FILE), run_dir=str(tmp_path / "b")))


def test_a_tiny_her_run_checkpoints_resumes_and_is_scored_by_the_evaluator(tmp_path):
    import yaml

    from agents.evaluate import evaluate
    from agents.train import TrainOptions, resume, train

    run_dir = tmp_path / "her"
    options = TrainOptions(
        "tqc", 80, ENV_ID, hyperparams=str(HER_FILE), overrides=TINY, env_kwargs=SHORT, run_dir=str(run_dir),
        eval_every=0, checkpoint_every=60, progress=False, command=["spacecapture", "train"],
    )  # fmt: skip
    train(options)
    checkpoints = run_dir / "checkpoints"
    buffers = sorted(checkpoints.glob("*_replay_buffer.npz"))
    assert [b.name for b in buffers] == ["step_0000000080_replay_buffer.npz"]
    with np.load(buffers[0], allow_pickle=False) as archive:
        assert {"observations.desired_goal", "next_observations.achieved_goal", "ep_length"} <= set(archive.files)
        assert archive["ep_length"][:60].min() > 0  # the two finished 30-decision episodes are sampled

    # A longer run killed after this checkpoint: its --resume loads the model and HER's buffer, no pickle.
    config = load_yaml_file(run_dir / "config.yml", "config")
    config["total_timesteps"] = 110
    (run_dir / "config.yml").write_text(yaml.safe_dump(config))
    resume(run_dir, progress=False, command=["spacecapture", "train", "--resume", str(run_dir)])
    meta = load_yaml_file(run_dir / "meta.json", "meta")
    assert meta["final_timesteps"] == 110 and meta["resumes"][0]["from_timesteps"] == 80
    assert meta["resumes"][0]["skipped_checkpoints"] == []

    report = evaluate(ENV_ID, str(run_dir / "model.zip"), 1, env_kwargs={**SHORT, "time_limit_s": 2.0}, progress=False)
    assert report["episodes"] == 1 and report["policy_details"]["algo"] == "tqc"
    assert Path(report["policy_details"]["path"]).name == "model.zip"


def test_the_curriculum_sets_the_training_envs_test_and_hers_reward():
    from agents.training_env import make_training_env
    from spacecapture_env.curriculum import DEFAULT_STAGES, CurriculumSchedule

    schedule = CurriculumSchedule()
    venv, _ = make_training_env(ENV_ID, SHORT, 2, 0, 1, None, "dummy", schedule)
    try:
        gap = np.zeros((1, 4))
        gap[0, 0], gap[0, 2] = 0.05, 0.5  # 5 cm and 0.5 m/s: within stage 0's test, far outside the strict one
        venv.reset()
        assert venv.env_method("compute_reward", gap, np.zeros((1, 4)), None) == [np.array([0.0])] * 2
        assert venv.get_attr("capture_test") == [DEFAULT_STAGES[0]] * 2
        schedule.stage = len(DEFAULT_STAGES) - 1  # every env follows the shared schedule at its next reset
        venv.reset()
        assert venv.env_method("compute_reward", gap, np.zeros((1, 4)), None) == [np.array([-1.0])] * 2
        assert venv.get_attr("capture_test") == [DEFAULT_STAGES[-1]] * 2
    finally:
        venv.close()
    with pytest.raises(ValueError, match="--curriculum needs --vec dummy"):
        make_training_env(ENV_ID, SHORT, 2, 0, 1, None, "native", schedule)


def test_a_curriculum_run_records_its_schedule_and_resumes_at_its_stage(tmp_path):
    import json

    import yaml

    from agents.train import TrainOptions, prepare_training, resume, train

    with pytest.raises(ValueError, match="--curriculum needs --vec dummy"):
        prepare_training(TrainOptions("sac", 64, ENV_ID, hyperparams=str(HER_FILE), env_kwargs=SHORT,
                                      vec="subproc", curriculum=True, run_dir=str(tmp_path / "bad")))  # fmt: skip
    run_dir = tmp_path / "her"
    options = TrainOptions(
        "sac", 80, ENV_ID, hyperparams=str(HER_FILE), overrides=TINY, env_kwargs=SHORT, run_dir=str(run_dir),
        eval_every=0, checkpoint_every=60, curriculum=True, progress=False, command=["spacecapture", "train"],
    )  # fmt: skip
    train(options)
    sidecar = run_dir / "checkpoints" / "step_0000000080.json"
    state = json.loads(sidecar.read_text())["curriculum"]
    assert state["stage"] == 0 and state["episodes"] == 2  # two 30-decision episodes finished in 80 steps
    assert load_yaml_file(run_dir / "meta.json", "meta")["curriculum"] == state
    # A resume continues from the checkpoint's stage, not from stage 0.
    sidecar.write_text(json.dumps({**json.loads(sidecar.read_text()), "curriculum": {**state, "stage": 2}}))
    config = load_yaml_file(run_dir / "config.yml", "config")
    config["total_timesteps"] = 110
    (run_dir / "config.yml").write_text(yaml.safe_dump(config))
    resume(run_dir, progress=False, command=["spacecapture", "train", "--resume", str(run_dir)])
    meta = load_yaml_file(run_dir / "meta.json", "meta")
    assert meta["curriculum"]["stage"] == 2 and meta["curriculum"]["episodes"] == 3
