"""cpc's compiled branch search (baselines.compiled_choice) against the ranked search it replaced, bit for bit."""

from __future__ import annotations

import collections
import math

import gymnasium as gym
import numpy as np
import pytest
from test_decision_kernels import SAMPLES, _episode_actions, random_state, reading_of, robot  # noqa: F401

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import compiled_choice, make_policy

# cpc's switches that reach the compiled branch search (a check, or the reach-in-time question, is on)
SWITCH_SETS = (
    {},  # cpc as shipped
    {"reach_in_time": False},
    {"collision_aware": False},
    {"tip_first": False, "avoid_arm_in_path": False, "collision_aware": False},  # reach in time alone
    {"tip_first": False, "reach_in_time": False, "avoid_arm_in_path": False},  # the contact check alone
)


def _comparable(answer):
    choice, evading, ready = answer
    if choice is not None:
        config, point, dexterity, time_to_point, feasible = choice
        choice = (config.tolist(), np.asarray(point).tolist(), dexterity, time_to_point, feasible)
    return choice, evading, ready


@pytest.fixture
def statuses(monkeypatch):
    """The statuses the compiled search answered with, counted."""
    seen: collections.Counter = collections.Counter()
    original = compiled_choice.branch_choice

    def counting(*args):
        out = original(*args)
        seen[out[0]] += 1
        return out

    monkeypatch.setattr(compiled_choice, "branch_choice", counting)
    return seen


@pytest.mark.parametrize("switches", SWITCH_SETS, ids=lambda s: ",".join(f"{k}={v}" for k, v in s.items()) or "cpc")
def test_compiled_branch_search_is_the_ranked_search(robot, switches, statuses):  # noqa: F811
    """Random lines, attitudes, joints, preferences, both elbows and both travel rules: the same answer."""
    vm, _, _ = robot
    env = gym.make("SpaceCapture-CaseA-v1")
    policy = make_policy("cpc", env, **switches)
    env.close()
    rng = np.random.default_rng(21)
    for _ in range(SAMPLES):
        state = random_state(rng)
        r = reading_of(vm, state)
        p, v = rng.normal(0, 1.5, 2), rng.normal(0, 0.05, 2)
        attitude = float(rng.uniform(-math.pi, math.pi))
        prefer = None if rng.random() < 0.3 else rng.uniform(-3, 3, 2)
        for elbow in (1.0, -1.0):
            in_limit = bool(rng.random() < 0.5)
            compiled = policy._branch_choice(r, p, v, attitude, elbow, prefer, in_limit)
            ranked = policy.ranked_branch_choice(r, p, v, attitude, elbow, prefer, in_limit)
            assert _comparable(compiled) == _comparable(ranked)
    # every answer but the hand-back is compared (the hand-back is the ranked search itself)
    assert statuses[compiled_choice.CHOSEN] > SAMPLES // 4 and statuses[compiled_choice.NO_CHOICE] > 10
    if switches.get("collision_aware", True) and any(switches.get(k, True) for k in ("tip_first", "reach_in_time")):
        assert statuses[compiled_choice.EVADE] > 5


def test_compiled_branch_search_in_whole_episodes(monkeypatch):
    """Whole cpc episodes: the compiled search, the ranked one alone, and the compiled one handing random
    branches back give the same actions and plans, bit for bit; both elbows are searched."""
    rng = np.random.default_rng(22)
    original = compiled_choice.branch_choice
    in_limit_calls = 0

    def handing_back(*args):
        nonlocal in_limit_calls
        out = original(*args)
        in_limit_calls += args[1][7]  # the checks' in_limit: both_elbows' other branch
        return (compiled_choice.HANDED_BACK, *out[1:]) if rng.random() < 0.3 else out

    def ranked_only(*args):
        return (compiled_choice.HANDED_BACK, *original(*args)[1:])

    for env_id, seed in (("SpaceCapture-CaseA-v1", 1_000_000), ("SpaceCapture-CaseC-v1", 1_000_001),
                         ("SpaceCapture-Random-v1", 1_000_003)):  # fmt: skip
        env = gym.make(env_id)
        with monkeypatch.context() as mp:
            mp.setattr(compiled_choice, "branch_choice", ranked_only)
            expected = _episode_actions(env, make_policy("cpc", env), seed)
        assert _episode_actions(env, make_policy("cpc", env), seed) == expected
        with monkeypatch.context() as mp:
            mp.setattr(compiled_choice, "branch_choice", handing_back)
            assert _episode_actions(env, make_policy("cpc", env), seed) == expected
        env.close()
    assert in_limit_calls > 0
