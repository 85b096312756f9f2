"""cpc's compiled branch search (baselines.compiled_choice) against the ranked search it replaced, bit for bit."""

from __future__ import annotations

import collections
import math

import gymnasium as gym
import numpy as np
import pytest
from test_decision_kernels import SAMPLES, _episode_actions, random_state, reading_of, robot  # noqa: F401

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import compiled_choice, compiled_decision, decision_kernels, make_policy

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


def _line_numbers(policy):
    """decide's line_numbers for capture_search, from the policy's packed constants and numbers."""
    c = dict(zip(decision_kernels.CONSTANTS, policy._plan_constants.tolist(), strict=True))
    n = dict(zip(compiled_decision.NUMBERS, policy._decision_numbers.tolist(), strict=True))
    return (c["b0"], c["l1"], c["l2"], n["joint_1_min"], n["joint_1_max"], n["joint_2_min"], n["joint_2_max"],
            int(n["chord_points"]), n["chord_shrink"], n["tie_band"], n["unsure_gap"])  # fmt: skip


def test_compiled_capture_search_is_capture_target(robot, monkeypatch):  # noqa: F811
    """The search inside the compiled decision against ``capture_target`` with the ranked search alone: random
    situations, both elbows (the branch adopted before or not), in and out of the terminal phase."""
    vm, _, _ = robot
    env = gym.make("SpaceCapture-CaseA-v1")
    policy = make_policy("cpc", env)
    env.close()
    original = compiled_choice.branch_choice
    rng = np.random.default_rng(23)
    seen: collections.Counter = collections.Counter()
    for _ in range(SAMPLES):
        state = random_state(rng)
        r = reading_of(vm, state)
        p, v = rng.normal(0, 1.5, 2), rng.normal(0, 0.05, 2)
        attitude = float(rng.uniform(-math.pi, math.pi))
        policy.reset()
        policy.terminal = bool(rng.random() < 0.2)
        policy._elbow = None if rng.random() < 0.5 else float(rng.choice([-1.0, 1.0]))
        previous = None if rng.random() < 0.3 else rng.uniform(-3, 3, 2)
        policy.plan.capture_configuration = previous
        elbow_before = policy._elbow
        prefer = policy.preferred_configuration(r)
        values = np.concatenate([state, np.zeros(5)])
        status, adopted, *found = compiled_choice.capture_search(
            policy._search, math.nan if elbow_before is None else elbow_before, policy.terminal, values, *p.tolist(),
            *v.tolist(), attitude, _line_numbers(policy), True, *prefer.tolist(),
        )  # fmt: skip
        with monkeypatch.context() as mp:  # after the kernel's call: it must not compile the stand-in
            mp.setattr(compiled_choice, "branch_choice", lambda *a: (compiled_choice.HANDED_BACK, *original(*a)[1:]))
            expected = policy.capture_target(r, p, v, attitude)
        seen[status] += 1
        if status == compiled_choice.HANDED_BACK:
            continue  # the Python search decides (evasion included)
        assert not policy.evading
        assert (adopted if adopted != 0.0 else elbow_before) == policy._elbow
        seen["adopted"] += adopted != 0.0
        if status == compiled_choice.NO_CHOICE:
            assert expected is None
        else:
            t1, t2, x, y, dexterity, time_to_point, feasible = found
            assert _comparable((expected, False, False))[0] == ([t1, t2], [x, y], dexterity, time_to_point, feasible)
    assert seen[compiled_choice.CHOSEN] > SAMPLES // 4 and seen[compiled_choice.NO_CHOICE] > 10
    assert seen["adopted"] > 5 and seen[compiled_choice.HANDED_BACK] > 5


def test_compiled_capture_search_in_whole_episodes(monkeypatch):
    """Whole cpc episodes, bit for bit: the Python decision with the ranked search alone (the reference), the
    compiled decision with its own search (as shipped), and the compiled decision leaving the search to
    Python, whose branch kernel hands random branches back to the ranked search."""
    rng = np.random.default_rng(22)
    original = compiled_choice.branch_choice
    decide = compiled_decision.decide
    in_limit_calls = 0
    outcomes: collections.Counter = collections.Counter()

    def handing_back(*args):
        nonlocal in_limit_calls
        out = original(*args)
        in_limit_calls += args[1][7]  # the checks' in_limit: both_elbows' other branch
        return (compiled_choice.HANDED_BACK, *out[1:]) if rng.random() < 0.3 else out

    def ranked_only(*args):
        return (compiled_choice.HANDED_BACK, *original(*args)[1:])

    def recording(*args):
        out = decide(*args)
        outcomes[out[0]] += 1
        return out

    for env_id, seed in (("SpaceCapture-CaseA-v1", 1_000_000), ("SpaceCapture-CaseC-v1", 1_000_001),
                         ("SpaceCapture-Random-v1", 1_000_003)):  # fmt: skip
        env = gym.make(env_id)
        with monkeypatch.context() as mp:
            mp.setattr(compiled_choice, "branch_choice", ranked_only)
            python = make_policy("cpc", env)
            python.compiled_kind = None
            expected = _episode_actions(env, python, seed)
        with monkeypatch.context() as mp:
            mp.setattr(compiled_decision, "decide", recording)
            assert _episode_actions(env, make_policy("cpc", env), seed) == expected
        with monkeypatch.context() as mp:
            mp.setattr(compiled_choice, "branch_choice", handing_back)
            policy = make_policy("cpc", env)
            policy._search = compiled_choice.no_search()
            assert _episode_actions(env, policy, seed) == expected
        env.close()
    assert in_limit_calls > 0
    # the search answers inside the compiled decision; the Python one only where it hands a branch back
    assert outcomes[compiled_decision.CAPTURE] > 1000
    assert 0 < outcomes[compiled_decision.NEEDS_CHOICE] < outcomes[compiled_decision.CAPTURE] // 50


def test_a_grid_without_its_ranking_goes_to_the_ranked_search(robot):  # noqa: F811
    """chord_on_line gives no ranking where a feasible point's D is NaN: the compiled checked search must not
    read the empty ranking, but hand the question to the ranked search."""
    from baselines import chord, kernels

    vm, _, limits = robot
    env = gym.make("SpaceCapture-CaseA-v1")
    policy = make_policy("cpc", env)
    env.close()
    state = np.array([0.3, 0.0, 0.5, 1.2, 0.0, 0.0])
    r = reading_of(vm, state)
    p, v = np.array([1.6, -1.2]), np.array([-0.01, 0.02])
    lims = (limits.joint_angle_min, limits.joint_angle_max)
    candidates = chord.chord_candidates(vm, 0.3, p, v, 1.0, *lims)
    assert candidates is not None and candidates.ok.any()
    candidates.ranked = np.empty(0, np.int64)
    memo = candidates.memo(policy.admissibility(r, p, v, 0.3))
    assert candidates._best_compiled(0.0, None, memo) is kernels.UNSURE
