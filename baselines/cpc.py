"""The coordinated planning and control expert (Xu et al., 2009, §3): as published, and with our additions.

* ``"cpc-paper"`` — the method exactly as §3 gives it, errata corrected
  (eqs 46 and 50), nothing added: Kalman prediction of the target line, the
  optimal rendezvous attitude θ0_bst (eq 28), the best capture configuration
  Θ_bst over N = 100 chord points by dexterity alone (eqs 29–34), end-effector
  and base-rate planning with the smooth ramp (eqs 35–41), damped-reciprocal
  joint rates within the joint-rate and arm-momentum limits (eqs 42–52), PD
  control with the feed-forward of the arm's reaction on the base and the arm
  yielding when the base leaves its bounds (eq 53, §3.6).  Where the paper is
  silent and a choice cannot be avoided, it takes the plainest one: eq 35's
  t_left has a floor (it divides), the arm stays on its current elbow branch,
  and while no chord point is feasible the base turns and the arm waits.
* ``"cpc"`` — the same with every addition of :data:`ADDITIONS` on (each can be switched off).

Each addition is a keyword of ``make_policy`` (``make_policy("cpc", env,
avoid_arm_in_path=False)``; ``make_policy("cpc-paper", env, terminal_tracking=True)``).
In rate mode both command Θ̇d and ω0d (within the ±base_rate_max a rate action reaches).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from spacecapture_env.kinematics import wrap_angle

from . import admissibility, chord, compiled_choice, compiled_decision, contact, planning
from . import clearance as clearance_module
from .capture import MOTION_TIME_MARGIN, NO_POINT_T_LEFT_S, WARMUP_STEPS, CaptureChoice, CapturePolicy, joint_gap
from .robot_model import Reading, RobotKnowledge

ARM_CLEARANCE_MARGIN_M = 0.05  # beyond target radius + link radius
# tip_first: the wrist's margin beyond contact.  On the paper's case Θ_bst's wrist passes 0.12–0.13 m from the
# path's last stretch (captured 20/20); on Case A episodes that end with the target sliding along link 2 it
# passes 0.072–0.087 m (contact at 0.09): 0.02 m keeps the one and drops the others.
TIP_FIRST_MARGIN_M = 0.02
PATH_SAMPLE_M = 0.05  # spacing of the incoming-path samples tested against the arm
EVADE_GRID_RAD = np.radians(15.0)  # joint grid searched for the configuration farthest from the path
EVADE_TIME_S = 10.0  # the arm heads for that configuration with this time constant (joint rates then limited)
EVADE_HORIZON_S = 120.0  # how far ahead along the path the evading arm keeps clear
EVADE_REFRESH_S = 2.0  # the evasion configuration is searched again this often (the search is costly)
Admissible = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (θ1, θ2, s) → mask of kept points

# Our additions to the paper's method: keyword → what it does.  Each one is a switch of "cpc" and "cpc-paper".
ADDITIONS: dict[str, str] = {
    "wait_for_estimate": "plan only once the filter knows the target's velocity to 5 mm/s (1σ)",
    "tie_to_previous_plan": "equally dexterous chord points (D depends on θ2 alone) tie toward the previous Θ_bst",
    "reach_in_time": "chord points the arm cannot reach before the target does (travel time × 1.5) are dropped",
    "avoid_arm_in_path": "chord points whose arm lies across the target's incoming path are dropped",
    "tip_first": "chord points whose last stretch of path (within clearance + gripper length) passes the wrist, "
    "so the target would meet link 2 before the gripper, are dropped",
    "collision_aware": "capture points the target reaches only after touching the base or the moving arm are "
    "dropped; with none left the arm moves out of the path (plan.mode 'evade')",
    "arrive_early": "while Θ is far from Θ_bst, move straight in joint space at the joint-rate limit, and turn the "
    "base within a few seconds' time constant: arrive early and wait, instead of eqs 36/39's timed approach",
    "joint_limit_guard": "move in joint space when eq 36's line would drive the arm the long way into a joint limit",
    "terminal_tracking": "at t_left's 2 s floor commit Θ_bst and compensate the base's measured, not planned, rate",
    "base_rate_limit": "ω0d within what the wheel can store, brake to rest at θ0_bst, and slew per step",
    "arm_momentum_slew": "the arm's momentum H_Θ·Θ̇d changes no faster than the wheel's torque can absorb",
    "arm_torque_cut": "the arm's torques cut to what the wheel can cancel (feed-forward within the wheel's torque)",
    "rate_lead": "rate mode: ω0d led by the env's base-rate loop lag (planned acceleration and the arm's reaction)",
    "terminal_integral": "the terminal tracker gets integral action on the gap within 3 cm (integral time 4 s), "
    "so that the hand's persistent velocity deficit cannot hold it just outside ε_p",
    "both_elbows": "when the arm's elbow branch has no capture point that is clear and reached in time, the "
    "other branch (θ2 of the other sign, the same dexterity) is searched and taken if it has one",
}
CPC_DEFAULTS: dict[str, bool] = dict.fromkeys(ADDITIONS, True)  # "cpc": every addition
PAPER_DEFAULTS: dict[str, bool] = dict.fromkeys(ADDITIONS, False)  # "cpc-paper": none


def check_additions(policy: str, switches: dict[str, Any]) -> None:
    """``TypeError`` naming an unknown switch (listing the known ones) or a switch that is not a bool."""
    for key, value in switches.items():
        if key not in ADDITIONS:
            raise TypeError(f"{policy!r} has no addition {key!r}; its switches are: {', '.join(ADDITIONS)}")
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{policy!r} switch {key} must be True or False, got {value!r}")


class CPCPolicy(CapturePolicy):
    """The paper's coordinated planning and control with our additions (each a keyword switch).

    ``make_policy("cpc", env, **switches)``: every key of :data:`ADDITIONS` may be given as True
    or False; those not given take :data:`CPC_DEFAULTS`.  ``self.additions`` records the switches.
    """

    name = "cpc"
    defaults: dict[str, bool] = CPC_DEFAULTS

    def __init__(self, knowledge: RobotKnowledge, **switches: bool) -> None:
        check_additions(self.name, switches)
        self.additions: dict[str, bool] = {key: bool(switches.get(key, on)) for key, on in self.defaults.items()}
        for key, on in self.additions.items():
            setattr(self, key, on)
        super().__init__(knowledge)
        self._joint_limits = (knowledge.limits.joint_angle_min, knowledge.limits.joint_angle_max)  # rad, built once
        # W of joint 1, joint 2 and the wrist (Σ_k W[j, k]·u(φ_k)), as the path and tip checks build them
        self._arm_weights = np.array(clearance_module._arm_point_weights(self.model, knowledge.params.gripper_length))
        self._check_templates = self._admissibility_templates()
        # combined_verdicts' ``use``: [tip first, arm path, contact] (a fixed array: the kernels read it)
        self._checks_on = np.array([self.tip_first, self.avoid_arm_in_path, self.collision_aware])
        self._any_check = bool(self._checks_on.any())
        self._line_parts = {sign: chord.line_parts(self.vm, sign, *self._joint_limits) for sign in (1.0, -1.0)}
        if self._any_check or self.reach_in_time:  # capture_target in the compiled decision (else no search)
            _, outline_weights, lengths = contact._outline_weights(self.model, knowledge.params)
            self._search = compiled_choice.search_arguments(
                True, self.reach_in_time, self.collision_aware, self.both_elbows, self._check_templates,
                self._checks_on, self._arm_weights, outline_weights, lengths, clearance_module.EDGE_MARGIN_M,
                MOTION_TIME_MARGIN, self.rate_max, chord.ADMISSIBLE_BLOCK,
            )  # fmt: skip

    def reset(self) -> None:
        super().reset()
        self.evading = False  # this step found no capture point the target reaches before contact
        self._path: tuple[np.ndarray, np.ndarray] | None = None  # predicted (p, v) of the last plan
        self._evasion: np.ndarray | None = None  # Θ the evading arm heads for
        self._evasion_t = -np.inf  # s, when it was searched
        self._elbow: float | None = None  # both_elbows: the branch adopted (None: the arm's current one)

    def compiled_decision_kind(self) -> int | None:
        """With one question of the chord and no admissibility check (as cpc-paper asks) the compiled decision
        finds the capture point by the plain chord search (``RENDEZVOUS``); else by this policy's own search,
        :meth:`capture_target` compiled (``GIVEN_CHOICE``: ``compiled_choice.capture_search``, the Python
        :meth:`capture_target` where it hands back)."""
        checked = self.avoid_arm_in_path or self.tip_first or self.collision_aware
        simple = not (checked or self.reach_in_time or self.both_elbows)
        return compiled_decision.RENDEZVOUS if simple else compiled_decision.GIVEN_CHOICE

    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        return planning.rendezvous_attitude(p, v)[0]  # eqs 27–28

    def capture_target(self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float) -> CaptureChoice | None:
        current = 1.0 if r.joint_angles[1] >= 0 else -1.0
        elbow = self._elbow if self.both_elbows and self._elbow is not None else current
        prefer = self.preferred_configuration(r)
        self._path = (p, v)
        choice, evading, ready = self._branch_choice(r, p, v, attitude, elbow, prefer)
        if self.both_elbows and not ready and not self.terminal:
            # The inverse kinematics has a second solution at every chord point (θ2 of the other sign, the
            # same D): when this branch has no capture point that is clear and reached in time, take the
            # other branch's if it has one (the arm then crosses θ2 = 0 in joint space, with arrive_early).
            # Its travel is timed along the in-limit joint path (through θ2 = 0), never the short way round.
            other, other_evading, other_ready = self._branch_choice(r, p, v, attitude, -elbow, prefer, in_limit=True)
            if other_ready:
                self._elbow = -elbow
                self.evading = other_evading
                return other
        self.evading = evading
        return choice

    def _branch_choice(
        self,
        r: Reading,
        p: np.ndarray,
        v: np.ndarray,
        attitude: float,
        elbow: float,
        prefer: np.ndarray | None,
        in_limit: bool = False,
    ) -> tuple[CaptureChoice | None, bool, bool]:
        """(choice, evading, ready) on the elbow branch ``elbow``: ready when the choice is clear and in time.

        ``in_limit``: the arm's travel is timed along the in-limit joint path (:func:`joint_gap`).  One
        compiled call (:func:`baselines.compiled_choice.branch_choice`); where it hands the branch back,
        :meth:`ranked_branch_choice` answers.
        """
        args = (self.vm, attitude, p, v, elbow, *self._joint_limits)
        if not self._any_check and not self.reach_in_time:  # one question of the chord: compiled whole
            answer = planning.best_capture_configuration(*args, prefer=prefer)
            return answer, False, answer is not None
        has_prefer = prefer is not None
        p1, p2 = (float(prefer[0]), float(prefer[1])) if has_prefer else (0.0, 0.0)
        j0, j1 = r.joint_angles.tolist()
        line = chord.on_line(self._line_parts[elbow], attitude, p, v)
        checks = tuple(self.check_arguments(r, p, v, attitude, in_limit))  # a tuple: numba types it faster
        status, ready, t1, t2, x, y, dexterity, time_to_point, feasible = compiled_choice.branch_choice(
            line, checks, self.reach_in_time, self.collision_aware, has_prefer, p1, p2, j0, j1, MOTION_TIME_MARGIN,
            self.rate_max, chord.TIE_BAND, chord.UNSURE_GAP_REL, chord.ADMISSIBLE_BLOCK,
        )  # fmt: skip
        if status == compiled_choice.CHOSEN:
            return (np.array([t1, t2]), np.array([x, y]), dexterity, time_to_point, feasible), False, ready
        if status == compiled_choice.HANDED_BACK:
            return self.ranked_branch_choice(r, p, v, attitude, elbow, prefer, in_limit)
        return None, status == compiled_choice.EVADE, False

    def ranked_branch_choice(
        self,
        r: Reading,
        p: np.ndarray,
        v: np.ndarray,
        attitude: float,
        elbow: float,
        prefer: np.ndarray | None,
        in_limit: bool = False,
    ) -> tuple[CaptureChoice | None, bool, bool]:
        """:meth:`_branch_choice` by the chord grid's ranked search and the admissibility memo (its reference)."""
        args = (self.vm, attitude, p, v, elbow, *self._joint_limits)
        admissible = self.admissibility(r, p, v, attitude, in_limit)
        # One chord grid (inverse kinematics, D) per decision; every question below is asked of it, and
        # each point's admissibility is computed at most once.
        candidates = chord.chord_candidates(*args)
        if candidates is None:
            return None, False, False
        memo = None if admissible is None else candidates.memo(admissible)
        first = candidates.best(prefer=prefer, admissible=memo)
        clear = first is not None
        if first is None and memo is not None:
            first = candidates.best(prefer=prefer)  # nothing clear: best effort
            memo = None
            if first is not None and self.collision_aware:
                return None, True, False  # the target would touch the robot before any capture point: clear its path
        if first is None or not self.reach_in_time:
            return first, False, clear
        # Keep only chord points the arm can reach in time (travel time with margin); if none, the best effort.
        earliest = self.earliest_capture_time(r, first[0], attitude, in_limit)
        timed = candidates.best(earliest, prefer=prefer, admissible=memo)
        return (timed, False, clear) if timed is not None else (first, False, False)

    def admissibility(
        self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float, in_limit: bool = False
    ) -> Admissible | None:
        """The AND of the switched-on checks (tip first, arm clear of the path, reached before contact), asked
        in one compiled call (:class:`baselines.admissibility.CombinedCheck`); None when none is on.

        Its verdicts are those of :meth:`plain_admissibility`'s closures, which it asks where a kernel
        hands a batch back.
        """
        if not self._any_check:
            return None
        checks = self.check_arguments(r, p, v, attitude, in_limit)
        return admissibility.CombinedCheck(checks, lambda: self.plain_admissibility(r, p, v, attitude, in_limit))

    def check_arguments(
        self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float, in_limit: bool = False
    ) -> admissibility.CheckArguments:
        """What :func:`baselines.admissibility.combined_verdicts` asks of this question set (its ``use``: the
        switched-on checks, maybe none)."""
        (p_x, p_y), (v_x, v_y), (j0, j1) = p.tolist(), v.tolist(), r.joint_angles.tolist()
        tip, path, contact_values = admissibility.question_parameters(
            *self._check_templates, p_x, p_y, v_x, v_y, float(attitude), float(r.base_attitude), j0, j1
        )
        _, outline_weights, lengths = contact._outline_weights(self.model, self.knowledge.params)
        return admissibility.CheckArguments(
            self._checks_on, tip, path, self._arm_weights, contact_values, outline_weights, lengths, bool(in_limit),
            clearance_module.EDGE_MARGIN_M,
        )  # fmt: skip

    def _admissibility_templates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The checks' parameters that do not change between decisions; :meth:`admissibility` fills in the rest."""
        params, k = self.knowledge.params, self.knowledge
        contact_m = k.target_radius + params.link_radius  # target centre to link axis at contact
        clearance = k.target_radius + params.link_radius + ARM_CLEARANCE_MARGIN_M
        w20, w21, w22 = self._arm_weights[2]
        reach, _, _ = contact._outline_weights(self.model, params)
        later = 0.0  # filled in per question set
        tip = admissibility.pack(admissibility.TIP, {
            "w20": w20, "w21": w21, "w22": w22, "attitude": later, "start_x": later, "start_y": later, "d_x": later,
            "d_y": later, "clearance": contact_m + TIP_FIRST_MARGIN_M,
            "stretch_m": contact_m + ARM_CLEARANCE_MARGIN_M + params.gripper_length,
        })  # fmt: skip
        path = admissibility.pack(admissibility.PATH, {
            "a0": later, "start_s": later, "start_h": later, "clearance": clearance,
            "gripper_length": params.gripper_length, "sample_m": PATH_SAMPLE_M,
        })  # fmt: skip
        contact_values = admissibility.pack(admissibility.CONTACT, {
            "speed": later, "v_x": later, "v_y": later, "start_x": later, "start_y": later, "attitude_now": later,
            "attitude_goal": later, "j0": later, "j1": later, "clearance": clearance,
            "gripper_length": params.gripper_length, "radius": reach + clearance + contact.REACH_MARGIN_M,
            "half_size": params.base_half_size, "sample_m": contact.CONTACT_SAMPLE_M,
            "max_samples": contact.MAX_CONTACT_SAMPLES, "motion_time_margin": MOTION_TIME_MARGIN,
            "rate_max": self.rate_max,
        })  # fmt: skip
        return tip, path, contact_values

    def plain_admissibility(
        self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float, in_limit: bool = False
    ) -> Admissible | None:
        """:meth:`admissibility` as the switched-on checks' closures, asked in turn (its reference)."""
        checks = []
        if self.avoid_arm_in_path:
            checks.append(self.path_clearance_check(p, v, attitude))
        if self.tip_first:
            checks.insert(0, self.tip_first_check(p, v, attitude))  # cheap: first
        if self.collision_aware:
            checks.append(self.contact_check(r, p, v, attitude, in_limit))
        return _all_of(checks)

    def path_clearance_check(self, p: np.ndarray, v: np.ndarray, attitude: float) -> Admissible:
        """``admissible(θ1, θ2, s)`` for :func:`planning.best_capture_configuration`: the arm clear of the path."""
        speed = math.sqrt(float(v @ v))  # np.linalg.norm: the same dot product
        direction = v / speed if speed > 0 else v
        params = self.knowledge.params
        clearance = self.knowledge.target_radius + params.link_radius + ARM_CLEARANCE_MARGIN_M

        def clear_of_path(t1: np.ndarray, t2: np.ndarray, s: np.ndarray) -> np.ndarray:
            return planning.arm_clears_path(
                self.model, attitude, t1, t2, s, p, direction, clearance, params.gripper_length, PATH_SAMPLE_M
            )

        return clear_of_path

    def tip_first_check(self, p: np.ndarray, v: np.ndarray, attitude: float) -> Admissible:
        """``admissible(θ1, θ2, s)``: the wrist stays clear of the path's last stretch before the capture point.

        ``avoid_arm_in_path`` leaves that stretch (clearance + gripper length) to the gripper; but a target
        coming in from behind the hand passes the wrist there and meets link 2 first.
        """
        speed = math.sqrt(float(v @ v))
        direction = v / speed if speed > 0 else v
        params = self.knowledge.params
        contact_m = self.knowledge.target_radius + params.link_radius  # target centre to link axis at contact
        clearance = contact_m + TIP_FIRST_MARGIN_M
        stretch = contact_m + ARM_CLEARANCE_MARGIN_M + params.gripper_length  # what avoid_arm_in_path leaves out

        def tip_first(t1: np.ndarray, t2: np.ndarray, s: np.ndarray) -> np.ndarray:
            args = (self.model, params, attitude, t1, t2, s, p, direction, clearance, stretch)
            return contact.wrist_clears_path_end(*args)

        return tip_first

    def contact_check(
        self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float, in_limit: bool = False
    ) -> Admissible:
        """``admissible(θ1, θ2, s)``: the target reaches the capture point before it touches the base or the arm.

        The time to contact is taken along the predicted path against the base box (turning to θ0_bst)
        and links 1–2 moving straight in joint space to the candidate in the arm's travel time.
        """
        params = self.knowledge.params
        clearance = self.knowledge.target_radius + params.link_radius + ARM_CLEARANCE_MARGIN_M
        joints = np.asarray(r.joint_angles, dtype=np.float64)

        j0, j1 = joints.tolist()
        gap = joint_gap(in_limit)  # both_elbows' other branch: the joints cannot pass ±180°
        attitude_goal = r.base_attitude + wrap_angle(attitude - r.base_attitude)

        def reached_before_contact(t1: np.ndarray, t2: np.ndarray, s: np.ndarray) -> np.ndarray:
            # The arm's travel time, in Python floats (the same operations as on the arrays, fewer calls).
            travel = [
                MOTION_TIME_MARGIN * max(gap(a - j0), gap(b - j1)) / self.rate_max
                for a, b in zip(t1.tolist(), t2.tolist(), strict=True)
            ]
            return contact.contact_free_capture(
                self.model,
                params,
                r.base_attitude,
                attitude_goal,
                joints,
                t1,
                t2,
                s,
                p,
                v,
                np.array(travel),
                clearance,
            )

        return reached_before_contact

    def no_capture_point(self, r: Reading, mass: np.ndarray, goal: float | None) -> np.ndarray:
        """As the paper's loop, unless evading: then the arm heads for the configuration farthest from the path."""
        if not self.evading or self._path is None:
            return super().no_capture_point(r, mass, goal)
        lim = self.knowledge.limits
        p, v = self._path
        if self._evasion is None or self.t - self._evasion_t >= EVADE_REFRESH_S:
            self._evasion, _ = contact.evasion_configuration(
                self.model,
                self.knowledge.params,
                r.base_attitude,
                p,
                v,
                EVADE_HORIZON_S,
                lim.joint_angle_min,
                lim.joint_angle_max,
                EVADE_GRID_RAD,
            )
            self._evasion_t = self.t
        evade = self._evasion
        h_theta = mass[0, 1:]
        gain = planning.ramp_gain(self.t - WARMUP_STEPS * self.dt)
        rates = gain * (evade - r.joint_angles) / EVADE_TIME_S  # straight in joint space: stays within the limits
        rates = planning.limit_joint_rates(rates, self.rate_max, h_theta, self.momentum_max)
        if self.arm_momentum_slew:
            rates = self.limit_arm_momentum_change(rates, h_theta)
        omega0_d = planning.base_rate(goal, r.base_attitude, NO_POINT_T_LEFT_S, gain) if goal is not None else 0.0
        self._attitude_error = None if goal is None else wrap_angle(goal - r.base_attitude)
        if self.base_rate_limit:
            omega0_d = self.limit_base_rate(omega0_d, mass[0, 0], h_theta)
        self._set_plan(goal, None, None, None, None, 0)
        self.plan.mode = "evade"
        self.plan.capture_configuration = None
        return self.control(r, mass, omega0_d, rates, hold=False)


def _all_of(checks: list[Admissible]) -> Admissible | None:
    """One admissibility check that keeps a point only if every one of ``checks`` does (None: no check).

    Later checks see only the points the earlier ones kept (cheap checks first saves the costly ones).
    """
    if not checks:
        return None
    if len(checks) == 1:
        return checks[0]

    def every(t1: np.ndarray, t2: np.ndarray, s: np.ndarray) -> np.ndarray:
        keep = np.array(checks[0](t1, t2, s), dtype=bool)  # a copy: it is written below
        for check in checks[1:]:
            kept = keep.tolist()
            if all(kept):  # mostly: the next check sees the same points, no need to pick them out
                keep = np.array(check(t1, t2, s), dtype=bool)
                continue
            alive = [i for i, k in enumerate(kept) if k]
            if not alive:
                break
            keep[alive] = check(t1.take(alive), t2.take(alive), s.take(alive))
        return keep

    return every


class PaperCPCPolicy(CPCPolicy):
    """The paper's method as published (§3, errata corrected): every addition off unless switched on."""

    name = "cpc-paper"
    defaults = PAPER_DEFAULTS
