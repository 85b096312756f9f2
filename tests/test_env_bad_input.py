"""Bad actions, keyword arguments and reset options fail loudly, naming what is wrong; edge cases are accepted."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest

from spacecapture_env.env import SpaceCaptureEnv


@pytest.fixture
def env():
    e = gym.make("SpaceCapture-Paper-v1")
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
    env_a, env_b = gym.make("SpaceCapture-Paper-v1"), gym.make("SpaceCapture-Paper-v1")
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
        gym.make("SpaceCapture-v1").unwrapped.step(np.zeros(3, dtype=np.float32))
    # Through gym.make, gymnasium's OrderEnforcing wrapper answers first.
    with pytest.raises(gym.error.ResetNeeded):
        gym.make("SpaceCapture-v1").step(np.zeros(3, dtype=np.float32))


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
        gym.make("SpaceCapture-v1", **kwargs)
    assert f"did you mean {suggestion!r}" in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "name", "allowed"),
    [
        ({"limits": {"wheel_torque_max": -1.0}}, "wheel_torque_max", "[0.001, 100.0]"),
        ({"limits": {"joint_rate_max": [0.1, 100.0]}}, "joint_rate_max", "[0.01, 1.0]"),
        ({"robot": {"base_mass": 0.0}}, "base_mass", "[10.0, 10000.0]"),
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
        gym.make("SpaceCapture-v1", **kwargs)
    assert f"allowed range {allowed}" in str(err.value)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_config_value_raises(value):
    with pytest.raises(ValueError, match="finite"):
        gym.make("SpaceCapture-v1", limits={"wheel_torque_max": value})


@pytest.mark.parametrize(
    "noise", [{"angle_deg": -1.0}, {"camera_m": math.nan}, {"rate_deg_s": 100.0}, {"wheel_momentum": -0.1}]
)
def test_out_of_range_sensor_noise_raises(noise):
    with pytest.raises(ValueError, match=next(iter(noise))):
        gym.make("SpaceCapture-v1", sensor_noise=noise)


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
        gym.make("SpaceCapture-v1", **kwargs)


@pytest.mark.filterwarnings("ignore:.*not in the possible render_modes")
def test_unknown_render_mode_raises():
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("SpaceCapture-v1", render_mode="ascii")


def test_inconsistent_joint_limits_raise():
    with pytest.raises(ValueError, match="joint_angle_min_deg"):
        gym.make("SpaceCapture-v1", limits={"joint_angle_min_deg": [10.0, -170.0], "joint_angle_max_deg": [0.0, 170.0]})


def test_valid_config_dicts_are_applied():
    env = gym.make(
        "SpaceCapture-v1",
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
        gym.make("SpaceCapture-v1", scenario=paper_scenario)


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
        gym.make("SpaceCapture-v1", scenario="B", time_limit_s=5.0)


# --- issue 7: every bad input a clear error naming the field ---------------------------------------
HUGE = 10**400  # beyond the float range


@pytest.mark.parametrize(
    ("action", "error", "mentions"),
    [
        ([HUGE, 0, 0], TypeError, "ints beyond 64 bits"),
        (np.array([1 + 2j, 0, 0]), TypeError, "complex"),
        (np.array(["0.1", "0", "0"]), TypeError, "string"),
        (["0.1", "0", "0"], TypeError, "string"),
        (np.array(["2024-01-01"] * 3, dtype="datetime64[D]"), TypeError, "datetime"),
        (np.array([True, False, True]), TypeError, "boolean"),
        (np.array([0.1, 0.2, 0.3], dtype=object), TypeError, "object"),
        ([None, 0.0, 0.0], TypeError, "object"),
        (None, TypeError, "object"),
        ([[0.1], [0.2, 0.3], 0.4], TypeError, "cannot read as an array"),
        (np.array(0.5), ValueError, r"shape \(\)"),
        ([[0.1, 0.2, 0.3]], ValueError, r"shape \(1, 3\)"),
    ],
    ids=[
        "huge-int",
        "complex",
        "str-array",
        "str-list",
        "datetime",
        "bool",
        "object",
        "none-entry",
        "none",
        "ragged",
        "0-d",
        "nested",
    ],
)
def test_non_real_action_raises_naming_the_expected_type(env, action, error, mentions):
    with pytest.raises(error, match=mentions) as err:
        env.step(action)
    assert "float array of shape (3,)" in str(err.value)


class _TensorLike:
    """Converts through __array__ only, like a CPU torch tensor."""

    def __init__(self, values):
        self.values = values

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.values, dtype=dtype)


@pytest.mark.parametrize(
    "action",
    [
        np.array([0.5, -0.5, 0.25], dtype=np.float16),
        np.array([1, 0, -1], dtype=np.int64),
        np.array([1, 0, 1], dtype=np.uint8),
        (0.5, -0.5, 0.25),
        _TensorLike([0.5, -0.5, 0.25]),
    ],
    ids=["float16", "int64", "uint8", "tuple", "array-like"],
)
def test_real_actions_of_any_numeric_kind_are_accepted(action):
    env_a, env_b = gym.make("SpaceCapture-v1"), gym.make("SpaceCapture-v1")
    env_a.reset(seed=1)
    env_b.reset(seed=1)
    obs_a, *_ = env_a.step(action)
    obs_b, *_ = env_b.step(np.asarray(np.asarray(action), dtype=np.float64))
    np.testing.assert_array_equal(obs_a, obs_b)


@pytest.mark.parametrize(
    ("kwargs", "error", "mentions"),
    [
        ({"time_limit_s": HUGE}, ValueError, r"time_limit_s=1000.*too large; allowed range \[1.0, 3600.0\] s"),
        ({"time_limit_s": [120.0]}, TypeError, "time_limit_s must be a single number in"),
        ({"decision_rate_hz": "20"}, TypeError, "decision_rate_hz must be a real number in"),
        ({"physics_substep_s": None}, TypeError, "physics_substep_s must be a real number"),
        ({"capture_tolerance_m": True}, TypeError, "capture_tolerance_m must be a real number"),
        ({"robot": {"link_masses": [10]}}, ValueError, r"link_masses must have exactly 2 entries.*got 1"),
        ({"robot": {"link_masses": 10.0}}, TypeError, "link_masses must be a list of 2 numbers"),
        ({"robot": {"base_mass": [400.0]}}, TypeError, "base_mass must be a single number"),
        ({"robot": {"link_inertias": [1.2, "1.2"]}}, TypeError, r"link_inertias\[1\] must be a real number"),
        ({"robot": {"joint_to_com": [0.5, HUGE]}}, ValueError, r"joint_to_com\[1\]=.*too large"),
        ({"robot": "heavy"}, TypeError, "robot must be a mapping"),
        ({"limits": {"joint_angle_max_deg": []}}, ValueError, "joint_angle_max_deg must have exactly 2 entries"),
        ({"limits": {"joint_rate_max": np.zeros((2, 2))}}, TypeError, "joint_rate_max must be a list of 2"),
        ({"reward_weights": {"progress": [1.0]}}, TypeError, "progress must be a single number"),
        ({"sensor_noise": {"camera_m": 1j}}, TypeError, "camera_m must be a real number"),
        ({"control_mode": ["torque"]}, TypeError, "control_mode must be one of"),
        ({"control_mode": np.array(["torque"])}, TypeError, "control_mode must be one of"),
        ({"reward_mode": None}, TypeError, "reward_mode must be one of"),
        ({"scenario": 5}, TypeError, "scenario must be one of"),
        ({"scenario": None}, TypeError, "scenario must be one of"),
        ({"render_size": (100000, 100000)}, ValueError, r"render_size must be .* ints in \[64, 4096\]"),
        ({"render_size": (600.0, 600.0)}, TypeError, "render_size must be"),
        ({"render_size": 600}, TypeError, "render_size must be"),
        ({"render_size": (600,)}, TypeError, "render_size must be"),
        ({"render_size": (True, 600)}, TypeError, "render_size must be"),
    ],
)
def test_bad_keyword_type_shape_or_magnitude_names_the_field(kwargs, error, mentions):
    with pytest.raises(error, match=mentions):
        SpaceCaptureEnv(**kwargs)


def test_type_errors_are_value_errors_too():
    """Callers that caught ValueError before types were told apart keep working."""
    with pytest.raises(ValueError, match="link_masses"):
        gym.make("SpaceCapture-v1", robot={"link_masses": 10.0})


def test_numpy_and_fraction_numbers_are_accepted_and_stored_as_floats():
    from fractions import Fraction

    env = SpaceCaptureEnv(
        time_limit_s=np.int64(100),
        robot={"base_mass": np.float32(500.0), "link_masses": np.array([10, 10])},
        limits={"wheel_torque_max": Fraction(1, 2)},
    )
    assert env.time_limit_s == 100.0
    assert env.robot_params.base_mass == 500.0 and type(env.robot_params.base_mass) is float
    assert env.robot_params.link_masses == (10.0, 10.0)
    assert type(env.limits.wheel_torque_max) is float


def test_render_size_range_is_accepted_at_both_ends():
    for size in ((64, 64), (4096, 64), [64, 128]):
        assert SpaceCaptureEnv(render_size=size).render_size == tuple(size)


@pytest.mark.parametrize(
    ("edit", "error", "mentions"),
    [
        (lambda s: s.update(base_attitude_deg=HUGE), ValueError, r"base_attitude_deg=1000.*too large"),
        (lambda s: s.update(base_attitude_deg="120"), TypeError, "base_attitude_deg must be a real number"),
        (lambda s: s.update(base_attitude_deg=[120.0]), TypeError, "base_attitude_deg must be a single number"),
        (lambda s: s.update(joint_angles_deg=150.0), TypeError, "joint_angles_deg must be a list of 2"),
        (lambda s: s.update(joint_angles_deg="ab"), TypeError, "joint_angles_deg must be a list of 2"),
        (lambda s: s.update(joint_rates_deg_s=[0.0, None]), TypeError, r"joint_rates_deg_s\[1\] must be a real"),
        (lambda s: s.update(target=[1.0, 2.0]), TypeError, "scenario.target must be a mapping"),
        (lambda s: s["target"].update(kind=None), TypeError, "kind must be one of"),
        (lambda s: s["target"].update(kind=np.array(["line"])), TypeError, "kind must be one of"),
        (lambda s: s["target"].update(velocity=np.array([[0.0, 0.1]])), TypeError, "velocity must be a list of 2"),
        (lambda s: s["target"].update(turn_rate_deg_s="0"), TypeError, "turn_rate_deg_s must be a real number"),
        (lambda s: s["target"].update(accel_std_m_s2=np.nan), ValueError, "accel_std_m_s2 must be finite"),
    ],
    ids=[
        "huge-attitude",
        "str-attitude",
        "list-attitude",
        "scalar-joints",
        "str-joints",
        "none-rate",
        "target-list",
        "kind-none",
        "kind-array",
        "velocity-2d",
        "str-turn",
        "nan-accel",
    ],
)
def test_bad_scenario_value_type_names_the_key(env, paper_scenario, edit, error, mentions):
    edit(paper_scenario)
    with pytest.raises(error, match=mentions):
        env.reset(options={"scenario": paper_scenario})


@pytest.mark.parametrize("options", ["scenario", 5, [("scenario", None)]])
def test_reset_options_not_a_dict_raise(env, options):
    with pytest.raises(TypeError, match="reset options must be a mapping"):
        env.reset(options=options)


@pytest.mark.parametrize(
    ("kwargs", "mentions"),
    [
        ({"scenario": "C", "limits": {"wheel_torque_max": 0.01}}, r"Case C.*limits\.wheel_torque_max=0\.01.*raise"),
        ({"scenario": "random", "limits": {"wheel_torque_max": 0.01}}, r"limits\.wheel_torque_max=0\.01"),
        (
            {"scenario": "A", "limits": {"joint_angle_min_deg": [-5.0, -170.0], "joint_angle_max_deg": [5.0, 170.0]}},
            r"limits\.joint_angle_min_deg\[0\]=-5\.0 .* less than 20 deg",
        ),
    ],
    ids=["wheel-too-weak-C", "wheel-too-weak-random", "joint1-range-too-narrow"],
)
def test_infeasible_sampled_scenarios_fail_at_construction(kwargs, mentions):
    """Not a RuntimeError or numpy's "high - low < 0" at the first reset: a ValueError now, naming what to change."""
    from spacecapture_env.scenario import ScenarioSamplingError

    with pytest.raises(ScenarioSamplingError, match=mentions) as err:
        SpaceCaptureEnv(**kwargs)
    assert isinstance(err.value, ValueError)


def test_arm_too_short_for_a_case_names_the_geometry():
    """Sampling Case A for an arm whose GWS is smaller than the base clearance: numpy said only "high - low < 0"."""
    from spacecapture_env.kinematics import VirtualManipulator
    from spacecapture_env.params import ActuatorLimits, RobotParams
    from spacecapture_env.scenario import ScenarioSamplingError, sample_case

    short = RobotParams(joint_to_com=(0.05, 0.05), com_to_next=(0.05, 0.2))
    vm = VirtualManipulator.from_params(short)
    with pytest.raises(ScenarioSamplingError, match=r"no Case A paths.*robot\.joint_to_com"):
        sample_case("A", np.random.default_rng(0), vm, ActuatorLimits(), 150.0)


def test_construction_probe_does_not_touch_the_episode_generator():
    """The feasibility probe uses its own generator: seeded episodes are what they were."""
    a, b = SpaceCaptureEnv(scenario="B", time_limit_s=150.0), SpaceCaptureEnv(scenario="B", time_limit_s=150.0)
    obs_a, info_a = a.reset(seed=5)
    obs_b, info_b = b.reset(seed=5)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(info_a["target_position"], info_b["target_position"])
    b.reset(seed=5)
    np.testing.assert_array_equal(info_a["target_position"], b.unwrapped.target.position)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True, -(2**64)])
def test_bad_seed_raises_a_clear_error(env, seed):
    with pytest.raises((ValueError, TypeError), match="seed"):
        env.reset(seed=seed)


def test_numpy_integer_seed_is_the_same_seed(env):
    obs_np, _ = env.reset(seed=np.int64(3))
    obs_int, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs_np, obs_int)


def test_options_must_be_a_mapping(env):
    with pytest.raises(TypeError, match="reset options"):
        env.reset(options=np.array([1, 2]))
