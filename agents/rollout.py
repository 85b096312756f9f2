"""The episode loop: one job, one deterministic episode of a policy on an env, measured.

:func:`run_episode` (on :func:`play_episode`) is the one loop every episode
of the benchmark goes through: evaluation (its episode 0 recorded there for
``--plot``/``--video``), evaluation during training, and the expert's
behaviour-cloning demonstrations (:mod:`agents.bc`).  What it keeps is
done by observers (:class:`EpisodeObserver`): the metrics (always), the
per-step record and snapshots (``record=True``), the rendered frames
(``frame_stride``), and any a caller passes in ``observers``.

The loop reads an episode through the env's public contract only: the
observation and ``info`` of ``reset``/``step``, the env's configuration as a
controller may know it (:class:`baselines.RobotKnowledge`: limits, decision
period, control mode, the kinematics for dexterity), the capture test in force
(``env.unwrapped.capture_test``), and ``render()``/``snapshot()`` for pictures.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from baselines import RobotKnowledge

from .eval_report import to_jsonable
from .eval_seeds import _is_int

SNAPSHOT_EVERY_STEPS = 100  # recorded snapshots: every 100 decisions (5 s at 20 Hz) and the last


@dataclasses.dataclass
class EpisodeRecord:
    """Per-step trace of one episode for plotting (index 0 is the reset state; SI units, inertial frame)."""

    t: np.ndarray  # (N,) s
    base_attitude: np.ndarray  # (N,) rad, unwrapped (continuous)
    joint_angles: np.ndarray  # (N, 2) rad [θ1, θ2]
    target_relative: np.ndarray  # (N, 2) m, target − end effector
    ee_position: np.ndarray  # (N, 2) m
    target_position: np.ndarray  # (N, 2) m
    wheel_momentum: np.ndarray  # (N,) N·m·s
    snapshots: list[Any]  # spacecapture_env.rendering.Snapshot, every SNAPSHOT_EVERY_STEPS and the last
    snapshot_steps: list[int]  # decision index of each snapshot
    plan: dict[str, Any] | None  # the policy's plan at the end (rad, m, s) or None
    capture_tolerance: float  # m
    wheel_momentum_max: float  # N·m·s
    termination_reason: str
    env_id: str | None = None
    policy: str | None = None


@dataclasses.dataclass
class EpisodeResult:
    """Metrics of one episode (units in :data:`METRIC_UNITS`), plus the record and frames when asked for."""

    seed: int
    success: bool
    termination_reason: str  # "captured", "collision" or "time limit"
    time_to_capture: float | None  # s
    final_capture_error: float  # m
    final_relative_speed: float | None  # m/s
    base_attitude_change: float  # deg
    peak_wheel_momentum: float  # N·m·s
    peak_wheel_momentum_fraction: float  # of wheel_momentum_max
    joint_effort: float | None  # N²·m²·s; None in rate mode
    dexterity_at_capture: float | None  # [0, 1]; None if not captured
    case: str  # "A"–"D" at reset
    episode_return: float
    steps: int
    duration: float  # s, simulated
    plan: dict[str, Any] | None = None
    record: EpisodeRecord | None = dataclasses.field(default=None, repr=False)
    frames: list[np.ndarray] | None = dataclasses.field(default=None, repr=False)

    def metrics(self) -> dict[str, Any]:
        """The JSON-ready metrics (everything but ``record`` and ``frames``)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("record", "frames")}
        return to_jsonable(out)


def policy_plan(policy: Any) -> dict[str, Any] | None:
    """The policy's current ``plan`` as a JSON-ready dict (rad, m, s), or None if it has none."""
    plan = getattr(policy, "plan", None)
    if plan is None:
        return None
    if dataclasses.is_dataclass(plan) and not isinstance(plan, type):
        return to_jsonable(plan)
    if isinstance(plan, Mapping):
        return to_jsonable(plan)
    return None


class EpisodeObserver:
    """A hook of :func:`run_episode`: sees the reset and every step (the base class ignores both)."""

    def on_reset(self, obs: Any, info: Mapping[str, Any]) -> None:
        """After ``env.reset``: the first observation and ``info``."""

    def on_step(self, step: int, action: Any, obs: Any, reward: float, info: Mapping[str, Any], done: bool) -> None:
        """After decision ``step`` (1, 2, ...): its action and what ``env.step`` returned; ``done`` at the last."""


def joint_torque_squares(actions: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """τ1² + τ2² (N²·m²) of the joint torques that torque-mode actions (..., 3) command: clipped, scaled by τ_max.

    Plain products and one sum, element by element (not a dot product, whose BLAS kernel may fuse them).
    """
    a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    t1, t2 = a[..., 1] * tau_max[0], a[..., 2] * tau_max[1]
    return t1 * t1 + t2 * t2


class _Metrics(EpisodeObserver):
    """The running metrics of an episode (return, attitudes, peak wheel momentum, joint effort)."""

    def __init__(self, knowledge: RobotKnowledge) -> None:
        self.torque_mode = knowledge.control_mode == "torque"
        self.tau_max = np.asarray(knowledge.limits.joint_torque_max, dtype=np.float64)
        self.dt = float(knowledge.decision_period)
        self.case = ""
        self.attitudes: list[float] = []
        self.peak_h = 0.0
        self.effort = 0.0
        self.episode_return = 0.0
        self.steps = 0

    def on_reset(self, obs: Any, info: Mapping[str, Any]) -> None:
        self.case = str(info["case"])
        self.attitudes = [float(info["base_attitude"])]
        self.peak_h = abs(float(info["wheel_momentum"]))

    def on_step(self, step: int, action: Any, obs: Any, reward: float, info: Mapping[str, Any], done: bool) -> None:
        torque_sq = float(joint_torque_squares(np.reshape(action, -1), self.tau_max)) if self.torque_mode else 0.0
        self.add(step, float(reward), float(info["base_attitude"]), float(info["wheel_momentum"]), torque_sq)

    def add(self, step: int, reward: float, base_attitude: float, wheel_momentum: float, torque_sq: float) -> None:
        """Decision ``step``'s numbers (SI): what :meth:`on_step` reads from its action and ``info``.

        ``torque_sq`` is :func:`joint_torque_squares` of the action (read in torque mode only).
        """
        self.steps = step
        self.episode_return += reward
        if self.torque_mode:
            self.effort += torque_sq * self.dt
        self.attitudes.append(base_attitude)
        self.peak_h = max(self.peak_h, abs(wheel_momentum))


class _Recorder(EpisodeObserver):
    """The per-step trace and the snapshots (every ``snapshot_every`` decisions and the last) of a record."""

    KEYS = ("t", "joint_angles", "ee_position", "target_position", "target_relative", "wheel_momentum")

    def __init__(self, env: gym.Env, policy: Any, snapshot_every: int) -> None:
        self.env = env
        self.policy = policy
        self.snapshot_every = snapshot_every
        self.trace: dict[str, list[Any]] = {k: [] for k in self.KEYS}
        self.snapshots: list[Any] = []
        self.snapshot_steps: list[int] = []

    def _keep(self, info: Mapping[str, Any]) -> None:
        ee = np.asarray(info["ee_position"], dtype=np.float64)
        tp = np.asarray(info["target_position"], dtype=np.float64)
        self.trace["t"].append(float(info["t"]))
        self.trace["joint_angles"].append(np.asarray(info["joint_angles"], dtype=np.float64))
        self.trace["ee_position"].append(ee)
        self.trace["target_position"].append(tp)
        self.trace["target_relative"].append(tp - ee)
        self.trace["wheel_momentum"].append(float(info["wheel_momentum"]))

    def _snap(self, step: int) -> None:
        snapshot = self.env.unwrapped.snapshot()
        point = getattr(getattr(self.policy, "plan", None), "capture_point", None)
        if point is not None:
            snapshot = dataclasses.replace(snapshot, capture_point=(float(point[0]), float(point[1])))
        self.snapshots.append(snapshot)
        self.snapshot_steps.append(step)

    def on_reset(self, obs: Any, info: Mapping[str, Any]) -> None:
        self._keep(info)
        self._snap(0)

    def on_step(self, step: int, action: Any, obs: Any, reward: float, info: Mapping[str, Any], done: bool) -> None:
        self._keep(info)
        if step % self.snapshot_every == 0 or done:
            self._snap(step)

    def record(self, attitude: np.ndarray, result: EpisodeResult, wheel_momentum_max: float) -> EpisodeRecord:
        env = self.env
        return EpisodeRecord(
            t=np.asarray(self.trace["t"]),
            base_attitude=attitude,
            joint_angles=np.asarray(self.trace["joint_angles"]).reshape(-1, 2),
            target_relative=np.asarray(self.trace["target_relative"]).reshape(-1, 2),
            ee_position=np.asarray(self.trace["ee_position"]).reshape(-1, 2),
            target_position=np.asarray(self.trace["target_position"]).reshape(-1, 2),
            wheel_momentum=np.asarray(self.trace["wheel_momentum"]),
            snapshots=self.snapshots,
            snapshot_steps=self.snapshot_steps,
            plan=result.plan,
            capture_tolerance=float(env.unwrapped.capture_test[0]),
            wheel_momentum_max=wheel_momentum_max,
            termination_reason=result.termination_reason,
            env_id=env.spec.id if env.spec is not None else None,
            policy=getattr(self.policy, "name", None) or getattr(self.policy, "source", None),
        )


class _Frames(EpisodeObserver):
    """Every ``stride``-th rendered frame, the first and the last always.

    An env made with ``render_mode="rgb_array"`` draws its own (``env.render()``)
    unless ``size`` asks for another; any other env's :meth:`snapshot` is drawn
    here at ``size`` (default: the env's ``render_size``), so one episode can be
    filmed without making the env render every other one.  Both draw the same
    picture: ``render()`` is the renderer applied to ``snapshot()``.
    """

    def __init__(self, env: gym.Env, stride: int, size: tuple[int, int] | None = None) -> None:
        self.env = env
        self.stride = stride
        self.frames: list[np.ndarray] = []
        self._renderer: Any = None
        if size is not None or env.render_mode != "rgb_array":
            from spacecapture_env.rendering import Renderer  # pygame only when frames are asked for

            width, height = size if size is not None else env.unwrapped.render_size
            self._renderer = Renderer(width, height)

    def _frame(self) -> np.ndarray:
        if self._renderer is None:
            return self.env.render()
        return self._renderer.render(self.env.unwrapped.snapshot())

    def on_reset(self, obs: Any, info: Mapping[str, Any]) -> None:
        self.frames.append(self._frame())

    def on_step(self, step: int, action: Any, obs: Any, reward: float, info: Mapping[str, Any], done: bool) -> None:
        if step % self.stride == 0 or done:
            self.frames.append(self._frame())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def check_recording(snapshot_every: Any, frame_stride: Any, frame_size: Any = None) -> tuple[int, int] | None:
    """``ValueError`` naming a bad recording argument of :func:`run_episode`; ``frame_size`` as ints (or None)."""
    if not _is_int(snapshot_every) or snapshot_every < 1:
        raise ValueError(f"snapshot_every must be an int ≥ 1 (decisions), got {snapshot_every!r}")
    if frame_stride is not None and (not _is_int(frame_stride) or frame_stride < 1):
        raise ValueError(f"frame_stride must be an int ≥ 1 (decisions), got {frame_stride!r}")
    if frame_size is None:
        return None
    from spacecapture_env.rendering import check_render_size

    try:
        return check_render_size(frame_size)
    except (TypeError, ValueError) as exc:  # its message names the env's keyword: name this one
        raise ValueError(f"frame_size must be a (width, height) pair like the env's render_size ({exc})") from None


def play_episode(
    env: gym.Env, policy: Any, seed: int, observers: Sequence[EpisodeObserver]
) -> tuple[Mapping[str, Any], bool]:
    """Reset ``env`` with ``seed`` and step ``policy`` (deterministic) to the end; (last ``info``, terminated).

    Each observer sees the reset and every step, in the order given.
    """
    policy.reset()
    obs, info = env.reset(seed=int(seed))
    for observer in observers:
        observer.on_reset(obs, info)
    # A recurrent policy (RecurrentPPO's LSTM) starts each episode from no state, reset again by episode_start
    # at the first decision, and carries the state it returns from one decision to the next.
    state = None
    episode_start = np.ones(1, dtype=bool)
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        for observer in observers:
            observer.on_step(steps, action, obs, float(reward), info, terminated or truncated)
    return info, bool(terminated)


def run_episode(
    env: gym.Env,
    policy: Any,
    seed: int,
    record: bool = False,
    snapshot_every: int = SNAPSHOT_EVERY_STEPS,
    frame_stride: int | None = None,
    observers: Sequence[EpisodeObserver] = (),
    frame_size: tuple[int, int] | None = None,
) -> EpisodeResult:
    """Run one episode of ``policy`` on ``env`` reset with ``seed``, deterministically, and measure it.

    Calls ``policy.reset()``, ``env.reset(seed=seed)``, then
    ``policy.predict(obs, state, episode_start, deterministic=True)`` until
    terminated or truncated.  Metrics come from the true state in ``info``.
    ``record=True`` keeps an :class:`EpisodeRecord` (per-step arrays and
    snapshots every ``snapshot_every`` decisions plus the last).  With
    ``frame_stride`` = s every s-th rendered frame is kept in ``frames``, the
    first and last always: ``env.render()`` of an env made with
    ``render_mode="rgb_array"``, else (or when ``frame_size`` = (width, height)
    is given) the env's snapshot drawn at that size, so the env itself need
    not render.  Recording reads the state only: the episode's metrics are
    those of the same episode without it.  ``observers`` see the episode too
    (after the evaluator's own).
    """
    if not _is_int(seed):
        raise ValueError(f"seed must be an int, got {seed!r}")
    size = check_recording(snapshot_every, frame_stride, frame_size)
    knowledge = RobotKnowledge.from_env(env)
    metrics = _Metrics(knowledge)
    recorder = _Recorder(env, policy, snapshot_every) if record else None
    frames = _Frames(env, frame_stride, size) if frame_stride is not None else None
    own = [o for o in (metrics, recorder, frames) if o is not None]
    try:
        info, terminated = play_episode(env, policy, seed, [*own, *observers])
    finally:
        if frames is not None:
            frames.close()
    result = _result(knowledge, metrics, int(seed), info, terminated, policy_plan(policy))
    result.frames = None if frames is None else frames.frames
    if recorder is not None:
        attitude = np.unwrap(np.asarray(metrics.attitudes))
        result.record = recorder.record(attitude, result, float(knowledge.limits.wheel_momentum_max))
    return result


def _result(
    knowledge: RobotKnowledge,
    metrics: _Metrics,
    seed: int,
    info: Mapping[str, Any],
    terminated: bool,
    plan: dict[str, Any] | None,
) -> EpisodeResult:
    """The :class:`EpisodeResult` of an episode that ended with ``info``."""
    reason = str(info.get("termination_reason") or "terminated") if terminated else "time limit"
    success = bool(info.get("is_success", False))
    attitude = np.unwrap(np.asarray(metrics.attitudes))
    dexterity = None
    if success:
        dexterity = float(knowledge.vm.dexterity(float(info["base_attitude"]), np.asarray(info["joint_angles"])))
    relative_speed = info.get("relative_speed")
    h_max = float(knowledge.limits.wheel_momentum_max)
    return EpisodeResult(
        seed=seed,
        success=success,
        termination_reason=reason,
        time_to_capture=float(info["t"]) if success else None,
        final_capture_error=float(info["capture_error"]),
        final_relative_speed=None if relative_speed is None else float(relative_speed),
        base_attitude_change=float(np.degrees(np.max(np.abs(attitude - attitude[0])))),
        peak_wheel_momentum=metrics.peak_h,
        peak_wheel_momentum_fraction=metrics.peak_h / h_max,
        joint_effort=metrics.effort if metrics.torque_mode else None,
        dexterity_at_capture=dexterity,
        case=metrics.case,
        episode_return=metrics.episode_return,
        steps=metrics.steps,
        duration=float(info["t"]),
        plan=plan,
    )


__all__ = [
    "SNAPSHOT_EVERY_STEPS",
    "EpisodeObserver",
    "EpisodeRecord",
    "EpisodeResult",
    "check_recording",
    "play_episode",
    "policy_plan",
    "run_episode",
]
