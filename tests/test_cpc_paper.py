"""The two experts: "cpc-paper" (the paper's §3 as published) and "cpc" (with our additions, each a switch).

Also the pieces of the collision-aware addition (time to contact along the predicted path) and the
ablation command's seeds, variants and output.
"""

import json

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import ADDITIONS, make_policy, policy_keywords
from baselines.ablation import ABLATION_SEED_BASE, ablation_seeds, env_id, run_ablation, variants
from baselines.contact import box_distances, contact_free_capture, evasion_configuration
from baselines.cpc import CPC_DEFAULTS, PAPER_DEFAULTS
from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.params import ActuatorLimits, RobotParams

PAPER_ENV = "SpaceCapture-Paper-v1"
STEPS = 200  # planning starts ≈ 1 s in; 10 s is enough for the additions to act


def _actions(name: str, steps: int = STEPS, seed: int = 0, **switches: bool) -> np.ndarray:
    env = gym.make(PAPER_ENV)
    policy = make_policy(name, env, **switches)
    obs, _ = env.reset(seed=seed)
    actions = []
    for _ in range(steps):
        action, _ = policy.predict(obs)
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()
    return np.array(actions)


@pytest.fixture(scope="module")
def env():
    e = gym.make(PAPER_ENV)
    yield e
    e.close()


def test_every_switch_is_accepted_by_both_experts(env):
    for key in ADDITIONS:
        assert make_policy("cpc", env, **{key: False}).additions[key] is False
        assert make_policy("cpc-paper", env, **{key: True}).additions[key] is True
    assert policy_keywords("cpc") == list(ADDITIONS) == policy_keywords("cpc-paper")


def test_cpc_paper_has_every_addition_off_and_cpc_its_defaults(env):
    assert make_policy("cpc-paper", env).additions == PAPER_DEFAULTS == dict.fromkeys(ADDITIONS, False)
    assert make_policy("cpc", env).additions == CPC_DEFAULTS
    assert make_policy("cpc-paper", env).name == "cpc-paper"


def test_unknown_or_non_bool_switches_are_refused_by_name(env):
    with pytest.raises(TypeError, match="avoid_arm_in_pth"):
        make_policy("cpc", env, avoid_arm_in_pth=False)
    with pytest.raises(TypeError, match=r"joint_limit_guard.*True or False"):
        make_policy("cpc-paper", env, joint_limit_guard=1)
    with pytest.raises(TypeError, match="'gjm' takes no keyword 'avoid_arm_in_path'"):
        make_policy("gjm", env, avoid_arm_in_path=True)
    with pytest.raises(TypeError, match="seed"):  # the random floor takes its seed, nothing else
        make_policy("random", env, sed=3)
    assert make_policy("random", env, seed=3).seed == 3


def test_cpc_with_its_defaults_spelled_out_is_cpc():
    np.testing.assert_array_equal(_actions("cpc"), _actions("cpc", **CPC_DEFAULTS))


def test_cpc_paper_differs_from_cpc_and_equals_cpc_with_every_addition_off():
    ours, paper = _actions("cpc"), _actions("cpc-paper")
    assert not np.array_equal(ours, paper)
    np.testing.assert_array_equal(paper, _actions("cpc", **PAPER_DEFAULTS))


def test_the_wheel_limit_on_the_base_rate_is_an_addition_that_matters():
    """The paper's eq 39 asks for the whole turn over t_left at once; ours is bounded by the wheel's torque."""
    assert not np.array_equal(_actions("cpc"), _actions("cpc", base_rate_limit=False))


# --- time to contact ---------------------------------------------------------------------------------------
def test_box_distance_is_zero_inside_and_euclidean_outside():
    centres, attitudes = np.zeros((3, 2)), np.array([0.0, 0.0, np.pi / 4])
    points = np.array([[0.2, 0.3], [1.5, 0.0], [1.0, 0.0]])
    d = box_distances(points, centres, attitudes, 0.5)
    np.testing.assert_allclose(d, [0.0, 1.0, 1.0 - 0.5 * np.sqrt(2.0)], atol=1e-12)


def test_contact_free_capture_rejects_a_point_reached_only_through_the_base():
    params = RobotParams()
    model = FreeFloatingModel.from_params(params)
    joints = np.array([0.0, 0.0])  # arm stretched along +x; base near the origin
    velocity = np.array([0.1, 0.0])
    clearance = 0.14
    # Along y = 0 from x = −4: the target crosses the base box before the hand at x ≈ 2.4 m.
    through_base = contact_free_capture(
        model, params, 0.0, 0.0, joints, np.zeros(1), np.zeros(1), np.array([6.3]),
        np.array([-4.0, 0.0]), velocity, np.zeros(1), clearance,
    )  # fmt: skip
    # From beyond the hand, head-on: nothing of the robot lies before the capture point.
    head_on = contact_free_capture(
        model, params, 0.0, 0.0, joints, np.zeros(1), np.zeros(1), np.array([2.5]),
        np.array([4.9, 0.0]), -velocity, np.zeros(1), clearance,
    )  # fmt: skip
    assert not through_base[0] and head_on[0]


def test_evasion_configuration_keeps_the_links_off_the_path():
    params, limits = RobotParams(), ActuatorLimits()
    model = FreeFloatingModel.from_params(params)
    config, gap = evasion_configuration(
        model, params, 0.0, np.array([-3.0, 1.2]), np.array([0.1, 0.0]), 60.0,
        limits.joint_angle_min, limits.joint_angle_max, np.radians(10.0),
    )  # fmt: skip
    assert gap > 0.3 and np.all(config >= limits.joint_angle_min) and np.all(config <= limits.joint_angle_max)


# --- the ablation command ----------------------------------------------------------------------------------
def test_ablation_seeds_are_training_side_and_variants_cover_every_addition():
    seeds = ablation_seeds(100)
    assert seeds[0] == ABLATION_SEED_BASE and max(seeds) < 1_000_000
    with pytest.raises(ValueError, match="episodes"):
        ablation_seeds(0)
    labels = [v[0] for v in variants(rate_mode=True)]
    assert labels[:2] == ["cpc-paper", "cpc"] and len(labels) == 2 + len(ADDITIONS)
    assert "cpc −rate_lead" not in [v[0] for v in variants()]  # torque mode: rate_lead cannot act
    assert "cpc −collision_aware" in labels  # on in cpc: its variant switches it off
    with pytest.raises(ValueError, match="additions"):
        variants(["nope"])
    assert env_id("A") == "SpaceCapture-CaseA-v1" and env_id("C", "learner") == "SpaceCapture-CaseC-Learn-v1"
    with pytest.raises(ValueError, match="case"):
        env_id("E")


def test_ablation_writes_json_and_markdown(tmp_path):
    cells = run_ablation(1, ["Paper"], tmp_path, additions=["avoid_arm_in_path"], command=["test"])
    assert [c["variant"] for c in cells] == ["cpc-paper", "cpc", "cpc −avoid_arm_in_path"]
    report = json.loads((tmp_path / "ablation.json").read_text())
    assert report["cells"][1]["aggregate"]["success_rate"]["mean"] == 1.0
    assert report["cells"][0]["seeds"] == [ABLATION_SEED_BASE]
    table = (tmp_path / "ablation.md").read_text()
    assert "cpc-paper" in table and "SpaceCapture-Paper-v1" in table
