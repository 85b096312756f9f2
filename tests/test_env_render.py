"""Rendering: rgb_array frames, the headless human window, and render_fps metadata."""

import gymnasium as gym
import numpy as np
import pytest

from spacecapture_env.env import SpaceCaptureEnv

MOVE = np.array([0.0, 1.0, 1.0], dtype=np.float32)


@pytest.fixture
def rgb_env():
    env = gym.make("SpaceCapture-Paper-v1", render_mode="rgb_array")
    env.reset(seed=0)
    yield env
    env.close()


def test_rgb_array_frame_format(rgb_env):
    frame = rgb_env.render()
    assert frame.shape == (600, 600, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 5.0  # not blank
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5  # several colours drawn


def test_frames_change_when_the_arm_moves(rgb_env):
    before = rgb_env.render()
    same = rgb_env.render()
    np.testing.assert_array_equal(before, same)  # rendering twice draws the same picture
    for _ in range(10):
        rgb_env.step(MOVE)
    after = rgb_env.render()
    assert np.any(before != after, axis=-1).sum() > 100


def test_render_size():
    env = gym.make("SpaceCapture-v1", render_mode="rgb_array", render_size=(320, 240))
    env.reset(seed=0)
    assert env.render().shape == (240, 320, 3)
    env.close()


def test_rendering_does_not_change_physics():
    plain = gym.make("SpaceCapture-Paper-v1")
    drawn = gym.make("SpaceCapture-Paper-v1", render_mode="rgb_array")
    obs_a, _ = plain.reset(seed=4)
    obs_b, _ = drawn.reset(seed=4)
    np.testing.assert_array_equal(obs_a, obs_b)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, size=(30, 3)).astype(np.float32)
    for action in actions:
        out_a = plain.step(action)
        drawn.render()
        out_b = drawn.step(action)
        drawn.render()
        np.testing.assert_array_equal(out_a[0], out_b[0])
        assert out_a[1:4] == out_b[1:4]
        np.testing.assert_array_equal(out_a[4]["ee_position"], out_b[4]["ee_position"])
    drawn.close()


def test_render_without_mode_returns_none():
    env = gym.make("SpaceCapture-v1")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.unwrapped.render() is None


def test_human_mode_headless():
    env = gym.make("SpaceCapture-Paper-v1", render_mode="human")
    env.reset(seed=0)
    for _ in range(3):
        env.step(MOVE)
    assert env.render() is None
    env.close()
    env.close()  # closing twice is allowed


def test_render_fps_is_the_decision_rate_and_per_instance():
    default = gym.make("SpaceCapture-v1")
    slow = gym.make("SpaceCapture-v1", decision_rate_hz=10)
    assert default.metadata["render_fps"] == 20
    assert slow.metadata["render_fps"] == 10
    assert slow.unwrapped.metadata["render_fps"] == 10
    assert set(default.metadata["render_modes"]) == {"human", "rgb_array"}
    default.unwrapped.metadata["render_fps"] = 99
    assert slow.metadata["render_fps"] == 10
    assert gym.make("SpaceCapture-v1").metadata["render_fps"] == 20
    assert SpaceCaptureEnv.metadata["render_fps"] == 20


def test_copy_of_a_rendering_env_renders():
    import pickle

    env = gym.make("SpaceCapture-Paper-v1", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    clone = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(clone.render(), first)
    env.close()
    clone.close()
