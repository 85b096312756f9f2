"""The native vector env (``vectorization_mode="vector_entry_point"``) is N single envs, bit for bit.

Every comparison here is exact (``np.array_equal``, ``==``): the vector env runs the
single env's arithmetic operation for operation and each robot alone in the shared
space's solver, so nothing may differ, not even in the last bit.  The references
are ``gym.make_vec(..., vectorization_mode="sync")`` (single envs through
``gym.make``) and, for SB3, ``make_vec_env(..., DummyVecEnv)`` — both over single envs.
Short time limits make episodes end (and autoreset) within the few hundred steps.
"""

from __future__ import annotations

import copy
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers.vector import RecordEpisodeStatistics

from spacecapture_env import ENV_IDS, LEARNER_ENV_IDS
from spacecapture_env.shared_space import SharedSpace
from spacecapture_env.vector import SpaceCaptureVectorEnv

PAPER, PAPER_LEARN = "SpaceCapture-Paper-v1", "SpaceCapture-Paper-Learn-v1"
SHORT = {"time_limit_s": 2.0}  # 40 decisions at 20 Hz, 10 at the learner's 5 Hz


def make_pair(env_id, num_envs, physics_threads=1, **kwargs):
    native = gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", physics_threads=physics_threads, **kwargs
    )
    sync = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync", **kwargs)
    return native, sync


def assert_vector_infos_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        assert x.dtype == y.dtype and x.shape == y.shape, key
        if x.dtype == object:
            assert list(x) == list(y), key
        else:
            assert np.array_equal(x, y), key


def assert_same_run(native, sync, actions, seed, options=None):
    """Both vector envs from the same seeds through ``actions``: every output equal; episode ends seen."""
    obs_a, info_a = native.reset(seed=seed, options=options)
    obs_b, info_b = sync.reset(seed=seed, options=options)
    assert np.array_equal(obs_a, obs_b)
    assert_vector_infos_equal(info_a, info_b)
    ends = np.zeros(native.num_envs, dtype=int)
    previous = None
    for k, action in enumerate(actions):
        out_a, out_b = native.step(action), sync.step(action)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), out_a[:4], out_b[:4], strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y), f"{name} differs at step {k}"
        assert_vector_infos_equal(out_a[4], out_b[4])
        if previous is not None:  # what a step returned is the caller's: the next step leaves it alone
            assert np.array_equal(previous[0][0], previous[1][0]), f"obs of step {k - 1} changed"
            assert_vector_infos_equal(previous[0][4], previous[1][4])
        previous = (out_a, copy.deepcopy(out_a))
        ends += out_a[2] | out_a[3]
    return ends


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize(("env_id", "steps"), [(PAPER, 300), (PAPER_LEARN, 40)])
def test_same_trajectories_as_single_envs_through_autoresets(env_id, steps, threads):
    """With ``physics_threads=2`` envs 0–1 share a pymunk space and env 2 has its own, stepped in parallel."""
    native, sync = make_pair(env_id, 3, physics_threads=threads, **SHORT)
    actions = np.random.default_rng(1).uniform(-1.2, 1.2, size=(steps, 3, 3)).astype(np.float32)
    ends = assert_same_run(native, sync, actions, seed=5)
    assert (ends >= 2).all()  # every env finished episodes and was autoreset (NEXT_STEP) in between
    # Env 0 alone starts over mid-episode: its robot leaves the shared space while the others stay.
    mask = np.array([True, False, False])
    obs_a, info_a = native.reset(seed=[9, None, None], options={"reset_mask": mask.copy()})
    obs_b, info_b = sync.reset(seed=[9, None, None], options={"reset_mask": mask.copy()})
    assert np.array_equal(obs_a, obs_b)
    assert_vector_infos_equal(info_a, info_b)
    assert not info_a["_t"][1:].any()
    for k, action in enumerate(actions[: steps // 2]):
        out_a, out_b = native.step(action), sync.step(action)
        assert all(np.array_equal(x, y) for x, y in zip(out_a[:4], out_b[:4], strict=True)), k
        assert_vector_infos_equal(out_a[4], out_b[4])
    native.close(), sync.close()


def test_max_episode_steps_truncates_as_gymnasiums_time_limit():
    """An explicit ``max_episode_steps`` adds TimeLimit's truncation in both paths, at the same step."""
    native, sync = make_pair(PAPER, 2, max_episode_steps=15)
    actions = np.random.default_rng(4).uniform(-1, 1, size=(40, 2, 3)).astype(np.float32)
    assert (assert_same_run(native, sync, actions, seed=3) == 2).all()


def test_arcs_with_random_accelerations_and_lines_side_by_side():
    """-Random-v1 seeds 4, 5, 6: a line, an arc with random accelerations (drawn per env), a line."""
    native, sync = make_pair("SpaceCapture-Random-v1", 3)
    assert native.reset(seed=4)[1]["case"].tolist() == sync.reset(seed=4)[1]["case"].tolist()
    assert native.unwrapped._accel_std.tolist() == [0.0, 1e-4, 0.0]
    actions = np.random.default_rng(5).uniform(-1, 1, size=(150, 3, 3)).astype(np.float32)
    assert_same_run(native, sync, actions, seed=4)


@pytest.mark.parametrize(
    "kwargs", [{"obs_mode": "goal"}, {"obs_mode": "estimate_body"}, {"reward_mode": "sparse", "control_mode": "rate"}]
)
def test_other_modes_match(kwargs):
    """The goal-conditioned Dict observation and HER reward; sparse reward with rate commands."""
    native, sync = make_pair("SpaceCapture-v1", 2, time_limit_s=2.0, **kwargs)

    def same_obs(a, b):
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(np.array_equal(a[key], b[key]) for key in a)
        return np.array_equal(a, b)

    assert same_obs(native.reset(seed=8)[0], sync.reset(seed=8)[0])
    actions = np.random.default_rng(6).uniform(-1, 1, size=(45, 2, 3)).astype(np.float32)
    for action in actions:
        out_a, out_b = native.step(action), sync.step(action)
        assert same_obs(out_a[0], out_b[0])
        assert all(np.array_equal(x, y) for x, y in zip(out_a[1:4], out_b[1:4], strict=True))
        assert_vector_infos_equal(out_a[4], out_b[4])


def test_same_trajectory_as_a_single_env_for_its_seed():
    """Sub-env i of ``reset(seed=s)`` is the single env reset with ``seed=s + i``, and not its neighbour."""
    native = gym.make_vec("SpaceCapture-CaseB-v1", num_envs=3, vectorization_mode="vector_entry_point")
    single = gym.make("SpaceCapture-CaseB-v1")
    obs, info = native.reset(seed=10)
    single_obs, single_info = single.reset(seed=12)
    assert np.array_equal(obs[2], single_obs) and not np.array_equal(obs[1], single_obs)
    assert info["target_position"][2].tolist() == single_info["target_position"].tolist()
    for action in np.random.default_rng(2).uniform(-1, 1, size=(60, 3)).astype(np.float32):
        obs, reward, *_, info = native.step(np.stack([-action, action, action]))
        single_obs, single_reward, *_, single_info = single.step(action)
        assert np.array_equal(obs[2], single_obs) and reward[2] == single_reward
        assert info["angular_momentum"][2] == single_info["angular_momentum"]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("env_id", [PAPER, PAPER_LEARN])
@pytest.mark.parametrize("event", ["capture", "collision", "approach"])
def test_capture_and_collision_events_match(env_id, event, threads, vm, paper_scenario):
    """Captures and collisions (at decisions, or inside one in the learner's sub-step test) end the same.

    With two physics threads each env has its own space, stepped in its own thread (collision callbacks there).
    """
    th0 = math.radians(paper_scenario["base_attitude_deg"])
    ee = vm.end_effector(th0, [math.radians(v) for v in paper_scenario["joint_angles_deg"]])
    targets = {
        "capture": {"start": list(ee), "velocity": [0.0, 0.0]},
        "collision": {"start": [0.0, 0.0], "velocity": [0.0, 0.0]},  # inside the base
        "approach": {"start": [ee[0] + 0.02, ee[1]], "velocity": [-0.015, 0.0]},  # reaches 10 mm at 0.67 s
    }
    paper_scenario["target"] = {"kind": "line", **targets[event]}
    native, sync = make_pair(env_id, 2, physics_threads=threads, time_limit_s=5.0)
    actions = np.zeros((20, 2, 3), dtype=np.float32)
    actions[:, 1] = 0.3  # env 1 moves its arm; env 0 holds still
    ends = assert_same_run(native, sync, actions, seed=0, options={"scenario": paper_scenario})
    if event == "approach":  # env 0 is captured and autoreset while env 1 steps on: a mixed step
        assert ends[0] > ends[1]
    native.reset(seed=0, options={"scenario": paper_scenario})
    decisions, info = 0, {"termination_reason": [None]}
    while info["termination_reason"][0] is None and decisions < 20:
        *_, info = native.step(np.zeros((2, 3), np.float32))
        decisions += 1
    assert info["termination_reason"][0] == {"capture": "captured", "collision": "collision"}.get(event, "captured")
    period = native.unwrapped._period
    if event == "approach" and env_id == PAPER_LEARN:  # the sub-step test ended the decision early
        assert (decisions - 1) * period < info["t"][0] < decisions * period


def test_a_target_from_afar_collides_as_in_a_single_env(paper_scenario):
    """The shape gate: shapes out while the target is far, in before it can touch; the collision is the same."""
    paper_scenario["target"] = {"kind": "line", "start": [-2.0, 0.0], "velocity": [0.5, 0.0]}  # hits the base
    native, sync = make_pair(PAPER, 2, time_limit_s=8.0)
    native.reset(seed=0, options={"scenario": paper_scenario})
    space = native.unwrapped._space
    assert not space.shapes_in.any()  # 1.3 m from the base's corner: no contact possible in one decision
    actions = np.zeros((80, 2, 3), dtype=np.float32)
    actions[:, 1] = -0.5
    ends = assert_same_run(native, sync, actions, seed=0, options={"scenario": paper_scenario})
    assert (ends >= 1).all()
    native.reset(seed=0, options={"scenario": paper_scenario})
    seen_in = False
    for _ in range(80):
        *_, info = native.step(actions[0])
        seen_in |= bool(space.shapes_in[0])
        if info["termination_reason"][0] is not None:
            break
    assert info["termination_reason"][0] == "collision" and seen_in


def test_joints_at_their_stops_cost_the_same(paper_scenario):
    """Joint-limit terms and the soft stops' narrowed motor bounds, batched, as in a single env."""
    paper_scenario["joint_angles_deg"] = [169.5, -169.5]  # both joints within 1° of a stop
    native, sync = make_pair(PAPER, 2, time_limit_s=5.0)
    actions = np.tile(np.array([[0.2, 1.0, -1.0], [-0.2, -1.0, 1.0]], np.float32), (30, 1, 1))
    assert_same_run(native, sync, actions, seed=0, options={"scenario": paper_scenario})
    native.reset(seed=0, options={"scenario": paper_scenario})
    *_, info = native.step(actions[0])
    assert (info["reward_joint_limit"] < 0).all()


def test_every_id_has_a_vector_entry_point():
    for env_id in {**ENV_IDS, **LEARNER_ENV_IDS}:
        assert gym.spec(env_id).vector_entry_point == "spacecapture_env.vector:make_vector_env"
    envs = gym.make_vec("SpaceCapture-v1", num_envs=2, vectorization_mode="vector_entry_point", obs_mode="goal")
    obs, _ = envs.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"} and obs["observation"].shape == (2, 13)
    assert envs.spec.id == "SpaceCapture-v1" and envs.spec.kwargs["obs_mode"] == "goal"


def test_gymnasium_vector_conventions():
    envs = gym.make_vec(PAPER, num_envs=4, vectorization_mode="vector_entry_point", **SHORT)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert isinstance(envs.unwrapped, SpaceCaptureVectorEnv) and envs.num_envs == 4
    assert envs.single_observation_space == gym.make(PAPER).observation_space
    assert envs.action_space.shape == (4, 3) and envs.observation_space.shape == (4, 12)
    envs = RecordEpisodeStatistics(envs)  # gymnasium's own vector wrapper reads the NEXT_STEP flags
    obs, info = envs.reset(seed=0)
    assert envs.observation_space.contains(obs) and info["_t"].all()
    envs.action_space.seed(0)
    for _ in range(40):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert envs.observation_space.contains(obs) and reward.dtype == np.float64
    assert truncated.all() and not terminated.any()
    assert info["_episode"].all() and (info["episode"]["l"] == 40).all()
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())  # the autoreset step
    assert (reward == 0).all() and not (terminated | truncated).any() and (info["t"] == 0).all()


def test_gymnasiums_environment_match_check():
    """gymnasium.utils.env_match.check_environments_match (its own tool; N = 1, where its flag test applies)."""
    from gymnasium.utils.env_match import check_environments_match

    native, sync = make_pair(PAPER_LEARN, 1, time_limit_s=1.0)  # 5 decisions: resets inside the check
    check_environments_match(native, sync, num_steps=20, seed=2)


def test_robots_in_one_space_do_not_touch():
    """All robots sit at one origin: their shapes never collide, and only an env's own target counts."""
    envs = SpaceCaptureVectorEnv(num_envs=3, scenario="paper", time_limit_s=5.0)
    envs.reset(seed=0)
    space = envs._space
    assert len(space.spaces) == 1  # one thread: one pymunk space for every robot
    assert len(space.spaces[0].bodies) == 3 * 5 and len(space.spaces[0].constraints) == 3 * 11
    types = {SharedSpace.collision_types(i) for i in range(3)}
    assert len(types) == 3 and all(robot + 1 == target for robot, target in types)
    threaded = SpaceCaptureVectorEnv(num_envs=3, physics_threads=2, scenario="paper", time_limit_s=5.0)
    threaded.reset(seed=0)
    assert [len(space.bodies) for space in threaded._space.spaces] == [10, 5]  # slots [0, 1] and [2]
    assert [len(space.constraints) for space in threaded._space.spaces] == [22, 11]
    threaded.close()


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"num_envs": 0}, ValueError, r"num_envs=0 is outside the allowed range \[1, inf\)"),
        ({"num_envs": -2}, ValueError, "num_envs"),
        ({"num_envs": 2.0}, TypeError, r"num_envs must be an int in \[1, inf\)"),
        ({"num_envs": True}, TypeError, "num_envs"),
        ({"num_envs": 2, "max_episode_steps": 0}, ValueError, "max_episode_steps"),
        ({"num_envs": 2, "render_mode": "human"}, ValueError, "render_mode"),
        (
            {"num_envs": 2, "physics_threads": 0},
            ValueError,
            r"physics_threads=0 is outside the allowed range \[1, 64\]",
        ),
        ({"num_envs": 2, "physics_threads": 65}, ValueError, "physics_threads"),
        ({"num_envs": 2, "physics_threads": 2.0}, TypeError, r"physics_threads must be an int in \[1, 64\]"),
        ({"num_envs": 2, "physics_threads": True}, TypeError, "physics_threads"),
        ({"num_envs": 2, "time_limit_s": -1.0}, ValueError, "time_limit_s"),
    ],
)
def test_bad_construction_is_refused(kwargs, error, match):
    with pytest.raises(error, match=match):
        gym.make_vec(PAPER, vectorization_mode="vector_entry_point", **kwargs)


@pytest.mark.parametrize(
    ("actions", "error", "match"),
    [
        (np.zeros(3, np.float32), ValueError, r"shape \(num_envs, 3\) = \(2, 3\).*got shape \(3,\)"),
        (np.zeros((2, 4), np.float32), ValueError, r"got shape \(2, 4\)"),
        (np.array([[0, 0, np.nan], [0, 0, 0]], np.float32), ValueError, r"finite.*env\(s\) \[0\]"),
        (np.zeros((2, 3), dtype=bool), TypeError, "boolean"),
        (np.zeros((2, 3), dtype=complex), TypeError, "complex"),
        ([[0, 0, 0], [0, 0]], TypeError, "actions must be"),
    ],
)
def test_bad_actions_are_refused(actions, error, match):
    envs = gym.make_vec(PAPER, num_envs=2, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    with pytest.raises(error, match=match):
        envs.step(actions)
    with pytest.raises(ValueError, match="num_envs=2"):
        envs.reset(seed=[1, 2, 3])


def test_unsound_physics_raises_as_in_a_single_env():
    """A state that leaves the physics guard's bounds raises the single env's UnsoundPhysicsError."""
    from spacecapture_env.soundness import UnsoundPhysicsError

    native = gym.make_vec(PAPER, num_envs=2, vectorization_mode="vector_entry_point")
    single = gym.make(PAPER)
    native.reset(seed=0), single.reset(seed=1)
    for world in (native.unwrapped.envs[1].world, single.unwrapped.world):
        world.link1.angular_velocity = 5.0  # 50× the joint's speed limit
    with pytest.raises(UnsoundPhysicsError) as vector_error:
        native.step(np.zeros((2, 3), np.float32))
    with pytest.raises(UnsoundPhysicsError) as single_error:
        single.step(np.zeros(3, np.float32))
    assert str(vector_error.value).split(" at t")[0] == str(single_error.value).split(" at t")[0]


def test_step_before_reset_is_refused():
    envs = gym.make_vec(PAPER, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 3), np.float32))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="warp"):  # the single env's own check of reset options
        envs.reset(seed=0, options={"warp": 1})
    with pytest.raises(RuntimeError, match="reset"):  # a failed reset leaves no half-reset env to step
        envs.step(np.zeros((2, 3), np.float32))
    envs.reset(seed=0)
    envs.step(np.zeros((2, 3), np.float32))


# --------------------------------------------------------------------------- SB3
def test_sb3_adapter_equals_dummy_vec_env_over_single_envs():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.eval_env import make_env
    from agents.native_vec import NativeVecEnv, make_native_vector_env

    kwargs = {"time_limit_s": 1.0}
    native = NativeVecEnv(make_native_vector_env(PAPER, kwargs, 3), info_keywords=("is_success",))
    native.seed(7)
    dummy = make_vec_env(
        lambda: make_env(PAPER, kwargs), n_envs=3, seed=7, vec_env_cls=DummyVecEnv,
        monitor_kwargs={"info_keywords": ("is_success",)},
    )  # fmt: skip
    assert native.env_is_wrapped(Monitor) == dummy.env_is_wrapped(Monitor) == [True] * 3
    assert np.array_equal(native.reset(), dummy.reset())
    episodes = 0
    for action in np.random.default_rng(3).uniform(-1, 1, size=(70, 3, 3)).astype(np.float32):
        obs_a, rew_a, done_a, infos_a = native.step(action)
        obs_b, rew_b, done_b, infos_b = dummy.step(action)
        assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b) and rew_a.dtype == rew_b.dtype
        assert np.array_equal(done_a, done_b)
        for a, b in zip(infos_a, infos_b, strict=True):
            assert a.keys() == b.keys()
            for key in a:
                if key == "episode":
                    assert a[key]["r"] == b[key]["r"] and a[key]["l"] == b[key]["l"] == 20
                    assert a[key]["is_success"] == b[key]["is_success"] and "t" in a[key]
                    episodes += 1
                else:
                    assert np.array_equal(a[key], b[key]), key
        assert [i["TimeLimit.truncated"] for i in infos_a] == list(done_a)
    assert episodes == 3 * 3
    assert native.get_attr("time_limit_s") == [1.0] * 3
    native.env_method("set_capture_test", 0.05, 0.05, indices=[1])
    assert native.get_attr("capture_test") == [(0.01, 0.02), (0.05, 0.05), (0.01, 0.02)]


def test_train_with_native_vector_env(tmp_path):
    """``--vec native`` trains; ``--physics-threads 2`` trains the same model (the same episodes, bit for bit)."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    import json

    import torch
    from stable_baselines3 import PPO

    from agents.cli import main

    def train(name, *extra):
        args = [
            "train", "--algo", "ppo", "--env", PAPER, "--env-kwargs", json.dumps({"time_limit_s": 5.0}),
            "--timesteps", "256", "--n-envs", "4", "--vec", "native", "--run-dir", str(tmp_path / name),
            "--set", "n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs.net_arch=[32,32]",
            "--eval-every", "256", "--eval-episodes", "1", "--checkpoint-every", "256", "--no-progress", *extra,
        ]  # fmt: skip
        assert main(args) == 0
        assert (tmp_path / name / "model.zip").is_file()
        return (tmp_path / name / "config.yml").read_text(), PPO.load(tmp_path / name / "model.zip").policy

    config, one = train("one")
    assert "vec: native" in config and "physics_threads: 1" in config
    config, two = train("two", "--physics-threads", "2")
    assert "physics_threads: 2" in config
    for (name, a), b in zip(one.state_dict().items(), two.state_dict().values(), strict=True):
        assert torch.equal(a, b), name
    with pytest.raises(SystemExit):  # threads are the native env's: refused with another vec kind
        main(["train", "--algo", "ppo", "--timesteps", "64", "--vec", "dummy", "--physics-threads", "2",
              "--run-dir", str(tmp_path / "refused")])  # fmt: skip


def test_reward_terms_are_the_single_envs_in_its_order():
    """The kernels sum the terms in ``REWARD_TERMS`` order: that must be the single env's own order."""
    from spacecapture_env.task import REWARD_TERMS

    env = gym.make(PAPER)
    env.reset(seed=0)
    *_, info = env.step(np.zeros(3, np.float32))
    assert tuple(key[len("reward_") :] for key in info if key.startswith("reward_")) == REWARD_TERMS


def test_a_failing_physics_thread_raises_in_the_stepping_thread(monkeypatch):
    """An error in a partition's thread reaches ``step``'s caller, after every thread has finished."""
    from spacecapture_env import shared_space

    envs = SpaceCaptureVectorEnv(num_envs=2, physics_threads=2, scenario="paper")
    envs.reset(seed=0)
    worker_space = envs._space.spaces[1]._space
    real = shared_space._substeps

    def failing(cp_space, count, h):
        if cp_space == worker_space:
            raise RuntimeError("partition 1 failed")
        real(cp_space, count, h)

    monkeypatch.setattr(shared_space, "_substeps", failing)
    with pytest.raises(RuntimeError, match="partition 1 failed"):
        envs.step(np.zeros((2, 3), np.float32))
    monkeypatch.setattr(shared_space, "_substeps", real)
    envs.close()
    assert all(not space._locked for space in envs._space.spaces)
