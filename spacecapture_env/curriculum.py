"""A tolerance curriculum for learners: a loose capture test first, the benchmark's strict one last.

Exploration never meets the strict test (10 mm and 0.02 m/s: exploring
policies come no closer than 1.6 m), so the capture bonus is invisible to a
learner from scratch.  The curriculum loosens the test and tightens it as the
learner succeeds, ending at the benchmark's test, which is what evaluation
always uses (evaluate on an env without this wrapper)::

    stage  tolerance   relative speed bound
    0      0.10 m      none (1 m/s)
    1      0.05 m      0.10 m/s
    2      0.02 m      0.05 m/s
    3      0.01 m      0.02 m/s   (the benchmark's test)

A :class:`CurriculumSchedule` holds the stage and a rolling window of episode
outcomes; it moves on when the success rate over the last ``window`` episodes
in the stage reaches ``threshold`` (and clears the window).  Wrap every
training env with :class:`ToleranceCurriculum` sharing one schedule, so that
all envs of a ``DummyVecEnv`` advance together (with subprocess vector envs
each process keeps its own schedule)::

    schedule = CurriculumSchedule()
    venv = DummyVecEnv([lambda: ToleranceCurriculum(gym.make(ID), schedule) for _ in range(8)])

Each episode's ``info`` carries ``curriculum_stage`` and the test in force.
``spacecapture train --curriculum`` does this for any algorithm (``agents.training_env``).

A path curriculum as well (:data:`PATH_STAGES`, ``spacecapture recipe
--path-curriculum``): a stage may carry a third entry, the share of episodes
on the env's own scenario sampler; the others run one fixed *anchor*
scenario (default the paper's §4 case, :data:`~spacecapture_env.scenario.PAPER_SCENARIO`).
Why: from scratch, PPO learns to capture on the paper's one path but never
comes within 0.10 m of a target on random paths, where the loose stage's
reward would begin (``results/learner/scratch-random``); the anchor path
teaches the approach first and the random paths come in as it succeeds::

    stage  tolerance  speed bound  share of the env's own paths
    0      0.10 m     none         0     (the anchor path only)
    1      0.10 m     none         0.25
    2      0.10 m     none         0.5
    3      0.10 m     none         1     (the env's paths only, as evaluated)
    4–6    0.05 → 0.02 → 0.01 m, 0.10 → 0.05 → 0.02 m/s, share 1

Every episode of a stage counts toward moving on, anchor or not.  Which path
an episode runs is drawn from the wrapper's own generator, seeded by
``reset(seed=...)`` (apart from the env's ``np_random``, whose draws it does
not touch); ``info["curriculum_anchor_path"]`` says which it was.
"""

from __future__ import annotations

import collections
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from .config import check_range
from .scenario import PAPER_SCENARIO

DEFAULT_STAGES: tuple[tuple[float, float], ...] = ((0.10, 1.0), (0.05, 0.10), (0.02, 0.05), (0.01, 0.02))
# (tolerance m, speed bound m/s, share of the env's own paths): the anchor path first, then the env's paths.
PATH_STAGES: tuple[tuple[float, float, float], ...] = (
    (0.10, 1.0, 0.0),
    (0.10, 1.0, 0.25),
    (0.10, 1.0, 0.5),
    (0.10, 1.0, 1.0),
    (0.05, 0.10, 1.0),
    (0.02, 0.05, 1.0),
    (0.01, 0.02, 1.0),
)
ANCHOR_STREAM = 0x5CA7  # SeedSequence key of the anchor-path draws, apart from the env's own stream
DEFAULT_WINDOW = 20  # episodes
DEFAULT_THRESHOLD = 0.6  # success rate over the window that moves the curriculum on


class CurriculumSchedule:
    """The stage of a tolerance curriculum and the outcomes that move it on."""

    def __init__(
        self,
        stages: Sequence[tuple[float, float]] = DEFAULT_STAGES,
        window: int = DEFAULT_WINDOW,
        threshold: float = DEFAULT_THRESHOLD,
    ) -> None:
        shape = "(tolerance_m, speed_max_m_s) or (tolerance_m, speed_max_m_s, sampled_share)"
        if not isinstance(stages, Sequence) or len(stages) == 0:
            raise ValueError(f"CurriculumSchedule.stages must be a non-empty sequence of {shape}")
        checked = []
        for i, stage in enumerate(stages):
            if not isinstance(stage, Sequence) or len(stage) not in (2, 3):
                raise ValueError(f"CurriculumSchedule.stages[{i}] must be {shape}, got {stage!r}")
            tol = check_range("CurriculumSchedule", f"stages[{i}][0]", stage[0], 1e-4, 0.5, "m")
            speed = check_range("CurriculumSchedule", f"stages[{i}][1]", stage[1], 1e-4, 1.0, "m/s")
            share = check_range("CurriculumSchedule", f"stages[{i}][2]", stage[2], 0.0, 1.0) if len(stage) == 3 else 1.0
            checked.append((tol, speed, share))
        if isinstance(window, bool) or not isinstance(window, int) or not 1 <= window <= 10_000:
            raise ValueError(f"CurriculumSchedule.window must be an int in [1, 10000], got {window!r}")
        self.threshold = check_range("CurriculumSchedule", "threshold", threshold, 0.0, 1.0)
        self.stages = tuple(checked)
        self.window = window
        self.stage = 0
        self._outcomes: collections.deque[bool] = collections.deque(maxlen=window)
        self.advanced_at_episode: list[int] = []
        self.episodes = 0

    @property
    def test(self) -> tuple[float, float]:
        """(tolerance m, speed bound m/s) of the current stage."""
        return self.stages[self.stage][:2]

    @property
    def sampled_share(self) -> float:
        """Share of the current stage's episodes on the env's own scenario sampler (1: no anchor path)."""
        return self.stages[self.stage][2]

    @property
    def final(self) -> bool:
        return self.stage == len(self.stages) - 1

    def record(self, success: bool) -> None:
        """One finished episode under the current stage."""
        self.episodes += 1
        self._outcomes.append(bool(success))
        full = len(self._outcomes) == self.window
        if not self.final and full and sum(self._outcomes) / self.window >= self.threshold:
            self.stage += 1
            self._outcomes.clear()
            self.advanced_at_episode.append(self.episodes)

    def state(self) -> dict[str, Any]:
        """Plain-data state, for run folders and resumes."""
        return {
            "stage": self.stage,
            "stages": [list(stage) for stage in self.stages],
            "outcomes": list(self._outcomes),
            "episodes": self.episodes,
            "advanced_at_episode": list(self.advanced_at_episode),
        }

    def load_state(self, state: dict[str, Any]) -> None:
        saved = state.get("stages")  # absent in states written before stages were recorded
        if saved is not None and [tuple(float(x) for x in s) for s in saved] != list(self.stages):
            raise ValueError(f"curriculum state: saved for stages {saved!r}, not this schedule's {self.stages!r}")
        stage = state.get("stage")
        if isinstance(stage, bool) or not isinstance(stage, int) or not 0 <= stage < len(self.stages):
            raise ValueError(f"curriculum state: stage must be an int in [0, {len(self.stages) - 1}], got {stage!r}")
        self.stage = stage
        self._outcomes.clear()
        self._outcomes.extend(bool(x) for x in state.get("outcomes", [])[-self.window :])
        self.episodes = int(state.get("episodes", 0))
        self.advanced_at_episode = [int(x) for x in state.get("advanced_at_episode", [])]


class ToleranceCurriculum(gym.Wrapper):
    """Sets the env's capture test (and, with 3-entry stages, its path) from a shared :class:`CurriculumSchedule`.

    ``anchor_scenario``: the scenario dict of the episodes not on the env's own sampler (stages whose
    third entry is below 1); a ``reset(options={"scenario": ...})`` of the caller's always wins.
    """

    def __init__(
        self,
        env: gym.Env,
        schedule: CurriculumSchedule | None = None,
        anchor_scenario: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "set_capture_test"):
            raise TypeError("ToleranceCurriculum needs a SpaceCapture env (one with set_capture_test)")
        if anchor_scenario is not None and not isinstance(anchor_scenario, dict):
            raise TypeError(f"ToleranceCurriculum.anchor_scenario must be a scenario dict, got {anchor_scenario!r}")
        self.schedule = schedule if schedule is not None else CurriculumSchedule()
        self.anchor_scenario = PAPER_SCENARIO if anchor_scenario is None else anchor_scenario
        self._episode_stage = self.schedule.stage
        self._anchor_episode = False
        self._path_rng: np.random.Generator | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self._episode_stage = self.schedule.stage
        self.env.unwrapped.set_capture_test(*self.schedule.test)
        if seed is not None or self._path_rng is None:
            # Its own stream, keyed apart from the env's (which reset(seed) seeds with the bare seed).
            entropy = None if seed is None else [int(seed), ANCHOR_STREAM]
            self._path_rng = np.random.default_rng(np.random.SeedSequence(entropy))
        share = self.schedule.sampled_share
        # One draw per episode whatever the share, so a stage change does not shift later episodes' draws.
        draw = float(self._path_rng.random())
        self._anchor_episode = draw >= share and not (options and "scenario" in options)
        if self._anchor_episode:
            options = {**(options or {}), "scenario": self.anchor_scenario}
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._annotate(info)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = self._annotate(info)  # the stage this episode ran under, before it counts
        if terminated or truncated:
            self.schedule.record(bool(info.get("is_success", False)))
        return obs, reward, terminated, truncated, info

    def _annotate(self, info: dict[str, Any]) -> dict[str, Any]:
        tol, speed = self.env.unwrapped.capture_test
        info["curriculum_stage"] = self._episode_stage
        info["curriculum_anchor_path"] = self._anchor_episode
        info["capture_tolerance_m"] = tol
        info["capture_speed_max_m_s"] = speed
        return info
