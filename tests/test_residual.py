"""Residual learning on cpc: a zero correction is the expert exactly, the scale bounds the rest, saved models load."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from agents.residual import (
    SCALE_RANGE,
    ExpertResidualEnv,
    ResidualPolicy,
    check_residual_settings,
    read_residual_settings,
    residual_action,
    residual_observation,
)
from baselines import make_policy

ENV_ID = "SpaceCapture-Paper-Learn-v1"
SHORT_S = 8.0  # long enough for cpc to plan and move (it plans after ~1 s of filtering)


def _cpc_actions(seed: int) -> list[np.ndarray]:
    env = gym.make(ENV_ID, time_limit_s=SHORT_S)
    expert = make_policy("cpc", env)
    obs, _ = env.reset(seed=seed)
    expert.reset()
    actions, done = [], False
    while not done:
        action, _ = expert.predict(obs, deterministic=True)
        actions.append(np.asarray(action, dtype=np.float32))
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    return actions


def test_residual_action_is_the_expert_plus_a_bounded_correction() -> None:
    expert = np.array([0.5, -0.95, 0.0], dtype=np.float32)
    np.testing.assert_array_equal(residual_action(expert, np.zeros(3), 0.2), expert)
    out = residual_action(expert, np.array([5.0, -1.0, 1.0]), 0.2)  # corrections clip to [-1, 1] first
    np.testing.assert_allclose(out, [0.7, -1.0, 0.2], atol=1e-6)  # and the sum to the action range
    assert residual_observation(np.ones(4), expert).shape == (7,)


def test_zero_correction_replays_the_expert_episode_exactly() -> None:
    reference = _cpc_actions(seed=11)
    env = ExpertResidualEnv(gym.make(ENV_ID, time_limit_s=SHORT_S), "cpc", 0.2)
    obs, _ = env.reset(seed=11)
    base_size = gym.make(ENV_ID).observation_space.shape[0]
    assert obs.shape == (base_size + 3,)
    assert env.observation_space.contains(obs)
    for expected in reference:
        np.testing.assert_array_equal(obs[base_size:], expected)  # the expert's action is in the observation
        obs, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        np.testing.assert_array_equal(info["expert_action"], expected)
    assert terminated or truncated
    assert np.abs(np.stack(reference)).max() > 0.05  # the expert really acted in this window


def test_the_correction_reaches_the_robot() -> None:
    rates = []
    for correction in (0.0, 1.0):
        env = ExpertResidualEnv(gym.make(ENV_ID, time_limit_s=SHORT_S), "cpc", 0.3)
        env.reset(seed=3)
        for _ in range(10):
            _, _, _, _, info = env.step(np.full(3, correction, dtype=np.float32))
        rates.append(np.asarray(info["joint_rates"]))
    assert np.abs(rates[1] - rates[0]).max() > 0.01  # rad/s: 0.3 of the rate range held for 2 s


@pytest.mark.parametrize(
    ("expert", "scale", "error"),
    [("zero", 0.2, ValueError), ("cpc", SCALE_RANGE[1] * 2, ValueError), ("cpc", float("nan"), ValueError),
     ("cpc", "0.2", TypeError), (3, 0.2, TypeError), ("cpc", True, TypeError)],
)  # fmt: skip
def test_bad_residual_settings_are_named(expert: object, scale: object, error: type) -> None:
    with pytest.raises(error, match="residual"):
        check_residual_settings(expert, scale)


def test_bad_correction_is_a_clear_error() -> None:
    env = ExpertResidualEnv(gym.make(ENV_ID, time_limit_s=SHORT_S))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0, 0.0]))


def test_saved_residual_model_loads_as_a_residual_policy(tmp_path) -> None:
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO

    from agents.rollout import run_episode
    from agents.sb3_loading import load_sb3_policy

    train_env = ExpertResidualEnv(gym.make(ENV_ID, time_limit_s=SHORT_S), "cpc", 0.2)
    model = PPO("MlpPolicy", train_env, n_steps=64, batch_size=64, seed=0, device="cpu")
    with torch.no_grad():  # a zero correction: the loaded policy must act as cpc does
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    path = tmp_path / "residual.zip"
    model.save(path)
    residual = {"expert": "cpc", "scale": 0.2, "switches": train_env.switches}
    sidecar = {"algo": "ppo", "env_id": ENV_ID, "residual": residual}
    (tmp_path / "residual.json").write_text(json.dumps(sidecar))

    env = gym.make(ENV_ID, time_limit_s=SHORT_S)
    policy = load_sb3_policy(path, env)
    assert isinstance(policy, ResidualPolicy)
    assert policy.describe()["residual"] == residual
    reference = _cpc_actions(seed=5)
    policy.reset()
    obs, _ = env.reset(seed=5)
    for k, expected in enumerate(reference):
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]), deterministic=True)
        np.testing.assert_array_equal(action, expected)
        obs, *_ = env.step(action)
    assert run_episode(env, policy, 5).metrics()  # the shared evaluator runs it

    (tmp_path / "residual.json").write_text(json.dumps({"algo": "ppo", "env_id": ENV_ID}))
    with pytest.raises(ValueError, match="observation size"):  # without the sidecar entry it cannot fit the env
        load_sb3_policy(path, env)


def test_the_experts_switches_are_pinned_by_the_sidecar() -> None:
    """A model keeps the expert it was trained on: the sidecar's switches, not the current defaults."""
    from baselines.cpc import CPC_DEFAULTS

    flipped = {"collision_aware": not CPC_DEFAULTS["collision_aware"]}
    env = ExpertResidualEnv(gym.make(ENV_ID, time_limit_s=SHORT_S), "cpc", 0.2, flipped)
    assert env.switches == {**CPC_DEFAULTS, **flipped} == env.expert.additions
    full = {**CPC_DEFAULTS, **flipped}  # what the recipe records: every switch the expert had then
    expert, scale, switches = read_residual_settings({"expert": "cpc", "scale": 0.2, "switches": full})
    assert (expert, scale, switches) == ("cpc", 0.2, full)
    assert read_residual_settings({"expert": "cpc", "scale": 0.2})[2] == {}  # older sidecars: the defaults
    with pytest.raises(TypeError, match="no addition 'warp_drive'"):
        read_residual_settings({"expert": "cpc", "scale": 0.2, "switches": {"warp_drive": True}})
    with pytest.raises(TypeError, match="switches must be an object"):
        read_residual_settings({"expert": "cpc", "scale": 0.2, "switches": ["collision_aware"]})


def test_an_addition_made_after_training_is_off_for_the_model() -> None:
    """A sidecar recorded before ``both_elbows`` and ``terminal_integral`` existed names neither: its model is
    scored on the expert it was trained on, with both off, not on today's defaults (both on)."""
    import json
    from pathlib import Path

    sidecar = json.loads(Path("agents/pretrained/ppo-residual-Paper-Learn.json").read_text(encoding="utf-8"))
    recorded = sidecar["residual"]["switches"]
    assert "both_elbows" not in recorded and "terminal_integral" not in recorded
    _, _, switches = read_residual_settings(sidecar["residual"])
    assert switches == {**recorded, "both_elbows": False, "terminal_integral": False}
    env = gym.make(ENV_ID, time_limit_s=SHORT_S)
    from agents.residual import wrap_residual

    policy = wrap_residual(None, ("cpc", 0.2, switches), env)
    assert policy.switches["both_elbows"] is False and policy.switches["terminal_integral"] is False
