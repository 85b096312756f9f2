"""Shared fixtures of the environment tests.

The display and plotting back-ends are chosen before anything imports pygame or
matplotlib, so ``render_mode="human"`` and any figure code run headless.
"""

import copy
import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from spacecapture_env.kinematics import VirtualManipulator
from spacecapture_env.params import ActuatorLimits, RobotParams
from spacecapture_env.scenario import PAPER_SCENARIO

ZERO_NOISE = {"angle_deg": 0.0, "rate_deg_s": 0.0, "camera_m": 0.0}


@pytest.fixture(scope="session")
def params():
    """Table 1 of Xu et al. (2009) plus the wheel rotor (the package defaults)."""
    return RobotParams()


@pytest.fixture(scope="session")
def limits():
    return ActuatorLimits()


@pytest.fixture(scope="session")
def vm(params):
    """Virtual manipulator of the default robot (eq 6, 14)."""
    return VirtualManipulator.from_params(params)


@pytest.fixture
def paper_scenario():
    """A fresh, mutable copy of the paper's §4 scenario dict."""
    return copy.deepcopy(PAPER_SCENARIO)


@pytest.fixture(scope="session")
def zero_noise():
    return dict(ZERO_NOISE)


@pytest.fixture(scope="session")
def play_episode():
    """``play(env_id, seed, policy_name, **switches) -> (actions (T, 3), last info, truncated, policy)``:
    one episode of a scripted policy, every action kept (the pinned-episode tests' loop)."""
    import gymnasium as gym
    import numpy as np

    from baselines import make_policy

    def play(env_id: str, seed: int, policy_name: str = "cpc", **switches):
        env = gym.make(env_id)
        policy = make_policy(policy_name, env, **switches)
        obs, _ = env.reset(seed=seed)
        actions, done = [], False
        while not done:
            action, _ = policy.predict(obs)
            actions.append(action)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        env.close()
        return np.array(actions), info, truncated, policy

    return play
