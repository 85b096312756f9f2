"""Shared machinery of the scripted capture policies: estimation, planning and PD control (paper §3).

:class:`CapturePolicy` runs one decision of the paper's loop (steps 2–8 of
§3): a Kalman filter predicts the target's line, the variant picks a base
attitude and a capture point (:meth:`~CapturePolicy.attitude_goal`,
:meth:`~CapturePolicy.capture_target`), eqs 35–52 plan ω0d and Θ̇d, and eq 53
with §3.6's coordination turns them into torques (or, in rate mode, into rate
commands).  Its class attributes switch our additions to the paper's method
on or off; :mod:`baselines.cpc` gives each one a keyword of ``make_policy``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from spacecapture_env.estimation import TargetKalmanFilter
from spacecapture_env.kinematics import wrap_angle
from spacecapture_env.robot import BASE_RATE_TIME_CONSTANT_S

from . import clearance, kernels, planning
from .planning import Plan
from .policy_base import Policy
from .robot_model import Reading, RobotKnowledge, decode

WARMUP_STEPS = 10  # camera frames fused before the first plan (0.5 s at 20 Hz)
VELOCITY_SIGMA_TO_PLAN = 0.005  # m/s: plan only once the filter knows the target's velocity this well
HOLD_BAND_DEG = (3.0, 1.0)  # §3.6 bounds on base attitude (deg) and rate (deg/s) error before the arm yields
JOINT_RATE_MARGIN = 0.9  # plan joint rates within 90 % of the motors' speed limits
JOINT_TIME_CONSTANT_S = 0.5  # joint rate loops: k_d = (joint inertia)/0.5 s
BASE_TIME_CONSTANT_S = 2.0  # base rate loop: k_d0 = (locked base inertia)/2 s
JOINT_KP = 5.0  # N·m/rad, eq 53's k_p: small, the loop is rate-driven (Θd is one period ahead)
BASE_KP = 2.0  # N·m/rad, eq 53's k_p0
APPROACH_SWITCH_RAD = math.radians(10.0)  # arrive_early hands the arm over to eq 36 this close to Θ_bst
EARLY_TURN_TIME_S = 5.0  # arrive_early: the base closes its attitude error with this time constant (not t_left)
MOTION_TIME_MARGIN = 1.5  # a chord point is feasible if the target reaches it after 1.5× the arm's travel time
NO_POINT_T_LEFT_S = 10.0 * planning.T_LEFT_FLOOR_S  # eq 39's t_left while no capture point is feasible yet
TERMINAL_INTEGRAL_S = 4.0  # terminal_integral: the tracker's integral time (v_ed += ∫gap dt / this)
TERMINAL_INTEGRAL_BAND_M = 0.03  # terminal_integral: the gap is integrated only this near the target
HORIZON_S = 300.0  # how far ahead the predicted line is classified
CLASSIFY_STEP_S = 1.0
_CLASSIFY_TIMES = np.arange(0.0, HORIZON_S, CLASSIFY_STEP_S)  # k·CLASSIFY_STEP_S, k = 0 … _CLASSIFY_SAMPLES − 1
_CLASSIFY_SAMPLES = len(_CLASSIFY_TIMES)

# Rate mode: the planned base acceleration fed forward is ω0d's step-to-step change low-passed over this
# time (the env's own base-loop time constant): raw, it carries the attitude readings' noise times 1/dt.
BASE_ACCEL_FILTER_S = BASE_RATE_TIME_CONSTANT_S

CaptureChoice = tuple[np.ndarray, np.ndarray, float, float, int]  # (Θ_bst, p_bst, D, time to p_bst (s), N')


def _wrapped_gap(delta: float) -> float:
    return abs(wrap_angle(delta))


def joint_gap(in_limit: bool) -> Callable[[float], float]:
    """|Δθ| of a joint's travel (rad): the short way round through ±180°, or (``in_limit``) the plain
    difference — the straight path between two configurations inside the ±170° limits."""
    return abs if in_limit else _wrapped_gap


class CapturePolicy(Policy):
    """Shared machinery of the scripted capture policies: estimation, planning, PD control.

    The boolean class attributes below are our additions to the paper's loop (the
    classical baselines keep them as set here; the cpc experts set them per instance).
    """

    name = "capture"
    uses_wheel = True
    joint_limit_guard = False  # the classical baselines plan in Cartesian space only
    wait_for_estimate = True  # plan only once the filter's velocity is known to VELOCITY_SIGMA_TO_PLAN
    tie_to_previous_plan = True  # equally dexterous chord points: keep the one nearest the previous plan
    terminal_tracking = True  # at t_left's floor commit Θ_bst and compensate the base's measured rate
    base_rate_limit = True  # ω0d within what the wheel can store, brake and slew
    arm_momentum_slew = True  # H_Θ·Θ̇d changes no faster than the wheel's torque can absorb
    arm_torque_cut = True  # the arm's torques cut to what the wheel can cancel
    rate_lead = True  # rate mode: ω0d led by the lag of the env's base-rate loop
    tip_first = False  # drop capture points the target reaches past the wrist (cpc's switch)
    arrive_early = False  # far from Θ_bst: joints straight at the rate limit, base on a short time constant
    terminal_integral = False  # integral action in the terminal tracker (cpc's switch)

    def __init__(self, knowledge: RobotKnowledge) -> None:
        super().__init__(knowledge)
        k = knowledge
        self.vm = k.vm
        self.model = k.model
        self.dt = k.decision_period
        self.rate_max = JOINT_RATE_MARGIN * min(k.limits.joint_rate_max)
        self.momentum_max = k.limits.wheel_momentum_max / planning.WHEEL_SAFETY_FACTOR
        self.filter = TargetKalmanFilter(self.dt, k.noise.camera_m, math.radians(k.noise.angle_deg))
        self._joint_torque_limits = tuple(float(t) for t in k.limits.joint_torque_max)  # N·m
        self._joint_rate_max = np.array(k.limits.joint_rate_max)
        # (q, φ_k − φ_l, M(φ), the locked inertia in q) of this decision
        self._dynamics: tuple[tuple[float, ...], np.ndarray, np.ndarray, np.ndarray] | None = None
        self._workspace_radii = (self.vm.gws_radius, self.vm.cws_radius, self.vm.rws_radius)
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
        self._rel_integral = np.zeros(2)  # terminal_integral: ∫ (target − hand) dt near the target (m·s)

    # --- hooks for the variants ---------------------------------------------------------
    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        """Base attitude to capture at (rad), or None for no attitude control."""
        raise NotImplementedError

    def capture_target(self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float) -> CaptureChoice | None:
        """(Θ_bst, p_bst, D, time to p_bst, N') for the variant's workspace, or None."""
        raise NotImplementedError

    def no_capture_point(self, r: Reading, mass: np.ndarray, goal: float | None) -> np.ndarray:
        """No capture point (yet): turn the base if planned, keep the arm still, try again next step."""
        h_theta = mass[0, 1:]
        gain = planning.ramp_gain(self.t - WARMUP_STEPS * self.dt)
        omega0_d = planning.base_rate(goal, r.base_attitude, NO_POINT_T_LEFT_S, gain) if goal is not None else 0.0
        self._attitude_error = None if goal is None else wrap_angle(goal - r.base_attitude)
        if self.base_rate_limit:
            omega0_d = self.limit_base_rate(omega0_d, mass[0, 0], h_theta)
        self._set_plan(goal, None, None, None, None, 0)
        return self.control(r, mass, omega0_d, np.zeros(2), hold=goal is None)

    def plan_joint_rates(self, r: Reading, v_ed: np.ndarray, omega0_d: float) -> np.ndarray:
        return planning.joint_rates(self.vm, r.base_attitude, r.joint_angles, v_ed, omega0_d)

    def preferred_configuration(self, r: Reading) -> np.ndarray | None:
        """What ties break toward: the previous Θ_bst, else the current Θ (None: the paper's plain argmax)."""
        if not self.tie_to_previous_plan:
            return None
        return self.plan.capture_configuration if self.plan.capture_configuration is not None else r.joint_angles

    # --- one decision ----------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        k = self.knowledge
        r = decode(obs, self.vm, k.limits.wheel_momentum_max)
        if self.initial_attitude is None:
            self.initial_attitude = r.base_attitude
        self.filter.update(r.target_position)
        self.steps += 1
        self.t += self.dt
        q = (r.base_attitude, *r.joint_angles.tolist())
        mass = self.relative_mass_matrix(q)
        h_theta = mass[0, 1:]
        unsure = self.wait_for_estimate and self.filter.velocity_sigma > VELOCITY_SIGMA_TO_PLAN
        if self.filter.updates < WARMUP_STEPS or unsure:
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
        if best is None:
            return self.no_capture_point(r, mass, goal)
        gain = planning.ramp_gain(self.t - WARMUP_STEPS * self.dt)

        config, point, dexterity, time_to_point, feasible = best
        # eq 35, floored: once the target is at or past p_bst the law becomes a tracker with a 2 s time constant.
        # With terminal tracking the arm then stays on the target rather than re-planning to a later chord point.
        if self.terminal_tracking and (self.terminal or time_to_point <= planning.T_LEFT_FLOOR_S):
            self.terminal = True
            time_to_point = 0.0
        t_left = max(time_to_point, planning.T_LEFT_FLOOR_S)
        if self.terminal and self.plan.capture_configuration is not None:
            self.plan.t_left = t_left  # the committed Θ_bst stays on record while the arm tracks the target
        else:
            self._set_plan(goal, config, point, dexterity, t_left, feasible)
        rel = p - r.end_effector
        v_ed = planning.end_effector_velocity(rel, v, t_left, gain)
        if self.terminal_integral and self.terminal:
            # PI tracker: the hand's persistent velocity deficit (joint-loop lag, the filter's lag on a turning
            # target) leaves the 2 s tracker T·δ short of the target; the integral of the gap, taken once the
            # hand is within TERMINAL_INTEGRAL_BAND_M, removes it.
            if math.sqrt(float(rel @ rel)) < TERMINAL_INTEGRAL_BAND_M:
                self._rel_integral = self._rel_integral + rel * self.dt
            v_ed = v_ed + gain * self._rel_integral / TERMINAL_INTEGRAL_S
        turn_time = min(t_left, EARLY_TURN_TIME_S) if self.arrive_early else t_left
        omega0_d = planning.base_rate(goal, r.base_attitude, turn_time, gain) if goal is not None else 0.0
        self._attitude_error = None if goal is None else wrap_angle(goal - r.base_attitude)
        if self.base_rate_limit:
            omega0_d = self.limit_base_rate(omega0_d, mass[0, 0], h_theta)
        # While tracking (terminal phase) the arm compensates the base's measured rate, not its plan:
        # what moves the hand off the target then is the base's actual motion.
        rates = self.plan_joint_rates(r, v_ed, r.base_rate if self.terminal else omega0_d)
        if self.joint_limit_guard and not self.terminal and float(rates @ (config - r.joint_angles)) < 0.0:
            # eq 36's straight line would take the arm the long way round, through a ±170° joint limit
            # (its inverse kinematics wraps through ±180°): move in joint space toward Θ_bst instead —
            # the straight joint path between two in-limit configurations stays within the limits.
            rates = gain * (config - r.joint_angles) / t_left
        if self.arrive_early and not self.terminal:
            error = config - r.joint_angles  # unwrapped: the straight joint path stays inside ±170°
            largest = max(abs(e) for e in error.tolist())  # = np.max(np.abs(error)), fewer calls
            if largest > APPROACH_SWITCH_RAD:
                rates = gain * self.rate_max * error / largest  # both joints arrive together, as soon as they can
        rates = planning.limit_joint_rates(rates, self.rate_max, h_theta, self.momentum_max)  # eqs 47–51
        if self.arm_momentum_slew:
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
        omega0_d = float(min(max(omega0_d, -top), top))
        step = accel * self.dt
        return float(min(max(omega0_d, self._omega0_d_prev - step), self._omega0_d_prev + step))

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
        """Case A–D of the predicted line against the workspaces at ``attitude`` (rad) (paper Fig. 3).

        The line is sampled every ``CLASSIFY_STEP_S`` over ``HORIZON_S``.  Each workspace test is
        decided from the few samples nearest the line's closest approach (the distance is convex
        along the line); only a sample within 1e-9 m of a workspace's edge sends it to the full test.
        """
        p0, p1, v0, v1 = float(p[0]), float(p[1]), float(v[0]), float(v[1])
        gws, cws, rws = self._workspace_radii
        inside = clearance.samples_within_circle(p0, p1, v0, v1, 0.0, 0.0, gws, _CLASSIFY_SAMPLES, CLASSIFY_STEP_S)
        if inside is None:
            return self._classify_all_samples(p, v, attitude)
        if inside:
            return "A"
        b0 = self.vm.b0_hat
        c0, c1 = b0 * math.cos(attitude), b0 * math.sin(attitude)
        inside = clearance.samples_within_circle(p0, p1, v0, v1, c0, c1, cws, _CLASSIFY_SAMPLES, CLASSIFY_STEP_S)
        if inside is None:
            return self._classify_all_samples(p, v, attitude)
        if inside:
            return "B"
        inside = clearance.samples_within_circle(p0, p1, v0, v1, 0.0, 0.0, rws, _CLASSIFY_SAMPLES, CLASSIFY_STEP_S)
        if inside is None:
            return self._classify_all_samples(p, v, attitude)
        return "C" if inside else "D"

    def _classify_all_samples(self, p: np.ndarray, v: np.ndarray, attitude: float) -> str:
        return self.vm.classify_points(p[None, :] + _CLASSIFY_TIMES[:, None] * v[None, :], attitude)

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

    def earliest_capture_time(
        self, r: Reading, config: np.ndarray | None, attitude: float, in_limit: bool = False
    ) -> float:
        """Seconds the arm needs to get to ``config`` at its planned joint speed (with margin).

        ``in_limit``: along the straight joint path inside the limits, never the short way through ±180°.
        """
        if config is None:
            return 0.0
        gap = joint_gap(in_limit)
        (c1, c2), (a1, a2) = config.tolist(), r.joint_angles.tolist()  # Python floats: the same operations
        return MOTION_TIME_MARGIN * max(gap(c1 - a1), gap(c2 - a2)) / self.rate_max

    def rate_action(
        self, mass: np.ndarray, joint_rates: np.ndarray, omega0_d: float, rates_d: np.ndarray
    ) -> np.ndarray:
        """Rate mode: command the planned Θ̇d, and the planned ω0d led by what the env's base loop lags it by.

        The env's loop τ = H_b·(ω_cmd − ω0)/T knows nothing of the plan or the arm: fed ω0d alone it leaves
        the base T·(α_d + ṁ_arm/H_b) behind its plan whenever the plan accelerates the base or the arm's
        momentum H_Θ·Θ̇ changes (the reaction turns the base).  Both are fed forward from the plan
        (``rate_lead``, our addition; off, the command is ω0d itself).
        """
        lim = self.knowledge.limits
        arm_momentum = float(mass[0, 1:] @ rates_d)
        if self.steps == 1:  # the arm may start in motion (scenario joint_rates_deg_s): its first change is real
            self._arm_momentum_prev = float(mass[0, 1:] @ joint_rates)
        lead = 0.0
        if self.uses_wheel and self.rate_lead:
            accel = (omega0_d - self._omega0_d_prev) / self.dt
            self._base_accel += self.dt / BASE_ACCEL_FILTER_S * (accel - self._base_accel)
            arm_torque = (arm_momentum - self._arm_momentum_prev) / self.dt
            lead = BASE_RATE_TIME_CONSTANT_S * (self._base_accel + arm_torque / mass[0, 0])
        # Remember the plan, not the lead: limit_base_rate's slew limit steps from the planned ω0d.
        self._omega0_d_prev = omega0_d
        self._arm_momentum_prev = arm_momentum
        base = (omega0_d + lead) / lim.base_rate_max if self.uses_wheel else 0.0
        return np.array([base, *(rates_d / self._joint_rate_max)]).clip(-1.0, 1.0)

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
        # Per joint in Python floats: the same operations as on the 2-vectors, without their calls.
        angles, planned, measured = r.joint_angles.tolist(), rates_d.tolist(), r.joint_rates.tolist()
        tau_m = []
        for j, torque_max in enumerate(self._joint_torque_limits):
            kd = float(mass[j + 1, j + 1]) / JOINT_TIME_CONSTANT_S
            joint_d = angles[j] + planned[j] * self.dt  # eq 52
            tau = JOINT_KP * (joint_d - angles[j]) + kd * (planned[j] - measured[j])
            tau_m.append(min(max(tau, -torque_max), torque_max))
        if not self.uses_wheel:
            self._planned_attitude = None
            return np.array([0.0, *(t / m for t, m in zip(tau_m, self._joint_torque_limits, strict=True))])

        kd0 = mass[0, 0] / BASE_TIME_CONSTANT_S
        attitude_d = r.base_attitude + omega0_d * self.dt  # eq 41
        # The planned base acceleration is not fed forward: differentiating ω0d, which is built from
        # noisy attitude readings, would inject that noise straight into the wheel.
        alpha_d = 0.0
        q = (r.base_attitude, *r.joint_angles)
        qd = (r.base_rate, *r.joint_rates)
        pd = BASE_KP * (attitude_d - r.base_attitude) + kd0 * (omega0_d - r.base_rate)
        # Feed-forward (§3.6): the wheel torque that gives the planned base acceleration despite the arm's torques.
        ff_none, ff_full = self.wheel_torques_for_base_acceleration(q, qd, ((0.0, 0.0), tau_m), alpha_d)
        tau_max = lim.wheel_torque_max
        scale = 1.0
        if self.arm_torque_cut and abs(pd + ff_full) > tau_max:
            # Largest s in [0, 1] with |pd + ff_none + s·(ff_full − ff_none)| ≤ τ_max: the arm's torque is cut
            # to what the wheel can cancel.
            base, slope = pd + ff_none, ff_full - ff_none
            if abs(base) >= tau_max or slope == 0.0:
                scale = 0.0
            else:
                bound = math.copysign(tau_max, slope)
                scale = min(max((bound - base) / slope, 0.0), 1.0)
        tau_m = [t * scale for t in tau_m]
        tau_b = pd + ff_none + scale * (ff_full - ff_none)
        self._omega0_d_prev = omega0_d
        self._planned_attitude = attitude_d
        arm = (t / m for t, m in zip(tau_m, self._joint_torque_limits, strict=True))
        return np.array([min(max(tau_b / tau_max, -1.0), 1.0), *arm])

    # --- the model's dynamics, once per decision ---------------------------------------------
    def relative_mass_matrix(self, q: tuple[float, float, float]) -> np.ndarray:
        """The model's ``relative_mass_matrix(q)``, keeping φ_k − φ_l and M(φ) for this decision's feed-forward.

        Compiled (:func:`baselines.kernels.mass_matrices`): the model's matrices to rounding.
        """
        model = self.model
        relative, mm, diff = kernels.mass_matrices(
            model.coupling, model.body_inertias, model.rotor_inertia, float(q[0]), float(q[1]), float(q[2])
        )
        self._dynamics = (tuple(q), diff, mm, relative)
        return relative

    def decision_mass_matrix(self, q: tuple[float, ...]) -> np.ndarray:
        """:meth:`relative_mass_matrix` at ``q``, taken from this decision's cache when it was computed there."""
        if self._dynamics is not None and self._dynamics[0] == tuple(q):
            return self._dynamics[3]
        return self.relative_mass_matrix(q)

    def wheel_torques_for_base_acceleration(
        self,
        q: tuple[float, ...],
        qd: tuple[float, ...],
        joint_torques: tuple[tuple[float, float] | np.ndarray, ...],
        base_acceleration: float,
    ) -> list[float]:
        """The model's ``wheel_torque_for_base_acceleration`` for each of ``joint_torques`` (one compiled call)."""
        if self._dynamics is None or self._dynamics[0] != tuple(q):
            self.relative_mass_matrix(q)
        _, diff, mm, _ = self._dynamics
        w0, w1, w2 = (float(w) for w in qd)
        rates = np.array([w0, w0 + w1, w0 + w1 + w2])  # φ̇ = R q̇
        torques = np.array([[float(t) for t in tau] for tau in joint_torques])
        return kernels.wheel_torques(self.model.coupling, diff, mm, rates, torques, float(base_acceleration)).tolist()
