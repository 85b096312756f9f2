"""The pymunk world: base, reaction-wheel rotor, two links and the target.

Design choices, each measured (see README, "Physics validation"):

* Pivot joints use ``error_bias = 0``: pymunk's default position correction
  pushes the two anchors together with forces applied at different points,
  which injects spurious angular momentum (measured over 60 s of random
  held torques at 2.5 ms sub-steps: 6–30× the drift without it).  Without
  it the end effector stays within 0.06 mm of the independent model over
  60 s and |L| below 2.2e-6 N·m·s.
* Each actuator is a :class:`GovernedMotor`: a torque source with a speed
  governor, made of two ``SimpleMotor`` constraints on the same axis, set
  once per decision (no Python cost per sub-step).  One drives toward +ω_max
  with (τ_max + τ)/2, the other toward −ω_max with (τ_max − τ)/2: inside the
  speed band both saturate and the joint receives exactly τ; at a speed limit
  the pair brakes with up to the actuator's full torque τ_max, whatever τ
  was commanded (0 included).  So the joints never exceed their rate limits
  and the wheel never its momentum capacity, also when the arm is driven by
  the base's reaction rather than by its own motor.
* Joint stops are approached softly: before each command the governor's
  speed bound toward a stop is cut to (distance to the stop) / (2 × decision
  period), so a joint closes at most half its remaining distance per decision
  and never strikes the stop (the software limits of real arms).  The
  ``RotaryLimitJoint`` stops behind them act only if a joint's torque cannot
  brake in time.  Hard impacts at 0.1 rad/s injected 1–4e-6 N·m·s of angular
  momentum each (the iterative solver does not converge within an impact) and
  let joints overshoot their speed limit by 25 %; the soft approach removes both.
* The target is a kinematic body with a *sensor* shape: its overlaps are
  reported but produce no contact impulse, so a collision can never inject
  momentum into the robot; the task ends the episode on it instead.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import numpy as np
import pymunk

try:  # pymunk's own step() adds ~1.7 µs of Python per call; the C step is ~1.2 µs for this robot
    from pymunk._chipmunk import lib as _cp
except ImportError:  # pragma: no cover - other pymunk builds: fall back to the public API
    _cp = None

from .dynamics import FreeFloatingModel
from .params import ActuatorLimits, RobotParams

SOLVER_ITERATIONS = 15
# Soft stops: the time constant of a joint's approach to a stop is at least this many decision periods
# (so it closes at most half the remaining distance per decision) and at least this many times the
# joint's worst-case braking time from its speed limit at full torque (so braking never comes too late).
SOFT_STOP_PERIODS = 2.0
SOFT_STOP_BRAKE_MARGIN = 2.0
STOP_INERTIA_GRID = 73  # θ2 samples (5° apart over ±180°) for the largest joint inertia


@functools.lru_cache(maxsize=64)
def stop_brake_times(params: RobotParams, limits: ActuatorLimits) -> tuple[float, float]:
    """Each joint's braking time from its speed limit at full torque, with the arm's largest inertia (s).

    The bound uses the joint's locked inertia M_ii (the other joints held), the
    largest over the elbow angle: an upper bound on what the governor must stop.
    """
    model = FreeFloatingModel.from_params(params)
    elbow = np.linspace(-math.pi, math.pi, STOP_INERTIA_GRID)
    inertia = np.max([np.diag(model.relative_mass_matrix((0.0, 0.0, th2)))[1:] for th2 in elbow], axis=0)
    return tuple(  # type: ignore[return-value]
        SOFT_STOP_BRAKE_MARGIN * limits.joint_rate_max[i] * float(inertia[i]) / limits.joint_torque_max[i]
        for i in range(2)
    )


ROBOT_GROUP = 1  # shapes in one group never collide with each other (no self-collision)
COLLISION_TYPE_ROBOT = 1
COLLISION_TYPE_GRIPPER = 2
COLLISION_TYPE_TARGET = 3


class GovernedMotor:
    """A torque- and speed-limited actuator between bodies ``a`` and ``b`` (torque acts on b, −torque on a).

    Two ``SimpleMotor`` constraints on one axis.  A ``SimpleMotor`` enforces
    ω_b − ω_a = −rate with at most ``max_force``: ``_up`` aims at the upper
    speed bound and ``_down`` at the lower one.  With forces (τ_max ± τ)/2 both
    saturate inside the speed band, so the net torque is exactly τ; at a bound
    the pair holds the speed with anything in [−τ_max, τ] (resp. [τ, τ_max]):
    a governor braking with up to the full torque.  The bounds are ±ω_max,
    narrowed near a joint stop by the world.  All values SI (N·m, rad/s).

    Commands are stored by :meth:`hold_torque` / :meth:`track_rate` and take
    effect at :meth:`apply`, which the world calls once per physics step call.
    """

    def __init__(self, a: pymunk.Body, b: pymunk.Body, torque_max: float, rate_max: float) -> None:
        self.torque_max = float(torque_max)
        self.rate_max = float(rate_max)
        self._up = pymunk.SimpleMotor(a, b, 0.0)
        self._down = pymunk.SimpleMotor(a, b, 0.0)
        self.constraints = (self._up, self._down)
        self._tracking, self._command = False, 0.0
        self.apply(-self.rate_max, self.rate_max)

    def hold_torque(self, torque: float) -> None:
        """Hold ``torque`` (N·m, clipped to ±τ_max) from the next :meth:`apply` on."""
        self._tracking, self._command = False, min(max(torque, -self.torque_max), self.torque_max)

    def track_rate(self, rate: float) -> None:
        """Track the relative rate ``rate`` (rad/s, within the speed bounds) with the full torque."""
        self._tracking, self._command = True, float(rate)

    def apply(self, lower: float, upper: float) -> None:
        """Set the constraints for the stored command under speed bounds lower ≤ 0 ≤ upper (rad/s)."""
        lower, upper = max(min(lower, 0.0), -self.rate_max), min(max(upper, 0.0), self.rate_max)
        tau = self._command
        if self._tracking:
            up = (self.torque_max, -min(max(tau, lower), upper))
            down = (0.0, -lower)
        else:
            up = (0.5 * (self.torque_max + tau), -upper)
            down = (0.5 * (self.torque_max - tau), -lower)
        if _cp is not None:
            _cp.cpConstraintSetMaxForce(self._up._constraint, up[0])
            _cp.cpSimpleMotorSetRate(self._up._constraint, up[1])
            _cp.cpConstraintSetMaxForce(self._down._constraint, down[0])
            _cp.cpSimpleMotorSetRate(self._down._constraint, down[1])
            return
        self._up.max_force, self._up.rate = up
        self._down.max_force, self._down.rate = down

    def get_state(self) -> tuple[bool, float]:
        return (self._tracking, self._command)

    def set_state(self, state: tuple[bool, float]) -> None:
        self._tracking, self._command = state


class RobotWorld:
    """One robot and one target in a pymunk space, stepped with held actuator torques."""

    def __init__(
        self,
        params: RobotParams,
        limits: ActuatorLimits,
        substep: float,
        target_radius: float,
    ) -> None:
        self.params = params
        self.limits = limits
        self.substep = substep
        self.model = FreeFloatingModel.from_params(params)
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0  # no damping: a free-floating system in vacuum
        # 15 solver iterations hold the motors' speed limits exactly when both joints push at once
        # (10, pymunk's default, overshot 0.1 rad/s by 0.34 %); measured cost +7 % per sub-step.
        self.space.iterations = SOLVER_ITERATIONS
        self._build_robot()
        self._build_target(target_radius)
        self.collided = False
        self.space.on_collision(COLLISION_TYPE_ROBOT, COLLISION_TYPE_TARGET, begin=self._on_robot_hits_target)
        bodies = (*self.bodies, self.wheel)
        self._mass_table = tuple((bd._body if _cp is not None else bd, bd.mass, bd.moment) for bd in bodies)
        self._total_mass = sum(bd.mass for bd in bodies)
        self._ee_offset = params.com_to_next[1]
        self._rotor_inertia = params.wheel_rotor_inertia
        self._target_ptr = self.target._body if _cp is not None else None
        self.space.step(0.0)  # runs pymunk's one-time body checks before the fast path takes over
        self._fast = None if _cp is None or not hasattr(self.space, "_space") else (_cp.cpSpaceStep, self.space._space)

    # --- pickling / copying ---------------------------------------------------------
    # The fast path holds raw cffi pointers, which cannot be pickled: a world is saved as
    # its constructor arguments plus the exact dynamic state, and rebuilt on load.
    _DYNAMIC_BODIES = ("base", "wheel", "link1", "link2", "target")

    def __getstate__(self) -> dict:
        bodies = {
            name: (tuple(bd.position), tuple(bd.velocity), bd.angle, bd.angular_velocity)
            for name in self._DYNAMIC_BODIES
            for bd in (getattr(self, name),)
        }
        motors = [m.get_state() for m in self.motors]
        return {
            "args": (self.params, self.limits, self.substep, self.target_shape.radius),
            "bodies": bodies,
            "motors": motors,
            "collided": self.collided,
        }

    def __setstate__(self, state: dict) -> None:
        self.__init__(*state["args"])
        for name, (pos, vel, angle, rate) in state["bodies"].items():
            bd = getattr(self, name)
            bd.position, bd.velocity, bd.angle, bd.angular_velocity = pos, vel, angle, rate
        for motor, motor_state in zip(self.motors, state["motors"], strict=True):
            motor.set_state(motor_state)
        self.collided = state["collided"]
        self.space.reindex_shapes_for_body(self.base)

    # --- construction -----------------------------------------------------------
    def _build_robot(self) -> None:
        p = self.params
        robot_filter = pymunk.ShapeFilter(group=ROBOT_GROUP)
        self.base = pymunk.Body(p.base_mass - p.wheel_rotor_mass, p.base_inertia - p.wheel_rotor_inertia)
        self.wheel = pymunk.Body(p.wheel_rotor_mass, p.wheel_rotor_inertia)
        self.link1 = pymunk.Body(p.link_masses[0], p.link_inertias[0])
        self.link2 = pymunk.Body(p.link_masses[1], p.link_inertias[1])
        h = p.base_half_size
        base_shape = pymunk.Poly.create_box(self.base, (2 * h, 2 * h))
        a, b, r = p.joint_to_com, p.com_to_next, p.link_radius
        link1_shape = pymunk.Segment(self.link1, (-a[0], 0.0), (b[0], 0.0), r)
        link2_shape = pymunk.Segment(self.link2, (-a[1], 0.0), (b[1] - p.gripper_length, 0.0), r)
        gripper_shape = pymunk.Segment(self.link2, (b[1] - p.gripper_length, 0.0), (b[1], 0.0), r)
        for shape in (base_shape, link1_shape, link2_shape):
            shape.collision_type = COLLISION_TYPE_ROBOT
        gripper_shape.collision_type = COLLISION_TYPE_GRIPPER
        shapes = (base_shape, link1_shape, link2_shape, gripper_shape)
        for shape in shapes:
            shape.filter = robot_filter
        self.pivot1 = pymunk.PivotJoint(self.base, self.link1, (p.base_to_joint1, 0.0), (-a[0], 0.0))
        self.pivot2 = pymunk.PivotJoint(self.link1, self.link2, (b[0], 0.0), (-a[1], 0.0))
        self.wheel_axle = pymunk.PivotJoint(self.base, self.wheel, (0.0, 0.0), (0.0, 0.0))
        for pivot in (self.pivot1, self.pivot2, self.wheel_axle):
            pivot.error_bias = 0.0
            pivot.collide_bodies = False
        lo, hi = self.limits.joint_angle_min, self.limits.joint_angle_max
        self.limit1 = pymunk.RotaryLimitJoint(self.base, self.link1, lo[0], hi[0])
        self.limit2 = pymunk.RotaryLimitJoint(self.link1, self.link2, lo[1], hi[1])
        lim = self.limits
        # The wheel's speed limit is its momentum capacity, as a rotor rate relative to the base.
        self.wheel_motor = GovernedMotor(
            self.base, self.wheel, lim.wheel_torque_max, lim.wheel_momentum_max / p.wheel_rotor_inertia
        )
        self.joint1_motor = GovernedMotor(self.base, self.link1, lim.joint_torque_max[0], lim.joint_rate_max[0])
        self.joint2_motor = GovernedMotor(self.link1, self.link2, lim.joint_torque_max[1], lim.joint_rate_max[1])
        self.motors = (self.wheel_motor, self.joint1_motor, self.joint2_motor)
        self._stop_angles = (lo, hi)
        self._stop_brake_times = stop_brake_times(p, lim)
        self.space.add(self.base, self.wheel, self.link1, self.link2, *shapes)
        self.space.add(self.pivot1, self.pivot2, self.wheel_axle, self.limit1, self.limit2)
        self.space.add(*(c for motor in self.motors for c in motor.constraints))
        self.bodies = (self.base, self.link1, self.link2)

    def _build_target(self, radius: float) -> None:
        self.target = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.target_shape = pymunk.Circle(self.target, radius)
        self.target_shape.sensor = True
        self.target_shape.collision_type = COLLISION_TYPE_TARGET
        self.space.add(self.target, self.target_shape)

    def _on_robot_hits_target(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.collided = True

    # --- state ------------------------------------------------------------------------
    def set_state(
        self,
        base_attitude: float,
        joint_angles: Sequence[float],
        base_rate: float = 0.0,
        joint_rates: Sequence[float] = (0.0, 0.0),
        wheel_momentum: float = 0.0,
    ) -> None:
        """Place the robot with its CoM at the origin and zero linear momentum (rad, rad/s, N·m·s)."""
        for name, lo, hi, value in (
            ("joint_angles[0]", self.limits.joint_angle_min[0], self.limits.joint_angle_max[0], joint_angles[0]),
            ("joint_angles[1]", self.limits.joint_angle_min[1], self.limits.joint_angle_max[1], joint_angles[1]),
        ):
            if not lo <= value <= hi:
                raise ValueError(
                    f"{name}={math.degrees(value):.2f} deg is outside the joint limits "
                    f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg"
                )
        phi = np.cumsum([base_attitude, joint_angles[0], joint_angles[1]])
        rates = np.cumsum([base_rate, joint_rates[0], joint_rates[1]])
        positions = self.model.body_positions(phi)
        # Velocities of the CoMs: d/dt Σ C[i,k] u(φ_k) = Σ C[i,k] φ̇_k u'(φ_k): zero total linear momentum.
        du = np.column_stack([-np.sin(phi), np.cos(phi)]) * rates[:, None]
        velocities = self.model.com_coeffs @ du
        for body, pos, vel, angle, rate in zip(self.bodies, positions, velocities, phi, rates, strict=True):
            body.position = (float(pos[0]), float(pos[1]))
            body.velocity = (float(vel[0]), float(vel[1]))
            body.angle = float(angle)
            body.angular_velocity = float(rate)
        self.wheel.position = self.base.position
        self.wheel.velocity = self.base.velocity
        self.wheel.angle = 0.0
        self.wheel.angular_velocity = base_rate + wheel_momentum / self.params.wheel_rotor_inertia
        for motor in self.motors:
            motor.hold_torque(0.0)
        self.collided = False
        self.space.reindex_shapes_for_body(self.base)

    def set_target(self, position: Sequence[float], velocity: Sequence[float]) -> None:
        """Place the target body (m, m/s); it moves at that velocity over the next sub-steps."""
        if _cp is not None:
            _cp.cpBodySetPosition(self._target_ptr, (float(position[0]), float(position[1])))
            _cp.cpBodySetVelocity(self._target_ptr, (float(velocity[0]), float(velocity[1])))
            return
        self.target.position = (float(position[0]), float(position[1]))
        self.target.velocity = (float(velocity[0]), float(velocity[1]))

    # --- actuation ----------------------------------------------------------------
    def set_torques(self, wheel_torque_on_base: float, joint_torques: Sequence[float]) -> None:
        """Hold actuator torques (N·m, clipped to the limits) until changed, under the speed governors."""
        self.wheel_motor.hold_torque(-wheel_torque_on_base)  # the rotor receives −τ_base
        self.joint1_motor.hold_torque(joint_torques[0])
        self.joint2_motor.hold_torque(joint_torques[1])

    def set_joint_rate_commands(self, joint_rates: Sequence[float]) -> None:
        """Let the joint motors track relative rates (rad/s) with their full torque (rate-command mode)."""
        self.joint1_motor.track_rate(joint_rates[0])
        self.joint2_motor.track_rate(joint_rates[1])

    def _apply_commands(self, duration: float) -> None:
        # Speed bound toward a stop = distance / time constant: an exponential approach (module docstring).
        if _cp is not None:
            get_angle = _cp.cpBodyGetAngle
            a0, a1, a2 = (get_angle(ptr) for ptr, _, _ in self._mass_table[:3])
        else:
            a0, a1, a2 = (body.angle for body in self.bodies)
        th1, th2 = a1 - a0, a2 - a1
        (lo1, lo2), (hi1, hi2) = self._stop_angles
        brake1, brake2 = self._stop_brake_times
        k1 = 1.0 / max(SOFT_STOP_PERIODS * duration, brake1)
        k2 = 1.0 / max(SOFT_STOP_PERIODS * duration, brake2)
        wheel = self.wheel_motor
        wheel.apply(-wheel.rate_max, wheel.rate_max)
        self.joint1_motor.apply((lo1 - th1) * k1, (hi1 - th1) * k1)
        self.joint2_motor.apply((lo2 - th2) * k2, (hi2 - th2) * k2)

    def step(self, duration: float, stop_after_substep: Callable[[], bool] | None = None) -> float:
        """Advance the physics by ``duration`` seconds in fixed sub-steps; returns the time advanced (s).

        With ``stop_after_substep``, it is called after every sub-step and the step ends early at
        the first ``True`` (the env's sub-step capture test); without it the sub-steps run in C.
        """
        n = max(1, round(duration / self.substep))
        h = duration / n
        self._apply_commands(duration)
        if self._fast is None:
            for k in range(n):
                self.space.step(h)
                if stop_after_substep is not None and stop_after_substep():
                    return (k + 1) * h
            return duration
        # Same as Space.step minus its bookkeeping, which this world never needs: it adds and
        # removes nothing during a step, and its one collision callback only sets a flag.
        cp_step, cp_space = self._fast
        space = self.space
        space._locked = True
        try:
            if stop_after_substep is None:
                for _ in range(n):
                    cp_step(cp_space, h)
                return duration
            for k in range(n):
                cp_step(cp_space, h)
                if stop_after_substep():
                    return (k + 1) * h
            return duration
        finally:
            space._locked = False

    def target_position(self) -> tuple[float, float]:
        """Where the kinematic target body is now (m, inertial frame)."""
        if _cp is not None:
            p = _cp.cpBodyGetPosition(self._target_ptr)
            return (p.x, p.y)
        return tuple(self.target.position)  # type: ignore[return-value]

    # --- readings -------------------------------------------------------------------
    def sense(self) -> tuple[float, ...]:
        """Everything a decision step needs, read once from the bodies (SI units):

        (θ0, ω0, θ1, θ2, θ̇1, θ̇2, h_w, p_ex, p_ey, v_ex, v_ey, L, P_x, P_y) — base attitude and
        rate, joint angles and rates, wheel momentum, end-effector position and velocity,
        angular momentum about the system CoM (wheel included) and linear momentum.
        """
        if _cp is not None:
            get_pos, get_vel = _cp.cpBodyGetPosition, _cp.cpBodyGetVelocity
            get_angle, get_rate = _cp.cpBodyGetAngle, _cp.cpBodyGetAngularVelocity
        else:
            get_pos, get_vel = (lambda b: b.position), (lambda b: b.velocity)
            get_angle, get_rate = (lambda b: b.angle), (lambda b: b.angular_velocity)
        (b0, m0, i0), (b1, m1, i1), (b2, m2, i2), (bw, mw, iw) = self._mass_table
        p0, p1, p2, pw = get_pos(b0), get_pos(b1), get_pos(b2), get_pos(bw)
        v0, v1, v2, vw = get_vel(b0), get_vel(b1), get_vel(b2), get_vel(bw)
        th0, th1, th2 = get_angle(b0), get_angle(b1), get_angle(b2)
        w0, w1, w2, ww = get_rate(b0), get_rate(b1), get_rate(b2), get_rate(bw)
        mx = m0 * p0.x + m1 * p1.x + m2 * p2.x + mw * pw.x
        my = m0 * p0.y + m1 * p1.y + m2 * p2.y + mw * pw.y
        px = m0 * v0.x + m1 * v1.x + m2 * v2.x + mw * vw.x
        py = m0 * v0.y + m1 * v1.y + m2 * v2.y + mw * vw.y
        cross = (
            m0 * (p0.x * v0.y - p0.y * v0.x)
            + m1 * (p1.x * v1.y - p1.y * v1.x)
            + m2 * (p2.x * v2.y - p2.y * v2.x)
            + mw * (pw.x * vw.y - pw.y * vw.x)
        )
        # About the CoM c: Σ m (r − c) × v = Σ m r × v − c × P.
        ang_mom = cross - (mx * py - my * px) / self._total_mass + i0 * w0 + i1 * w1 + i2 * w2 + iw * ww
        d = self._ee_offset
        c2, s2 = math.cos(th2), math.sin(th2)
        return (
            th0,
            w0,
            th1 - th0,
            th2 - th1,
            w1 - w0,
            w2 - w1,
            self._rotor_inertia * (ww - w0),
            p2.x + d * c2,
            p2.y + d * s2,
            v2.x - w2 * d * s2,
            v2.y + w2 * d * c2,
            ang_mom,
            px,
            py,
        )

    def state(self) -> tuple[float, float, float, float, float, float, float]:
        """(θ0, ω0, θ1, θ2, θ̇1, θ̇2, h_w): base attitude and rate, joints, wheel momentum (SI)."""
        return self.sense()[:7]  # type: ignore[return-value]

    def end_effector(self) -> tuple[float, float]:
        """End-effector position (m), inertial frame."""
        return self.sense()[7:9]  # type: ignore[return-value]

    def center_of_mass(self) -> np.ndarray:
        """System CoM (m) from the pymunk bodies."""
        bodies = (*self.bodies, self.wheel)
        m = np.array([bd.mass for bd in bodies])
        pos = np.array([tuple(bd.position) for bd in bodies])
        return (m @ pos) / m.sum()

    def linear_momentum(self) -> np.ndarray:
        """Total linear momentum (kg·m/s)."""
        return np.array(self.sense()[12:14])

    def angular_momentum(self) -> float:
        """Total angular momentum about the system CoM (N·m·s), wheel included."""
        return self.sense()[11]
