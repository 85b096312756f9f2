"""cpc with the additions it had when these were recorded, pinned, and its fast admissibility checks.

collision_aware's time-to-contact test and tip_first's wrist test are computed the fast way, and a distance
within EDGE_MARGIN_M of its clearance is measured the plain way, so the verdicts are the plain ones.  The
pins were recorded with the plain checks (before the speed-up); the fast ones give the same actions bit for
bit on the recording machine, and the tolerances are those of test_cpc_speed_equivalence (another platform's
last-bit rounding).  A batch of observations is served row for row as independent policies serve them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import contact, make_policy
from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.params import RobotParams

ACTION_ATOL = 1e-6
TIME_ATOL_S = 1e-6
CLEARANCE_M = 0.05 + 0.04 + 0.05  # target radius + link radius + cpc's margin, as cpc asks
# Additions made after the pins were recorded, off: the pins guard the fast checks' arithmetic, not the strategy
# (the later additions have their own tests in test_cpc_additions.py).
LATER_ADDITIONS_OFF = {"terminal_integral": False, "both_elbows": False}


class Pinned(NamedTuple):
    env: str
    seed: int
    steps: int
    reason: str
    t: float
    config: tuple[float, float]  # the last plan's Θ_bst (rad)
    action_sum: tuple[float, float, float]
    action_abs_sum: tuple[float, float, float]
    sampled_steps: tuple[int, ...]
    sampled_actions: tuple[tuple[float, float, float], ...]


PINNED = (
    Pinned(  # the target meets the arm in the end: collision_aware's and tip_first's checks on every step
        "SpaceCapture-CaseA-v1",
        300014,
        steps=873,
        reason="collision",
        t=43.650000000000006,
        config=(2.035613830159682, -2.276141169111646),
        action_sum=(4.422038237098604, -7.692437002886436, -9.296825147097934),
        action_abs_sum=(446.2872805404477, 24.934182519107708, 11.726728617969911),
        sampled_steps=(0, 79, 159, 238, 317, 396, 476, 555, 634, 713, 793, 872),
        sampled_actions=(
            (-0.054651692509651184, -0.003818713128566742, -0.0003299983509350568),
            (0.45533639192581177, -0.008060101419687271, 0.016134947538375854),
            (0.6665823459625244, 0.005373333115130663, 0.002316376892849803),
            (0.8824533820152283, 0.014143516309559345, -0.008638234809041023),
            (0.20940889418125153, -0.025272106751799583, -0.02693452686071396),
            (-0.11180324107408524, -0.03611363470554352, -0.029473457485437393),
            (-0.4210021197795868, -0.029936231672763824, -0.024797607213258743),
            (-0.444558322429657, -0.024952536448836327, -0.016889464110136032),
            (-0.8631466627120972, -0.0358101911842823, -0.010933652520179749),
            (-0.7604115009307861, -0.029588518664240837, -0.009404029697179794),
            (0.24468936026096344, 0.010101381689310074, -0.0009320041863247752),
            (0.0728072077035904, -0.013706939294934273, -0.007374193519353867),
        ),
    ),
    Pinned(  # tip_first's case (test_cpc_additions): captured
        "SpaceCapture-CaseA-v1",
        300059,
        steps=1087,
        reason="captured",
        t=54.35,
        config=(1.446730521014076, -2.1724374243022764),
        action_sum=(-16.822057490724546, -0.03879244517202096, -2.0352114130823793),
        action_abs_sum=(398.2012221913683, 19.89652707029063, 4.910730279057589),
        sampled_steps=(0, 99, 197, 296, 395, 494, 592, 691, 790, 889, 987, 1086),
        sampled_actions=(
            (-0.09665597975254059, -0.006848988588899374, -0.0018234698800370097),
            (0.6859366297721863, 0.02741667814552784, 0.0004213145293761045),
            (0.2942141890525818, -0.01417321152985096, 0.0144520103931427),
            (0.32947292923927307, 0.05274032801389694, -0.008501862175762653),
            (-1.0, -0.04177035391330719, -0.010540105402469635),
            (-0.4353317618370056, -0.003017270704731345, -0.0012499993899837136),
            (0.23199333250522614, 0.009587492793798447, -0.001630156533792615),
            (0.06518605351448059, 0.0045632836408913136, 0.0002059461548924446),
            (0.08724106103181839, 0.003868796629831195, 0.0007064268575049937),
            (0.016083363443613052, 0.005185536574572325, -0.001436266116797924),
            (0.049344249069690704, 0.0023042147513478994, 0.0017608877969905734),
            (-0.22342157363891602, -0.017901219427585602, 0.0005781479412689805),
        ),
    ),
    Pinned(  # rate mode
        "SpaceCapture-CaseA-Learn-v1",
        300000,
        steps=206,
        reason="captured",
        t=41.1375,
        config=(-0.2820957824621022, 2.2867422520009635),
        action_sum=(137.3746260800399, -47.74650067277253, 48.049911441252334),
        action_abs_sum=(138.11596490303054, 50.20806992985308, 48.053672886657296),
        sampled_steps=(0, 19, 37, 56, 75, 93, 112, 130, 149, 168, 186, 205),
        sampled_actions=(
            (-0.01478765532374382, 0.0, 0.0),
            (0.4164280891418457, -0.620309591293335, 0.6159761548042297),
            (1.0, -0.5477468967437744, 0.7141242027282715),
            (1.0, -0.5517234802246094, 0.7110564112663269),
            (1.0, -0.35893896222114563, 0.2969312369823456),
            (0.999965488910675, 0.010495717637240887, 0.00261353119276464),
            (1.0, 0.012576295994222164, 0.0033926591277122498),
            (0.9920786619186401, 0.006022077053785324, -0.0005163908936083317),
            (0.51850825548172, 0.02036711946129799, 0.010680020786821842),
            (0.31106528639793396, 0.004864851478487253, 0.014391728676855564),
            (0.09463591128587723, -0.24479268491268158, 0.2016754150390625),
            (0.09671323746442795, -0.6968784928321838, 0.3660687208175659),
        ),
    ),
)


@pytest.mark.parametrize("pinned", PINNED, ids=lambda p: f"{p.env}-{p.seed}")
def test_default_cpc_outcome_and_actions_are_pinned(pinned: Pinned, play_episode) -> None:
    actions, info, _, policy = play_episode(pinned.env, pinned.seed, "cpc", **LATER_ADDITIONS_OFF)
    assert len(actions) == pinned.steps
    assert info["termination_reason"] == pinned.reason
    assert info["t"] == pytest.approx(pinned.t, abs=TIME_ATOL_S)
    np.testing.assert_allclose(policy.plan.capture_configuration, pinned.config, atol=1e-9)
    wide = np.array(actions, dtype=np.float64)
    np.testing.assert_allclose(wide.sum(axis=0), pinned.action_sum, atol=ACTION_ATOL * pinned.steps)
    np.testing.assert_allclose(np.abs(wide).sum(axis=0), pinned.action_abs_sum, atol=ACTION_ATOL * pinned.steps)
    np.testing.assert_allclose(wide[list(pinned.sampled_steps)], pinned.sampled_actions, atol=ACTION_ATOL)


def test_batched_rows_equal_independent_policies() -> None:
    """Row i of a batched predict is what a policy of its own gives that env, bit for bit, plan included;
    ``episode_start`` restarts a row as a reset does."""
    seeds, steps, restart = (300000, 300014, 300030), 200, 100
    envs = [gym.make("SpaceCapture-CaseA-v1") for _ in seeds]
    batched = make_policy("cpc", envs[0])
    singles = [make_policy("cpc", env) for env in envs]
    obs = [env.reset(seed=seed)[0] for env, seed in zip(envs, seeds, strict=True)]
    starts = np.ones(len(envs), bool)
    for step in range(steps):
        if step == restart:  # row 1 begins a new episode
            obs[1] = envs[1].reset(seed=seeds[1] + 1)[0]
            singles[1].reset()
            starts[1] = True
        rows, _ = batched.predict(np.stack(obs), episode_start=starts)
        starts[:] = False
        for i, (env, policy) in enumerate(zip(envs, singles, strict=True)):
            action, _ = policy.predict(obs[i])
            assert np.array_equal(rows[i], action), (step, i)
            plan, row = policy.plan, batched._copies[i].plan
            assert (plan.case, plan.mode, plan.feasible_points) == (row.case, row.mode, row.feasible_points)
            for a, b in ((plan.capture_configuration, row.capture_configuration), (plan.t_left, row.t_left)):
                assert (a is None and b is None) or np.array_equal(a, b), (step, i)
            obs[i], _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                obs[i] = env.reset()[0]
                policy.reset()
                starts[i] = True


# --- the fast checks against the plain computations they replace ---------------------------------------------
@pytest.fixture(scope="module")
def robot() -> tuple[RobotParams, FreeFloatingModel]:
    params = RobotParams()
    return params, FreeFloatingModel.from_params(params)


def _contact_case(rng: np.random.Generator, params: RobotParams, n: int, on_grid: bool) -> tuple:
    """Random candidates of the time-to-contact test; ``on_grid``: tested limits exactly on the sample grid."""
    t1, t2 = rng.uniform(-3.0, 3.0, n), rng.uniform(-3.0, 3.0, n)
    angle = rng.uniform(-math.pi, math.pi)
    speed = 10 ** rng.uniform(-3.0, -0.5)
    velocity = speed * np.array([math.cos(angle), math.sin(angle)])
    start = -velocity / speed * rng.uniform(0.0, 6.0) + rng.normal(0.0, 0.7, 2)
    capture_s = rng.uniform(-0.5, 9.0, n)
    if on_grid:  # capture_s − clearance − gripper on a sample k·step·speed (and a last bit either side)
        step_s = contact.CONTACT_SAMPLE_M / math.sqrt(float(velocity @ velocity))
        capture_s = (rng.integers(0, 60, n) * step_s) * speed + CLEARANCE_M + params.gripper_length
        capture_s = capture_s + rng.choice([0.0, 1e-15, -1e-15], n)
    joints, travel = rng.uniform(-3.0, 3.0, 2), rng.uniform(0.0, 60.0, n)
    attitude_now, attitude_goal = rng.uniform(-math.pi, math.pi, 2)
    return attitude_now, attitude_goal, joints, t1, t2, capture_s, start, velocity, travel


def test_contact_free_capture_equals_measuring_every_sample(robot) -> None:
    params, model = robot
    rng = np.random.default_rng(21)
    rejected = 0
    for trial in range(1500):
        case = _contact_case(rng, params, int(rng.integers(1, 9)), on_grid=trial % 2 == 1)
        args = (model, params, *case, CLEARANCE_M)
        plain = contact._contact_free_capture_every_sample(*args)
        np.testing.assert_array_equal(contact.contact_free_capture(*args), plain, err_msg=f"trial {trial}")
        rejected += int((~plain).sum())
    assert rejected > 1500  # both verdicts are exercised


def test_contact_free_capture_at_the_clearance_edge(robot) -> None:
    """At the clearance where the plain verdict flips (found to the last bit), and a hair either side."""
    params, model = robot
    rng = np.random.default_rng(22)
    flips = 0
    while flips < 25:
        case = _contact_case(rng, params, 1, on_grid=False)

        def plain(clearance: float, case: tuple = case) -> bool:
            return bool(contact._contact_free_capture_every_sample(model, params, *case, clearance)[0])

        lo, hi = 0.0, 1.0
        if plain(lo) == plain(hi):
            continue
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if plain(mid) == plain(lo) else (lo, mid)
        flips += 1
        for clearance in (lo, hi, math.nextafter(lo, 0.0), math.nextafter(hi, 1.0), lo - 1e-10, hi + 1e-10):
            fast = bool(contact.contact_free_capture(model, params, *case, clearance)[0])
            assert fast == plain(clearance), (flips, clearance)


def test_wrist_clears_path_end_equals_the_outline_reference(robot) -> None:
    params, model = robot
    rng = np.random.default_rng(23)
    stretch = CLEARANCE_M + params.gripper_length
    dropped = 0
    for trial in range(2000):
        n = int(rng.integers(1, 9))
        t1, t2 = rng.uniform(-3.0, 3.0, n), rng.uniform(-3.0, 3.0, n)
        angle = rng.uniform(-math.pi, math.pi)
        direction = np.array([math.cos(angle), math.sin(angle)])
        start = -direction * rng.uniform(0.0, 4.0) + rng.normal(0.0, 0.7, 2)
        capture_s, attitude = rng.uniform(-0.5, 6.0, n), rng.uniform(-math.pi, math.pi)
        clearance = rng.uniform(0.05, 1.5)
        if trial % 2:  # the clearance at the reference's own gap for the first candidate, to the last bit
            wrist = contact.robot_outline(model, params, np.full(n, attitude), t1, t2)[3]
            along = (wrist - start) @ direction
            across = (wrist - start) @ np.array([-direction[1], direction[0]])
            nearest = np.clip(along, np.maximum(capture_s - stretch, 0.0), capture_s)
            clearance = float(np.hypot(along - nearest, across)[0]) + (0.0, 1e-12, -1e-12, 1e-10)[trial // 2 % 4]
        args = (model, params, attitude, t1, t2, capture_s, start, direction, clearance, stretch)
        reference = contact._wrist_clears_path_end_by_outline(*args)
        np.testing.assert_array_equal(contact.wrist_clears_path_end(*args), reference, err_msg=f"trial {trial}")
        dropped += int((~reference).sum())
    assert dropped > 1000
