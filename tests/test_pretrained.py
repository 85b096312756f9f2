"""The shipped learned models load and run through the evaluator, as a fresh clone would use them."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from agents.benchmark import pretrained_models
from agents.evaluate import evaluate, load_policy
from agents.sb3_loading import read_sidecar

MODELS = pretrained_models()
V0_MODELS = [m for m in MODELS if read_sidecar(m).get("env_id", "").endswith("-v0")]


def read_env(path):
    return str(read_sidecar(path).get("env_id", ""))


@pytest.mark.skipif(not MODELS, reason="no shipped models in agents/pretrained")
@pytest.mark.parametrize("path", MODELS, ids=[Path(p).stem for p in MODELS])
def test_shipped_model_loads_and_acts(path):
    # Each model on an env of its own interface: the recipe's on its learner's id, v0's on Case B.
    env = gym.make("SpaceCapture-Paper-Learn-v1" if "-Learn-" in read_env(path) else "SpaceCapture-CaseB-v1")
    policy = load_policy(path, env)
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(20):
        action, _ = policy.predict(obs, deterministic=True)
        assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)
        obs, *_ = env.step(action)
    env.close()


@pytest.mark.skipif(not V0_MODELS, reason="no shipped v0 models in agents/pretrained")
def test_shipped_model_evaluates_like_the_expert():
    short = {"time_limit_s": 5.0}
    # The shipped models' sidecars name v0 ids (trained before v1's dynamics): scored on v1 only when asked.
    with pytest.raises(ValueError, match="--allow-env-mismatch"):
        evaluate("SpaceCapture-Paper-v1", V0_MODELS[0], 1, env_kwargs=short, progress=False)
    learned = evaluate(
        "SpaceCapture-Paper-v1", V0_MODELS[0], 1, env_kwargs=short, progress=False, allow_env_mismatch=True
    )
    assert "trained on" in learned["env_mismatch"]
    expert = evaluate("SpaceCapture-Paper-v1", "cpc", 1, env_kwargs=short, progress=False)
    assert learned["per_episode"][0].keys() == expert["per_episode"][0].keys()


def test_benchmark_pairs_models_only_with_envs_of_their_interface():
    from agents.benchmark import serves

    recipe = next(m for m in MODELS if "-Learn-" in read_env(m))
    assert serves(recipe, "SpaceCapture-Paper-Learn-v1") and not serves(recipe, "SpaceCapture-CaseB-v1")
    assert serves("cpc", "SpaceCapture-Paper-Learn-v1") and serves("cpc", "SpaceCapture-CaseB-v1")
    if V0_MODELS:
        assert serves(V0_MODELS[0], "SpaceCapture-CaseB-v1") and not serves(V0_MODELS[0], "SpaceCapture-Paper-Learn-v1")
