"""The SpaceCapture Gymnasium environment: a junction of world, robot, sensors and task.

Each job has its own module; the env wires them: :mod:`.arguments` checks its keywords,
:mod:`.scenario` poses each episode, :mod:`.world` runs the physics one decision at a time
(:mod:`.decision`), :mod:`.robot` applies actions, :mod:`.sensors` and :mod:`.observation` make
observations, :mod:`.task` rewards and ends episodes, :mod:`.info` reports, :mod:`.rendering` draws.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .arguments import RESET_OPTION_KEYS, check_capture_test, check_reset_options, check_seed, resolve_arguments
from .decision import CAPTURE_CHECKS, SUBSTEP_GATE_SPEED_M_S, gap, move_target, substep_event, substep_gate_open
from .info import step_info
from .kinematics import VirtualManipulator
from .observation import GoalObservation, make_observation
from .params import ActuatorLimits, RobotParams, SensorNoise
from .robot import SpaceRobot, validate_action
from .scenario import (
    SCENARIO_MODES,
    TURN_TORQUE_SHARE,
    Scenario,
    balancing_wheel_momentum,
    check_sampling_feasible,
    fastest_turn_time,
    parse_scenario,
    sample_scenario,
)
from .sensors import Sensors
from .soundness import PhysicsGuard
from .target import TargetMotion
from .task import CaptureTask, RewardWeights
from .world import RobotWorld

PATH_PREVIEW_STEP_S = 0.5  # sampling of the nominal target path (case test and drawing)

# The names this module has always offered, wherever each now lives.
__all__ = ["CAPTURE_CHECKS", "PATH_PREVIEW_STEP_S", "RESET_OPTION_KEYS", "SCENARIO_MODES", "SUBSTEP_GATE_SPEED_M_S"]
__all__ += ["TURN_TORQUE_SHARE", "SpaceCaptureEnv", "check_seed"]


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
    over its range kept 10° inside each limit, |θ2| ∈ [30°, 150°] with a random sign, and a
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
    ``TimeLimit``.  ``gym.make_vec(id, num_envs=N,
    vectorization_mode="vector_entry_point")`` takes the same arguments and steps
    N of these envs in one call, each bit-identical to this one for its seed
    (``spacecapture_env.vector``).

    ## Learner interface

    ``obs_mode`` (``spacecapture_env.observation``): ``"sensors"`` (default,
    the 12 entries above), ``"estimate"`` (``Box(19,)``: the sensors, then the
    expert's Kalman-filter estimate of the target relative to the measured end
    effector — position m, velocity m/s, log10 speed σ, distance m — and the
    elapsed-time fraction; computed from the same noisy observations, no
    privileged state), ``"estimate_body"`` (``Box(21,)``: the same seen from
    the base — no attitude entries, vectors in the base's axes, plus the
    target's position and velocity — so a scene turned about the CoM looks
    the same), or ``"goal"`` (``Dict`` with ``observation``,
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
      ``capture_check`` and ``-Learn-v1`` ids (new).  Later additions that
      leave every id's defaults as they were: ``obs_mode="estimate_body"``.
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
        args = resolve_arguments(
            scenario=scenario,
            control_mode=control_mode,
            decision_rate_hz=decision_rate_hz,
            physics_substep_s=physics_substep_s,
            time_limit_s=time_limit_s,
            capture_tolerance_m=capture_tolerance_m,
            capture_speed_max_m_s=capture_speed_max_m_s,
            target_radius_m=target_radius_m,
            reward_mode=reward_mode,
            reward_weights=reward_weights,
            robot=robot,
            limits=limits,
            sensor_noise=sensor_noise,
            render_mode=render_mode,
            render_size=render_size,
            obs_mode=obs_mode,
            capture_check=capture_check,
            render_modes=tuple(self.metadata["render_modes"]),
        )
        self.obs_mode, self.capture_check, self.control_mode = args.obs_mode, args.capture_check, args.control_mode
        self.metadata = {"render_modes": ["human", "rgb_array"], "render_fps": args.decision_rate_hz}
        self.render_mode, self.render_size = args.render_mode, args.render_size
        self.robot_params, self.limits, self.noise = args.robot_params, args.limits, args.sensor_noise
        self.reward_weights = args.reward_weights
        self.decision_rate = float(args.decision_rate_hz)
        self.decision_period = 1.0 / args.decision_rate_hz
        self.time_limit_s = float(args.time_limit_s)
        self.target_radius = float(args.target_radius_m)
        self.vm = VirtualManipulator.from_params(self.robot_params)
        self._scenario_mode, self._fixed_scenario = args.scenario_mode, args.fixed_scenario
        self.physics_substep = args.physics_substep_s
        self._guard = PhysicsGuard(self.robot_params, self.limits)
        self._build_world()
        if self._fixed_scenario is None:  # a robot, limits or time limit that leave a case no paths fail now
            check_sampling_feasible(self._scenario_mode, self.vm, self.limits, self.time_limit_s, self._turn_time)
        self.sensors = Sensors(self.noise, self.limits.wheel_momentum_max)
        tolerance, speed_max = args.capture_tolerance_m, args.capture_speed_max_m_s
        self.task = CaptureTask(
            self.reward_weights,
            args.reward_mode,
            tolerance,
            speed_max,
            self.limits.wheel_momentum_max,
            self.limits.joint_angle_min,
            self.limits.joint_angle_max,
            self.decision_period,
        )
        self._term_names = tuple(f.name for f in dataclasses.fields(RewardWeights))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._observation = make_observation(
            self.obs_mode, self.vm, self.limits, self.decision_period, self.noise, tolerance, speed_max
        )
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
        options = check_reset_options(options)
        if "scenario" in options:
            scenario = parse_scenario(options["scenario"], self.limits)
        elif self._fixed_scenario is not None:
            scenario = self._fixed_scenario
        else:
            scenario = sample_scenario(
                self._scenario_mode, self.np_random, self.vm, self.limits, self.time_limit_s, self._turn_time
            )
        self.scenario = scenario
        self.target = scenario.target.copy()
        self._build_world()
        # The wheel takes up whatever momentum initial rates would give: total momentum stays zero.
        wheel_momentum = balancing_wheel_momentum(scenario, self.model, self.limits)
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
        self._distance, rel_speed = gap(sensed, tp, tv)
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
        velocity = move_target(self.world, self.target, self.decision_period, self.decision_rate, self.np_random)
        self._substep_target_velocity = velocity
        t_start = self._steps * self.decision_period
        # The gate is read only in sub-step mode: the benchmark ids' hot path pays nothing for it.
        if self.capture_check == "substep" and substep_gate_open(
            self._distance, self.task.capture_tolerance, self.decision_period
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
        distance, rel_speed = gap(sensed, tp, tv)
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
        tolerance_m, speed_max_m_s = check_capture_test(tolerance_m, speed_max_m_s)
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

    def snapshot(self) -> Any:
        """Everything the renderer draws, from the true state (never steps physics)."""
        from .rendering import world_snapshot

        return world_snapshot(
            self.world, self.vm, self.target, self.target_radius, self._target_path, self._t, self.case, self._status
        )

    # --- helpers ------------------------------------------------------------------------
    def _build_world(self) -> None:
        # A fresh world per episode: pymunk keeps solver warm-start impulses that no public call clears,
        # and they would make an episode depend (at round-off) on the one before it.
        self.world = RobotWorld(self.robot_params, self.limits, self.physics_substep, self.target_radius)
        self.model = self.world.model
        self.robot = SpaceRobot(self.world, self.limits, self.model, self.control_mode)

    def _substep_event(self) -> bool:
        # After each physics sub-step near the target: a collision, or the capture test on the true state.
        return substep_event(self.world, self.task, self._substep_target_velocity)

    def _turn_time(self, angle: float, configuration: tuple[float, float, float]) -> float:
        """Fastest rest-to-rest base turn by ``angle`` (rad) with the arm locked, at 2/3 of the wheel torque (s)."""
        return fastest_turn_time(self.model, self.limits, angle, configuration)

    def _info(
        self, sensed: tuple[float, ...], reason: str | None, terms: Mapping[str, float], rel_speed: float, tp: Any
    ) -> dict[str, Any]:
        """``info`` now: the outcome and reward ``terms``, the relative speed and the target position ``tp``."""
        return step_info(sensed, reason, terms, self._t, self._distance, rel_speed, tp, self.target.velocity, self.case)
