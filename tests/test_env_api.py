"""Gymnasium/SB3 API conformance and the behaviour promised by ``SpaceCaptureEnv``'s docstring."""

import copy
import dataclasses
import math
import pickle
from collections import Counter

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import env_checker as gym_env_checker
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import SubprocVecEnv

from spacecapture_env import DECISION_RATE_HZ, ENV_IDS
from spacecapture_env.task import RewardWeights

ALL_IDS = list(ENV_IDS)
EXPECTED_IDS = {
    "SpaceCapture-Paper-v1",
    "SpaceCapture-CaseA-v1",
    "SpaceCapture-CaseB-v1",
    "SpaceCapture-CaseC-v1",
    "SpaceCapture-Random-v1",
    "SpaceCapture-v1",
}
REWARD_TERMS = [f.name for f in dataclasses.fields(RewardWeights)]
INFO_KEYS = {
    "is_success",
    "termination_reason",
    "t",
    "capture_error",
    "base_attitude",
    "base_rate",
    "joint_angles",
    "joint_rates",
    "wheel_momentum",
    "ee_position",
    "target_position",
    "angular_momentum",
    "linear_momentum",
    "case",
    *(f"reward_{name}" for name in REWARD_TERMS),
}
VECTOR_INFO_KEYS = {"joint_angles": (2,), "joint_rates": (2,), "ee_position": (2,), "target_position": (2,)}
DT = 1.0 / DECISION_RATE_HZ


def seeded_actions(n, seed=0, scale=1.0):
    return np.random.default_rng(seed).uniform(-scale, scale, size=(n, 3)).astype(np.float32)


def assert_infos_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        else:
            assert a[key] == b[key], key


def assert_infos_close(a, b, atol):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], (np.ndarray, float)) and not isinstance(a[key], bool):
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=atol, err_msg=key)
        else:
            assert a[key] == b[key], key


# --- registration and checkers ---------------------------------------------------------------
def test_registered_ids_are_the_documented_ones():
    assert set(ENV_IDS) == EXPECTED_IDS
    for env_id in EXPECTED_IDS:
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_the_env_is_the_one_owner_of_the_time_limit(env_id):
    spec = gym.spec(env_id)
    time_limit = ENV_IDS[env_id]["time_limit_s"]
    assert spec.max_episode_steps is None  # no registered TimeLimit that could disagree with time_limit_s
    env = gym.make(env_id)
    assert env.unwrapped.time_limit_s == time_limit
    assert env.unwrapped.decision_rate == 20.0
    env.close()


def test_a_longer_time_limit_is_honoured():
    """v1 before this fix: the registration's TimeLimit cut time_limit_s=200 at 120 s."""
    env = gym.make("SpaceCapture-v1", time_limit_s=200.0, decision_rate_hz=2.0)
    env.reset(seed=0)
    steps = 0
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(3))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and steps == 400 and info["t"] == pytest.approx(200.0)


@pytest.mark.filterwarnings("ignore:.*Box observation space m")
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_check_env(env_id):
    gym_env_checker.check_env(gym.make(env_id).unwrapped)


@pytest.mark.filterwarnings("ignore:.*Box observation space m")
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_check_env_other_checks(env_id, monkeypatch):
    """Everything ``check_env`` checks except step determinism (covered by the test above), render modes too."""
    monkeypatch.setattr(gym_env_checker, "check_step_determinism", lambda env: None)
    gym_env_checker.check_env(gym.make(env_id).unwrapped)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_sb3_check_env(env_id):
    sb3_check_env(gym.make(env_id), warn=True)


# --- determinism -----------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", ["SpaceCapture-Paper-v1", "SpaceCapture-Random-v1"])
def test_same_seed_same_trajectory(env_id):
    env_a, env_b = gym.make(env_id), gym.make(env_id)
    obs_a, info_a = env_a.reset(seed=42)
    obs_b, info_b = env_b.reset(seed=42)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert_infos_equal(info_a, info_b)
    for action in seeded_actions(200, seed=3):
        out_a, out_b = env_a.step(action), env_b.step(action)
        np.testing.assert_array_equal(out_a[0], out_b[0])
        assert out_a[1:4] == out_b[1:4]
        assert_infos_equal(out_a[4], out_b[4])
        if out_a[2] or out_a[3]:
            break


def test_different_seeds_different_noise():
    env_a, env_b = gym.make("SpaceCapture-Paper-v1"), gym.make("SpaceCapture-Paper-v1")
    obs_a, info_a = env_a.reset(seed=0)
    obs_b, info_b = env_b.reset(seed=1)
    # Same (fixed) paper state, different sensor noise.
    assert info_a["base_attitude"] == info_b["base_attitude"]
    np.testing.assert_array_equal(info_a["joint_angles"], info_b["joint_angles"])
    assert not np.array_equal(obs_a, obs_b)
    obs_a, *_ = env_a.step(np.zeros(3, dtype=np.float32))
    obs_b, *_ = env_b.step(np.zeros(3, dtype=np.float32))
    assert not np.array_equal(obs_a, obs_b)


def test_seed_changes_sampled_scenario():
    env = gym.make("SpaceCapture-CaseA-v1")
    starts = {tuple(env.reset(seed=s)[1]["target_position"]) for s in range(5)}
    assert len(starts) == 5


def test_reseeding_same_env_reproduces_a_fresh_env():
    actions = seeded_actions(20, seed=9)
    fresh = gym.make("SpaceCapture-Paper-v1")
    fresh.reset(seed=5)
    reference = [fresh.step(a) for a in actions]
    used = gym.make("SpaceCapture-Paper-v1")
    used.reset(seed=1)
    for a in seeded_actions(30, seed=1):
        used.step(a)
    used.reset(seed=5)
    for a, ref in zip(actions, reference, strict=True):
        out = used.step(a)
        np.testing.assert_array_equal(out[0], ref[0])
        assert out[1] == ref[1]
        assert_infos_equal(out[4], ref[4])


# --- info and reward -------------------------------------------------------------------------
def check_info(info):
    missing = INFO_KEYS - info.keys()
    assert not missing, f"info lacks {sorted(missing)}"
    for key, shape in VECTOR_INFO_KEYS.items():
        assert np.shape(info[key]) == shape, key
    assert np.shape(info["linear_momentum"]) == (2,)
    assert info["case"] in ("A", "B", "C", "D")
    assert isinstance(info["is_success"], bool)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_info_keys_and_dense_reward_is_sum_of_terms(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=11)
    check_info(info)
    assert {k for k in info if k.startswith("reward_")} == {f"reward_{n}" for n in REWARD_TERMS}
    for action in seeded_actions(30, seed=4):
        _, reward, terminated, truncated, info = env.step(action)
        check_info(info)
        total = sum(info[f"reward_{name}"] for name in REWARD_TERMS)
        assert reward == pytest.approx(total, abs=1e-12)
        assert not (terminated or truncated)
    assert info["t"] == pytest.approx(30 * DT, abs=1e-9)


def test_sparse_reward_is_zero_without_capture():
    env = gym.make("SpaceCapture-Paper-v1", reward_mode="sparse")
    env.reset(seed=0)
    terms_seen = 0.0
    for action in seeded_actions(100, seed=5):
        _, reward, terminated, _, info = env.step(action)
        assert reward == 0.0
        assert not info["is_success"] and not terminated
        terms_seen += abs(info["reward_progress"]) + abs(info["reward_control_effort"])
    assert terms_seen > 0.0  # the terms are still reported in sparse mode


def test_zero_weights_give_zero_dense_reward():
    env = gym.make("SpaceCapture-Paper-v1", reward_weights=dict.fromkeys(REWARD_TERMS, 0.0))
    env.reset(seed=0)
    for action in seeded_actions(20, seed=6):
        _, reward, *_ = env.step(action)
        assert reward == 0.0


def capture_scenario(vm, paper_scenario):
    """Target parked exactly on the end effector of the paper's start pose."""
    th0 = math.radians(paper_scenario["base_attitude_deg"])
    joints = [math.radians(v) for v in paper_scenario["joint_angles_deg"]]
    paper_scenario["target"] = {"kind": "line", "start": list(vm.end_effector(th0, joints)), "velocity": [0.0, 0.0]}
    return paper_scenario


@pytest.mark.parametrize(("mode", "expected"), [("dense", None), ("sparse", 1.0)])
def test_capture_terminates_with_success(vm, paper_scenario, mode, expected):
    env = gym.make("SpaceCapture-v1", reward_mode=mode)
    _, info = env.reset(seed=0, options={"scenario": capture_scenario(vm, paper_scenario)})
    assert info["capture_error"] < 1e-9
    _, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
    assert terminated and not truncated
    assert info["is_success"] and info["termination_reason"] == "captured"
    assert info["reward_capture"] == RewardWeights().capture
    if expected is None:
        assert reward == pytest.approx(sum(info[f"reward_{n}"] for n in REWARD_TERMS), abs=1e-12)
        assert reward > 9.0
    else:
        assert reward == expected


def test_collision_terminates_with_failure(paper_scenario):
    # A target parked on the system CoM sits inside the base (a 1 m square around its CoM).
    paper_scenario["target"] = {"kind": "line", "start": [0.0, 0.0], "velocity": [0.0, 0.0]}
    env = gym.make("SpaceCapture-v1")
    env.reset(seed=0, options={"scenario": paper_scenario})
    _, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
    assert terminated and not truncated
    assert not info["is_success"] and info["termination_reason"] == "collision"
    assert info["reward_collision"] == -RewardWeights().collision
    assert reward < -9.0
    # No contact impulse: the robot's momenta stay those of a free-floating system.
    assert abs(info["angular_momentum"]) < 1e-9
    assert np.abs(info["linear_momentum"]).max() < 1e-9


# --- observation vs true state -----------------------------------------------------------------
def expected_observation(info, wheel_momentum_max=12.0):
    th0 = info["base_attitude"]
    th1, th2 = info["joint_angles"].tolist()
    w1, w2 = info["joint_rates"].tolist()
    dx = info["target_position"][0] - info["ee_position"][0]
    dy = info["target_position"][1] - info["ee_position"][1]
    c, s = math.cos(th0 + th1 + th2), math.sin(th0 + th1 + th2)
    return np.array(
        [
            math.cos(th0),
            math.sin(th0),
            info["base_rate"],
            math.cos(th1),
            math.sin(th1),
            math.cos(th2),
            math.sin(th2),
            w1,
            w2,
            info["wheel_momentum"] / wheel_momentum_max,
            c * dx + s * dy,
            -s * dx + c * dy,
        ],
        dtype=np.float32,
    )


def test_noise_free_observation_is_the_true_state(zero_noise):
    env = gym.make("SpaceCapture-Random-v1", sensor_noise=zero_noise)
    obs, info = env.reset(seed=3)
    np.testing.assert_array_equal(obs, expected_observation(info))
    for action in seeded_actions(60, seed=7):
        obs, _, terminated, truncated, info = env.step(action)
        np.testing.assert_array_equal(obs, expected_observation(info))
        assert env.observation_space.contains(obs)
        assert not (terminated or truncated)
    # The camera reading is the target in link 2's frame: rotating it back gives the world offset.
    hand = info["base_attitude"] + info["joint_angles"].sum()
    c, s = math.cos(hand), math.sin(hand)
    world = np.array([c * obs[10] - s * obs[11], s * obs[10] + c * obs[11]])
    np.testing.assert_allclose(world, info["target_position"] - info["ee_position"], atol=1e-5)


def test_default_noise_has_the_paper_standard_deviations():
    """σ = 0.1° on angles, 0.1°/s on rates, 5 mm on the camera (eqs 54–56): estimated from 400 samples."""
    env = gym.make("SpaceCapture-Paper-v1")
    samples = [env.reset(seed=0)]
    for action in seeded_actions(399, seed=8, scale=0.3):
        obs, _, _, _, info = env.step(action)
        samples.append((obs, info))
    res = {"angle": [], "rate": [], "camera": []}
    for obs, info in samples:
        truth = expected_observation(info)
        for i, j in ((0, 1), (3, 4), (5, 6)):
            res["angle"].append(math.atan2(obs[j], obs[i]) - math.atan2(truth[j], truth[i]))
        res["rate"].extend((obs[[2, 7, 8]] - truth[[2, 7, 8]]).tolist())
        res["camera"].extend((obs[[10, 11]] - truth[[10, 11]]).tolist())
        assert obs[9] == truth[9]  # wheel tachometer is noise-free by default
    sigmas = {"angle": math.radians(0.1), "rate": math.radians(0.1), "camera": 0.005}
    for name, sigma in sigmas.items():
        r = np.array(res[name])
        assert 0.85 * sigma < r.std() < 1.15 * sigma, name
        assert abs(r.mean()) < 4 * sigma / math.sqrt(len(r)), name


# --- scenarios -----------------------------------------------------------------------------------
def test_paper_scenario_start_and_target_motion(vm):
    env = gym.make("SpaceCapture-Paper-v1")
    _, info = env.reset(seed=0)
    assert info["base_attitude"] == pytest.approx(math.radians(120.0), abs=1e-12)
    np.testing.assert_allclose(info["joint_angles"], np.radians([150.0, -90.0]), atol=1e-12)
    np.testing.assert_allclose(info["target_position"], [-4.0, -1.0], atol=1e-12)
    assert info["case"] == "B"
    assert info["base_rate"] == 0.0 and np.all(info["joint_rates"] == 0.0) and info["wheel_momentum"] == 0.0
    np.testing.assert_allclose(
        info["ee_position"], vm.end_effector(info["base_attitude"], info["joint_angles"]), atol=1e-12
    )
    n = 137
    for _ in range(n):
        _, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        assert not (terminated or truncated)
    expected = np.array([-4.0, -1.0]) + n * DT * np.array([0.0495, 0.0495])
    np.testing.assert_allclose(info["target_position"], expected, atol=1e-9)
    assert info["t"] == pytest.approx(n * DT, abs=1e-9)


@pytest.mark.parametrize("case", ["A", "B", "C"])
def test_case_envs_sample_their_case(case, vm, limits):
    env = gym.make(f"SpaceCapture-Case{case}-v1")
    margin = math.radians(10.0) - 1e-12
    for seed in range(20):
        _, info = env.reset(seed=seed)
        assert info["case"] == case, seed
        # Spec of the samplers (env docstring, "Starting State").
        assert np.hypot(*info["target_position"]) >= vm.rws_radius + 0.3 - 1e-9
        assert 0.03 - 1e-12 <= np.hypot(*info["target_velocity"]) <= 0.08 + 1e-12
        th1, th2 = info["joint_angles"]
        assert limits.joint_angle_min[0] + margin <= th1 <= limits.joint_angle_max[0] - margin
        assert math.radians(30.0) - 1e-12 <= abs(th2) <= math.radians(150.0) + 1e-12


def test_random_env_mixes_cases():
    env = gym.make("SpaceCapture-Random-v1")
    cases = Counter(env.reset(seed=seed)[1]["case"] for seed in range(60))
    # Fixed seeds: measured A 17, B 18, C 19, D 6 (the mix is 25/25/25/15 % arcs/10 % D).
    assert len(cases) >= 3
    assert set(cases) == {"A", "B", "C", "D"}
    assert 1 <= cases["D"] <= 15


def test_case_d_evaluation_episodes_cannot_be_captured():
    """The benchmark's ceiling on Random-v1: its Case D evaluation episodes are out of every policy's reach.

    Linear momentum stays zero, so the system CoM stays put, and the end effector is never farther from the
    CoM than the reachable-workspace radius (the virtual manipulator's full length).  A Case D target's
    realized path (random accelerations included) stays farther than that plus the capture tolerance, so
    no action can capture it: success on these 100 episodes is at most 100 − (the number of Case D).
    """
    env = gym.make("SpaceCapture-Random-v1")
    u = env.unwrapped
    case_d = [s for s in range(1_000_000, 1_000_100) if env.reset(seed=s)[1]["case"] == "D"]
    # Measured: 8 of the 100 (1 000 010, 029, 031, 051, 058, 063, 065, 078); the mix draws 10 % Case D.
    assert len(case_d) == 8
    for seed in case_d:
        _, info = env.reset(seed=seed)
        com0 = u.world.center_of_mass()
        closest = math.inf
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
            closest = min(closest, float(np.hypot(*(np.asarray(info["target_position"]) - com0))))
            done = terminated or truncated
        assert np.hypot(*(u.world.center_of_mass() - com0)) < 1e-6  # the CoM did not move
        assert not info["is_success"] and info["termination_reason"] is None
        # Measured closest approaches 2.83–3.28 m against the 2.43 m radius (≥ 0.4 m to spare).
        assert closest > u.vm.rws_radius + u.task.capture_tolerance, seed


def test_case_d_runs_to_truncation(paper_scenario):
    paper_scenario["target"] = {"kind": "line", "start": [-6.0, 4.0], "velocity": [0.05, 0.0]}
    env = gym.make("SpaceCapture-v1", time_limit_s=5.0, max_episode_steps=100)
    _, info = env.reset(seed=0, options={"scenario": paper_scenario})
    assert info["case"] == "D"
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        steps += 1
        assert not terminated
        if truncated:
            break
        assert steps < 100
    assert steps == 100
    assert info["case"] == "D" and info["termination_reason"] is None and not info["is_success"]
    assert info["t"] == pytest.approx(5.0, abs=1e-9)


def test_env_own_time_limit_truncates_without_wrapper():
    env = gym.make("SpaceCapture-v1", time_limit_s=2.0, max_episode_steps=1000).unwrapped
    env.reset(seed=0)
    truncated_at = None
    for k in range(1, 60):
        *_, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
        if truncated:
            truncated_at = k
            break
    assert truncated_at == 40


def test_case_d_sampler():
    env = gym.make("SpaceCapture-v1", scenario="D")
    for seed in range(5):
        assert env.reset(seed=seed)[1]["case"] == "D"


# --- actuators -----------------------------------------------------------------------------------
def test_rate_mode_joint_rate_tracking():
    env = gym.make("SpaceCapture-Paper-v1", control_mode="rate")
    env.reset(seed=0)
    for _ in range(40):
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0], dtype=np.float32))
    assert info["joint_rates"][0] == pytest.approx(0.1, rel=0.05)
    assert abs(info["joint_rates"][1]) < 0.005
    env.reset(seed=0)
    for _ in range(40):
        _, _, _, _, info = env.step(np.array([0.0, -0.5, 0.3], dtype=np.float32))
    np.testing.assert_allclose(info["joint_rates"], [-0.05, 0.03], rtol=0.05)


@pytest.mark.parametrize("command", [0.2, -0.2])
def test_rate_mode_base_rate_tracking(command):
    """Base rate command 0.2 × 0.05 rad/s: the wheel (0.2 N·m on ~80 kg·m²) needs ~4 s, then the loop holds it."""
    env = gym.make("SpaceCapture-Paper-v1", control_mode="rate")
    env.reset(seed=0)
    for _ in range(100):
        _, _, _, _, info = env.step(np.array([command, 0.0, 0.0], dtype=np.float32))
    assert info["base_rate"] == pytest.approx(command * 0.05, rel=0.05)
    assert np.abs(info["joint_rates"]).max() < 1e-6


def test_torque_mode_joint_speed_limit():
    env = gym.make("SpaceCapture-Paper-v1")
    env.reset(seed=0)
    rates = []
    for _ in range(60):
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0], dtype=np.float32))
        rates.append(info["joint_rates"][0])
    rates = np.array(rates)
    assert 0.0 < rates[0] < rates[1]  # accelerated by the 10 N·m torque
    assert rates.max() <= 0.1 + 1e-6  # the motor's speed limit
    assert rates.max() >= 0.1 - 1e-6  # and it is reached


def test_torque_mode_joint_speed_limit_with_both_joints_driven(paper_scenario):
    paper_scenario["joint_angles_deg"] = [-160.0, -160.0]
    env = gym.make("SpaceCapture-v1")
    env.reset(seed=0, options={"scenario": paper_scenario})
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([0.0, -1.0, -1.0], dtype=np.float32))
        assert np.abs(info["joint_rates"]).max() <= 0.1 + 1e-6


def test_wheel_momentum_capacity():
    env = gym.make("SpaceCapture-v1", time_limit_s=200.0, max_episode_steps=4000)
    env.reset(seed=0)
    limits = env.unwrapped.limits
    torque, capacity = limits.wheel_torque_max, limits.wheel_momentum_max
    h = []
    for _ in range(math.ceil(capacity / torque / DT) + 200):  # saturation after capacity/torque seconds
        obs, _, terminated, truncated, info = env.step(np.array([1.0, 0.0, 0.0], dtype=np.float32))
        assert not (terminated or truncated)
        h.append(info["wheel_momentum"])
        if len(h) == 1:
            # Torque τ on the base for 50 ms: the rotor takes −τ·Δt (less I_w/H_b ≈ 0.1 %).
            assert h[0] == pytest.approx(-torque * DT, rel=0.01)
            assert info["base_rate"] > 0.0
    h = np.abs(np.array(h))
    assert h.max() <= capacity * (1 + 1e-3)
    assert h.max() > capacity * 0.99
    assert obs[9] == pytest.approx(-1.0, abs=1e-3)
    assert info["reward_wheel_saturation"] == pytest.approx(-DT, rel=0.02)
    # The wheel's speed limit is an internal torque: total momentum stays zero.
    assert abs(info["angular_momentum"]) < 1e-5


@pytest.mark.parametrize(
    ("joints_deg", "action", "limit_deg"),
    [([150.0, -90.0], [0.0, 1.0, 0.0], [170.0, None]), ([-160.0, -160.0], [0.0, -1.0, -1.0], [-170.0, -170.0])],
)
def test_joint_limits_hold(paper_scenario, joints_deg, action, limit_deg):
    paper_scenario["joint_angles_deg"] = joints_deg
    env = gym.make("SpaceCapture-v1")
    env.reset(seed=0, options={"scenario": paper_scenario})
    angles = []
    for _ in range(250):
        _, _, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
        assert not (terminated or truncated)
        angles.append(np.degrees(info["joint_angles"]))
    angles = np.array(angles)
    for i, lim in enumerate(limit_deg):
        if lim is None:
            continue
        if lim > 0:
            assert angles[:, i].max() <= lim + 0.5
            assert angles[-1, i] > lim - 0.5  # pressed against the stop
        else:
            assert angles[:, i].min() >= lim - 0.5
            assert angles[-1, i] < lim + 0.5
    assert info["reward_joint_limit"] < 0.0


# --- vectorization and copying -------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    envs = gym.make_vec("SpaceCapture-Paper-v1", num_envs=2, vectorization_mode=mode)
    try:
        obs, info = envs.reset(seed=0)
        assert obs.shape == (2, 12)
        assert list(info["case"]) == ["B", "B"]
        for action in seeded_actions(3, seed=1):
            obs, reward, terminated, truncated, info = envs.step(np.stack([action, -action]))
        assert obs.shape == (2, 12) and reward.shape == (2,)
        assert not terminated.any() and not truncated.any()
        assert reward[0] != reward[1]
    finally:
        envs.close()


def _make_paper_env():
    return gym.make("SpaceCapture-Paper-v1")


def test_sb3_subproc_vec_env():
    envs = SubprocVecEnv([_make_paper_env, _make_paper_env], start_method="spawn")
    try:
        envs.seed(0)
        obs = envs.reset()
        assert obs.shape == (2, 12)
        for action in seeded_actions(3, seed=2):
            obs, reward, done, infos = envs.step(np.stack([action, action]))
        assert obs.shape == (2, 12) and reward.shape == (2,) and not done.any()
        assert infos[0]["case"] == "B"
    finally:
        envs.close()


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("env_id", ["SpaceCapture-Paper-v1", "SpaceCapture-Random-v1"])
def test_copy_mid_episode_continues_identically(env_id, how):
    env = gym.make(env_id)
    env.reset(seed=7)
    for action in seeded_actions(50, seed=10):
        env.step(action)
    clone = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert clone.unwrapped.world is not env.unwrapped.world
    for action in seeded_actions(150, seed=11):
        a, b = env.step(action), clone.step(action)
        # The solver's warm-start cache is not copied: states agree to ~1e-11, so a float32
        # observation may differ by one ulp (measured 7.5e-9) and rewards/infos by ~1e-12.
        np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-6)
        assert a[1] == pytest.approx(b[1], abs=1e-9)
        assert a[2:4] == b[2:4]
        assert_infos_close(a[4], b[4], atol=1e-9)
    # The copy is independent: stepping it leaves the original where it is.
    angle = env.unwrapped.world.base.angle
    clone.step(np.ones(3, dtype=np.float32))
    assert env.unwrapped.world.base.angle == angle
