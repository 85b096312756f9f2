"""What the physics solver can integrate: the accepted parameter box, a run-time guard, a corner sweep.

pymunk solves the joints with an iterative impulse solver.  Its answers are
sound (momentum conserved to < 1e-5 N·m·s over 60 s, motors within their
limits) only while the robot is well conditioned.  Measured failures, each
with everything else at the defaults (60 s of random held torques):

* a link whose radius of gyration is tiny against its length
  (``link_inertias=[1e-4, 1e-4]`` with 10 kg, 1 m links) or an arm heavier
  than the base (``link_masses=[1e4, 1e4]`` on a 400 kg base): inf/NaN within
  seconds;
* a base whose radius of gyration is tiny against its size
  (``base_inertia=0.1`` for a 400 kg, 1 m base): |L| = 5e-5;
* joints whose full-torque acceleration turns them too far within one
  sub-step (``joint_torque_max=1e4``): |L| = 7e-2;
* a wheel whose torque back-drives the arm joints (``wheel_torque_max=100``
  against 10 N·m joints): joint rates at 2.8× their limit — the physics is
  right, the robot is not one whose joints can hold their speed.

So besides the per-field ranges of :mod:`spacecapture_env.params`,
:func:`check_integrable` rejects these combinations up front, with the rule
and the fields in the message, and :class:`PhysicsGuard` stops any step whose
state leaves physical bounds (:class:`UnsoundPhysicsError`) instead of
returning inf/NaN.  :func:`corner_sweep` runs the corners of the accepted box
(``python -m spacecapture_env.soundness``); ``tests/test_physics.py`` runs a
fixed subset.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from .dynamics import FreeFloatingModel
from .params import ActuatorLimits, RobotParams

# --- the accepted box's combined rules (dimensionless; defaults in brackets) -----------------------
LINK_GYRATION_RANGE = (0.1, 1.0)  # √(I_i/m_i) / link length  [0.35; a uniform rod 0.29]
BASE_GYRATION_RANGE = (0.2, 2.0)  # √(I_0/m_0) / base half size  [0.55; a uniform square 0.82]
ARM_TO_BASE_MASS_MAX = 1.0  # (m1 + m2) / m0  [0.05]
# The rotation a joint's full-torque acceleration adds in one sub-step, α·h² (rad)  [6.8e-5 at 2.5 ms].
# The pivots drift apart by about that times the link length each sub-step, and closing the drift at
# two different points injects angular momentum: at 2.7e-4 (5 ms sub-steps, or 30 N·m joints at 2.5 ms)
# |L| reached 1.2–1.6e-5 over 60 s, over the bound.
SUBSTEP_ROTATION_MAX = 1.2e-4
JOINT_CARRY_MARGIN = 1.0  # joint torque / torque needed to carry the arm when the wheel turns the base  [22]
WHEEL_CARRY_MARGIN = 1.0  # wheel torque / torque needed to carry the rotor when the joints turn the base  [125]
ELBOW_GRID = 73  # θ2 samples (5° apart) over which inertias are bounded

# --- momentum bounds -------------------------------------------------------------------------------
# |L| ≤ 1e-5 N·m·s over 60 s for Table 1's robot, whose arm carries ≈ 3 N·m·s at its speed limits.
# Solver errors grow with the momentum the joints carry, so for a robot carrying more the bound
# grows in proportion (a fixed 1e-5 would ask a 1e4 kg robot for 1e-9 relative accuracy).
MOMENTUM_BOUND = 1e-5  # N·m·s, README's bound for Table 1's robot
MOMENTUM_GUARD_FACTOR = 100.0  # the run-time guard trips at 100× the bound: a solver failure, not round-off

# --- run-time guard ---------------------------------------------------------------------------------
LINEAR_MOMENTUM_GUARD = 1e-6  # kg·m/s
SPEED_LIMIT_GUARD = 1.5  # joint rate / limit, wheel momentum / capacity: the governor has failed beyond

# --- corner sweep --------------------------------------------------------------------------------
SWEEP_DURATION_S = 60.0
SWEEP_DECISION_S = 0.05
SPEED_BOUND = 1.03  # rate / limit: the iterative solver leaves up to 2.4 % at instants (measured), never more
RANDOM_CORNER_TRIES = 200
SWEEP_START_DEG = (120.0, 150.0, -90.0)  # the paper's start; joints outside a narrowed range start mid-range


class UnsoundPhysicsError(ValueError):
    """The solver's state left physical bounds: the configuration is one it cannot integrate."""


@dataclasses.dataclass(frozen=True)
class ArmInertias:
    """Bounds over the elbow angle on the inertias each joint motor drives (kg·m²)."""

    locked_max: tuple[float, float]  # M_ii, the other joints held: the most a joint must brake
    base_min: float  # M_00, the robot locked: the least inertia the joints' reactions turn
    free_min: tuple[float, float]  # 1/(M⁻¹)_ii, everything else free: the least it can push
    carry_ratio_max: tuple[float, float]  # |M_i0| / M_00: share of a base turn's torque joint i transmits


@functools.lru_cache(maxsize=64)
def arm_inertias(params: RobotParams) -> ArmInertias:
    """Inertia bounds of the arm from the reduced-coordinate model (cached per robot)."""
    model = FreeFloatingModel.from_params(params)
    locked, free, carry, base = [], [], [], []
    for th2 in np.linspace(-math.pi, math.pi, ELBOW_GRID):
        m = model.relative_mass_matrix((0.0, 0.0, th2))
        locked.append(np.diag(m)[1:])
        free.append(1.0 / np.diag(np.linalg.inv(m))[1:])
        carry.append(np.abs(m[1:, 0]) / m[0, 0])
        base.append(m[0, 0])
    return ArmInertias(
        tuple(np.max(locked, axis=0).tolist()),  # type: ignore[arg-type]
        float(np.min(base)),
        tuple(np.min(free, axis=0).tolist()),  # type: ignore[arg-type]
        tuple(np.max(carry, axis=0).tolist()),  # type: ignore[arg-type]
    )


def _outside(value: float, bounds: tuple[float, float]) -> bool:
    return not bounds[0] <= value <= bounds[1]


def check_integrable(params: RobotParams, limits: ActuatorLimits, substep_s: float) -> None:
    """Raise ``ValueError`` naming the rule and fields if the solver cannot integrate this robot soundly."""
    for i in range(2):
        length = params.joint_to_com[i] + params.com_to_next[i]
        gyration = math.sqrt(params.link_inertias[i] / params.link_masses[i]) / length
        if _outside(gyration, LINK_GYRATION_RANGE):
            raise ValueError(
                f"robot.link_inertias[{i}]={params.link_inertias[i]!r} with link_masses[{i}]="
                f"{params.link_masses[i]!r} kg and a {length:g} m link (joint_to_com[{i}] + com_to_next[{i}]) "
                f"gives a radius of gyration of "
                f"{gyration:.3g} link lengths; allowed {list(LINK_GYRATION_RANGE)} (a uniform rod: 0.29)"
            )
    base_gyration = math.sqrt(params.base_inertia / params.base_mass) / params.base_half_size
    if _outside(base_gyration, BASE_GYRATION_RANGE):
        raise ValueError(
            f"robot.base_inertia={params.base_inertia!r} with base_mass={params.base_mass!r} kg and "
            f"base_half_size={params.base_half_size!r} m gives a radius of gyration of {base_gyration:.3g} "
            f"half sizes; allowed {list(BASE_GYRATION_RANGE)} (a uniform square: 0.82)"
        )
    arm_mass = sum(params.link_masses)
    if arm_mass > ARM_TO_BASE_MASS_MAX * params.base_mass:
        raise ValueError(
            f"robot.link_masses={list(params.link_masses)!r} sum to {arm_mass:g} kg, more than "
            f"{ARM_TO_BASE_MASS_MAX:g} × base_mass={params.base_mass!r} kg: not a base carrying an arm"
        )
    inertias = arm_inertias(params)
    for i in range(2):
        rotation = limits.joint_torque_max[i] / inertias.free_min[i] * substep_s**2
        if rotation > SUBSTEP_ROTATION_MAX:
            raise ValueError(
                f"limits.joint_torque_max[{i}]={limits.joint_torque_max[i]!r} N·m turns joint {i + 1} (least "
                f"inertia {inertias.free_min[i]:.3g} kg·m²) by {rotation:.3g} rad per physics sub-step of "
                f"{substep_s:g} s from its acceleration alone; at most {SUBSTEP_ROTATION_MAX:g} rad integrates "
                f"soundly: lower the torque or physics_substep_s"
            )
        needed = limits.wheel_torque_max * inertias.carry_ratio_max[i]
        if limits.joint_torque_max[i] < JOINT_CARRY_MARGIN * needed:
            raise ValueError(
                f"limits.joint_torque_max[{i}]={limits.joint_torque_max[i]!r} N·m cannot carry the arm when "
                f"the wheel turns the base with wheel_torque_max={limits.wheel_torque_max!r} N·m "
                f"(needs ≥ {needed:.3g} N·m): the wheel would back-drive joint {i + 1} past its speed limit"
            )
    # The joints' reactions turn the base; the wheel's governor must turn its rotor along with it.
    rotor_torque = params.wheel_rotor_inertia * sum(limits.joint_torque_max) / inertias.base_min
    if limits.wheel_torque_max < WHEEL_CARRY_MARGIN * rotor_torque:
        raise ValueError(
            f"limits.wheel_torque_max={limits.wheel_torque_max!r} N·m cannot hold the rotor "
            f"(robot.wheel_rotor_inertia={params.wheel_rotor_inertia!r} kg·m²) at its speed limit while the "
            f"joints (joint_torque_max={list(limits.joint_torque_max)!r} N·m) turn the base (needs ≥ "
            f"{rotor_torque:.3g} N·m)"
        )


def momentum_scale(params: RobotParams, limits: ActuatorLimits) -> float:
    """Angular momentum the arm carries with both joints at their speed limits, locked inertias (N·m·s)."""
    inertias = arm_inertias(params)
    return sum(inertias.locked_max[i] * limits.joint_rate_max[i] for i in range(2))


def momentum_bound(params: RobotParams, limits: ActuatorLimits) -> float:
    """Bound on |L| over 60 s: ``MOMENTUM_BOUND``, scaled up for robots carrying more than Table 1's (N·m·s)."""
    reference = momentum_scale(RobotParams(), ActuatorLimits())
    return MOMENTUM_BOUND * max(1.0, momentum_scale(params, limits) / reference)


def describe_configuration(params: RobotParams, limits: ActuatorLimits) -> str:
    """The fields that differ from the defaults, for error messages."""
    changed = [
        f"{owner}.{f.name}={getattr(obj, f.name)!r}"
        for owner, obj, default in (("robot", params, RobotParams()), ("limits", limits, ActuatorLimits()))
        for f in dataclasses.fields(obj)
        if getattr(obj, f.name) != getattr(default, f.name)
    ]
    return ", ".join(changed) or "the default robot and limits"


class PhysicsGuard:
    """Checks one sensed state (:meth:`RobotWorld.sense` order) against physical bounds."""

    def __init__(self, params: RobotParams, limits: ActuatorLimits) -> None:
        self._params, self._limits = params, limits
        self._momentum_guard = MOMENTUM_GUARD_FACTOR * momentum_bound(params, limits)
        self._rate_guard = tuple(SPEED_LIMIT_GUARD * r for r in limits.joint_rate_max)
        self._wheel_guard = SPEED_LIMIT_GUARD * limits.wheel_momentum_max

    def check(self, sensed: Sequence[float], t: float) -> None:
        """Raise :class:`UnsoundPhysicsError` if the state is non-finite or breaks a conservation law."""
        ang_mom, px, py = sensed[11], sensed[12], sensed[13]
        total = sum(sensed)
        problem = None
        if total - total != 0.0:  # NaN or ±inf anywhere makes the sum non-finite: one test for all
            problem = "a non-finite state"
        elif abs(ang_mom) > self._momentum_guard:
            problem = f"|angular momentum| = {abs(ang_mom):.3g} N·m·s (guard {self._momentum_guard:.3g}; starts at 0)"
        elif math.hypot(px, py) > LINEAR_MOMENTUM_GUARD:
            problem = f"|linear momentum| = {math.hypot(px, py):.3g} kg·m/s (bound {LINEAR_MOMENTUM_GUARD:g})"
        elif abs(sensed[4]) > self._rate_guard[0] or abs(sensed[5]) > self._rate_guard[1]:
            problem = f"joint rates {sensed[4]:.3g}, {sensed[5]:.3g} rad/s beyond {SPEED_LIMIT_GUARD:g}× their limits"
        elif abs(sensed[6]) > self._wheel_guard:
            problem = f"wheel momentum {sensed[6]:.3g} N·m·s beyond {SPEED_LIMIT_GUARD:g}× its capacity"
        if problem is not None:
            raise UnsoundPhysicsError(
                f"the physics solver failed at t = {t:.3f} s with {problem}; this robot cannot be simulated "
                f"soundly ({describe_configuration(self._params, self._limits)})"
            )


# --- corner sweep ----------------------------------------------------------------------------------
SWEPT = {
    "robot": ("base_mass", "base_inertia", "base_to_joint1", "link_masses", "link_inertias", "joint_to_com",
              "com_to_next", "wheel_rotor_inertia"),
    "limits": ("wheel_torque_max", "wheel_momentum_max", "joint_torque_max", "joint_rate_max"),
}  # fmt: skip


def _field_corner(cls: type, name: str, high: bool) -> Any:
    field = next(f for f in dataclasses.fields(cls) if f.name == name)
    value = field.metadata["hi"] if high else field.metadata["lo"]
    return tuple([value] * len(field.default)) if isinstance(field.default, tuple) else value


def corners(n_random: int, seed: int, substep_s: float) -> Iterator[tuple[str, RobotParams, ActuatorLimits]]:
    """Accepted corners of the box: each swept field at each end alone, then random joint corners.

    A corner that the combined rules reject is skipped (it lies outside the accepted box); random
    vertices (every swept field at one end) are drawn until ``n_random`` accepted ones are found
    (at most ``RANDOM_CORNER_TRIES``× as many tries).
    """
    classes = {"robot": RobotParams, "limits": ActuatorLimits}

    def build(settings: dict[str, dict[str, Any]]) -> tuple[RobotParams, ActuatorLimits] | None:
        try:
            params, limits = RobotParams(**settings["robot"]), ActuatorLimits(**settings["limits"])
            check_integrable(params, limits, substep_s)
        except ValueError:
            return None
        return params, limits

    for owner, names in SWEPT.items():
        for name in names:
            for high in (False, True):
                settings: dict[str, dict[str, Any]] = {"robot": {}, "limits": {}}
                settings[owner][name] = _field_corner(classes[owner], name, high)
                built = build(settings)
                if built is not None:
                    yield f"{owner}.{name}={'max' if high else 'min'}", *built
    rng = np.random.default_rng(seed)
    found = 0
    for _ in range(RANDOM_CORNER_TRIES * n_random):
        if found >= n_random:
            break
        settings = {"robot": {}, "limits": {}}
        label = []
        for owner, names in SWEPT.items():
            for name in names:
                high = bool(rng.integers(2))
                settings[owner][name] = _field_corner(classes[owner], name, high)
                label.append(f"{name}={'max' if high else 'min'}")
        built = build(settings)
        if built is not None:
            found += 1
            yield "random: " + ", ".join(label), *built


def held_torque_episode(
    params: RobotParams, limits: ActuatorLimits, seed: int, substep_s: float, duration_s: float = SWEEP_DURATION_S
) -> dict[str, float]:
    """Random held torques over the full actuator ranges: worst |L|, rate / limit, wheel / capacity."""
    from .world import RobotWorld

    world = RobotWorld(params, limits, substep_s, 0.05)
    lo, hi = limits.joint_angle_min, limits.joint_angle_max
    start = [math.radians(v) for v in SWEEP_START_DEG]
    joints = [s if lo[i] < s < hi[i] else 0.5 * (lo[i] + hi[i]) for i, s in enumerate(start[1:])]
    world.set_state(start[0], joints)
    rng = np.random.default_rng(seed)
    scale = np.array([limits.wheel_torque_max, *limits.joint_torque_max])
    worst = {"finite": 1.0, "angular_momentum": 0.0, "rate_over_limit": 0.0, "wheel_over_capacity": 0.0}
    for _ in range(round(duration_s / SWEEP_DECISION_S)):
        tau = rng.uniform(-1.0, 1.0, 3) * scale
        world.set_torques(tau[0], tau[1:])
        world.step(SWEEP_DECISION_S)
        s = world.sense()
        if not all(math.isfinite(x) for x in s):
            worst["finite"] = 0.0
            break
        worst["angular_momentum"] = max(worst["angular_momentum"], abs(s[11]))
        rate = max(abs(s[4]) / limits.joint_rate_max[0], abs(s[5]) / limits.joint_rate_max[1])
        worst["rate_over_limit"] = max(worst["rate_over_limit"], rate)
        worst["wheel_over_capacity"] = max(worst["wheel_over_capacity"], abs(s[6]) / limits.wheel_momentum_max)
    return worst


def violations(row: dict[str, float], bound: float) -> list[str]:
    """The bounds a sweep row breaks (empty when sound); ``bound`` on |L| from :func:`momentum_bound`."""
    out = []
    if not row["finite"]:
        out.append("non-finite")
    if row["angular_momentum"] > bound:
        out.append(f"|L| {row['angular_momentum']:.2e} > {bound:.2e}")
    if row["rate_over_limit"] > SPEED_BOUND:
        out.append(f"joint rate {row['rate_over_limit']:.3f}× limit")
    if row["wheel_over_capacity"] > SPEED_BOUND:
        out.append(f"wheel {row['wheel_over_capacity']:.3f}× capacity")
    return out


def corner_sweep(
    n_random: int = 64, seed: int = 0, substep_s: float = 0.0025, duration_s: float = SWEEP_DURATION_S
) -> list[dict[str, Any]]:
    """Run :func:`held_torque_episode` on every corner of :func:`corners`; one row per corner."""
    rows = []
    for k, (label, params, limits) in enumerate(corners(n_random, seed, substep_s)):
        row: dict[str, Any] = {"corner": label, **held_torque_episode(params, limits, seed + k, substep_s, duration_s)}
        row["momentum_bound"] = momentum_bound(params, limits)
        row["violations"] = violations(row, row["momentum_bound"])
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    import argparse

    parser = argparse.ArgumentParser(description="Sweep the corners of the accepted parameter box.")
    parser.add_argument("--random-corners", type=int, default=256, help="random joint corners beyond the axis ones")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--substep-s", type=float, default=0.0025)
    args = parser.parse_args(argv)
    if args.random_corners < 0:
        parser.error("--random-corners must be ≥ 0")
    if not 1e-4 <= args.substep_s <= 0.01:
        parser.error("--substep-s must lie in [1e-4, 0.01] s")
    start = time.perf_counter()
    rows = corner_sweep(args.random_corners, args.seed, args.substep_s)
    bad = [r for r in rows if r["violations"]]
    for r in bad:
        print(f"VIOLATION {r['corner']}: {'; '.join(r['violations'])}")
    worst_l = max(rows, key=lambda r: r["angular_momentum"] / r["momentum_bound"])
    print("| corners (60 s each) | violations | worst |L| / bound | worst rate / limit | worst wheel / capacity |")
    print("|---|---|---|---|---|")
    print(
        f"| {len(rows)} | {len(bad)} | {worst_l['angular_momentum'] / worst_l['momentum_bound']:.3f} "
        f"({worst_l['angular_momentum']:.2e} N·m·s) | {max(r['rate_over_limit'] for r in rows):.4f} | "
        f"{max(r['wheel_over_capacity'] for r in rows):.4f} |"
    )
    print(f"(sub-step {args.substep_s:g} s, seed {args.seed}, {time.perf_counter() - start:.0f} s wall)")
    return rows


if __name__ == "__main__":
    main()
