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
"""

from __future__ import annotations

import collections
from collections.abc import Sequence
from typing import Any

import gymnasium as gym

from .config import check_range

DEFAULT_STAGES: tuple[tuple[float, float], ...] = ((0.10, 1.0), (0.05, 0.10), (0.02, 0.05), (0.01, 0.02))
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
        if not isinstance(stages, Sequence) or len(stages) == 0:
            raise ValueError("CurriculumSchedule.stages must be a non-empty sequence of (tolerance_m, speed_m_s)")
        checked = []
        for i, stage in enumerate(stages):
            if not isinstance(stage, Sequence) or len(stage) != 2:
                raise ValueError(f"CurriculumSchedule.stages[{i}] must be (tolerance_m, speed_max_m_s), got {stage!r}")
            tol = check_range("CurriculumSchedule", f"stages[{i}][0]", stage[0], 1e-4, 0.5, "m")
            speed = check_range("CurriculumSchedule", f"stages[{i}][1]", stage[1], 1e-4, 1.0, "m/s")
            checked.append((tol, speed))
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
        return self.stages[self.stage]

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
            "outcomes": list(self._outcomes),
            "episodes": self.episodes,
            "advanced_at_episode": list(self.advanced_at_episode),
        }

    def load_state(self, state: dict[str, Any]) -> None:
        stage = state.get("stage")
        if isinstance(stage, bool) or not isinstance(stage, int) or not 0 <= stage < len(self.stages):
            raise ValueError(f"curriculum state: stage must be an int in [0, {len(self.stages) - 1}], got {stage!r}")
        self.stage = stage
        self._outcomes.clear()
        self._outcomes.extend(bool(x) for x in state.get("outcomes", [])[-self.window :])
        self.episodes = int(state.get("episodes", 0))
        self.advanced_at_episode = [int(x) for x in state.get("advanced_at_episode", [])]


class ToleranceCurriculum(gym.Wrapper):
    """Sets the env's capture test from a shared :class:`CurriculumSchedule` at every reset."""

    def __init__(self, env: gym.Env, schedule: CurriculumSchedule | None = None) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "set_capture_test"):
            raise TypeError("ToleranceCurriculum needs a SpaceCapture env (one with set_capture_test)")
        self.schedule = schedule if schedule is not None else CurriculumSchedule()
        self._episode_stage = self.schedule.stage

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._episode_stage = self.schedule.stage
        self.env.unwrapped.set_capture_test(*self.schedule.test)
        obs, info = self.env.reset(**kwargs)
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
        info["capture_tolerance_m"] = tol
        info["capture_speed_max_m_s"] = speed
        return info
