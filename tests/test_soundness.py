"""Sound physics over the whole accepted parameter box (issue 7): governors, soft stops, rules, guard.

Bounds are the README's: |L| ≤ 1e-5 N·m·s over 60 s for Table 1's robot (scaled with the momentum a
bigger robot's arm carries, ``soundness.momentum_bound``), joint rates ≤ their limit within the solver's
iteration residual (``soundness.SPEED_BOUND``, 3 %), no joint past its stop.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

from spacecapture_env import soundness
from spacecapture_env.params import ActuatorLimits, RobotParams
from spacecapture_env.soundness import UnsoundPhysicsError, check_integrable, corner_sweep
from spacecapture_env.world import RobotWorld

PAPER_START_DEG = (120.0, 150.0, -90.0)
JOINT_LIMIT_DEG = 170.0
STOP_OVERSHOOT_DEG = 0.01  # a joint may sit at its stop, never measurably past it


def test_corners_of_the_accepted_box_are_sound():
    """Every axis corner of the box, and 16 random vertices that pass the combined rules: 60 s each."""
    rows = corner_sweep(n_random=16, seed=3)
    assert len(rows) >= 16 + 8  # the random vertices plus the axis corners the rules accept
    bad = {row["corner"]: row["violations"] for row in rows if row["violations"]}
    assert not bad


@pytest.mark.parametrize("seed", range(6))
def test_random_held_torques_keep_momentum_speed_and_stop_bounds(seed):
    """From the paper's start, 30 s of random held torques over the full ranges: stops are reached often."""
    env = gym.make("SpaceCapture-Paper-v1", sensor_noise={"angle_deg": 0.0, "rate_deg_s": 0.0, "camera_m": 0.0})
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    worst_l = worst_rate = worst_angle = 0.0
    for _ in range(600):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 3))
        worst_l = max(worst_l, abs(info["angular_momentum"]))
        worst_rate = max(worst_rate, float(np.abs(info["joint_rates"]).max()))
        worst_angle = max(worst_angle, float(np.degrees(np.abs(info["joint_angles"])).max()))
        if terminated or truncated:
            break
    assert worst_l <= soundness.MOMENTUM_BOUND
    assert worst_rate <= ActuatorLimits().joint_rate_max[0] * soundness.SPEED_BOUND
    assert worst_angle <= JOINT_LIMIT_DEG + STOP_OVERSHOOT_DEG


def test_a_joint_driven_only_by_the_base_reaction_holds_its_speed_limit():
    """Wheel only, 20 s: v0's free joints reached 0.59 rad/s; the governors brake them at 0.1 rad/s."""
    env = gym.make("SpaceCapture-Paper-v1")
    env.reset(seed=0)
    worst = 0.0
    for _ in range(400):
        _, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0]))
        worst = max(worst, float(np.abs(info["joint_rates"]).max()))
    assert 0.09 < worst <= ActuatorLimits().joint_rate_max[0] * soundness.SPEED_BOUND  # it does reach the limit


def test_commanded_torque_is_exact_inside_the_speed_band(params, limits):
    """Two governor motors add up to exactly the commanded torque away from the limits: τ·Δt of momentum."""
    world = RobotWorld(params, limits, 0.0025, 0.05)
    world.set_state(*np.radians([120.0]), np.radians([100.0, -90.0]))
    tau = 0.3  # N·m on the base from the wheel, for 1 s: the rotor's own spin momentum changes by −τ·t
    for _ in range(20):
        world.set_torques(tau, (0.0, 0.0))
        world.step(0.05)
    assert params.wheel_rotor_inertia * world.wheel.angular_velocity == pytest.approx(-tau * 1.0, rel=1e-9)


def test_joint_approaching_a_stop_slows_down_and_never_strikes_it(params, limits):
    world = RobotWorld(params, limits, 0.0025, 0.05)
    world.set_state(math.radians(120.0), (math.radians(160.0), math.radians(-90.0)))
    rates = []
    for _ in range(400):
        world.set_torques(0.0, (limits.joint_torque_max[0], 0.0))
        world.step(0.05)
        rates.append(world.sense()[4])
    angle = math.degrees(world.sense()[2])
    assert JOINT_LIMIT_DEG - 0.5 < angle <= JOINT_LIMIT_DEG + STOP_OVERSHOOT_DEG  # it gets there ...
    assert max(rates) <= limits.joint_rate_max[0] * soundness.SPEED_BOUND
    assert abs(rates[-1]) < 1e-3  # ... and comes to rest against the soft stop
    assert abs(world.sense()[11]) < 1e-7  # no impact, so no momentum injected


@pytest.mark.parametrize(
    ("kwargs", "names"),
    [
        ({"robot": {"link_inertias": [0.01, 0.01]}}, "link_inertias"),
        ({"robot": {"base_inertia": 0.1}}, "base_inertia"),
        ({"robot": {"link_masses": [300.0, 300.0]}}, "link_masses"),
        ({"limits": {"wheel_torque_max": 100.0, "wheel_momentum_max": 1000.0}}, "wheel_torque_max"),
        ({"limits": {"joint_torque_max": [100.0, 100.0]}}, "joint_torque_max"),
        ({"physics_substep_s": 0.005}, "physics_substep_s"),
    ],
)
def test_combinations_the_solver_cannot_integrate_are_refused(kwargs, names):
    with pytest.raises(ValueError, match=names):
        gym.make("SpaceCapture-v1", **kwargs)


def test_the_issue_examples_no_longer_give_inf():
    """v0 accepted these and returned inf observations (link_inertias 0.01) or |L| = 1.5e3 (0.02)."""
    for inertia in (0.01, 0.02):
        with pytest.raises(ValueError, match="radius of gyration"):
            check_integrable(RobotParams(link_inertias=(inertia, inertia)), ActuatorLimits(), 0.0025)
    with pytest.raises(ValueError, match="link_masses"):
        RobotParams(link_masses=(1e4, 1e4))


def test_guard_stops_a_step_that_leaves_physical_bounds():
    env = gym.make("SpaceCapture-v1", robot={"base_mass": 500.0}).unwrapped
    env.reset(seed=0)
    env.world.link2.angular_velocity = float("nan")
    with pytest.raises(UnsoundPhysicsError, match=r"non-finite.*robot\.base_mass=500\.0"):
        env.step(np.zeros(3))
    env.reset(seed=0)
    env.world.link2.angular_velocity = 1.0  # 1 N·m·s of angular momentum from nowhere
    with pytest.raises(UnsoundPhysicsError, match="angular momentum"):
        env.step(np.zeros(3))
    assert issubclass(UnsoundPhysicsError, ValueError)


def test_relative_speed_is_a_float_from_reset():
    env = gym.make("SpaceCapture-Paper-v1")
    _, info = env.reset(seed=0)
    assert isinstance(info["relative_speed"], float)
    assert info["relative_speed"] == pytest.approx(math.hypot(0.0495, 0.0495), rel=1e-9)  # robot at rest
