"""The learner's interface (issue 9): 5 Hz rate ids, sub-step capture test, estimate/goal observations, curriculum."""

import math

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env
from agents.time_limit import episode_steps
from baselines import make_policy
from spacecapture_env.curriculum import PATH_STAGES, CurriculumSchedule, ToleranceCurriculum
from spacecapture_env.estimation import ESTIMATE_NAMES, TargetEstimator, estimate_features
from spacecapture_env.observation import BODY_NAMES
from spacecapture_env.scenario import PAPER_SCENARIO
from spacecapture_env.sensors import OBSERVATION_SIZE

PAPER_LEARN = "SpaceCapture-Paper-Learn-v1"
RANDOM_LEARN = "SpaceCapture-Random-Learn-v1"
ZERO_NOISE = {"angle_deg": 0.0, "rate_deg_s": 0.0, "camera_m": 0.0}
TRAINING_SIDE_SEED = 123  # not an evaluation seed (those are ≥ 1 000 000)


def run_cpc(env, seed):
    obs, info = env.reset(seed=seed)
    policy = make_policy("cpc", env)
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info


def test_learner_ids_keep_the_task_and_change_the_interface():
    assert set(spacecapture_env.LEARNER_ENV_IDS) == {
        f"SpaceCapture-{name}-Learn-v1" for name in ("Paper", "CaseA", "CaseB", "CaseC", "Random")
    }
    env = gym.make(PAPER_LEARN)
    base = env.unwrapped
    assert base.control_mode == "rate" and base.decision_rate == 5.0 and base.capture_check == "substep"
    assert base.capture_test == (0.01, 0.02)  # the benchmark's strict test
    assert base.time_limit_s == 120.0 and episode_steps(env) == 600
    assert env.observation_space.shape == (OBSERVATION_SIZE + len(ESTIMATE_NAMES),)


def test_cpc_captures_between_decisions_under_the_substep_test():
    info = run_cpc(gym.make(PAPER_LEARN), TRAINING_SIDE_SEED)
    assert info["termination_reason"] == "captured"
    period = 0.2
    assert abs(info["t"] / period - round(info["t"] / period)) > 1e-6  # ended inside a decision
    assert info["capture_error"] <= 0.01 and info["relative_speed"] <= 0.02


def test_substep_test_runs_only_near_the_target(monkeypatch):
    env = gym.make(PAPER_LEARN).unwrapped
    env.reset(seed=TRAINING_SIDE_SEED)
    calls = []
    monkeypatch.setattr(env, "_substep_event", lambda: calls.append(1) or False)
    env.step(np.zeros(3))  # the target starts ~4 m away: far beyond the gate
    assert calls == []
    env._distance = 0.05  # within the gate: every one of the 80 sub-steps is tested
    env.step(np.zeros(3))
    assert len(calls) == round(0.2 / 0.0025)


def test_decision_check_is_unchanged_for_the_benchmark_ids():
    assert gym.make("SpaceCapture-Paper-v1").unwrapped.capture_check == "decision"


def test_estimate_observation_comes_from_the_sensors_alone():
    env = gym.make(PAPER_LEARN)
    obs, _ = env.reset(seed=TRAINING_SIDE_SEED)
    base = env.unwrapped
    replay = TargetEstimator(base.vm, base.limits.wheel_momentum_max, base.decision_period, 0.005, math.radians(0.1))
    rng = np.random.default_rng(0)
    for k in range(30):
        np.testing.assert_allclose(
            obs[OBSERVATION_SIZE:], estimate_features(replay.update(obs[:OBSERVATION_SIZE]), k * 0.2 / 120.0),
            rtol=1e-5, atol=1e-6,
        )  # fmt: skip
        obs, *_ = env.step(rng.uniform(-1, 1, 3))


def test_estimate_matches_the_truth_without_noise():
    env = gym.make(PAPER_LEARN, sensor_noise=ZERO_NOISE)
    obs, info = env.reset(seed=TRAINING_SIDE_SEED)
    for _ in range(20):
        obs, _, _, _, info = env.step(np.zeros(3))
    truth = info["target_position"] - info["ee_position"]
    np.testing.assert_allclose(obs[OBSERVATION_SIZE : OBSERVATION_SIZE + 2], truth, atol=1e-4)
    assert obs[OBSERVATION_SIZE + 5] == pytest.approx(float(np.hypot(*truth)), abs=1e-4)


def _rotated(scenario: dict, degrees: float) -> dict:
    """The scenario turned about the system CoM: base attitude, target start and velocity."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    target = scenario["target"]
    turn = [[c, -s], [s, c]]
    return {
        **scenario,
        "base_attitude_deg": scenario["base_attitude_deg"] + degrees,
        "target": {**target, "start": (turn @ np.array(target["start"])).tolist(),
                   "velocity": (turn @ np.array(target["velocity"])).tolist()},
    }  # fmt: skip


@pytest.mark.parametrize("degrees", [73.0, -160.0])
def test_estimate_body_observation_is_the_same_for_a_rotated_scene(degrees):
    """The free-floating robot is symmetric under a rotation about its CoM: estimate_body sees none of it.

    Same seed (the same noise draws), same actions, the scene turned: the observations agree to float32
    rounding of metre-scale values (≈ 5e-7 m; 1e-5 allowed), while the inertial ``estimate`` mode's differ.
    """
    actions = np.random.default_rng(0).uniform(-1, 1, (60, 3))
    runs = {}
    for mode in ("estimate_body", "estimate"):
        for turn in (0.0, degrees):
            env = gym.make(PAPER_LEARN, obs_mode=mode)
            obs, _ = env.reset(seed=TRAINING_SIDE_SEED, options={"scenario": _rotated(PAPER_SCENARIO, turn)})
            seen = [obs]
            for action in actions:
                obs, *_ = env.step(action)
                seen.append(obs)
            runs[mode, turn] = np.array(seen)
    assert runs["estimate_body", 0.0].shape == (61, len(BODY_NAMES))
    assert runs["estimate", 0.0].shape == (61, OBSERVATION_SIZE + len(ESTIMATE_NAMES))
    np.testing.assert_allclose(runs["estimate_body", degrees], runs["estimate_body", 0.0], rtol=0, atol=1e-5)
    assert np.abs(runs["estimate", degrees] - runs["estimate", 0.0]).max() > 0.1


def test_goal_observation_and_compute_reward():
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(PAPER_LEARN, obs_mode="goal")
    assert isinstance(env.observation_space, gym.spaces.Dict)
    check_env(env.unwrapped, warn=False)
    obs, _ = env.reset(seed=TRAINING_SIDE_SEED)
    obs, reward, _, _, info = env.step(np.zeros(3))
    compute = env.unwrapped.compute_reward
    assert reward == compute(obs["achieved_goal"], obs["desired_goal"], info) == -1.0
    goal = obs["desired_goal"]
    batch = np.stack([goal, goal + np.array([0.005, 0.0, 0.0, 0.0]), goal + np.array([0.05, 0.0, 0.0, 0.0])])
    np.testing.assert_array_equal(compute(batch, np.stack([goal] * 3), [info] * 3), [0.0, 0.0, -1.0])
    assert not hasattr(gym.make(PAPER_LEARN).unwrapped, "compute_reward")  # only goal envs have it


def test_curriculum_advances_on_success_and_sets_the_test():
    schedule = CurriculumSchedule(window=3, threshold=0.6)
    assert schedule.test == (0.10, 1.0)
    for outcome in (True, False, True):
        schedule.record(outcome)
    assert schedule.stage == 1 and schedule.test == (0.05, 0.10)
    for _ in range(20):
        schedule.record(False)
    assert schedule.stage == 1  # failure never moves it on
    env = ToleranceCurriculum(gym.make(PAPER_LEARN), schedule)
    _, info = env.reset(seed=TRAINING_SIDE_SEED)
    assert env.unwrapped.capture_test == (0.05, 0.10) and info["curriculum_stage"] == 1
    restored = CurriculumSchedule(window=3)
    restored.load_state(schedule.state())
    assert restored.stage == 1


def test_loose_stage_captures_what_the_strict_test_does_not():
    """At stage 0 (0.10 m, no speed test) cpc 'captures' before it has matched the target's velocity."""
    strict = run_cpc(gym.make(PAPER_LEARN), TRAINING_SIDE_SEED)
    env = ToleranceCurriculum(gym.make(PAPER_LEARN), CurriculumSchedule())
    loose = run_cpc(env, TRAINING_SIDE_SEED)
    assert loose["termination_reason"] == strict["termination_reason"] == "captured"
    assert loose["t"] < strict["t"] and loose["capture_error"] <= 0.10


def test_path_stages_mix_the_anchor_path_with_the_envs_own():
    """Share 0: the anchor (paper) path every episode; share 1: the env's sampler; between: a seeded draw."""
    schedule = CurriculumSchedule(PATH_STAGES)
    env = ToleranceCurriculum(gym.make(RANDOM_LEARN), schedule)
    anchor_start = PAPER_SCENARIO["target"]["start"]

    def episode_paths(n: int, seed: int) -> list[tuple[bool, tuple[float, ...]]]:
        paths = []
        for k in range(n):
            _, info = env.reset(seed=seed if k == 0 else None)
            start = tuple(env.unwrapped.scenario.target.position.tolist())
            assert info["curriculum_anchor_path"] == (start == tuple(anchor_start))
            assert env.unwrapped.capture_test == schedule.test
            paths.append((info["curriculum_anchor_path"], start))
        return paths

    assert all(anchor for anchor, _ in episode_paths(4, TRAINING_SIDE_SEED))  # stage 0: share 0
    schedule.stage = 2  # share 0.5
    mixed = episode_paths(20, TRAINING_SIDE_SEED)
    assert 0 < sum(anchor for anchor, _ in mixed) < 20
    assert episode_paths(20, TRAINING_SIDE_SEED) == mixed  # seeded: the same episodes again
    schedule.stage = 3  # share 1: the env's own paths only, as evaluated
    assert not any(anchor for anchor, _ in episode_paths(4, TRAINING_SIDE_SEED))
    schedule.stage = 0  # a caller's scenario wins over the anchor
    env.reset(seed=1, options={"scenario": {**PAPER_SCENARIO, "base_attitude_deg": 30.0}})
    assert env.unwrapped.scenario.base_attitude == pytest.approx(np.radians(30.0))
    restored = CurriculumSchedule()  # a state saved for other stages is refused, not silently misread
    with pytest.raises(ValueError, match="stages"):
        restored.load_state(schedule.state())


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"stages": []}, "stages"),
        ({"stages": [(0.0, 0.1)]}, "stages[0][0]"),
        ({"stages": [(0.1, 0.1, 1.5)]}, "stages[0][2]"),
        ({"stages": [(0.1, 0.1, 0.5, 1.0)]}, "stages[0]"),
        ({"window": 0}, "window"),
        ({"threshold": 1.5}, "threshold"),
    ],
)
def test_curriculum_rejects_bad_settings(kwargs, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        CurriculumSchedule(**kwargs)


def test_set_capture_test_is_validated():
    env = gym.make(PAPER_LEARN).unwrapped
    with pytest.raises(ValueError, match="tolerance_m"):
        env.set_capture_test(0.0, 0.02)
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("SpaceCapture-v1", obs_mode="pixels")
    with pytest.raises(ValueError, match="capture_check"):
        gym.make("SpaceCapture-v1", capture_check="sometimes")


def test_shipped_recipe_model_captures_under_the_strict_test():
    """PPO from scratch (agents/pretrained/ppo-recipe-Paper-Learn.zip), loaded without unpickling anything."""
    pytest.importorskip("stable_baselines3")
    from pathlib import Path

    from agents.evaluate import evaluate

    model = Path(__file__).resolve().parents[1] / "agents" / "pretrained" / "ppo-recipe-Paper-Learn.zip"
    report = evaluate(PAPER_LEARN, str(model), 2, seed=7, progress=False)
    assert report["aggregate"]["success_rate"]["mean"] == 1.0  # 100/100 on evaluation block 0 (README)
    for episode in report["per_episode"]:
        assert episode["final_capture_error"] <= 0.01
