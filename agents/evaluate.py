"""The benchmark's one evaluator: scripted experts and saved SB3 models run through the same code.

Seeds
-----
Episode ``i`` of ``evaluate(..., seed=s)`` resets the env with the seed
``EVALUATION_SEED_BASE + 1000·s + i`` (:func:`evaluation_seed`), with
``EVALUATION_SEED_BASE = 1_000_000``.  Training must use env seeds below
1 000 000, so training and evaluation episodes never share a seed, and the
evaluation episodes of a given ``(env_id, seed, i)`` are the same for every
policy and every run.  ``s`` must be ≥ 0 and an evaluation has at most 1000
episodes, so the seed blocks of different ``s`` never overlap.

Metrics of one episode (:class:`EpisodeResult`; units in :data:`METRIC_UNITS`)
---------------------------------------------------------------------------
``success`` (captured), ``termination_reason`` ("captured", "collision" or
"time limit"), ``time_to_capture`` (s; None if not captured),
``final_capture_error`` (m, end effector to target at the last step),
``final_relative_speed`` (m/s), ``base_attitude_change`` (deg, the largest
|θ0(t) − θ0(0)| over the episode, on the unwrapped attitude),
``peak_wheel_momentum`` (N·m·s, largest |h_w|) and
``peak_wheel_momentum_fraction`` (of the wheel's capacity), ``joint_effort``
(N²·m²·s, Σ (τ1² + τ2²)·Δt with τ = clip(action[1:])·joint_torque_max; None in
rate mode, where actions are not torques), ``dexterity_at_capture`` (D =
1/cond(Ĵ_m2) in [0, 1] at the capture step; None if not captured), ``case``
(capture case A–D at reset), ``episode_return``, ``steps``, ``duration`` (s of
simulated time), ``seed`` and the policy's final ``plan`` (scripted experts
only: angles in rad, points in m, times in s; None otherwise).

Aggregates (:func:`summarize`)
------------------------------
For each numeric metric: mean, standard deviation and a 95 % percentile
bootstrap confidence interval of the mean (2000 resamples, generator seeded
with 0, so the numbers are deterministic).  The success rate is the mean of
the 0/1 successes; ``time_to_capture`` and ``dexterity_at_capture`` are over
the captured episodes only.  Also counts of termination reasons and
per-case success rates.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import spacecapture_env
from spacecapture_env.env import SpaceCaptureEnv

from .run_checks import check_model_env
from .sb3_loading import SB3_ALGORITHMS, load_sb3_policy, sidecar_paths
from .time_limit import episode_steps, with_time_limit

EVALUATION_SEED_BASE = 1_000_000
SEED_BLOCK = 1000  # evaluation seeds per --seed value; also the most episodes one evaluation may have
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_RNG_SEED = 0
CONFIDENCE = 0.95
SNAPSHOT_EVERY_STEPS = 100  # recorded snapshots: every 100 decisions (5 s at 20 Hz) and the last
TERMINATION_REASONS = ("captured", "collision", "time limit")

METRIC_UNITS: dict[str, str] = {
    "success": "bool",
    "termination_reason": "",
    "time_to_capture": "s",
    "final_capture_error": "m",
    "final_relative_speed": "m/s",
    "base_attitude_change": "deg",
    "peak_wheel_momentum": "N·m·s",
    "peak_wheel_momentum_fraction": "1",
    "joint_effort": "N²·m²·s",
    "dexterity_at_capture": "1",
    "case": "",
    "episode_return": "",
    "steps": "decisions",
    "duration": "s",
    "seed": "",
    "plan": "rad, m, s",
}

# Aggregated metrics: (name in the aggregate, per-episode key, over captured episodes only).
AGGREGATED_METRICS: tuple[tuple[str, str, bool], ...] = (
    ("success_rate", "success", False),
    ("time_to_capture", "time_to_capture", True),
    ("final_capture_error", "final_capture_error", False),
    ("final_relative_speed", "final_relative_speed", False),
    ("base_attitude_change", "base_attitude_change", False),
    ("peak_wheel_momentum", "peak_wheel_momentum", False),
    ("peak_wheel_momentum_fraction", "peak_wheel_momentum_fraction", False),
    ("joint_effort", "joint_effort", False),
    ("dexterity_at_capture", "dexterity_at_capture", True),
    ("episode_return", "episode_return", False),
    ("steps", "steps", False),
)


# --------------------------------------------------------------------------- seeds and arguments
def evaluation_seed(index: int, seed: int = 0) -> int:
    """Env seed of evaluation episode ``index`` under ``--seed`` ``seed``: 1 000 000 + 1000·seed + index."""
    return EVALUATION_SEED_BASE + SEED_BLOCK * int(seed) + int(index)


def evaluation_seeds(episodes: int, seed: int = 0) -> list[int]:
    """The env seeds of an evaluation of ``episodes`` episodes under ``--seed`` ``seed`` (all ≥ 1 000 000)."""
    _check_episodes(episodes)
    _check_seed(seed)
    return [evaluation_seed(i, seed) for i in range(episodes)]


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_episodes(episodes: Any) -> None:
    if not _is_int(episodes) or not 1 <= episodes <= SEED_BLOCK:
        raise ValueError(f"episodes must be an int in [1, {SEED_BLOCK}], got {episodes!r}")


def _check_seed(seed: Any) -> None:
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be an int ≥ 0 (evaluation seed block), got {seed!r}")


def spacecapture_env_ids() -> list[str]:
    """Registered gymnasium ids served by the SpaceCapture environment class."""
    return sorted(
        env_id for env_id, spec in gym.envs.registry.items() if spec.entry_point == spacecapture_env.ENTRY_POINT
    )


def validate_arguments(
    env_id: Any,
    policy_spec: Any,
    episodes: Any = 1,
    seed: Any = 0,
    env_kwargs: Any = None,
) -> None:
    """Raise ``ValueError`` naming the first bad argument of :func:`evaluate` (nothing is built)."""
    if not isinstance(env_id, str) or env_id not in gym.envs.registry:
        known = spacecapture_env_ids()
        close = difflib.get_close_matches(str(env_id), known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"env_id {env_id!r} is not a registered gymnasium id{hint} SpaceCapture ids: {known}")
    check_policy_spec(policy_spec)
    _check_episodes(episodes)
    _check_seed(seed)
    if env_kwargs is not None:
        if not isinstance(env_kwargs, Mapping):
            raise ValueError(f"env_kwargs must be a dict or None, got {type(env_kwargs).__name__}")
        for key in env_kwargs:
            if not isinstance(key, str):
                raise ValueError(f"env_kwargs keys must be strings, got {key!r}")
        if "render_mode" in env_kwargs:
            raise ValueError("env_kwargs must not set render_mode: the evaluator decides when to render")


def scripted_policy_names() -> list[str]:
    """Names accepted by :func:`load_policy` for the scripted policies of :mod:`baselines`."""
    from baselines import POLICIES

    return sorted(POLICIES)


def _looks_like_path(spec: str) -> bool:
    return spec.endswith(".zip") or "/" in spec or "\\" in spec or Path(spec).exists()


def check_policy_spec(spec: Any) -> None:
    """``ValueError`` unless ``spec`` is a scripted policy name or the path of an existing SB3 model ``.zip``."""
    names = scripted_policy_names()
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"policy must be a scripted policy name {names} or a model .zip path, got {spec!r}")
    if spec in names:
        return
    if _looks_like_path(spec):
        path = _model_path(spec)
        if not path.is_file():
            raise ValueError(f"policy: no SB3 model file at {str(path)!r}")
        return
    close = difflib.get_close_matches(spec, names, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"policy: unknown policy {spec!r}{hint} Valid names: {names}, or a path to a saved SB3 model .zip")


def _model_path(spec: str) -> Path:
    path = Path(spec)
    if path.suffix != ".zip" and not path.is_file() and path.with_name(path.name + ".zip").is_file():
        return path.with_name(path.name + ".zip")
    return path


# --------------------------------------------------------------------------- environments
def make_env(
    env_id: str,
    env_kwargs: Mapping[str, Any] | None = None,
    render_mode: str | None = None,
    render_size: tuple[int, int] | None = None,
) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)`` for a SpaceCapture id, with errors as ``ValueError`` naming env_kwargs.

    ``env_kwargs`` may hold ``max_episode_steps`` (and any other ``gym.make``
    keyword); ``time_limit_s`` is the episode length (:mod:`agents.time_limit`).
    """
    kwargs = with_time_limit(env_id, env_kwargs or {})
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    if render_size is not None:
        kwargs["render_size"] = tuple(render_size)
    try:
        env = gym.make(env_id, **kwargs)
    except TypeError as exc:
        raise ValueError(f"env_kwargs: {exc}") from exc
    except ValueError as exc:
        raise ValueError(f"env_kwargs: {exc}") from exc
    if not isinstance(env.unwrapped, SpaceCaptureEnv):
        env.close()
        raise ValueError(f"env_id {env_id!r} is not a SpaceCapture environment (ids: {spacecapture_env_ids()})")
    return env


# --------------------------------------------------------------------------- policies
def load_policy(spec: str, env: gym.Env, trust_pickle: bool = False) -> Any:
    """A policy with ``predict(obs, state, episode_start, deterministic)`` and ``reset()`` from ``spec``.

    ``spec`` is a scripted policy name (``baselines.POLICIES``: "cpc", "gjm",
    "attitude-hold", "zero", "random") or the path of a saved SB3 model
    ``.zip``, returned as an :class:`SB3Policy` (see :func:`load_sb3_policy`).
    Unknown names raise ``ValueError`` listing the valid ones.  A model whose
    loading would unpickle anything is refused unless ``trust_pickle``.
    """
    check_policy_spec(spec)
    if spec in scripted_policy_names():
        from baselines import make_policy

        return make_policy(spec, env)
    return load_sb3_policy(_model_path(spec), env, trust_pickle=trust_pickle)


class SB3Policy:
    """Adapter that serves a Stable-Baselines3 model one (or n) raw observations at a time, without a VecEnv.

    It reproduces what the training VecEnv wrappers did to observations:

    * ``VecNormalize`` statistics (``obs_mean``, ``obs_var``, ``clip_obs``,
      ``epsilon``): obs ← clip((obs − mean)/√(var + ε), ±clip_obs), as float32;
    * ``VecFrameStack`` with ``frame_stack`` = k: the last k observations,
      oldest first, concatenated on the last axis, zero-padded at an episode
      start (the frame stack is cleared by :meth:`reset` and by
      ``episode_start``).

    When both are used the order follows the statistics' size: stats of one
    frame mean normalize-then-stack (rl-zoo's order), stats of k frames mean
    stack-then-normalize.
    """

    def __init__(
        self,
        model: Any,
        algo: str,
        frame_stack: int = 1,
        obs_mean: np.ndarray | None = None,
        obs_var: np.ndarray | None = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        source: str | None = None,
    ) -> None:
        if not _is_int(frame_stack) or frame_stack < 1:
            raise ValueError(f"frame_stack must be an int ≥ 1, got {frame_stack!r}")
        if (obs_mean is None) != (obs_var is None):
            raise ValueError("obs_mean and obs_var must be given together")
        self.model = model
        self.algo = algo
        self.frame_stack = int(frame_stack)
        self.source = source
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64).reshape(-1)
        self.obs_var = None if obs_var is None else np.asarray(obs_var, dtype=np.float64).reshape(-1)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)
        self._stack: np.ndarray | None = None
        space = getattr(model, "observation_space", None)
        self.input_size = int(np.prod(space.shape)) if space is not None and space.shape else None

    @property
    def normalized(self) -> bool:
        """Whether VecNormalize statistics are applied."""
        return self.obs_mean is not None

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (algorithm, source path, frame stack, normalization)."""
        return {
            "kind": "sb3",
            "algo": self.algo,
            "path": self.source,
            "frame_stack": self.frame_stack,
            "vecnormalize": self.normalized,
        }

    def reset(self) -> None:
        """Forget the episode: the frame stack restarts from zeros."""
        self._stack = None

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        assert self.obs_mean is not None and self.obs_var is not None
        out = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(out, -self.clip_obs, self.clip_obs).astype(np.float32)

    def prepare(self, observation: np.ndarray, episode_start: np.ndarray | None = None) -> np.ndarray:
        """The model input for raw ``observation`` (shape (d,) or (n, d)), updating the frame stack."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim not in (1, 2):
            raise ValueError(f"observation must have shape (d,) or (n, d), got {obs.shape}")
        d = obs.shape[-1]
        k = self.frame_stack
        if self.normalized and self.obs_mean.size not in (d, k * d):  # type: ignore[union-attr]
            raise ValueError(
                f"VecNormalize statistics have size {self.obs_mean.size}, "  # type: ignore[union-attr]
                f"expected {d} (one frame) or {k * d} (the stack of {k})"
            )
        normalize_first = self.normalized and self.obs_mean.size == d and k > 1  # type: ignore[union-attr]
        if normalize_first or (self.normalized and k == 1):
            obs = self._normalize(obs)
        if k > 1:
            shape = (*obs.shape[:-1], k * d)
            if self._stack is None or self._stack.shape != shape:
                self._stack = np.zeros(shape, dtype=np.float32)
            if episode_start is not None:
                starts = np.asarray(episode_start, dtype=bool).reshape(-1)
                if obs.ndim == 1:
                    if starts.size and starts[0]:
                        self._stack[...] = 0.0
                else:
                    if starts.size == 1:
                        starts = np.repeat(starts, obs.shape[0])
                    self._stack[starts[: obs.shape[0]]] = 0.0
            self._stack = np.roll(self._stack, -d, axis=-1)
            self._stack[..., -d:] = obs
            obs = self._stack.copy()
            if self.normalized and not normalize_first:
                obs = self._normalize(obs)
        if self.input_size is not None and obs.shape[-1] != self.input_size:
            raise ValueError(
                f"the model expects observations of size {self.input_size}, the adapter made {obs.shape[-1]}: "
                f"set 'frame_stack' in the model's sidecar JSON (now {k})"
            )
        return obs

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's ``predict`` on the prepared observation: (action, recurrent state)."""
        obs = self.prepare(observation, episode_start)
        action, state = self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        return np.asarray(action), state


def describe_policy(policy: Any, spec: str) -> dict[str, Any]:
    """JSON-ready description of a loaded policy."""
    if isinstance(policy, SB3Policy):
        return policy.describe()
    return {"kind": "scripted", "name": getattr(policy, "name", spec), "class": type(policy).__name__}


# --------------------------------------------------------------------------- episodes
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


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy scalars/arrays, tuples, paths and dataclasses turned into JSON types."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable({f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, Path):
        return str(value)
    return value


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


def run_episode(
    env: gym.Env,
    policy: Any,
    seed: int,
    record: bool = False,
    snapshot_every: int = SNAPSHOT_EVERY_STEPS,
    frame_stride: int | None = None,
) -> EpisodeResult:
    """Run one episode of ``policy`` on ``env`` reset with ``seed``, deterministically, and measure it.

    Calls ``policy.reset()``, ``env.reset(seed=seed)``, then
    ``policy.predict(obs, state, episode_start, deterministic=True)`` until
    terminated or truncated.  Metrics come from the true state in ``info``.
    ``record=True`` keeps an :class:`EpisodeRecord` (per-step arrays and
    snapshots every ``snapshot_every`` decisions plus the last).  With
    ``frame_stride`` = s (env made with ``render_mode="rgb_array"``) every s-th
    frame from ``env.render()`` is kept in ``frames``, the first and last always.
    """
    if not _is_int(seed):
        raise ValueError(f"seed must be an int, got {seed!r}")
    if not _is_int(snapshot_every) or snapshot_every < 1:
        raise ValueError(f"snapshot_every must be an int ≥ 1 (decisions), got {snapshot_every!r}")
    if frame_stride is not None:
        if not _is_int(frame_stride) or frame_stride < 1:
            raise ValueError(f"frame_stride must be an int ≥ 1 (decisions), got {frame_stride!r}")
        if env.render_mode != "rgb_array":
            raise ValueError("frame_stride needs an env made with render_mode='rgb_array'")
    base = env.unwrapped
    limits = base.limits
    h_max = float(limits.wheel_momentum_max)
    dt = float(base.decision_period)
    torque_mode = base.robot.mode == "torque"
    tau_max = np.asarray(limits.joint_torque_max, dtype=np.float64)

    policy.reset()
    obs, info = env.reset(seed=int(seed))
    case = str(info["case"])
    attitudes = [float(info["base_attitude"])]
    peak_h = abs(float(info["wheel_momentum"]))
    effort = 0.0
    episode_return = 0.0
    steps = 0
    trace: dict[str, list[Any]] | None = None
    snapshots: list[Any] = []
    snapshot_steps: list[int] = []
    frames: list[np.ndarray] | None = [] if frame_stride is not None else None

    def keep(info: dict[str, Any]) -> None:
        assert trace is not None
        ee = np.asarray(info["ee_position"], dtype=np.float64)
        tp = np.asarray(info["target_position"], dtype=np.float64)
        trace["t"].append(float(info["t"]))
        trace["joint_angles"].append(np.asarray(info["joint_angles"], dtype=np.float64))
        trace["ee_position"].append(ee)
        trace["target_position"].append(tp)
        trace["target_relative"].append(tp - ee)
        trace["wheel_momentum"].append(float(info["wheel_momentum"]))

    def snap(step: int) -> None:
        snapshot = base.snapshot()
        plan = getattr(policy, "plan", None)
        point = getattr(plan, "capture_point", None)
        if point is not None:
            snapshot = dataclasses.replace(snapshot, capture_point=(float(point[0]), float(point[1])))
        snapshots.append(snapshot)
        snapshot_steps.append(step)

    if record:
        trace = {k: [] for k in ("t", "joint_angles", "ee_position", "target_position", "target_relative")}
        trace["wheel_momentum"] = []
        keep(info)
        snap(0)
    if frames is not None:
        frames.append(env.render())

    state = None
    episode_start = np.ones(1, dtype=bool)
    terminated = truncated = False
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        episode_return += float(reward)
        if torque_mode:
            a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
            tau = a[1:3] * tau_max
            effort += float(tau @ tau) * dt
        attitudes.append(float(info["base_attitude"]))
        peak_h = max(peak_h, abs(float(info["wheel_momentum"])))
        done = terminated or truncated
        if trace is not None:
            keep(info)
            if steps % snapshot_every == 0 or done:
                snap(steps)
        if frames is not None and (steps % frame_stride == 0 or done):  # type: ignore[operator]
            frames.append(env.render())

    if terminated:
        reason = str(info.get("termination_reason") or "terminated")
    else:
        reason = "time limit"
    success = bool(info.get("is_success", False))
    unwrapped_attitude = np.unwrap(np.asarray(attitudes))
    attitude_change = float(np.degrees(np.max(np.abs(unwrapped_attitude - unwrapped_attitude[0]))))
    dexterity = None
    if success:
        dexterity = float(base.vm.dexterity(float(info["base_attitude"]), np.asarray(info["joint_angles"])))
    relative_speed = info.get("relative_speed")
    plan = policy_plan(policy)
    result = EpisodeResult(
        seed=int(seed),
        success=success,
        termination_reason=reason,
        time_to_capture=float(info["t"]) if success else None,
        final_capture_error=float(info["capture_error"]),
        final_relative_speed=None if relative_speed is None else float(relative_speed),
        base_attitude_change=attitude_change,
        peak_wheel_momentum=peak_h,
        peak_wheel_momentum_fraction=peak_h / h_max,
        joint_effort=effort if torque_mode else None,
        dexterity_at_capture=dexterity,
        case=case,
        episode_return=episode_return,
        steps=steps,
        duration=float(info["t"]),
        plan=plan,
        frames=frames,
    )
    if trace is not None:
        result.record = EpisodeRecord(
            t=np.asarray(trace["t"]),
            base_attitude=unwrapped_attitude,
            joint_angles=np.asarray(trace["joint_angles"]).reshape(-1, 2),
            target_relative=np.asarray(trace["target_relative"]).reshape(-1, 2),
            ee_position=np.asarray(trace["ee_position"]).reshape(-1, 2),
            target_position=np.asarray(trace["target_position"]).reshape(-1, 2),
            wheel_momentum=np.asarray(trace["wheel_momentum"]),
            snapshots=snapshots,
            snapshot_steps=snapshot_steps,
            plan=plan,
            capture_tolerance=float(base.task.capture_tolerance),
            wheel_momentum_max=h_max,
            termination_reason=reason,
            env_id=env.spec.id if env.spec is not None else None,
            policy=getattr(policy, "name", None) or getattr(policy, "source", None),
        )
    return result


# --------------------------------------------------------------------------- aggregation
def bootstrap_ci(
    values: Sequence[float],
    resamples: int = BOOTSTRAP_RESAMPLES,
    confidence: float = CONFIDENCE,
    rng_seed: int = BOOTSTRAP_RNG_SEED,
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of ``values`` (deterministic: fixed rng seed)."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("bootstrap_ci needs at least one value")
    if x.size == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(rng_seed)
    means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return float(low), float(high)


def describe_values(values: Sequence[float]) -> dict[str, Any]:
    """{"mean", "std", "ci_low", "ci_high", "n"} of ``values`` (None entries when there are none)."""
    x = np.asarray([v for v in values if v is not None], dtype=np.float64)
    if x.size == 0:
        return {"mean": None, "std": None, "ci_low": None, "ci_high": None, "n": 0}
    low, high = bootstrap_ci(x)
    return {"mean": float(x.mean()), "std": float(x.std()), "ci_low": low, "ci_high": high, "n": int(x.size)}


def summarize(per_episode: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Aggregate per-episode metric dicts: mean, std and 95 % bootstrap CI per metric, reasons, per-case rates."""
    if not per_episode:
        raise ValueError("summarize needs at least one episode")
    aggregate: dict[str, Any] = {}
    for name, key, captured_only in AGGREGATED_METRICS:
        rows = [ep for ep in per_episode if ep["success"]] if captured_only else list(per_episode)
        values = [float(ep[key]) if ep[key] is not None else None for ep in rows]
        aggregate[name] = describe_values(values)
    reasons = dict.fromkeys(TERMINATION_REASONS, 0)
    for ep in per_episode:
        reasons[ep["termination_reason"]] = reasons.get(ep["termination_reason"], 0) + 1
    aggregate["termination_reasons"] = reasons
    per_case: dict[str, Any] = {}
    for case in sorted({ep["case"] for ep in per_episode}):
        rows = [ep for ep in per_episode if ep["case"] == case]
        successes = sum(1 for ep in rows if ep["success"])
        per_case[case] = {"episodes": len(rows), "successes": successes, "success_rate": successes / len(rows)}
    aggregate["per_case"] = per_case
    return aggregate


# --------------------------------------------------------------------------- evaluation
def _progress_bar(total: int, enabled: bool, desc: str) -> Any:
    if not enabled or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is an optional dependency
        return None
    return tqdm(total=total, desc=desc, unit="ep", leave=False)


def evaluate(
    env_id: str,
    policy_spec: str,
    episodes: int,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    progress: bool = True,
    command: Sequence[str] | None = None,
    trust_pickle: bool = False,
    allow_env_mismatch: bool = False,
) -> dict[str, Any]:
    """Evaluate ``policy_spec`` on ``env_id`` over ``episodes`` fixed-seed episodes; a JSON-ready report.

    ``policy_spec``: a scripted policy name or an SB3 model ``.zip`` path (see
    :func:`load_policy`).  ``env_kwargs`` go to ``gym.make`` (``max_episode_steps``
    included, see :func:`make_env`).  Episode ``i`` uses the env seed
    :func:`evaluation_seed` (i, ``seed``).  Same arguments → identical numbers.

    Returns ``{"env_id", "env_kwargs", "max_episode_steps", "policy",
    "policy_details", "episodes", "seed", "seeds", "seed_scheme", "per_episode",
    "aggregate", "units", "bootstrap", "command", "version"}``; ``command`` is
    what the caller passes (the CLI passes its argv), else None.
    ``trust_pickle``: see :func:`load_policy`.  A model trained on another env id (its sidecar's) is a
    ``ValueError`` unless ``allow_env_mismatch``; the report's ``env_mismatch`` then says so.
    """
    validate_arguments(env_id, policy_spec, episodes, seed, env_kwargs)
    mismatch = check_model_env(policy_spec, env_id, allow_env_mismatch)
    seeds = evaluation_seeds(episodes, seed)
    env = make_env(env_id, env_kwargs)
    bar = None
    try:
        policy = load_policy(policy_spec, env, trust_pickle=trust_pickle)
        bar = _progress_bar(episodes, progress, f"{policy_spec} on {env_id}")
        per_episode = []
        successes = 0
        for episode_seed in seeds:
            metrics = run_episode(env, policy, episode_seed).metrics()
            per_episode.append(metrics)
            successes += int(metrics["success"])
            if bar is not None:
                bar.update(1)
                bar.set_postfix(success=f"{successes}/{len(per_episode)}")
        max_steps = episode_steps(env)
        details = describe_policy(policy, policy_spec)
    finally:
        if bar is not None:
            bar.close()
        env.close()
    return {
        "env_id": env_id,
        "env_kwargs": to_jsonable(dict(env_kwargs or {})),
        "max_episode_steps": max_steps,
        "policy": policy_spec,
        "policy_details": details,
        "env_mismatch": mismatch,
        "episodes": episodes,
        "seed": seed,
        "seeds": seeds,
        "seed_scheme": f"env seed of episode i = {EVALUATION_SEED_BASE} + {SEED_BLOCK}*seed + i "
        f"(training uses seeds < {EVALUATION_SEED_BASE})",
        "per_episode": per_episode,
        "aggregate": summarize(per_episode),
        "units": dict(METRIC_UNITS),
        "bootstrap": {
            "method": "percentile",
            "resamples": BOOTSTRAP_RESAMPLES,
            "confidence": CONFIDENCE,
            "rng_seed": BOOTSTRAP_RNG_SEED,
        },
        "command": None if command is None else [str(c) for c in command],
        "version": spacecapture_env.__version__,
    }


def record_episode(
    env_id: str,
    policy_spec: str,
    seed: int = 0,
    index: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    render: bool = False,
    frame_stride: int = 1,
    render_size: tuple[int, int] | None = None,
    snapshot_every: int = SNAPSHOT_EVERY_STEPS,
    trust_pickle: bool = False,
    allow_env_mismatch: bool = False,
) -> EpisodeResult:
    """Re-run evaluation episode ``index`` (env seed :func:`evaluation_seed` (index, seed)) with a record.

    A fresh env and policy are built, as :func:`evaluate` does, so the
    metrics equal that evaluation's episode ``index`` for ``index`` = 0 (for
    later indices too, unless the policy carries memory across episodes, like
    "random").  With ``render=True`` the env is made with
    ``render_mode="rgb_array"`` (``render_size`` pixels) and every
    ``frame_stride``-th frame is kept in ``result.frames``.
    """
    validate_arguments(env_id, policy_spec, 1, seed, env_kwargs)
    check_model_env(policy_spec, env_id, allow_env_mismatch)
    if not _is_int(index) or not 0 <= index < SEED_BLOCK:
        raise ValueError(f"index must be an int in [0, {SEED_BLOCK}), got {index!r}")
    env = make_env(env_id, env_kwargs, render_mode="rgb_array" if render else None, render_size=render_size)
    try:
        policy = load_policy(policy_spec, env, trust_pickle=trust_pickle)
        return run_episode(
            env,
            policy,
            evaluation_seed(index, seed),
            record=True,
            snapshot_every=snapshot_every,
            frame_stride=frame_stride if render else None,
        )
    finally:
        env.close()


__all__ = [
    "EVALUATION_SEED_BASE",
    "METRIC_UNITS",
    "SB3_ALGORITHMS",
    "EpisodeRecord",
    "EpisodeResult",
    "SB3Policy",
    "bootstrap_ci",
    "evaluate",
    "evaluation_seed",
    "evaluation_seeds",
    "load_policy",
    "load_sb3_policy",
    "make_env",
    "record_episode",
    "run_episode",
    "sidecar_paths",
    "summarize",
    "validate_arguments",
]
