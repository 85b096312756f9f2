"""Bad actions, keyword arguments and reset options fail loudly, naming what is wrong; edge cases are accepted."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest

from spacecapture_env.env import SpaceCaptureEnv


@pytest.fixture
def env():
    e = gym.make("SpaceCapture-Paper-v0")
    e.reset(seed=0)
    yield e
    e.close()


# --- actions -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "action",
    [
        [math.nan, 0.0, 0.0],
        [0.0, math.inf, 0.0],
        [0.0, 0.0, -math.inf],
        np.array([np.nan, np.nan, np.nan], dtype=np.float32),
        np.zeros(2),
        np.zeros((3, 1)),
        np.zeros((1, 3)),
        np.zeros(4),
        0.5,
    ],
    ids=["nan", "inf", "-inf", "nan32", "shape2", "shape3x1", "shape1x3", "shape4", "scalar"],
)
def test_invalid_action_raises(env, action):
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_invalid_action_leaves_env_usable(env):
    with pytest.raises(ValueError):
        env.step([math.nan, 0.0, 0.0])
    _, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
    assert not (terminated or truncated)
    assert info["t"] == pytest.approx(0.05)  # the failed call did not advance time


@pytest.mark.parametrize(
    ("big", "clipped"),
    [([5.0, -5.0, 0.0], [1.0, -1.0, 0.0]), ([0.5, 2.0, -3.0], [0.5, 1.0, -1.0]), ([1e30, -1e30, 1.0], [1, -1, 1])],
)
def test_out_of_range_actions_are_clipped(big, clipped):
    env_a, env_b = gym.make("SpaceCapture-Paper-v0"), gym.make("SpaceCapture-Paper-v0")
    env_a.reset(seed=3)
    env_b.reset(seed=3)
    for _ in range(20):
        obs_a, rew_a, term_a, trunc_a, info_a = env_a.step(np.array(big))
        obs_b, rew_b, term_b, trunc_b, info_b = env_b.step(np.array(clipped, dtype=np.float32))
        np.testing.assert_array_equal(obs_a, obs_b)
        assert rew_a == rew_b  # control effort is charged on the clipped action
        assert (term_a, trunc_a) == (term_b, trunc_b)
        np.testing.assert_array_equal(info_a["joint_rates"], info_b["joint_rates"])
        assert info_a["reward_control_effort"] == info_b["reward_control_effort"]


def test_step_before_reset_raises():
    raw = SpaceCaptureEnv()
    with pytest.raises(RuntimeError, match="reset"):
        raw.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        gym.make("SpaceCapture-v0").unwrapped.step(np.zeros(3, dtype=np.float32))
    # Through gym.make, gymnasium's OrderEnforcing wrapper answers first.
    with pytest.raises(gym.error.ResetNeeded):
        gym.make("SpaceCapture-v0").step(np.zeros(3, dtype=np.float32))


def test_render_before_reset_raises():
    raw = SpaceCaptureEnv(render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        raw.render()


# --- keyword arguments ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "key", "suggestion"),
    [
        ({"limits": {"wheel_torque_mx": 1.0}}, "wheel_torque_mx", "wheel_torque_max"),
        ({"limits": {"joint_rate_mx": [0.1, 0.1]}}, "joint_rate_mx", "joint_rate_max"),
        ({"robot": {"base_mas": 400.0}}, "base_mas", "base_mass"),
        ({"robot": {"link_mass": [10.0, 10.0]}}, "link_mass", "link_masses"),
        ({"sensor_noise": {"camera": 0.01}}, "camera", "camera_m"),
        ({"sensor_noise": {"angle_degs": 0.1}}, "angle_degs", "angle_deg"),
        ({"reward_weights": {"captur": 1.0}}, "captur", "capture"),
        ({"reward_weights": {"progres": 1.0}}, "progres", "progress"),
    ],
)
def test_misspelt_config_key_names_key_and_suggests(kwargs, key, suggestion):
    with pytest.raises(ValueError, match=re.escape(repr(key))) as err:
        gym.make("SpaceCapture-v0", **kwargs)
    assert f"did you mean {suggestion!r}" in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "name", "allowed"),
    [
        ({"limits": {"wheel_torque_max": -1.0}}, "wheel_torque_max", "[0.0001, 100.0]"),
        ({"limits": {"joint_rate_max": [0.1, 100.0]}}, "joint_rate_max", "[0.001, 10.0]"),
        ({"robot": {"base_mass": 0.0}}, "base_mass", "[1.0, 100000.0]"),
        ({"reward_weights": {"capture": -1.0}}, "capture", "[0.0, 10000.0]"),
        ({"decision_rate_hz": 0}, "decision_rate_hz", "[1.0, 100.0]"),
        ({"physics_substep_s": 1}, "physics_substep_s", "[0.0001, 0.01]"),
        ({"time_limit_s": 0.0}, "time_limit_s", "[1.0, 3600.0]"),
        ({"capture_tolerance_m": 5.0}, "capture_tolerance_m", "[0.0001, 0.5]"),
        ({"target_radius_m": 0.0}, "target_radius_m", "[0.005, 0.5]"),
    ],
)
def test_out_of_range_value_names_the_allowed_range(kwargs, name, allowed):
    with pytest.raises(ValueError, match=re.escape(name)) as err:
        gym.make("SpaceCapture-v0", **kwargs)
    assert f"allowed range {allowed}" in str(err.value)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_config_value_raises(value):
    with pytest.raises(ValueError, match="finite"):
        gym.make("SpaceCapture-v0", limits={"wheel_torque_max": value})


@pytest.mark.parametrize(
    "noise", [{"angle_deg": -1.0}, {"camera_m": math.nan}, {"rate_deg_s": 100.0}, {"wheel_momentum": -0.1}]
)
def test_out_of_range_sensor_noise_raises(noise):
    with pytest.raises(ValueError, match=next(iter(noise))):
        gym.make("SpaceCapture-v0", sensor_noise=noise)


@pytest.mark.parametrize(
    ("kwargs", "mentions"),
    [
        ({"control_mode": "velocity"}, "control_mode"),
        ({"reward_mode": "shaped"}, "reward_mode"),
        ({"scenario": "E"}, "scenario"),
        ({"scenario": "paper "}, "scenario"),
    ],
)
def test_unknown_choice_raises(kwargs, mentions):
    with pytest.raises(ValueError, match=mentions):
        gym.make("SpaceCapture-v0", **kwargs)


@pytest.mark.filterwarnings("ignore:.*not in the possible render_modes")
def test_unknown_render_mode_raises():
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("SpaceCapture-v0", render_mode="ascii")


def test_inconsistent_joint_limits_raise():
    with pytest.raises(ValueError, match="joint_angle_min_deg"):
        gym.make("SpaceCapture-v0", limits={"joint_angle_min_deg": [10.0, -170.0], "joint_angle_max_deg": [0.0, 170.0]})


def test_valid_config_dicts_are_applied():
    env = gym.make(
        "SpaceCapture-v0",
        limits={"wheel_torque_max": 0.1, "joint_rate_max": [0.05, 0.05]},
        robot={"base_mass": 500.0},
        sensor_noise={"camera_m": 0.0},
        reward_weights={"capture": 5.0},
    ).unwrapped
    assert env.limits.wheel_torque_max == 0.1
    assert env.limits.joint_rate_max == (0.05, 0.05)
    assert env.robot_params.base_mass == 500.0
    assert env.noise.camera_m == 0.0
    assert env.reward_weights.capture == 5.0
    env.reset(seed=0)
    for _ in range(80):
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0], dtype=np.float32))
    assert abs(info["joint_rates"][0]) <= 0.05 + 1e-6  # the configured speed limit


# --- reset options and scenarios -------------------------------------------------------------------
def test_unknown_reset_option_raises(env, paper_scenario):
    with pytest.raises(ValueError, match="'scenaro'") as err:
        env.reset(options={"scenaro": paper_scenario})
    assert "did you mean 'scenario'" in str(err.value)


def _rename(d, old, new):
    d[new] = d.pop(old)


@pytest.mark.parametrize(
    ("edit", "mentions"),
    [
        (lambda s: _rename(s, "base_attitude_deg", "base_attitude"), "did you mean 'base_attitude_deg'"),
        (lambda s: s.update(joint_angles_deg=[200.0, -90.0]), "joint_angles_deg"),
        (lambda s: s.update(joint_angles_deg=[150.0, 200.0]), "joint_angles_deg"),
        (lambda s: s.update(joint_angles_deg=[175.0, -90.0]), r"joint_angles_deg\[0\]=175.0 is outside .*joint limits"),
        (lambda s: s.update(joint_angles_deg=[150.0]), "joint_angles_deg"),
        (lambda s: s.update(base_attitude_deg=math.nan), "base_attitude_deg"),
        (lambda s: s.update(base_rate_deg_s=100.0), "base_rate_deg_s"),
        (lambda s: s.pop("target"), "target"),
        (lambda s: s["target"].update(kind="spiral"), "kind"),
        (lambda s: s["target"].update(start=[math.nan, -1.0]), r"target\.start"),
        (lambda s: s["target"].update(start=[-4.0, math.inf]), r"target\.start"),
        (lambda s: s["target"].update(start=[1.0, 2.0, 3.0]), r"target\.start"),
        (lambda s: s["target"].update(velocity=[5.0, 0.0]), r"target\.velocity"),
        (lambda s: _rename(s["target"], "velocity", "veloctiy"), "did you mean 'velocity'"),
        (lambda s: s["target"].update(turn_rate_deg_s=0.5), "turn_rate_deg_s"),
        (lambda s: s["target"].update(kind="arc", turn_rate_deg_s=50.0), "turn_rate_deg_s"),
    ],
    ids=[
        "misspelt-key",
        "joint1-200",
        "joint2-200",
        "joint1-beyond-limit",
        "joint-pair-length",
        "nan-attitude",
        "base-rate-range",
        "missing-target",
        "spiral",
        "nan-start",
        "inf-start",
        "start-length",
        "too-fast",
        "misspelt-target-key",
        "turn-on-line",
        "turn-rate-range",
    ],
)
def test_bad_scenario_raises_naming_the_field(env, paper_scenario, edit, mentions):
    edit(paper_scenario)
    with pytest.raises(ValueError, match=mentions):
        env.reset(options={"scenario": paper_scenario})


def test_bad_scenario_kwarg_raises_at_construction(paper_scenario):
    paper_scenario["target"]["kind"] = "spiral"
    with pytest.raises(ValueError, match="kind"):
        gym.make("SpaceCapture-v0", scenario=paper_scenario)


def test_case_d_scenario_is_accepted(env, paper_scenario):
    paper_scenario["target"] = {"kind": "line", "start": [-6.0, 4.0], "velocity": [0.05, 0.0]}
    _, info = env.reset(seed=0, options={"scenario": paper_scenario})
    assert info["case"] == "D"
    np.testing.assert_allclose(info["target_position"], [-6.0, 4.0])
    # A later plain reset returns to the env's own scenario.
    _, info = env.reset(seed=0)
    assert info["case"] == "B"
    np.testing.assert_allclose(info["target_position"], [-4.0, -1.0])


def test_scenario_at_the_joint_limits_is_accepted(env, paper_scenario):
    paper_scenario["joint_angles_deg"] = [170.0, -170.0]
    _, info = env.reset(seed=0, options={"scenario": paper_scenario})
    np.testing.assert_allclose(np.degrees(info["joint_angles"]), [170.0, -170.0], atol=1e-9)


def test_arc_scenario_is_accepted(env, paper_scenario):
    paper_scenario["target"].update(kind="arc", turn_rate_deg_s=0.3, accel_std_m_s2=1e-4)
    _, info = env.reset(seed=0, options={"scenario": paper_scenario})
    for _ in range(20):
        _, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
    assert np.hypot(*info["target_velocity"]) == pytest.approx(0.0495 * math.sqrt(2), rel=0.01)


def test_time_limit_too_short_for_random_scenarios_raises():
    with pytest.raises(ValueError, match="time_limit_s"):
        gym.make("SpaceCapture-v0", scenario="B", time_limit_s=5.0)
