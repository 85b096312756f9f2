"""The shipped learned models load and run through the evaluator, as a fresh clone would use them."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from agents.benchmark import pretrained_models
from agents.evaluate import evaluate, load_policy

MODELS = pretrained_models()


@pytest.mark.skipif(not MODELS, reason="no shipped models in agents/pretrained")
@pytest.mark.parametrize("path", MODELS, ids=[Path(p).stem for p in MODELS])
def test_shipped_model_loads_and_acts(path):
    env = gym.make("SpaceCapture-CaseB-v1")
    policy = load_policy(path, env)
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(20):
        action, _ = policy.predict(obs, deterministic=True)
        assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)
        obs, *_ = env.step(action)
    env.close()


@pytest.mark.skipif(not MODELS, reason="no shipped models in agents/pretrained")
def test_shipped_model_evaluates_like_the_expert():
    short = {"time_limit_s": 5.0}
    # The shipped models' sidecars name v0 ids (trained before v1's dynamics): scored on v1 only when asked.
    with pytest.raises(ValueError, match="--allow-env-mismatch"):
        evaluate("SpaceCapture-Paper-v1", MODELS[0], 1, env_kwargs=short, progress=False)
    learned = evaluate(
        "SpaceCapture-Paper-v1", MODELS[0], 1, env_kwargs=short, progress=False, allow_env_mismatch=True
    )
    assert "trained on" in learned["env_mismatch"]
    expert = evaluate("SpaceCapture-Paper-v1", "cpc", 1, env_kwargs=short, progress=False)
    assert learned["per_episode"][0].keys() == expert["per_episode"][0].keys()
