"""The expert-labelled training seed scheme: one job, which env seed each imitation episode is reset with.

Behaviour cloning (:mod:`agents.bc`) and DAgger (:mod:`agents.dagger`) play
episodes labelled by the ``"cpc"`` expert before reinforcement learning.  Each
training seed ``s`` (``spacecapture train --seed``) owns the block of env seeds
``[1000·s, 1000·s + 1000)``, split in two halves so that the two never share
an episode, whatever their flags:

* offsets 0 … 499: behaviour cloning demonstrations, episode ``i`` →
  ``1000·s + i`` (:func:`demonstration_seeds`; at most 500 episodes);
* offsets 500 … 999: DAgger, round ``r`` (1, 2, …) of ``K`` episodes, episode
  ``k`` → ``1000·s + 500 + (r − 1)·K + k`` (:func:`dagger_seeds`; at most
  500 episodes over all rounds, R·K ≤ 500).

``s`` ≤ 999 keeps every block below the evaluation seeds
(:data:`agents.eval_seeds.EVALUATION_SEED_BASE` = 1 000 000), so nothing
imitated is ever an evaluation episode, and the blocks of different training
seeds never overlap.  A round's seeds do not depend on how many rounds a run
has, so round 1 of ``--dagger-rounds 3`` is round 1 of ``--dagger-rounds 1``.
This module is the scheme's one owner: every other module asks it.
"""

from __future__ import annotations

from typing import Any

from .eval_seeds import EVALUATION_SEED_BASE, _is_int

IMITATION_SEED_STRIDE = 1000  # env seeds per training seed (its block)
DEMO_SEED_STRIDE = IMITATION_SEED_STRIDE  # name kept for agents.bc's readers
DAGGER_SEED_OFFSET = 500  # DAgger's half of the block starts here; behaviour cloning has the half below
MAX_DEMO_EPISODES = DAGGER_SEED_OFFSET  # beyond it demonstrations would reach DAgger's seeds
MAX_DAGGER_EPISODES = IMITATION_SEED_STRIDE - DAGGER_SEED_OFFSET  # R·K: beyond it the next training seed's block
MAX_TRAINING_SEED = EVALUATION_SEED_BASE // IMITATION_SEED_STRIDE - 1  # 999: the last block below the evaluation


def _check_seed(seed: Any) -> int:
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be an int ≥ 0, got {seed!r}")
    if seed > MAX_TRAINING_SEED:
        last = IMITATION_SEED_STRIDE * int(seed)
        raise ValueError(
            f"imitation seeds seed·{IMITATION_SEED_STRIDE} + i reach {last} ≥ {EVALUATION_SEED_BASE} (the evaluation "
            f"seeds) with seed {seed}: behaviour cloning and DAgger need a training seed ≤ {MAX_TRAINING_SEED}"
        )
    return int(seed)


def demonstration_seeds(episodes: int, seed: int) -> list[int]:
    """Env seeds of the demonstration episodes of training seed ``seed``: ``seed·1000 + i``, i < ``episodes``.

    Raises ``ValueError`` if ``episodes`` is not in [1, 500] (the other half of
    the block is DAgger's) or ``seed`` is not in [0, 999] (the evaluation seeds).
    """
    if not _is_int(episodes) or not 1 <= episodes <= MAX_DEMO_EPISODES:
        raise ValueError(f"demonstration episodes must be an int in [1, {MAX_DEMO_EPISODES}], got {episodes!r}")
    base = IMITATION_SEED_STRIDE * _check_seed(seed)
    return [base + i for i in range(int(episodes))]


def check_dagger_budget(rounds: Any, episodes: Any) -> None:
    """``ValueError`` naming the flags unless ``rounds`` and ``episodes`` are ints ≥ 1 with rounds·episodes ≤ 500."""
    if not _is_int(rounds) or rounds < 1:
        raise ValueError(f"--dagger-rounds must be an int ≥ 1, got {rounds!r}")
    if not _is_int(episodes) or episodes < 1:
        raise ValueError(f"--dagger-episodes must be an int ≥ 1, got {episodes!r}")
    if rounds * episodes > MAX_DAGGER_EPISODES:
        raise ValueError(
            f"--dagger-rounds × --dagger-episodes must be ≤ {MAX_DAGGER_EPISODES} (DAgger's half of the training "
            f"seed's block of env seeds), got {rounds} × {episodes} = {rounds * episodes}"
        )


def dagger_seeds(round_index: int, episodes: int, seed: int) -> list[int]:
    """Env seeds of DAgger round ``round_index`` (1, 2, …) of ``episodes`` episodes under training seed ``seed``.

    ``seed·1000 + 500 + (round_index − 1)·episodes + k`` for k < ``episodes``;
    ``ValueError`` if the round reaches past DAgger's half of the block.
    """
    check_dagger_budget(round_index, episodes)
    base = IMITATION_SEED_STRIDE * _check_seed(seed) + DAGGER_SEED_OFFSET + (int(round_index) - 1) * int(episodes)
    return [base + k for k in range(int(episodes))]


__all__ = [
    "DAGGER_SEED_OFFSET",
    "DEMO_SEED_STRIDE",
    "IMITATION_SEED_STRIDE",
    "MAX_DAGGER_EPISODES",
    "MAX_DEMO_EPISODES",
    "MAX_TRAINING_SEED",
    "check_dagger_budget",
    "dagger_seeds",
    "demonstration_seeds",
]
