"""RecurrentPPO's LSTM policy with its training pass run as one LSTM call per minibatch.

sb3-contrib's ``RecurrentActorCriticPolicy._process_sequence`` calls the
LSTM once per time step, in Python, whenever *any* element of the padded
minibatch marks an episode start.  Its rollout buffer splits sequences at
episode starts, so in a gradient update an episode start can only be the
*first* step of a sequence, and nearly every minibatch holds one: the slow
loop is the common case.  Measured on this project's recipe settings
(``python results/learner/lstm-1M/bench_segmented.py``: 8 envs × 256 steps,
minibatch 256, 10 epochs, 256-unit LSTMs for actor and critic,
``SpaceCapture-Paper-Learn-v1``, one torch thread, 2-core x86_64 with a
training on the other core): 117 env-steps/s with the loop, 700 with
:class:`SegmentedLstmPolicy`.

The numbers are the same: a start at a sequence's first step only zeroes the
state that sequence begins from, so that state is masked once and the whole
sequence goes through ``nn.LSTM`` in one call.  A sequence with a start
later on (never produced by the buffer, but possible from a caller) takes
sb3-contrib's own per-step loop.  ``tests/test_lstm_policy.py`` checks
outputs, states and gradients against the original, and whole training
updates.

``spacecapture train --algo ppo_lstm`` and ``spacecapture recipe --algo
ppo_lstm`` build this class for the ``MlpLstmPolicy`` alias
(:data:`agents.algorithms.ALGORITHMS`' ``fast_policy``), and the safe loader
rebuilds saved ``MlpLstmPolicy`` models as it.  ``python -m rl_zoo3.train``
on ``agents/hyperparams/ppo_lstm.yml`` uses sb3-contrib's class: the same
numbers, slower.
"""

from __future__ import annotations

import torch as th
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from torch import nn


class SegmentedLstmPolicy(RecurrentActorCriticPolicy):
    """``MlpLstmPolicy`` whose sequences with a start only at their first step run as one LSTM call."""

    @staticmethod
    def _process_sequence(
        features: th.Tensor,
        lstm_states: tuple[th.Tensor, th.Tensor],
        episode_starts: th.Tensor,
        lstm: nn.LSTM,
    ) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
        n_seq = lstm_states[0].shape[1]
        # (padded batch, features) -> (max length, n_seq, features), as sb3-contrib lays them out
        features_sequence = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)
        starts = episode_starts.reshape((n_seq, -1)).swapaxes(0, 1)
        if not th.all(starts[1:] == 0.0):
            return RecurrentActorCriticPolicy._process_sequence(features, lstm_states, episode_starts, lstm)
        keep = (1.0 - starts[0]).view(1, n_seq, 1)  # a start at step 0 begins its sequence from the zero state
        lstm_output, states = lstm(features_sequence, (keep * lstm_states[0], keep * lstm_states[1]))
        return th.flatten(lstm_output.transpose(0, 1), start_dim=0, end_dim=1), states


__all__ = ["SegmentedLstmPolicy"]
