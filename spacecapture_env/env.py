"""The SpaceCapture Gymnasium environment: a junction of world, robot, sensors and task."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import InputTypeError, check_choice, check_range, from_mapping, reject_unknown_keys, short_repr
from .estimation import TargetEstimator
from .kinematics import VirtualManipulator
from .observation import OBS_MODES, EstimateObservation, GoalObservation, SensorObservation
from .params import ActuatorLimits, RobotParams, SensorNoise
from .robot import CONTROL_MODES, SpaceRobot, validate_action
from .scenario import (
    CLOSEST_APPROACH_TIME_S,
    END_MARGIN_S,
    PAPER_SCENARIO,
    Scenario,
    check_sampling_feasible,
    parse_scenario,
    sample_case,
    sample_random,
)
from .sensors import Sensors
from .soundness import PhysicsGuard, check_integrable
from .target import TargetMotion
from .task import REWARD_MODES, CaptureTask, RewardWeights
from .world import RobotWorld

SCENARIO_MODES = ("paper", "A", "B", "C", "D", "random")
CAPTURE_CHECKS = ("decision", "substep")
# Capture within one decision needs the gap closed at a relative speed below this (m/s): far beyond
# the arm's reach at its speed limits (≈ 0.5 m/s) plus the fastest target (0.08 m/s).  Farther away,
# a decision cannot end in a capture, so its sub-steps run without the per-sub-step test.
SUBSTEP_GATE_SPEED_M_S = 1.5


def check_seed(seed: object) -> int | None:
    """``None`` or a non-negative integer (numpy integers included) as a plain int; else a clear error."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputTypeError(f"reset seed must be None or a non-negative integer, got {short_repr(seed)}")
    if int(seed) < 0:  # numpy's SeedSequence takes any non-negative int, however large
        raise ValueError(f"reset seed={short_repr(seed)} is outside the allowed range [0, inf)")
    return int(seed)
RESET_OPTION_KEYS = ("scenario",)
PATH_PREVIEW_STEP_S = 0.5  # sampling of the nominal target path (case test and drawing)
TURN_TORQUE_SHARE = 2.0 / 3.0  # samplers budget base turns at this share of the wheel torque


class SpaceCaptureEnv(gym.Env):
    """
    ## Description

    A planar free-floating space robot — a 400 kg satellite base whose attitude
    is driven by a reaction wheel, carrying a 2-link arm (Table 1 of Xu et al.,
    2009) — must bring its end effector onto a moving target and match its
    velocity.  Nothing external acts on the robot: the system centre of mass
    stays at the origin and total angular momentum stays zero, so every arm
    motion turns the base unless the wheel absorbs it.  The target's path may
    miss the arm's guaranteed workspace (GWS) and even the workspace of the
    current base attitude (CWS); it can be captured only by turning the base
    to a good attitude while the arm moves (capture cases A–D, see
    ``spacecapture_env.kinematics.CASE_DESCRIPTIONS``).

    Physics runs on pymunk with fixed sub-steps (default 2.5 ms) under actions
    held over each decision period (default 20 Hz).  Validated against an
    independent reduced-coordinate model (``spacecapture_env.dynamics``).

    ## Action Space

    ``Box(-1, 1, (3,), float32)``; finite values outside [−1, 1] are clipped,
    NaN/inf or a wrong shape raises ``ValueError``, a non-real dtype (bool,
    complex, string, datetime, object) ``TypeError``.

    | idx | ``control_mode="torque"`` (default)          | ``control_mode="rate"``               |
    |-----|----------------------------------------------|---------------------------------------|
    | 0   | wheel torque on the base, × 1.0 N·m          | base rate command, × 0.05 rad/s       |
    | 1   | joint 1 torque, × 10 N·m                     | joint 1 rate command, × 0.1 rad/s     |
    | 2   | joint 2 torque, × 10 N·m                     | joint 2 rate command, × 0.1 rad/s     |

    The scales are ``ActuatorLimits`` (``limits=`` keyword).  Motors are speed
    limited too: joints at 0.1 rad/s, the wheel at its 12 N·m·s capacity.  A
    governor in each motor brakes with up to the actuator's full torque at its
    speed limit, whatever was commanded (0 included), so a joint driven only
    by the base's reaction also stays within it; and joints approach their
    ±170° stops softly (the speed toward a stop falls with the distance to
    it), so they never strike them (``spacecapture_env.world``).

    ## Observation Space

    ``Box(12,) float32``, the robot's own sensors with the paper's noise
    (σ 0.1°, 0.1°/s, 5 mm; ``sensor_noise=``):

    | idx | observation                                   | unit  | min  | max  |
    |-----|-----------------------------------------------|-------|------|------|
    | 0   | cos θ0 (base attitude)                        | –     | −1   | 1    |
    | 1   | sin θ0                                        | –     | −1   | 1    |
    | 2   | ω0, base rate                                 | rad/s | −inf | inf  |
    | 3   | cos θ1 (joint 1)                              | –     | −1   | 1    |
    | 4   | sin θ1                                        | –     | −1   | 1    |
    | 5   | cos θ2 (joint 2)                              | –     | −1   | 1    |
    | 6   | sin θ2                                        | –     | −1   | 1    |
    | 7   | θ̇1, joint 1 rate                             | rad/s | −inf | inf  |
    | 8   | θ̇2, joint 2 rate                             | rad/s | −inf | inf  |
    | 9   | wheel momentum / capacity                     | –     | −inf | inf  |
    | 10  | target x in the hand-eye camera frame         | m     | −inf | inf  |
    | 11  | target y in the hand-eye camera frame         | m     | −inf | inf  |

    The camera frame is link 2's: x along the link, y to its left.  Rates are
    bounded in practice by the motor limits (|θ̇| ≤ 0.1 rad/s), the wheel
    fraction by 1.  The observation does not contain the target's velocity: a
    policy must infer it from successive camera readings.  The scripted expert
    does so with a Kalman filter; a memoryless policy should be given a short
    history (``gymnasium.wrappers.FrameStackObservation`` or SB3's
    ``VecFrameStack``, e.g. 4–8 frames) or be recurrent.

    ## Rewards

    ``reward_mode="dense"`` (default) sums the named terms of
    ``spacecapture_env.task`` (weights from ``reward_weights=``, defaults in
    ``RewardWeights``): potential-based progress toward the target (1 per m),
    capture bonus (+10), base attitude disturbance (−1 per rad travelled),
    wheel saturation (−1 per s in the last 10 % of capacity), joint-limit
    contact (−0.1 per s per joint), control effort (−0.01 per s at full
    effort), collision (−10).  ``reward_mode="sparse"``: 1 on capture, else 0.
    Every term is echoed in ``info`` as ``reward_<name>``.

    ## Starting State

    The robot at rest with its centre of mass at the origin, zero linear and
    angular momentum.  ``-Paper-v1``: θ0 = 120°, Θ = [150°, −90°], target from
    (−4, −1) m at (0.0495, 0.0495) m/s (paper eqs 57–60) — only the sensor
    noise is random.  ``-CaseA/B/C-v1``: base attitude uniform, θ1 uniform
    within 10° of its limits, |θ2| ∈ [30°, 150°] with a random sign, and a
    straight path at 0.03–0.08 m/s whose case, over the episode, is the named
    one (kept 0.1 m clear of every workspace boundary), starting ≥ 0.3 m
    outside the RWS and passing its closest point 45–80 s after the start —
    later when the base must turn far: never sooner than the wheel's fastest
    rest-to-rest turn (at 2/3 of its torque) to the path's optimal rendezvous
    attitude plus 25 s, and at least 40 s before the time limit.
    ``-Random-v1``: 25 % each A, B, C lines, 15 % arcs (0.1–0.5 °/s turn,
    1e-4 m/s² random accelerations), 10 % Case D.  ``reset(options={"scenario":
    {...}})`` poses any scenario (``spacecapture_env.scenario``).

    ## Episode End

    Terminated on capture (end effector within ``capture_tolerance_m`` = 10 mm
    of the target, the paper's ε_p, and relative speed ≤
    ``capture_speed_max_m_s`` = 0.02 m/s: a gripper closing in ~0.5 s then
    drifts no more than ε_p) — success — or on collision (base or arm other
    than the gripper touching the target) — failure.  Both are tested at
    each decision instant.  Truncated at ``time_limit_s`` (Paper: 120 s,
    cases: 150 s), by the env itself.  Case D
    episodes run to the time limit with ``info["case"] == "D"``.  ``info["case"]``
    is the case of the target's nominal path over the episode's time limit,
    fixed at reset (a path that reaches the RWS only after the time limit is D).

    ## Arguments

    ``gym.make("SpaceCapture-v1", scenario="paper" | "A" | "B" | "C" | "D" |
    "random" | dict, control_mode="torque" | "rate", decision_rate_hz=20.0,
    physics_substep_s=0.0025, time_limit_s=120.0, capture_tolerance_m=0.01,
    capture_speed_max_m_s=0.02, target_radius_m=0.05, reward_mode="dense",
    reward_weights=None, robot=None, limits=None, sensor_noise=None,
    render_mode=None, render_size=(600, 600), obs_mode="sensors",
    capture_check="decision")``.  ``robot``, ``limits``,
    ``sensor_noise`` and ``reward_weights`` are dicts of ``RobotParams``,
    ``ActuatorLimits``, ``SensorNoise`` and ``RewardWeights`` fields; unknown
    keys and out-of-range values raise ``ValueError``.  Beyond each field's
    range, robots the physics solver cannot integrate soundly at the chosen
    ``physics_substep_s`` are refused with a ``ValueError`` naming the rule
    (``spacecapture_env.soundness.check_integrable``: link and base radii of
    gyration, arm-to-base mass ratio, rotation per sub-step at full torque, joints
    and wheel strong enough to carry what they drive); should a step still
    leave physical bounds (non-finite state, momentum drift 100× the bound,
    governors overrun), it raises ``UnsoundPhysicsError`` (a ``ValueError``)
    instead of returning inf/NaN.  ``time_limit_s`` alone sets the episode
    length: the env returns ``truncated=True`` at t ≥ ``time_limit_s``, and
    the ids register no
    ``max_episode_steps`` (``env.spec.max_episode_steps`` is None; the length
    in decisions is ⌈time_limit_s × decision_rate_hz⌉,
    ``agents.time_limit.episode_steps(env)``).  An explicit
    ``max_episode_steps`` passed to ``gym.make`` still adds gymnasium's
    ``TimeLimit``.

    ## Learner interface

    ``obs_mode`` (``spacecapture_env.observation``): ``"sensors"`` (default,
    the 12 entries above), ``"estimate"`` (``Box(19,)``: the sensors, then the
    expert's Kalman-filter estimate of the target relative to the measured end
    effector — position m, velocity m/s, log10 speed σ, distance m — and the
    elapsed-time fraction; computed from the same noisy observations, no
    privileged state), or ``"goal"`` (``Dict`` with ``observation``,
    ``achieved_goal`` = measured EE position and velocity, ``desired_goal`` =
    filtered target position and velocity; reward and ``compute_reward`` are 0
    where the estimated gap meets the capture test, else −1, for HER).
    ``capture_check``: ``"decision"`` (default) tests capture and collision at
    decision instants; ``"substep"`` after every physics sub-step whenever a
    decision starts within tolerance + 1.5 m/s × period of the target, ending
    the step at the first event — so a coarse decision rate cannot step over a
    capture.  ``set_capture_test(tolerance_m, speed_max_m_s)`` changes the test
    between episodes (``spacecapture_env.curriculum.ToleranceCurriculum``).
    The ``-Learn-v1`` ids are the scenarios above with ``control_mode="rate"``,
    ``decision_rate_hz=5``, ``capture_check="substep"``,
    ``obs_mode="estimate"`` — the same task, the same 10 mm / 0.02 m/s test.

    ## Version History

    * v1: motors with speed governors braking at full torque (v0's joints
      commanded 0 were free and reached 0.59 rad/s under the wheel's
      reaction); soft approach to the joint stops (v0's stop impacts injected
      ≈ 1–4e-6 N·m·s of angular momentum each); parameter combinations the
      solver cannot integrate refused; ``info["relative_speed"]`` a float from
      reset (v0: ``None`` at reset); the learner's ``obs_mode``,
      ``capture_check`` and ``-Learn-v1`` ids (new).
    * v0: initial release.
    """

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 20}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | Mapping[str, Any] = "paper",
        control_mode: str = "torque",
        decision_rate_hz: float = 20.0,
        physics_substep_s: float = 0.0025,
        time_limit_s: float = 120.0,
        capture_tolerance_m: float = 0.01,
        capture_speed_max_m_s: float = 0.02,
        target_radius_m: float = 0.05,
        reward_mode: str = "dense",
        reward_weights: Mapping[str, float] | RewardWeights | None = None,
        robot: Mapping[str, Any] | RobotParams | None = None,
        limits: Mapping[str, Any] | ActuatorLimits | None = None,
        sensor_noise: Mapping[str, float] | SensorNoise | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (600, 600),
        obs_mode: str = "sensors",
        capture_check: str = "decision",
    ) -> None:
        from .rendering import check_render_size  # rendering.py imports pygame only inside Renderer

        # Each check returns the value as a float (or the choice itself): only checked values are used below.
        own = "SpaceCaptureEnv"
        decision_rate_hz = check_range(own, "decision_rate_hz", decision_rate_hz, 1.0, 100.0, "Hz")
        physics_substep_s = check_range(own, "physics_substep_s", physics_substep_s, 1e-4, 0.01, "s")
        time_limit_s = check_range(own, "time_limit_s", time_limit_s, 1.0, 3600.0, "s")
        capture_tolerance_m = check_range(own, "capture_tolerance_m", capture_tolerance_m, 1e-4, 0.5, "m")
        capture_speed_max_m_s = check_range(own, "capture_speed_max_m_s", capture_speed_max_m_s, 1e-4, 1.0, "m/s")
        target_radius_m = check_range(own, "target_radius_m", target_radius_m, 0.005, 0.5, "m")
        control_mode = check_choice(own, "control_mode", control_mode, CONTROL_MODES)
        reward_mode = check_choice(own, "reward_mode", reward_mode, REWARD_MODES)
        self.obs_mode = check_choice(own, "obs_mode", obs_mode, OBS_MODES)
        self.capture_check = check_choice(own, "capture_check", capture_check, CAPTURE_CHECKS)
        if render_mode is not None:
            check_choice(own, "render_mode", render_mode, tuple(self.metadata["render_modes"]))
        if isinstance(scenario, str):
            check_choice(own, "scenario", scenario, SCENARIO_MODES)
        elif not isinstance(scenario, Mapping):
            raise InputTypeError(
                f"{own}.scenario must be one of {SCENARIO_MODES} or a scenario dict, got "
                f"{type(scenario).__name__} {short_repr(scenario)}"
            )
        self.metadata = {"render_modes": ["human", "rgb_array"], "render_fps": decision_rate_hz}
        self.render_mode = render_mode
        self.render_size = check_render_size(render_size)

        self.robot_params = from_mapping(RobotParams, robot, "robot")
        self.limits = from_mapping(ActuatorLimits, limits, "limits")
        self.noise = from_mapping(SensorNoise, sensor_noise, "sensor_noise")
        self.reward_weights = from_mapping(RewardWeights, reward_weights, "reward_weights")
        self.decision_rate = float(decision_rate_hz)
        self.decision_period = 1.0 / decision_rate_hz
        self.time_limit_s = float(time_limit_s)
        self.target_radius = float(target_radius_m)
        self.vm = VirtualManipulator.from_params(self.robot_params)

        if isinstance(scenario, str):
            if scenario not in SCENARIO_MODES:
                raise ValueError(f"scenario must be a dict or one of {SCENARIO_MODES}, got {scenario!r}")
            self._scenario_mode = scenario
            self._fixed_scenario = parse_scenario(PAPER_SCENARIO, self.limits, "paper") if scenario == "paper" else None
            shortest = CLOSEST_APPROACH_TIME_S[0] + END_MARGIN_S  # the samplers' window must fit in the episode
            if scenario in ("A", "B", "C", "random") and time_limit_s < shortest:
                raise ValueError(
                    f"SpaceCaptureEnv.time_limit_s={time_limit_s!r} is too short for scenario {scenario!r}: "
                    f"random scenarios need at least {shortest:g} s"
                )
        else:
            self._scenario_mode = "fixed"
            self._fixed_scenario = parse_scenario(scenario, self.limits)

        self.physics_substep = float(physics_substep_s)
        check_integrable(self.robot_params, self.limits, self.physics_substep)
        self._guard = PhysicsGuard(self.robot_params, self.limits)
        self.control_mode = control_mode
        self._build_world()
        if self._fixed_scenario is None:  # a robot, limits or time limit that leave a case no paths fail now
            check_sampling_feasible(self._scenario_mode, self.vm, self.limits, self.time_limit_s, self._turn_time)
        self.sensors = Sensors(self.noise, self.limits.wheel_momentum_max)
        self.task = CaptureTask(
            self.reward_weights,
            reward_mode,
            capture_tolerance_m,
            capture_speed_max_m_s,
            self.limits.wheel_momentum_max,
            self.limits.joint_angle_min,
            self.limits.joint_angle_max,
            self.decision_period,
        )
        self._term_names = tuple(f.name for f in dataclasses.fields(RewardWeights))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._observation = self._make_observation(capture_tolerance_m, capture_speed_max_m_s)
        self.observation_space = self._observation.space
        if self.obs_mode == "goal":
            # Only a goal env has compute_reward: checkers (SB3's check_env) take its presence to mean one.
            self.compute_reward = self._goal_reward

        self._renderer = None
        self.scenario: Scenario | None = None
        self.target: TargetMotion | None = None
        self.case = "D"
        self._target_path = np.zeros((0, 2))
        self._t = 0.0
        self._distance = 0.0
        self._status = "running"

    # --- gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=check_seed(seed))
        if options is None:
            options = {}
        reject_unknown_keys("reset options", options, RESET_OPTION_KEYS)
        if "scenario" in options:
            scenario = parse_scenario(options["scenario"], self.limits)
        elif self._fixed_scenario is not None:
            scenario = self._fixed_scenario
        elif self._scenario_mode == "random":
            scenario = sample_random(self.np_random, self.vm, self.limits, self.time_limit_s, self._turn_time)
        else:
            scenario = sample_case(
                self._scenario_mode, self.np_random, self.vm, self.limits, self.time_limit_s, turn_time=self._turn_time
            )
        self.scenario = scenario
        self.target = scenario.target.copy()
        self._build_world()
        # The wheel takes up whatever momentum initial rates would give: total momentum stays zero.
        q = (scenario.base_attitude, *scenario.joint_angles)
        wheel_momentum = -self.model.angular_momentum(q, (scenario.base_rate, *scenario.joint_rates), 0.0)
        if abs(wheel_momentum) > self.limits.wheel_momentum_max:
            raise ValueError(
                f"scenario base_rate_deg_s / joint_rates_deg_s need {abs(wheel_momentum):.3g} N·m·s of wheel "
                f"momentum to keep the total at zero, beyond limits.wheel_momentum_max="
                f"{self.limits.wheel_momentum_max!r} N·m·s: start slower or with a bigger wheel"
            )
        self.world.set_state(
            scenario.base_attitude, scenario.joint_angles, scenario.base_rate, scenario.joint_rates, wheel_momentum
        )
        self.world.set_target(self.target.position, self.target.velocity)
        self._target_path = self.target.nominal_path(self.time_limit_s, PATH_PREVIEW_STEP_S)
        self.case = self.vm.classify_points(self._target_path, scenario.base_attitude)
        self._t = 0.0
        self._steps = 0
        self._status = "running"
        sensed = self.world.sense()
        tp, tv = self.target.position, self.target.velocity
        self._distance = math.hypot(tp[0] - sensed[7], tp[1] - sensed[8])
        rel_speed = math.hypot(tv[0] - sensed[9], tv[1] - sensed[10])
        self._observation.reset()
        obs = self._observation.build(self.sensors.observe(sensed, tp, self.np_random), 0.0)
        info = self._info(sensed, None, dict.fromkeys(self._term_names, 0.0), rel_speed, tp)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.target is None:
            raise RuntimeError("call reset() before step()")
        a = validate_action(action)
        self.robot.set_action(a)
        self.world.collided = False
        # The target moves exactly on its path; the kinematic body follows its chord at constant velocity.
        x0, y0 = self.target.position
        self.target.step(self.decision_period, self.np_random)
        x1, y1 = self.target.position
        velocity = ((x1 - x0) * self.decision_rate, (y1 - y0) * self.decision_rate)
        self.world.set_target((x0, y0), velocity)
        self._substep_target_velocity = velocity
        t_start = self._steps * self.decision_period
        # The gate is read only in sub-step mode: the benchmark ids' hot path pays nothing for it.
        if self.capture_check == "substep" and (
            self._distance <= self.task.capture_tolerance + SUBSTEP_GATE_SPEED_M_S * self.decision_period
        ):
            elapsed = self.world.step(self.decision_period, self._substep_event)
        else:
            elapsed = self.world.step(self.decision_period)
        self._steps += 1
        # A product, not a running sum: no drift; an event inside the step ends the episode there.
        self._t = self._steps * self.decision_period if elapsed >= self.decision_period else t_start + elapsed

        sensed = self.world.sense()
        self._guard.check(sensed, self._t)
        if elapsed >= self.decision_period:
            tp, tv = self.target.position, self.target.velocity
        else:  # an event inside the step: the target's place on its chord at that instant
            tp, tv = self.world.target_position(), velocity
        distance = math.hypot(tp[0] - sensed[7], tp[1] - sensed[8])
        rel_speed = math.hypot(tv[0] - sensed[9], tv[1] - sensed[10])
        outcome = self.task.evaluate(
            self._distance,
            distance,
            rel_speed,
            sensed[1],
            (sensed[2], sensed[3]),
            sensed[6],
            a[0] * a[0] + a[1] * a[1] + a[2] * a[2],
            self.world.collided,
        )
        self._distance = distance
        truncated = (not outcome.terminated) and self._t >= self.time_limit_s - 1e-9
        self._status = outcome.reason or ("time limit" if truncated else "running")
        obs = self._observation.build(self.sensors.observe(sensed, tp, self.np_random), self._t / self.time_limit_s)
        info = self._info(sensed, outcome.reason, outcome.terms, rel_speed, tp)
        reward = outcome.reward
        if self.obs_mode == "goal":
            reward = self._goal_reward(obs["achieved_goal"], obs["desired_goal"], info)
        if self.render_mode == "human":
            self.render()
        return obs, reward, outcome.terminated, truncated, info

    def _goal_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray | float:
        """Goal reward, exposed as ``compute_reward`` in ``obs_mode="goal"`` only (where HER looks for it)."""
        assert isinstance(self._observation, GoalObservation)
        return self._observation.compute_reward(achieved_goal, desired_goal, info)

    def set_capture_test(self, tolerance_m: float, speed_max_m_s: float) -> None:
        """Loosen or tighten the capture test (m, m/s) between episodes, e.g. for a curriculum."""
        own = "SpaceCaptureEnv.set_capture_test"
        tolerance_m = check_range(own, "tolerance_m", tolerance_m, 1e-4, 0.5, "m")
        speed_max_m_s = check_range(own, "speed_max_m_s", speed_max_m_s, 1e-4, 1.0, "m/s")
        self.task.capture_tolerance, self.task.capture_speed_max = tolerance_m, speed_max_m_s
        if isinstance(self._observation, GoalObservation):
            self._observation.capture_tolerance_m = tolerance_m
            self._observation.capture_speed_max_m_s = speed_max_m_s

    @property
    def capture_test(self) -> tuple[float, float]:
        """(tolerance m, relative speed bound m/s) of the capture test in force."""
        return (self.task.capture_tolerance, self.task.capture_speed_max)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.target is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from .rendering import Renderer  # pygame only when rendering is asked for

            self._renderer = Renderer(*self.render_size)
        frame = self._renderer.render(self.snapshot())
        if self.render_mode == "human":
            self._renderer.show(frame, self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a pygame window cannot travel; a copy opens its own
        return state

    # --- helpers ------------------------------------------------------------------------
    def _build_world(self) -> None:
        # A fresh world per episode: pymunk keeps solver warm-start impulses that no public call clears,
        # and they would make an episode depend (at round-off) on the one before it.
        self.world = RobotWorld(self.robot_params, self.limits, self.physics_substep, self.target_radius)
        self.model = self.world.model
        self.robot = SpaceRobot(self.world, self.limits, self.model, self.control_mode)

    def _make_observation(
        self, capture_tolerance_m: float, capture_speed_max_m_s: float
    ) -> SensorObservation | EstimateObservation | GoalObservation:
        if self.obs_mode == "sensors":
            return SensorObservation()
        estimator = TargetEstimator(
            self.vm,
            self.limits.wheel_momentum_max,
            self.decision_period,
            self.noise.camera_m,
            math.radians(self.noise.angle_deg),
        )
        if self.obs_mode == "estimate":
            return EstimateObservation(estimator)
        return GoalObservation(estimator, capture_tolerance_m, capture_speed_max_m_s)

    def _substep_event(self) -> bool:
        # After each physics sub-step near the target: a collision, or the capture test on the true state.
        if self.world.collided:
            return True
        sensed = self.world.sense()
        tp = self.world.target_position()
        v = self._substep_target_velocity
        distance = math.hypot(tp[0] - sensed[7], tp[1] - sensed[8])
        return self.task.is_captured(distance, math.hypot(v[0] - sensed[9], v[1] - sensed[10]))

    def _turn_time(self, angle: float, configuration: tuple[float, float, float]) -> float:
        """Fastest rest-to-rest base turn by ``angle`` (rad) with the arm locked, at 2/3 of the wheel torque (s)."""
        locked_inertia = self.model.relative_mass_matrix(configuration)[0, 0]
        accel = TURN_TORQUE_SHARE * self.limits.wheel_torque_max / locked_inertia
        return 2.0 * math.sqrt(abs(angle) / accel)

    def _info(
        self,
        sensed: tuple[float, ...],
        reason: str | None,
        terms: Mapping[str, float],
        relative_speed: float,
        target_position: tuple[float, float],
    ) -> dict[str, Any]:
        info: dict[str, Any] = {
            "is_success": reason == "captured",
            "termination_reason": reason,
            "t": self._t,
            "capture_error": self._distance,
            "relative_speed": relative_speed,
            "base_attitude": sensed[0],
            "base_rate": sensed[1],
            "joint_angles": np.array(sensed[2:4]),
            "joint_rates": np.array(sensed[4:6]),
            "wheel_momentum": sensed[6],
            "ee_position": np.array(sensed[7:9]),
            "target_position": np.array(target_position, dtype=float),
            "target_velocity": self.target.velocity.copy(),
            "angular_momentum": sensed[11],
            "linear_momentum": np.array(sensed[12:14]),
            "case": self.case,
        }
        for name, value in terms.items():
            info["reward_" + name] = value
        return info

    def snapshot(self) -> Any:
        """Everything the renderer draws, from the true state (never steps physics)."""
        from .rendering import Snapshot

        w = self.world
        p = self.robot_params
        th0 = w.base.angle
        j1 = w.base.local_to_world((p.base_to_joint1, 0.0))
        j2 = w.link1.local_to_world((p.com_to_next[0], 0.0))
        sensed = w.sense()
        ee = sensed[7:9]
        h_w = sensed[6]
        return Snapshot(
            t=self._t,
            case=self.case,
            status=self._status,
            base_position=tuple(w.base.position),
            base_attitude=th0,
            base_half_size=p.base_half_size,
            link1=(tuple(j1), tuple(j2)),
            link2=(tuple(j2), tuple(ee)),
            link_radius=p.link_radius,
            gripper_length=p.gripper_length,
            wheel_angle=w.wheel.angle,
            wheel_momentum_fraction=h_w / self.limits.wheel_momentum_max,
            end_effector=tuple(ee),
            target_position=tuple(self.target.position),
            target_radius=self.target_radius,
            target_path=self._target_path,
            rws_radius=self.vm.rws_radius,
            gws_radius=self.vm.gws_radius,
            cws_center=tuple(self.vm.cws_center(th0)),
            cws_radius=self.vm.cws_radius,
            capture_point=None,
        )
