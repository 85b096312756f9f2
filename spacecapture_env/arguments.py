"""The env's arguments: its constructor keywords and ``reset`` inputs, validated and resolved.

:func:`resolve_arguments` checks every keyword of ``SpaceCaptureEnv(...)`` (the
env docstring's Arguments) and returns them as one :class:`EnvArguments`
record, in a fixed order, so that of several wrong keywords the same one is
always named: the numbers' ranges, then the choices, the ``scenario`` kind and
``render_size``, then the config records built from their dicts (``robot``,
``limits``, ``sensor_noise``, ``reward_weights``), the scenario itself, and
last whether the physics solver can integrate the robot at the chosen
sub-step (:func:`~spacecapture_env.soundness.check_integrable`).  Each check
returns the value as a float (or the choice itself): only checked values go on.

Whether a sampled scenario mode can draw its case at all needs the robot's
dynamics model, so the env tests it once its world is built
(:func:`~spacecapture_env.scenario.check_sampling_feasible`).

:func:`check_seed` and :func:`check_reset_options` check ``reset``'s inputs,
:func:`check_capture_test` those of ``set_capture_test``, :func:`check_vector_actions` the native
vector env's ``step`` actions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from .config import InputTypeError, check_choice, check_range, from_mapping, reject_unknown_keys, short_repr
from .decision import CAPTURE_CHECKS
from .observation import OBS_MODES
from .params import ActuatorLimits, RobotParams, SensorNoise
from .robot import CONTROL_MODES, DTYPE_KIND_NAMES, REAL_DTYPE_KINDS
from .scenario import (
    CLOSEST_APPROACH_TIME_S,
    END_MARGIN_S,
    PAPER_SCENARIO,
    SCENARIO_MODES,
    Scenario,
    parse_scenario,
)
from .soundness import check_integrable
from .task import REWARD_MODES, RewardWeights

OWNER = "SpaceCaptureEnv"  # the name error messages give the keywords: SpaceCaptureEnv.<keyword>
RESET_OPTION_KEYS = ("scenario",)


@dataclasses.dataclass(frozen=True)
class EnvArguments:
    """The env's keywords, checked: floats in their ranges, choices, config records and the scenario."""

    scenario_mode: str  # "paper", "A"–"D", "random", or "fixed" for a scenario dict
    fixed_scenario: Scenario | None  # the scenario every episode poses ("paper", a dict); None when sampled
    control_mode: str
    decision_rate_hz: float
    physics_substep_s: float
    time_limit_s: float
    capture_tolerance_m: float
    capture_speed_max_m_s: float
    target_radius_m: float
    reward_mode: str
    reward_weights: RewardWeights
    robot_params: RobotParams
    limits: ActuatorLimits
    sensor_noise: SensorNoise
    render_mode: str | None
    render_size: tuple[int, int]
    obs_mode: str
    capture_check: str


def resolve_arguments(
    *,
    scenario: str | Mapping[str, Any],
    control_mode: str,
    decision_rate_hz: float,
    physics_substep_s: float,
    time_limit_s: float,
    capture_tolerance_m: float,
    capture_speed_max_m_s: float,
    target_radius_m: float,
    reward_mode: str,
    reward_weights: Mapping[str, float] | RewardWeights | None,
    robot: Mapping[str, Any] | RobotParams | None,
    limits: Mapping[str, Any] | ActuatorLimits | None,
    sensor_noise: Mapping[str, float] | SensorNoise | None,
    render_mode: str | None,
    render_size: tuple[int, int],
    obs_mode: str,
    capture_check: str,
    render_modes: tuple[str, ...],
) -> EnvArguments:
    """The env's keywords checked and resolved (see the module docstring); ``ValueError``/``TypeError`` naming one."""
    from .rendering import check_render_size  # rendering.py imports pygame only inside Renderer

    own = OWNER
    decision_rate_hz = check_range(own, "decision_rate_hz", decision_rate_hz, 1.0, 100.0, "Hz")
    physics_substep_s = check_range(own, "physics_substep_s", physics_substep_s, 1e-4, 0.01, "s")
    time_limit_s = check_range(own, "time_limit_s", time_limit_s, 1.0, 3600.0, "s")
    capture_tolerance_m = check_range(own, "capture_tolerance_m", capture_tolerance_m, 1e-4, 0.5, "m")
    capture_speed_max_m_s = check_range(own, "capture_speed_max_m_s", capture_speed_max_m_s, 1e-4, 1.0, "m/s")
    target_radius_m = check_range(own, "target_radius_m", target_radius_m, 0.005, 0.5, "m")
    control_mode = check_choice(own, "control_mode", control_mode, CONTROL_MODES)
    reward_mode = check_choice(own, "reward_mode", reward_mode, REWARD_MODES)
    obs_mode = check_choice(own, "obs_mode", obs_mode, OBS_MODES)
    capture_check = check_choice(own, "capture_check", capture_check, CAPTURE_CHECKS)
    if render_mode is not None:
        check_choice(own, "render_mode", render_mode, render_modes)
    if isinstance(scenario, str):
        check_choice(own, "scenario", scenario, SCENARIO_MODES)
    elif not isinstance(scenario, Mapping):
        raise InputTypeError(
            f"{own}.scenario must be one of {SCENARIO_MODES} or a scenario dict, got "
            f"{type(scenario).__name__} {short_repr(scenario)}"
        )
    render_size = check_render_size(render_size)

    robot_params = from_mapping(RobotParams, robot, "robot")
    limits_ = from_mapping(ActuatorLimits, limits, "limits")
    noise = from_mapping(SensorNoise, sensor_noise, "sensor_noise")
    weights = from_mapping(RewardWeights, reward_weights, "reward_weights")

    if isinstance(scenario, str):
        if scenario not in SCENARIO_MODES:
            raise ValueError(f"scenario must be a dict or one of {SCENARIO_MODES}, got {scenario!r}")
        scenario_mode = scenario
        fixed_scenario = parse_scenario(PAPER_SCENARIO, limits_, "paper") if scenario == "paper" else None
        shortest = CLOSEST_APPROACH_TIME_S[0] + END_MARGIN_S  # the samplers' window must fit in the episode
        if scenario in ("A", "B", "C", "random") and time_limit_s < shortest:
            raise ValueError(
                f"SpaceCaptureEnv.time_limit_s={time_limit_s!r} is too short for scenario {scenario!r}: "
                f"random scenarios need at least {shortest:g} s"
            )
    else:
        scenario_mode = "fixed"
        fixed_scenario = parse_scenario(scenario, limits_)

    physics_substep_s = float(physics_substep_s)
    check_integrable(robot_params, limits_, physics_substep_s)
    return EnvArguments(
        scenario_mode=scenario_mode,
        fixed_scenario=fixed_scenario,
        control_mode=control_mode,
        decision_rate_hz=decision_rate_hz,
        physics_substep_s=physics_substep_s,
        time_limit_s=time_limit_s,
        capture_tolerance_m=capture_tolerance_m,
        capture_speed_max_m_s=capture_speed_max_m_s,
        target_radius_m=target_radius_m,
        reward_mode=reward_mode,
        reward_weights=weights,
        robot_params=robot_params,
        limits=limits_,
        sensor_noise=noise,
        render_mode=render_mode,
        render_size=render_size,
        obs_mode=obs_mode,
        capture_check=capture_check,
    )


def check_seed(seed: object) -> int | None:
    """``None`` or a non-negative integer (numpy integers included) as a plain int; else a clear error."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputTypeError(f"reset seed must be None or a non-negative integer, got {short_repr(seed)}")
    if int(seed) < 0:  # numpy's SeedSequence takes any non-negative int, however large
        raise ValueError(f"reset seed={short_repr(seed)} is outside the allowed range [0, inf)")
    return int(seed)


def check_reset_options(options: Mapping[str, Any] | None) -> Mapping[str, Any]:
    """``reset``'s ``options`` (``{}`` for None), with no key beyond :data:`RESET_OPTION_KEYS`."""
    if options is None:
        options = {}
    reject_unknown_keys("reset options", options, RESET_OPTION_KEYS)
    return options


def check_capture_test(tolerance_m: float, speed_max_m_s: float) -> tuple[float, float]:
    """``set_capture_test``'s (tolerance m, speed bound m/s) as floats in the ranges of the env's keywords."""
    own = f"{OWNER}.set_capture_test"
    tolerance_m = check_range(own, "tolerance_m", tolerance_m, 1e-4, 0.5, "m")
    speed_max_m_s = check_range(own, "speed_max_m_s", speed_max_m_s, 1e-4, 1.0, "m/s")
    return tolerance_m, speed_max_m_s


# --- the native vector env's own arguments -----------------------------------------
PHYSICS_THREADS_MAX = 64  # more threads than cores only adds switching


def check_num_envs(num_envs: object) -> int:
    """``num_envs`` as an int ≥ 1, else ``TypeError``/``ValueError`` naming the field and its range."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise InputTypeError(f"num_envs must be an int in [1, inf), got {short_repr(num_envs)}")
    if int(num_envs) < 1:
        raise ValueError(f"num_envs={int(num_envs)} is outside the allowed range [1, inf)")
    return int(num_envs)


def check_physics_threads(value: object) -> int:
    """``physics_threads`` as an int in [1, :data:`PHYSICS_THREADS_MAX`], else ``TypeError``/``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputTypeError(f"physics_threads must be an int in [1, {PHYSICS_THREADS_MAX}], got {short_repr(value)}")
    if not 1 <= int(value) <= PHYSICS_THREADS_MAX:
        raise ValueError(f"physics_threads={int(value)} is outside the allowed range [1, {PHYSICS_THREADS_MAX}]")
    return int(value)


def check_max_episode_steps(value: object) -> int | None:
    """``max_episode_steps`` as None or an int ≥ 1 (the vector env's TimeLimit), else ``ValueError``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) < 1:
        raise ValueError(f"max_episode_steps must be None or an int in [1, inf), got {short_repr(value)}")
    return int(value)


def check_vector_actions(actions: Any, num_envs: int, action_dim: int, live: np.ndarray) -> np.ndarray:
    """``actions`` (num_envs, action_dim) as float64 clipped to [−1, 1], the single env's rules per row.

    ``live``: the rows that step (only they must be finite; a resetting env's row is ignored).
    """
    expected = f"an array of shape (num_envs, {action_dim}) = ({num_envs}, {action_dim}) of real numbers"
    try:
        a = actions if type(actions) is np.ndarray else np.asarray(actions)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputTypeError(f"actions must be {expected}, got something numpy cannot read ({exc})") from None
    kind = a.dtype.kind
    if kind not in REAL_DTYPE_KINDS:
        raise InputTypeError(
            f"actions must be {expected}, got dtype {a.dtype} ({DTYPE_KIND_NAMES.get(kind, 'not real')})"
        )
    if a.shape != (num_envs, action_dim):
        raise ValueError(f"actions must be {expected}, got shape {a.shape}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        finite = np.isfinite(a[live]).all(axis=1)
        if not finite.all():
            rows = live[~finite].tolist()
            raise ValueError(f"actions must be finite, got NaN or inf for env(s) {rows}: {a[rows].tolist()}")
    # min(max(x, −1), 1) as Python's, bit for bit (the bounds are not zeros, ties are equal values), in place:
    # astype made ``a`` this step's own copy.  (np.clip does the same through a costlier wrapper.)
    np.maximum(a, -1.0, out=a)
    return np.minimum(a, 1.0, out=a)
