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

from . import chord, clearance, compiled_choice, compiled_decision, decision_kernels, kernels, planning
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
    # m: None, Θ̇d from the virtual manipulator (eqs 42–46); a length λ, gjm's damped generalized-Jacobian solve
    JG_DAMPING: float | None = None
    # The compiled decision's kind (baselines.compiled_decision: HOLD_ATTITUDE, RENDEZVOUS, GWS_AIM) for a
    # variant whose attitude goal and capture point it has; None: the Python decision only.
    compiled_law: int | None = None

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
        self._torque_limits = np.array([*self._joint_torque_limits, k.limits.wheel_torque_max])  # N·m
        self._control_gains = np.array([JOINT_KP, JOINT_TIME_CONSTANT_S, BASE_KP, BASE_TIME_CONSTANT_S, self.dt])
        self._joint_rate_max = np.array(k.limits.joint_rate_max)
        # (q, φ_k − φ_l, M(φ), the locked inertia in q) of this decision
        self._dynamics: tuple[tuple[float, ...], np.ndarray, np.ndarray, np.ndarray] | None = None
        self._workspace_radii = (self.vm.gws_radius, self.vm.cws_radius, self.vm.rws_radius)
        lim = k.limits
        self._wheel_torque = lim.wheel_torque_max / planning.WHEEL_SAFETY_FACTOR  # N·m, the planner's share
        # rad/s: the most a rate action can ask for (plan the arm for what the base does); torque mode: none
        self._base_rate_top = lim.base_rate_max if k.control_mode == "rate" else math.inf
        constants = {
            "decision_period_s": self.dt,
            "joint_rate_max": self.rate_max,
            "momentum_max": self.momentum_max,
            "wheel_torque": self._wheel_torque,
            "base_rate_top": self._base_rate_top,
            "terminal_integral_band_m": TERMINAL_INTEGRAL_BAND_M,
            "terminal_integral_s": TERMINAL_INTEGRAL_S,
            "early_turn_time_s": EARLY_TURN_TIME_S,
            "approach_switch_rad": APPROACH_SWITCH_RAD,
            "b0": self.vm.b0_hat,
            "l1": self.vm.L1_hat,
            "l2": self.vm.L2_hat,
            "singularity_band": planning.SINGULARITY_BAND,
            "singularity_damping": planning.SINGULARITY_DAMPING,
            "jg_damping_squared": 0.0 if self.JG_DAMPING is None else self.JG_DAMPING**2,
        }
        self._plan_constants = np.array([float(constants[key]) for key in decision_kernels.CONSTANTS])
        switches = {
            "terminal": False,  # set every decision
            "terminal_integral": self.terminal_integral,
            "arrive_early": self.arrive_early,
            "base_rate_limit": self.base_rate_limit,
            "joint_limit_guard": self.joint_limit_guard,
            "arm_momentum_slew": self.arm_momentum_slew,
            "generalized_jacobian": self.JG_DAMPING is not None,
        }
        self._plan_switches = np.array([bool(switches[key]) for key in decision_kernels.SWITCHES])
        self._plan_memory = np.zeros(5)  # plan_rates' memory, filled from the attributes below each decision
        self._plan_config = np.full(2, math.nan)  # the compiled decision's copy of the previous Θ_bst
        (t1_min, t2_min), (t1_max, t2_max) = lim.joint_angle_min, lim.joint_angle_max
        self._decision_flags, self._decision_numbers = compiled_decision.pack(
            flags={
                "wait_for_estimate": self.wait_for_estimate,
                "tie_to_previous_plan": self.tie_to_previous_plan,
                "terminal_tracking": self.terminal_tracking,
                "uses_wheel": self.uses_wheel,
                "arm_torque_cut": self.arm_torque_cut,
            },
            numbers={
                "warmup_steps": WARMUP_STEPS,
                "velocity_sigma_to_plan": VELOCITY_SIGMA_TO_PLAN,
                "t_left_floor_s": planning.T_LEFT_FLOOR_S,
                "no_point_t_left_s": NO_POINT_T_LEFT_S,
                "ramp_time_s": planning.RAMP_TIME_S,
                "hold_band_attitude_deg": HOLD_BAND_DEG[0],
                "hold_band_rate_deg_s": HOLD_BAND_DEG[1],
                "classify_samples": _CLASSIFY_SAMPLES,
                "classify_step_s": CLASSIFY_STEP_S,
                **dict(zip(("gws_radius", "cws_radius", "rws_radius"), self._workspace_radii, strict=True)),
                "joint_1_min": t1_min,
                "joint_1_max": t1_max,
                "joint_2_min": t2_min,
                "joint_2_max": t2_max,
                "chord_points": chord.CHORD_POINTS,
                "chord_shrink": chord.CHORD_SHRINK,
                "tie_band": chord.TIE_BAND,
                "unsure_gap": chord.UNSURE_GAP_REL,
            },
        )
        self._search = compiled_choice.no_search()  # decide's cpc search (CPCPolicy sets its own)
        self._adopted = np.zeros(1)  # where decide's search writes the elbow branch it adopts
        # The compiled decision serves torque mode only (rate mode's action is rate_action's, in Python).
        self.compiled_kind = self.compiled_decision_kind() if k.control_mode == "torque" else None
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
        self._state: tuple[Reading, np.ndarray] | None = None  # this decision's reading as [θ0, ω0, Θ, Θ̇]

    # --- hooks for the variants ---------------------------------------------------------
    def compiled_decision_kind(self) -> int | None:
        """The kind of :func:`baselines.compiled_decision.decide` this instance's switches fit (None: none)."""
        return self.compiled_law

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
        if self.compiled_kind is not None:
            action = compiled_decision.fast_act(self, r, mass)
            if action is not None:
                return action  # else a question only the Python decision below can call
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
        return self.plan_to_capture(r, mass, goal, best)

    def plan_to_capture(self, r: Reading, mass: np.ndarray, goal: float | None, best: CaptureChoice) -> np.ndarray:
        """The decision's rest once it has a capture point ``best``: t_left (eq 35), the plan and the torques."""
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
        # eqs 36–52 (v_ed, ω0d, Θ̇d within the limits; PI tracking, the joint guard and arrive_early where
        # switched on): one compiled call, then eq 53's.
        switches = self._plan_switches
        switches[0] = self.terminal
        memory = self.plan_memory()
        c1, c2 = config.tolist()
        omega0_d, error, rate_1, rate_2 = decision_kernels.plan_rates(
            self._state_array(r), r.end_effector, self.filter.x, mass, math.nan if goal is None else float(goal),
            c1, c2, t_left, gain, memory, switches, self._plan_constants,
        )  # fmt: skip
        self._rel_integral = memory[0:2].copy()
        self._rates_prev = memory[2:4].copy()
        self._attitude_error = None if goal is None else error
        return self.control(r, mass, omega0_d, np.array([rate_1, rate_2]), hold=False)

    def limit_base_rate(self, omega0_d: float, h_base: float, h_theta: np.ndarray) -> float:
        """Keep ω0d within what the wheel can store and change per step (with eq 48's safety factor).

        Our addition: the paper bounds the arm's momentum by the wheel's capacity (eq 48); the same
        wheel also bounds the base's planned momentum and, through its torque, how fast either changes.
        """
        error = math.nan if self._attitude_error is None else self._attitude_error
        return decision_kernels.limited_base_rate(
            float(omega0_d), float(h_base), self._wheel_torque, self.momentum_max, self._base_rate_top, error,
            float(self._omega0_d_prev), self.dt,
        )  # fmt: skip

    def limit_arm_momentum_change(self, rates: np.ndarray, h_theta: np.ndarray) -> np.ndarray:
        """Scale Θ̇d so the arm's momentum H_Θ·Θ̇ changes no faster than the wheel can absorb (our addition)."""
        (r1, r2), (p1, p2), (h1, h2) = rates.tolist(), self._rates_prev.tolist(), h_theta.tolist()
        step = self._wheel_torque * self.dt  # N·m·s: what the wheel absorbs in one step
        rates = np.array(decision_kernels.slewed_rates(r1, r2, p1, p2, h1, h2, step))
        self._rates_prev = rates.copy()
        return rates

    def classify(self, p: np.ndarray, v: np.ndarray, attitude: float) -> str:
        """Case A–D of the predicted line against the workspaces at ``attitude`` (rad) (paper Fig. 3).

        The line is sampled every ``CLASSIFY_STEP_S`` over ``HORIZON_S``.  Each workspace test is
        decided from the few samples nearest the line's closest approach (the distance is convex
        along the line); only a sample within 1e-9 m of a workspace's edge sends it to the full test.
        """
        (p0, p1), (v0, v1) = p.tolist(), v.tolist()
        case = clearance.capture_case(
            p0, p1, v0, v1, float(attitude), self.vm.b0_hat, self._workspace_radii, _CLASSIFY_SAMPLES, CLASSIFY_STEP_S
        )
        return self._classify_all_samples(p, v, attitude) if case == kernels.UNSURE else clearance.CASES[case]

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
        if self.knowledge.control_mode == "rate":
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
        # eqs 52, 41 and 53 with the feed-forward and the torque cut: one compiled call.
        state = self._state_array(r)
        q = (r.base_attitude, float(state[2]), float(state[3]))
        if self._dynamics is None or self._dynamics[0] != q:
            self.relative_mass_matrix(q)
        _, diff, mm, _ = self._dynamics
        action, attitude_d = decision_kernels.torque_action(
            mass, mm, diff, self.model.coupling, state, np.asarray(rates_d, dtype=np.float64), float(omega0_d),
            self._control_gains, self._torque_limits, self.uses_wheel, self.arm_torque_cut,
        )  # fmt: skip
        if self.uses_wheel:
            self._omega0_d_prev = omega0_d
            self._planned_attitude = attitude_d
        else:
            self._planned_attitude = None
        return action

    def plan_memory(self) -> np.ndarray:
        """plan_rates' memory filled from this policy's state: [∫gap (2), previous Θ̇d (2), previous ω0d]."""
        memory = self._plan_memory
        memory[0], memory[1] = self._rel_integral.tolist()
        memory[2], memory[3] = self._rates_prev.tolist()
        memory[4] = self._omega0_d_prev
        return memory

    def _state_array(self, r: Reading) -> np.ndarray:
        """[θ0, ω0, θ1, θ2, θ̇1, θ̇2] of ``r``, built once per reading."""
        if r.values is not None:
            return r.values[:6]  # decode's own array leads with them
        if self._state is None or self._state[0] is not r:
            (a1, a2), (w1, w2) = r.joint_angles.tolist(), r.joint_rates.tolist()
            self._state = (r, np.array([r.base_attitude, r.base_rate, a1, a2, w1, w2]))
        return self._state[1]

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
