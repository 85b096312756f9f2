"""cpc's approach additions: arrive early (joint space at the rate limit), tip first, and the checks' chaining."""

from __future__ import annotations

import ast
import math

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import contact, make_policy
from baselines.capture import APPROACH_SWITCH_RAD
from baselines.cpc import _all_of

PAPER_CAPTURE_S = 51.35  # cpc's capture time on the paper's §4 case (results/paper), as the paper's timed approach
RATE_LIMIT_SLACK = 1.05  # the joint loops overshoot the planned rate norm by a few per cent at the start


def _paper_approach(arrive_early: bool) -> tuple[float | None, float, float, str | None, float, int]:
    """(first time Θ is within the hand-over band of Θ_bst, peak joint-rate norm, end time, outcome, rate limit,
    how often the arm yielded to the base (§3.6))."""
    env = gym.make("SpaceCapture-Paper-v1")
    policy = make_policy("cpc", env, arrive_early=arrive_early)
    obs, info = env.reset(seed=0)
    policy.reset()
    near, peak = None, 0.0
    while True:
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        peak = max(peak, float(np.linalg.norm(info["joint_rates"])))
        plan = policy.plan.capture_configuration
        if near is None and plan is not None and np.max(np.abs(info["joint_angles"] - plan)) < APPROACH_SWITCH_RAD:
            near = info["t"]
        if terminated or truncated:
            return near, peak, info["t"], info["termination_reason"], policy.rate_max, policy.plan.replans


def test_arrive_early_reaches_the_capture_configuration_at_the_rate_limit_and_waits() -> None:
    """The paper's case: Θ must turn 117° in θ1.  At the 0.09 rad/s rate norm that is ≈ 23 s plus the ramp;
    the timed approach (eq 36) gets there only just before the target does."""
    near_early, peak_early, end_early, outcome_early, rate_max, _ = _paper_approach(True)
    near_timed, _, end_timed, outcome_timed, _, replans_timed = _paper_approach(False)
    assert outcome_early == outcome_timed == "captured"
    assert replans_timed == 0  # the timed approach never pushes the base out of §3.6's bounds here
    travel_s = math.radians(117.0) / rate_max
    assert near_early < travel_s + 5.0 < near_timed  # early: within a ramp of the straight joint path
    assert end_timed - near_timed < 5.0 < end_early - near_early  # the early arm waits for the target
    assert 0.95 * rate_max < peak_early <= RATE_LIMIT_SLACK * rate_max
    assert end_early == pytest.approx(PAPER_CAPTURE_S, abs=1.0)  # the target, not the arm, sets the time


def _stretched_arm() -> tuple[object, np.ndarray, np.ndarray]:
    env = gym.make("SpaceCapture-Paper-v1")
    policy = make_policy("cpc", env, tip_first=True)
    params = policy.knowledge.params
    t1, t2 = np.zeros(1), np.zeros(1)
    _, _, _, wrist = contact.robot_outline(policy.model, params, np.zeros(1), t1, t2)
    tip = wrist[0] + np.array([params.gripper_length, 0.0])  # the arm lies along +x at attitude 0
    return policy, tip, np.array([t1[0], t2[0]])


def test_tip_first_keeps_a_target_meeting_the_gripper_head_on() -> None:
    policy, tip, (t1, t2) = _stretched_arm()
    v = np.array([-0.05, 0.0])  # from beyond the tip, toward the base
    start = tip + np.array([1.0, 0.0])
    check = policy.tip_first_check(start, v, 0.0)
    assert check(np.array([t1]), np.array([t2]), np.array([1.0])).tolist() == [True]
    side = tip + np.array([0.0, -1.0])  # across the tip, perpendicular to link 2: the wrist is 0.15 m off the path
    check = policy.tip_first_check(side, np.array([0.0, 0.05]), 0.0)
    assert check(np.array([t1]), np.array([t2]), np.array([1.0])).tolist() == [True]


def test_tip_first_drops_a_target_that_passes_the_wrist() -> None:
    """Coming from behind the hand at 30° to link 2, the path passes 0.15·sin 30° = 0.075 m from the wrist
    (less than the 0.11 m the check asks: contact at 0.09 m) 0.13 m before the tip: the target meets link 2
    before the gripper."""
    policy, tip, (t1, t2) = _stretched_arm()
    direction = np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    start = tip - 1.0 * direction
    v = 0.05 * direction
    check = policy.tip_first_check(start, v, 0.0)
    assert check(np.array([t1]), np.array([t2]), np.array([1.0])).tolist() == [False]
    # avoid_arm_in_path alone keeps it: it leaves the last clearance + gripper length before the point untested.
    clear = policy.path_clearance_check(start, v, 0.0)
    assert clear(np.array([t1]), np.array([t2]), np.array([1.0])).tolist() == [True]


def test_chained_checks_equal_the_and_of_each_check() -> None:
    """Later checks see only what earlier ones kept; the verdicts equal every check applied to every point."""
    rng = np.random.default_rng(3)
    t1, t2, s = rng.uniform(-3, 3, (3, 200))
    calls = []

    def first(a, b, c):
        return a > 0

    def second(a, b, c):
        calls.append(len(a))
        return b + c > 0

    np.testing.assert_array_equal(_all_of([first, second])(t1, t2, s), (t1 > 0) & (t2 + s > 0))
    assert calls == [int(np.sum(t1 > 0))]
    none_kept = _all_of([lambda a, b, c: np.zeros(len(a), bool), second])
    assert not none_kept(t1, t2, s).any() and calls == [int(np.sum(t1 > 0))]  # the second is not asked at all


def test_trace_names_the_part_hit_and_tip_first_avoids_it(capsys: pytest.CaptureFixture[str]) -> None:
    """Training-side seed 300 059 (Case A): without tip_first the target slides along link 2 into it;
    with it cpc picks another point and captures.  The trace's last line reads the part from the physics."""
    from baselines.trace import trace

    assert trace("SpaceCapture-CaseA-v1", 300059, 100.0, {"tip_first": False}) == "collision"
    lines = capsys.readouterr().out.splitlines()
    parts = ast.literal_eval(lines[-2].split("parts ")[1])
    assert parts["link2"] <= 0.0 < parts["link1"]
    assert trace("SpaceCapture-CaseA-v1", 300059, 100.0, {}) == "captured"


def test_both_elbows_takes_the_other_branch_when_this_ones_points_come_too_late() -> None:
    """Training-side seed 300 014 (Case A): on the arm's elbow branch Θ_bst needs θ1 to turn ≈ 234° the long way
    (the ±170° limits forbid the short one) and no chord point there is clear and reached in time: the arm sweeps
    through the path late and link 1 is hit.  The other branch (θ2 of the other sign, the same D) has a point."""
    from baselines.trace import trace

    assert trace("SpaceCapture-CaseA-v1", 300014, 100.0, {"both_elbows": False}) == "collision"
    assert trace("SpaceCapture-CaseA-v1", 300014, 100.0, {}) == "captured"


def test_both_elbows_times_the_other_branch_along_the_in_limit_joint_path() -> None:
    """Training-side seed 300 032 (Case A): the other branch's Θ_bst is 269° away in θ2 through θ2 = 0 but 91°
    the short way round through ±180°, which the limits forbid; timed the short way the plan flips to it, finds
    it late, flips back and never captures.  Timed along the in-limit path it stays and captures."""
    from baselines.trace import trace

    assert trace("SpaceCapture-CaseA-v1", 300032, 100.0, {}) == "captured"


def test_terminal_integral_closes_the_last_centimetre() -> None:
    """Training-side seed 300 042 (Random, a turning target): the filter lags the arc and the 2 s tracker holds
    the hand 14 mm off (0.002 m/s relative speed) until the target reaches the base; the integral closes it."""
    from baselines.trace import trace

    assert trace("SpaceCapture-Random-v1", 300042, 100.0, {"terminal_integral": False}) == "collision"
    assert trace("SpaceCapture-Random-v1", 300042, 100.0, {}) == "captured"
