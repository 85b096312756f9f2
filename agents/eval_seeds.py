"""The evaluation seed scheme: one job, which env seed each evaluation episode is reset with.

Episode ``i`` of an evaluation under ``--seed s`` resets the env with the seed
``EVALUATION_SEED_BASE + SEED_BLOCK·s + i`` (:func:`evaluation_seed`), with
``EVALUATION_SEED_BASE = 1_000_000`` and ``SEED_BLOCK = 1000``.  Training must use
env seeds below 1 000 000, so training and evaluation episodes never share a
seed, and the evaluation episodes of a given ``(env_id, s, i)`` are the same
for every policy and every run.  ``s`` must be ≥ 0 and an evaluation has at
most 1000 episodes, so the seed blocks of different ``s`` never overlap.
This module is the scheme's one owner: every other module asks it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

EVALUATION_SEED_BASE = 1_000_000
SEED_BLOCK = 1000  # evaluation seeds per --seed value; also the most episodes one evaluation may have
SEED_SCHEME = (
    f"env seed of episode i = {EVALUATION_SEED_BASE} + {SEED_BLOCK}*seed + i "
    f"(training uses seeds < {EVALUATION_SEED_BASE})"
)


def evaluation_seed(index: int, seed: int = 0) -> int:
    """Env seed of evaluation episode ``index`` under ``--seed`` ``seed``: 1 000 000 + 1000·seed + index."""
    return EVALUATION_SEED_BASE + SEED_BLOCK * int(seed) + int(index)


def evaluation_seeds(episodes: int, seed: int = 0) -> list[int]:
    """The env seeds of an evaluation of ``episodes`` episodes under ``--seed`` ``seed`` (all ≥ 1 000 000)."""
    check_episodes(episodes)
    check_seed(seed)
    return [evaluation_seed(i, seed) for i in range(episodes)]


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_episodes(episodes: Any) -> None:
    """``ValueError`` unless ``episodes`` is an int in [1, :data:`SEED_BLOCK`]."""
    if not _is_int(episodes) or not 1 <= episodes <= SEED_BLOCK:
        raise ValueError(f"episodes must be an int in [1, {SEED_BLOCK}], got {episodes!r}")


def check_seed(seed: Any) -> None:
    """``ValueError`` unless ``seed`` is an int ≥ 0 (an evaluation seed block)."""
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be an int ≥ 0 (evaluation seed block), got {seed!r}")


def check_index(index: Any) -> None:
    """``ValueError`` unless ``index`` is an episode index of one seed block, in [0, :data:`SEED_BLOCK`)."""
    if not _is_int(index) or not 0 <= index < SEED_BLOCK:
        raise ValueError(f"index must be an int in [0, {SEED_BLOCK}), got {index!r}")


__all__ = [
    "EVALUATION_SEED_BASE",
    "SEED_BLOCK",
    "SEED_SCHEME",
    "check_episodes",
    "check_index",
    "check_seed",
    "evaluation_seed",
    "evaluation_seeds",
]
