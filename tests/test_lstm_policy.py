"""agents/lstm_policy.py: the segmented LSTM pass computes sb3-contrib's numbers, and training and loading use it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

th = pytest.importorskip("torch")
pytest.importorskip("sb3_contrib")

from sb3_contrib import RecurrentPPO  # noqa: E402
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from agents.algorithms import fast_policy_class, training_policy  # noqa: E402
from agents.lstm_policy import SegmentedLstmPolicy  # noqa: E402
from agents.safe_load import guess_algo, load_sb3_model, read_model_data  # noqa: E402

FEATURES, HIDDEN, N_SEQ, LENGTH = 6, 8, 4, 7


def _sequence_pass(process, starts: np.ndarray, seed: int = 0):
    """Outputs, final states and the gradients of a loss through ``process`` for one padded minibatch.

    ``starts`` is (sequences, length): the episode-start flags of each padded sequence.
    """
    n_seq, length = starts.shape
    th.manual_seed(seed)
    lstm = th.nn.LSTM(FEATURES, HIDDEN)
    features = th.randn(n_seq * length, FEATURES, requires_grad=True)
    states = (th.randn(1, n_seq, HIDDEN), th.randn(1, n_seq, HIDDEN))
    episode_starts = th.as_tensor(starts, dtype=th.float32).reshape(-1)  # sequence-major, as the buffer pads
    output, (hidden, cell) = process(features, states, episode_starts, lstm)
    (output.square().sum() + hidden.sum() + 0.5 * cell.sum()).backward()
    grads = [features.grad] + [p.grad for p in lstm.parameters()]
    return output.detach(), hidden.detach(), cell.detach(), grads


def _assert_same_pass(starts: np.ndarray) -> None:
    ours = _sequence_pass(SegmentedLstmPolicy._process_sequence, starts)
    theirs = _sequence_pass(RecurrentActorCriticPolicy._process_sequence, starts)
    for a, b in zip(ours[:3], theirs[:3], strict=True):
        th.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    for a, b in zip(ours[3], theirs[3], strict=True):
        th.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def test_starts_at_the_first_step_give_sb3_contribs_outputs_states_and_gradients():
    starts = np.zeros((N_SEQ, LENGTH))
    starts[[0, 2], 0] = 1.0  # two sequences begin an episode, two continue one (the buffer's minibatches)
    _assert_same_pass(starts)
    _assert_same_pass(np.zeros((N_SEQ, LENGTH)))  # no start at all: sb3-contrib's own one-call case


def test_a_start_later_in_a_sequence_still_resets_the_state_there():
    starts = np.zeros((N_SEQ, LENGTH))
    starts[1, 3] = 1.0  # a single call over the sequence would carry the state through this reset
    starts[2, 0] = 1.0
    _assert_same_pass(starts)


def test_a_rollout_step_with_some_envs_starting_matches():
    _assert_same_pass(np.array([[1.0], [0.0], [1.0], [0.0]]))  # data collection: one step per env


def _trained(policy, steps: int = 512):
    # Pendulum's 200-step episodes end inside 64-step rollouts: minibatches hold sequences that start episodes
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(2)])
    model = RecurrentPPO(
        policy, env, n_steps=64, batch_size=32, n_epochs=2, seed=3, device="cpu",
        policy_kwargs={"net_arch": [16], "lstm_hidden_size": 8, "enable_critic_lstm": True},
    )  # fmt: skip
    model.learn(steps)
    env.close()
    return model


def test_training_updates_are_sb3_contribs():
    ours, theirs = _trained(SegmentedLstmPolicy), _trained("MlpLstmPolicy")
    assert type(ours.policy) is SegmentedLstmPolicy and type(theirs.policy) is not SegmentedLstmPolicy
    ours_params, theirs_params = ours.policy.state_dict(), theirs.policy.state_dict()
    assert ours_params.keys() == theirs_params.keys()
    moved = 0.0
    initial = _trained(SegmentedLstmPolicy, steps=0).policy.state_dict()
    for key in ours_params:
        th.testing.assert_close(ours_params[key], theirs_params[key], rtol=1e-6, atol=1e-6)  # seen: 1.5e-8
        moved = max(moved, float((ours_params[key] - initial[key]).abs().max()))
    assert moved > 1e-3  # the updates did change the weights: the comparison is not of two initial policies


def test_training_builds_the_segmented_policy_for_the_default_alias_only():
    assert fast_policy_class("ppo_lstm") is SegmentedLstmPolicy
    assert issubclass(SegmentedLstmPolicy, RecurrentPPO.policy_aliases["MlpLstmPolicy"])
    assert training_policy("ppo_lstm", "MlpLstmPolicy") is SegmentedLstmPolicy
    assert training_policy("ppo", "MlpPolicy") == "MlpPolicy" and fast_policy_class("ppo") is None
    assert training_policy("sac", "MultiInputPolicy") == "MultiInputPolicy"


@pytest.mark.parametrize("saved_as", ["MlpLstmPolicy", SegmentedLstmPolicy])
def test_both_classes_load_safely_as_the_segmented_policy(tmp_path, saved_as):
    model = _trained(saved_as, steps=128)
    path = tmp_path / "model.zip"
    model.save(path)
    data = read_model_data(path)
    assert guess_algo(data) == "ppo_lstm"
    loaded = load_sb3_model(path, "ppo_lstm", model.observation_space, model.action_space, device="cpu")
    assert type(loaded.policy) is SegmentedLstmPolicy
    obs = np.array([[0.3, -0.2, 0.5], [1.0, 0.0, -0.4]], dtype=np.float32)
    starts = np.array([True, True])
    expected, _ = model.predict(obs, episode_start=starts, deterministic=True)
    got, _ = loaded.predict(obs, episode_start=starts, deterministic=True)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)
