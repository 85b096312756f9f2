"""The shipped learned model loads and runs through the evaluator, as a fresh clone would use it."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from agents.evaluate import evaluate, load_policy
from agents.sb3_loading import read_sidecar

PRETRAINED = Path(__file__).resolve().parents[1] / "agents" / "pretrained"
MODELS = sorted(str(p) for p in PRETRAINED.glob("*.zip"))
RECIPE = str(PRETRAINED / "ppo-recipe-Paper-Learn.zip")  # from scratch (README, Learned agents)
RESIDUAL = str(PRETRAINED / "ppo-residual-Paper-Learn.zip")  # expert-guided: a correction on cpc
SHORT = {"time_limit_s": 5.0}
RANDOM_SHORTEST = {"time_limit_s": 85.0}  # the shortest episode a random-case id accepts


def read_env(path):
    return str(read_sidecar(path).get("env_id", ""))


def test_only_the_v1_learner_models_are_shipped():
    # The v0 PPO/SAC models scored 0 % and were withdrawn with v1's dynamics: none may come back unnoticed.
    assert MODELS == sorted([RECIPE, RESIDUAL])
    assert all(not read_env(m).endswith("-v0") for m in MODELS)


@pytest.mark.parametrize("path", MODELS, ids=[Path(p).stem for p in MODELS])
def test_shipped_model_loads_and_acts(path):
    env = gym.make(read_env(path))
    policy = load_policy(path, env)
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(20):
        action, _ = policy.predict(obs, deterministic=True)
        assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)
        obs, *_ = env.step(action)
    env.close()


def test_shipped_model_evaluates_like_the_expert():
    # Scored on another env than its sidecar's only when asked (here one of the same interface).
    with pytest.raises(ValueError, match="--allow-env-mismatch"):
        evaluate("SpaceCapture-CaseB-Learn-v1", RECIPE, 1, env_kwargs=SHORT, progress=False)
    other = evaluate(
        "SpaceCapture-CaseB-Learn-v1", RECIPE, 1, env_kwargs=RANDOM_SHORTEST, progress=False, allow_env_mismatch=True
    )
    assert "trained on" in other["env_mismatch"]
    learned = evaluate("SpaceCapture-Paper-Learn-v1", RECIPE, 1, env_kwargs=SHORT, progress=False)
    assert learned["env_mismatch"] is None
    expert = evaluate("SpaceCapture-Paper-Learn-v1", "cpc", 1, env_kwargs=SHORT, progress=False)
    assert learned["per_episode"][0].keys() == expert["per_episode"][0].keys()


def test_the_shipped_residual_is_cpc_plus_its_correction():
    from agents.residual import ResidualPolicy

    env = gym.make("SpaceCapture-Paper-Learn-v1", **SHORT)
    policy = load_policy(RESIDUAL, env)
    assert isinstance(policy, ResidualPolicy) and policy.describe()["residual"]["expert"] == "cpc"
    env.close()


def test_benchmark_pairs_models_only_with_envs_of_their_interface():
    from agents.benchmark import serves

    assert serves(RECIPE, "SpaceCapture-Paper-Learn-v1") and not serves(RECIPE, "SpaceCapture-CaseB-v1")
    assert serves("cpc", "SpaceCapture-Paper-Learn-v1") and serves("cpc", "SpaceCapture-CaseB-v1")
