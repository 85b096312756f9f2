"""Scripted policies with SB3's ``predict`` interface: the paper's CP&C expert and its baselines.

Every policy sees only the environment's observation plus the robot's own
known parameters (:class:`~baselines.robot_model.RobotKnowledge`).

* ``"cpc"`` — coordinated planning and control (Xu et al., 2009, §3): Kalman
  prediction of the target line, optimal rendezvous attitude θ0_bst (eq 28),
  best capture configuration Θ_bst over N = 100 chord points (eqs 29–34),
  end-effector and base-rate planning with the smooth ramp (eqs 35–41),
  damped-reciprocal joint rates with rate and arm-momentum limits
  (eqs 42–52), PD control with model-based feed-forward of the arm's reaction
  on the base and the arm yielding when the base leaves its bounds (eq 53, §3.6).
  In rate mode it commands Θ̇d and ω0d (within the ±base_rate_max a rate action
  reaches), ω0d led by the lag of the env's base-rate loop (:meth:`CapturePolicy.rate_action`).
* ``"gjm"`` — Umetani & Yoshida's resolved motion rate control with the
  generalized Jacobian; wheel idle (free-floating).  It aims where it is sure
  to reach whatever the base does: the chord of the path with the GWS.
* ``"attitude-hold"`` — the wheel holds the initial attitude; the arm uses
  resolved-rate control in that attitude's fixed CWS.
* ``"zero"``, ``"random"`` — floors.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from spacecapture_env.estimation import ESTIMATE_NAMES, TargetKalmanFilter
from spacecapture_env.kinematics import wrap_angle
from spacecapture_env.robot import BASE_RATE_TIME_CONSTANT_S
from spacecapture_env.sensors import OBSERVATION_SIZE

from . import planning
from .planning import Plan
from .robot_model import Reading, RobotKnowledge, decode

WARMUP_STEPS = 10  # camera frames fused before the first plan (0.5 s at 20 Hz)
VELOCITY_SIGMA_TO_PLAN = 0.005  # m/s: plan only once the filter knows the target's velocity this well
HOLD_BAND_DEG = (3.0, 1.0)  # §3.6 bounds on base attitude (deg) and rate (deg/s) error before the arm yields
ESTIMATE_OBSERVATION_SIZE = OBSERVATION_SIZE + len(ESTIMATE_NAMES)  # scripted policies use only the sensors
JOINT_RATE_MARGIN = 0.9  # plan joint rates within 90 % of the motors' speed limits
JOINT_TIME_CONSTANT_S = 0.5  # joint rate loops: k_d = (joint inertia)/0.5 s
BASE_TIME_CONSTANT_S = 2.0  # base rate loop: k_d0 = (locked base inertia)/2 s
JOINT_KP = 5.0  # N·m/rad, eq 53's k_p: small, the loop is rate-driven (Θd is one period ahead)
BASE_KP = 2.0  # N·m/rad, eq 53's k_p0
MOTION_TIME_MARGIN = 1.5  # a chord point is feasible if the target reaches it after 1.5× the arm's travel time
ARM_CLEARANCE_MARGIN_M = 0.05  # beyond target radius + link radius
PATH_SAMPLE_M = 0.05  # spacing of the incoming-path samples tested against the arm
HORIZON_S = 300.0  # how far ahead the predicted line is classified
CLASSIFY_STEP_S = 1.0
# Rate mode: the planned base acceleration fed forward is ω0d's step-to-step change low-passed over this
# time (the env's own base-loop time constant): raw, it carries the attitude readings' noise times 1/dt.
BASE_ACCEL_FILTER_S = BASE_RATE_TIME_CONSTANT_S


class Policy:
    """SB3-style policy: ``predict(obs, state, episode_start, deterministic) -> (action, state)``.

    Scripted policies keep per-episode memory inside the object; a batch of
    observations (n, 12) is served by n independent copies, and
    ``episode_start[i]`` resets copy i (as SB3's recurrent policies do).
    """

    name = "policy"

    def __init__(self, knowledge: RobotKnowledge) -> None:
        self.knowledge = knowledge
        self._copies: list[Policy] = []

    def reset(self) -> None:
        """Forget the episode (call at every env reset)."""

    def spawned(self, index: int) -> None:
        """Called on the copy that serves batch row ``index`` (e.g. to give it its own random stream)."""

    def act(self, obs: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        if isinstance(observation, dict):  # obs_mode="goal": the sensors lead its "observation" entry
            observation = np.asarray(observation.get("observation"), dtype=np.float64)[..., :OBSERVATION_SIZE]
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim >= 1 and obs.shape[-1] == ESTIMATE_OBSERVATION_SIZE:
            obs = obs[..., :OBSERVATION_SIZE]  # obs_mode="estimate": the sensors, then the env's own estimate
        if obs.ndim == 1:
            if obs.shape != (12,):
                raise ValueError(f"observation must have shape (12,) or (n, 12), got {obs.shape}")
            if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
                self.reset()
            return self.act(obs).astype(np.float32), state
        if obs.ndim != 2 or obs.shape[1] != 12:
            raise ValueError(f"observation must have shape (12,) or (n, 12), got {obs.shape}")
        while len(self._copies) < obs.shape[0]:
            clone = copy.deepcopy(self)
            clone._copies = []
            clone.spawned(len(self._copies))
            clone.reset()
            self._copies.append(clone)
        starts = np.zeros(obs.shape[0], bool) if episode_start is None else np.asarray(episode_start, bool)
        actions = []
        for i, row in enumerate(obs):
            if starts[i]:
                self._copies[i].reset()
            actions.append(self._copies[i].act(row))
        return np.array(actions, dtype=np.float32), state


class ZeroPolicy(Policy):
    """All actuators off: the robot drifts."""

    name = "zero"

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(3)


class RandomPolicy(Policy):
    """Uniform random actions in [−1, 1]³ from its own seeded generator."""

    name = "random"

    def __init__(self, knowledge: RobotKnowledge, seed: int = 0) -> None:
        super().__init__(knowledge)
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass  # the stream continues across episodes, like a vector env's sampler

    def spawned(self, index: int) -> None:
        self.rng = np.random.default_rng([self.seed, index])

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, 3)


class CapturePolicy(Policy):
    """Shared machinery of the scripted capture policies: estimation, planning, PD control."""

    name = "capture"
    uses_wheel = True
    joint_limit_guard = False  # the classical baselines plan in Cartesian space only

    def __init__(self, knowledge: RobotKnowledge) -> None:
        super().__init__(knowledge)
        k = knowledge
        self.vm = k.vm
        self.model = k.model
        self.dt = k.decision_period
        self.rate_max = JOINT_RATE_MARGIN * min(k.limits.joint_rate_max)
        self.momentum_max = k.limits.wheel_momentum_max / planning.WHEEL_SAFETY_FACTOR
        self.filter = TargetKalmanFilter(self.dt, k.noise.camera_m, math.radians(k.noise.angle_deg))
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self.t = 0.0
        self.steps = 0
        self.plan = Plan(case="D")
        self.initial_attitude: float | None = None
        self._omega0_d_prev = 0.0
        self._planned_attitude: float | None = None
        self.replans = 0
        self.terminal = False
        self._attitude_error: float | None = None
        self._rates_prev = np.zeros(2)
        self._arm_momentum_prev = 0.0
        self._base_accel = 0.0

    # --- hooks for the variants ---------------------------------------------------------
    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        """Base attitude to capture at (rad), or None for no attitude control."""
        raise NotImplementedError

    def capture_target(
        self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float
    ) -> tuple[np.ndarray, np.ndarray, float, float, int] | None:
        """(Θ_bst, p_bst, D, time to p_bst, N') for the variant's workspace, or None."""
        raise NotImplementedError

    def plan_joint_rates(self, r: Reading, v_ed: np.ndarray, omega0_d: float) -> np.ndarray:
        return planning.joint_rates(self.vm, r.base_attitude, r.joint_angles, v_ed, omega0_d)

    # --- one decision ----------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        k = self.knowledge
        r = decode(obs, self.vm, k.limits.wheel_momentum_max)
        if self.initial_attitude is None:
            self.initial_attitude = r.base_attitude
        self.filter.update(r.target_position)
        self.steps += 1
        self.t += self.dt
        q = (r.base_attitude, r.joint_angles[0], r.joint_angles[1])
        mass = self.model.relative_mass_matrix(q)
        h_theta = mass[0, 1:]
        if self.filter.updates < WARMUP_STEPS or self.filter.velocity_sigma > VELOCITY_SIGMA_TO_PLAN:
            return self.control(r, mass, 0.0, np.zeros(2), hold=True)

        p, v = self.filter.position, self.filter.velocity
        case = self.classify(p, v, r.base_attitude)
        if case == "D":
            self.plan = Plan(case="D", replans=self.replans)  # no rendezvous, nothing planned
            return self.control(r, mass, 0.0, np.zeros(2), hold=True)  # nothing to reach: stay put, harm nothing
        self.plan.case = case

        goal = self.attitude_goal(r, p, v)
        attitude_for_arm = goal if goal is not None else r.base_attitude
        best = self.capture_target(r, p, v, attitude_for_arm)
        gain = planning.ramp_gain(self.t - WARMUP_STEPS * self.dt)
        if best is None:
            # No capture point (yet): turn the base if planned, keep the arm still, try again next step.
            t_left = planning.T_LEFT_FLOOR_S * 10.0
            omega0_d = planning.base_rate(goal, r.base_attitude, t_left, gain) if goal is not None else 0.0
            self._attitude_error = None if goal is None else wrap_angle(goal - r.base_attitude)
            omega0_d = self.limit_base_rate(omega0_d, mass[0, 0], h_theta)
            self._set_plan(goal, None, None, None, None, 0)
            return self.control(r, mass, omega0_d, np.zeros(2), hold=goal is None)

        config, point, dexterity, time_to_point, feasible = best
        # eq 35, floored: once the target is at or past p_bst the law becomes a tracker with a 2 s time constant.
        # From then on the arm stays on the target rather than re-planning to a later chord point.
        if self.terminal or time_to_point <= planning.T_LEFT_FLOOR_S:
            self.terminal = True
            time_to_point = 0.0
        t_left = max(time_to_point, planning.T_LEFT_FLOOR_S)
        if self.terminal and self.plan.capture_configuration is not None:
            self.plan.t_left = t_left  # the committed Θ_bst stays on record while the arm tracks the target
        else:
            self._set_plan(goal, config, point, dexterity, t_left, feasible)
        rel = p - r.end_effector
        v_ed = planning.end_effector_velocity(rel, v, t_left, gain)
        omega0_d = planning.base_rate(goal, r.base_attitude, t_left, gain) if goal is not None else 0.0
        self._attitude_error = None if goal is None else wrap_angle(goal - r.base_attitude)
        omega0_d = self.limit_base_rate(omega0_d, mass[0, 0], h_theta)
        # While tracking (terminal phase) the arm compensates the base's measured rate, not its plan:
        # what moves the hand off the target then is the base's actual motion.
        rates = self.plan_joint_rates(r, v_ed, r.base_rate if self.terminal else omega0_d)
        if self.joint_limit_guard and not self.terminal and float(rates @ (config - r.joint_angles)) < 0.0:
            # eq 36's straight line would take the arm the long way round, through a ±170° joint limit
            # (its inverse kinematics wraps through ±180°): move in joint space toward Θ_bst instead —
            # the straight joint path between two in-limit configurations stays within the limits.
            rates = gain * (config - r.joint_angles) / t_left
        rates = planning.limit_joint_rates(rates, self.rate_max, h_theta, self.momentum_max)
        rates = self.limit_arm_momentum_change(rates, h_theta)
        return self.control(r, mass, omega0_d, rates, hold=False)

    def limit_base_rate(self, omega0_d: float, h_base: float, h_theta: np.ndarray) -> float:
        """Keep ω0d within what the wheel can store and change per step (with eq 48's safety factor).

        Our addition: the paper bounds the arm's momentum by the wheel's capacity (eq 48); the same
        wheel also bounds the base's planned momentum and, through its torque, how fast either changes.
        """
        lim = self.knowledge.limits
        accel = lim.wheel_torque_max / planning.WHEEL_SAFETY_FACTOR / h_base  # rad/s², the wheel's share
        top = self.momentum_max / h_base
        if self.knowledge.control_mode == "rate":
            top = min(top, lim.base_rate_max)  # the most a rate action can ask for: plan the arm for what the base does
        if self._attitude_error is not None:
            # Never faster than the wheel can brake to rest at the goal: ω² ≤ 2·α·|Δθ0|.
            top = min(top, math.sqrt(2.0 * accel * abs(self._attitude_error)))
        omega0_d = float(np.clip(omega0_d, -top, top))
        step = accel * self.dt
        return float(np.clip(omega0_d, self._omega0_d_prev - step, self._omega0_d_prev + step))

    def limit_arm_momentum_change(self, rates: np.ndarray, h_theta: np.ndarray) -> np.ndarray:
        """Scale Θ̇d so the arm's momentum H_Θ·Θ̇ changes no faster than the wheel can absorb (our addition)."""
        lim = self.knowledge.limits
        step = lim.wheel_torque_max / planning.WHEEL_SAFETY_FACTOR * self.dt
        new, old = float(h_theta @ rates), float(h_theta @ self._rates_prev)
        if abs(new - old) > step:
            target = old + math.copysign(step, new - old)
            # Blend from the previous rates toward the new ones until the momentum step fits.
            denom = new - old
            frac = (target - old) / denom if denom != 0.0 else 0.0
            rates = self._rates_prev + frac * (rates - self._rates_prev)
        self._rates_prev = rates.copy()
        return rates

    def classify(self, p: np.ndarray, v: np.ndarray, attitude: float) -> str:
        times = np.arange(0.0, HORIZON_S, CLASSIFY_STEP_S)
        return self.vm.classify_points(p[None, :] + times[:, None] * v[None, :], attitude)

    def _set_plan(self, goal, config, point, dexterity, t_left, feasible) -> None:
        self.plan = Plan(
            case=self.plan.case,
            rendezvous_attitude=goal,
            capture_configuration=None if config is None else np.array(config),
            capture_point=None if point is None else np.array(point),
            dexterity=dexterity,
            t_left=t_left,
            feasible_points=feasible,
            replans=self.replans,
        )

    def earliest_capture_time(self, r: Reading, config: np.ndarray | None, attitude: float) -> float:
        """Seconds the arm needs to get to ``config`` at its planned joint speed (with margin)."""
        if config is None:
            return 0.0
        travel = float(np.max(np.abs([wrap_angle(a - b) for a, b in zip(config, r.joint_angles, strict=True)])))
        return MOTION_TIME_MARGIN * travel / self.rate_max

    def rate_action(
        self, mass: np.ndarray, joint_rates: np.ndarray, omega0_d: float, rates_d: np.ndarray
    ) -> np.ndarray:
        """Rate mode: command the planned Θ̇d, and the planned ω0d led by what the env's base loop lags it by.

        The env's loop τ = H_b·(ω_cmd − ω0)/T knows nothing of the plan or the arm: fed ω0d alone it leaves
        the base T·(α_d + ṁ_arm/H_b) behind its plan whenever the plan accelerates the base or the arm's
        momentum H_Θ·Θ̇ changes (the reaction turns the base).  Both are fed forward from the plan.
        """
        lim = self.knowledge.limits
        arm_momentum = float(mass[0, 1:] @ rates_d)
        if self.steps == 1:  # the arm may start in motion (scenario joint_rates_deg_s): its first change is real
            self._arm_momentum_prev = float(mass[0, 1:] @ joint_rates)
        lead = 0.0
        if self.uses_wheel:
            accel = (omega0_d - self._omega0_d_prev) / self.dt
            self._base_accel += self.dt / BASE_ACCEL_FILTER_S * (accel - self._base_accel)
            arm_torque = (arm_momentum - self._arm_momentum_prev) / self.dt
            lead = BASE_RATE_TIME_CONSTANT_S * (self._base_accel + arm_torque / mass[0, 0])
        # Remember the plan, not the lead: limit_base_rate's slew limit steps from the planned ω0d.
        self._omega0_d_prev = omega0_d
        self._arm_momentum_prev = arm_momentum
        base = (omega0_d + lead) / lim.base_rate_max if self.uses_wheel else 0.0
        return np.array([base, *(rates_d / np.array(lim.joint_rate_max))]).clip(-1.0, 1.0)

    # --- eq 53 with coordination ---------------------------------------------------------
    def control(self, r: Reading, mass: np.ndarray, omega0_d: float, rates_d: np.ndarray, hold: bool) -> np.ndarray:
        """Torques (as a normalized action) that track ω0d and Θ̇d; the arm yields to the wheel's limits."""
        k = self.knowledge
        lim = k.limits
        if k.control_mode == "rate":
            return self.rate_action(mass, r.joint_rates, omega0_d, rates_d)
        # §3.6: if the base strays from its plan, the arm yields (slows) until the base recovers.
        if self.uses_wheel and self._planned_attitude is not None and not hold:
            att_err = abs(math.degrees(wrap_angle(r.base_attitude - self._planned_attitude)))
            rate_err = abs(math.degrees(r.base_rate - self._omega0_d_prev))
            excess = max(att_err / HOLD_BAND_DEG[0], rate_err / HOLD_BAND_DEG[1])
            if excess > 1.0:
                rates_d = rates_d / excess
                self.replans += 1
                self.plan.replans = self.replans
        kd = np.diag(mass)[1:] / JOINT_TIME_CONSTANT_S
        joint_d = r.joint_angles + rates_d * self.dt  # eq 52
        tau_m = JOINT_KP * (joint_d - r.joint_angles) + kd * (rates_d - r.joint_rates)
        tau_m = np.clip(tau_m, -np.array(lim.joint_torque_max), np.array(lim.joint_torque_max))
        if not self.uses_wheel:
            self._planned_attitude = None
            return np.array([0.0, *(tau_m / np.array(lim.joint_torque_max))])

        kd0 = mass[0, 0] / BASE_TIME_CONSTANT_S
        attitude_d = r.base_attitude + omega0_d * self.dt  # eq 41
        # The planned base acceleration is not fed forward: differentiating ω0d, which is built from
        # noisy attitude readings, would inject that noise straight into the wheel.
        alpha_d = 0.0
        q = (r.base_attitude, *r.joint_angles)
        qd = (r.base_rate, *r.joint_rates)
        pd = BASE_KP * (attitude_d - r.base_attitude) + kd0 * (omega0_d - r.base_rate)
        # Feed-forward: the wheel torque that gives the planned base acceleration despite the arm's torques.
        ff_none = self.model.wheel_torque_for_base_acceleration(q, qd, (0.0, 0.0), alpha_d)
        ff_full = self.model.wheel_torque_for_base_acceleration(q, qd, tau_m, alpha_d)
        tau_max = lim.wheel_torque_max
        scale = 1.0
        if abs(pd + ff_full) > tau_max:
            # Largest s in [0, 1] with |pd + ff_none + s·(ff_full − ff_none)| ≤ τ_max: the arm's torque is cut
            # to what the wheel can cancel.
            base, slope = pd + ff_none, ff_full - ff_none
            if abs(base) >= tau_max or slope == 0.0:
                scale = 0.0
            else:
                bound = math.copysign(tau_max, slope)
                scale = float(np.clip((bound - base) / slope, 0.0, 1.0))
        tau_m = tau_m * scale
        tau_b = pd + ff_none + scale * (ff_full - ff_none)
        self._omega0_d_prev = omega0_d
        self._planned_attitude = attitude_d
        return np.array([np.clip(tau_b / tau_max, -1.0, 1.0), *(tau_m / np.array(lim.joint_torque_max))])


class CPCPolicy(CapturePolicy):
    """The paper's coordinated planning and control.

    ``joint_limit_guard`` (default on) is our addition for joint limits, which the paper's eq 36 does
    not see: when its Cartesian line would drive the arm away from Θ_bst in joint space (the long way
    round, into a ±170° limit), the arm moves straight to Θ_bst in joint space instead.
    ``avoid_arm_in_path`` (default on), also ours: chord points whose capture configuration puts
    link 1 or link 2 across the target's incoming path are dropped (the target would hit the arm
    first); if every point is dropped, the paper's choice stands.
    """

    name = "cpc"

    def __init__(
        self, knowledge: RobotKnowledge, joint_limit_guard: bool = True, avoid_arm_in_path: bool = True
    ) -> None:
        self.joint_limit_guard = joint_limit_guard
        self.avoid_arm_in_path = avoid_arm_in_path
        super().__init__(knowledge)

    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        return planning.rendezvous_attitude(p, v)[0]

    def capture_target(self, r, p, v, attitude):
        lim = self.knowledge.limits
        elbow = 1.0 if r.joint_angles[1] >= 0 else -1.0
        args = (self.vm, attitude, p, v, elbow, lim.joint_angle_min, lim.joint_angle_max)
        prefer = self.plan.capture_configuration if self.plan.capture_configuration is not None else r.joint_angles
        speed = float(np.linalg.norm(v))
        direction = v / speed if speed > 0 else v
        params = self.knowledge.params
        clearance = self.knowledge.target_radius + params.link_radius + ARM_CLEARANCE_MARGIN_M

        def clear_of_path(t1: np.ndarray, t2: np.ndarray, s: np.ndarray) -> np.ndarray:
            return planning.arm_clears_path(
                self.model, attitude, t1, t2, s, p, direction, clearance, params.gripper_length, PATH_SAMPLE_M
            )

        admissible = clear_of_path if self.avoid_arm_in_path else None
        first = planning.best_capture_configuration(*args, prefer=prefer, admissible=admissible)
        if first is None and admissible is not None:
            first = planning.best_capture_configuration(*args, prefer=prefer)  # nothing clear: best effort
            admissible = None
        if first is None:
            return None
        # Keep only chord points the arm can reach in time (travel time with margin); if none, the best effort.
        earliest = self.earliest_capture_time(r, first[0], attitude)
        timed = planning.best_capture_configuration(*args, earliest_s=earliest, prefer=prefer, admissible=admissible)
        return timed if timed is not None else first


class AttitudeHoldPolicy(CapturePolicy):
    """Wheel holds the initial attitude; resolved-rate arm control in that fixed CWS."""

    name = "attitude-hold"

    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        return self.initial_attitude

    def capture_target(self, r, p, v, attitude):
        lim = self.knowledge.limits
        elbow = 1.0 if r.joint_angles[1] >= 0 else -1.0
        prefer = self.plan.capture_configuration if self.plan.capture_configuration is not None else r.joint_angles
        return planning.best_capture_configuration(
            self.vm, attitude, p, v, elbow, lim.joint_angle_min, lim.joint_angle_max, prefer=prefer
        )


class GJMPolicy(CapturePolicy):
    """Free-floating resolved motion rate control with the generalized Jacobian (wheel idle)."""

    name = "gjm"
    uses_wheel = False
    JG_DAMPING = 0.05  # m: damped least squares on J_g near singularity

    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        return None

    def capture_target(self, r, p, v, attitude):
        # Aim inside the GWS, reachable whatever the base turns to; else at the path's closest point to the CoM.
        speed = float(np.linalg.norm(v))
        if speed < 1e-9:
            return None
        d = v / speed
        chord = planning.line_chord(p, d, (0.0, 0.0), self.vm.gws_radius)
        s = 0.5 * (chord[0] + chord[1]) if chord is not None else -float(p @ d)
        s = max(s, 0.0)
        point = p + d * s
        return np.array(r.joint_angles), point, 0.0, s / speed, 1

    def plan_joint_rates(self, r: Reading, v_ed: np.ndarray, omega0_d: float) -> np.ndarray:
        j_g, _ = self.model.generalized_jacobian((r.base_attitude, *r.joint_angles))
        lam2 = self.JG_DAMPING**2
        return j_g.T @ np.linalg.solve(j_g @ j_g.T + lam2 * np.eye(2), v_ed)
