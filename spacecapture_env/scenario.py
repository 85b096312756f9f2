"""Capture scenarios: the paper's §4 case, validated user scenarios, and samplers per capture case.

A scenario is a plain dict (so it can come from YAML, JSON or
``reset(options={"scenario": ...})``)::

    {"base_attitude_deg": 120.0,            # θ0 (deg)
     "joint_angles_deg": [150.0, -90.0],    # [θ1, θ2] (deg), inside the joint limits
     "target": {"kind": "line",             # "line" or "arc"
                "start": [-4.0, -1.0],      # m, inertial frame at the system CoM
                "velocity": [0.0495, 0.0495],  # m/s
                "turn_rate_deg_s": 0.0,     # arc only: rate at which the velocity turns (deg/s)
                "accel_std_m_s2": 0.0}}     # optional random acceleration (m/s², per axis)

Optional keys: ``base_rate_deg_s`` and ``joint_rates_deg_s`` (initial rates,
within ``limits.base_rate_max`` and ``limits.joint_rate_max``; default at
rest — momentum is still zero because the CoM is placed at rest and the wheel
takes up the rest).  :func:`parse_scenario` validates it and
names the key and range of anything wrong.

The samplers draw robot states and straight paths whose *capture case*
(A: crosses the GWS; B: misses the GWS, crosses the current CWS; C: misses the
current CWS, crosses the RWS; D: misses the RWS) is the one asked for, with
the target entering from outside the RWS and passing its closest point to the
system CoM 45–80 s after the start, so there is time to capture.  "Time to
capture" is made physical: when a ``turn_time`` callable is given (the env
passes the wheel's fastest rest-to-rest turn of the locked robot at 2/3 of its
torque), the closest approach comes no sooner than that turn to the path's
optimal rendezvous attitude plus ``TURN_MARGIN_S``, shifting the 45–80 s window
later, and at least ``END_MARGIN_S`` before the time limit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .config import check_choice, check_range, reject_unknown_keys
from .kinematics import VirtualManipulator
from .params import ActuatorLimits
from .target import TargetMotion

if TYPE_CHECKING:
    from .dynamics import FreeFloatingModel

SCENARIO_MODES = ("paper", "A", "B", "C", "D", "random")  # the env's scenario= names (or a scenario dict)
SCENARIO_KEYS = ("base_attitude_deg", "joint_angles_deg", "target", "base_rate_deg_s", "joint_rates_deg_s")
TARGET_KEYS = ("kind", "start", "velocity", "turn_rate_deg_s", "accel_std_m_s2")
TARGET_KINDS = ("line", "arc")
POSITION_LIMIT_M = 50.0  # targets farther than this are surely a units mistake
SPEED_LIMIT_M_S = 1.0  # faster than any gripper could match
TURN_RATE_LIMIT_DEG_S = 10.0
ACCEL_STD_LIMIT = 0.01  # m/s²
BASE_ATTITUDE_LIMIT_DEG = 360.0  # one turn either way; anything larger is surely a units mistake
RATE_LIMIT_DEG_S = 10.0  # initial base and joint rates: 100× the joints' default speed limit

PAPER_SCENARIO: dict[str, Any] = {
    "base_attitude_deg": 120.0,
    "joint_angles_deg": [150.0, -90.0],
    "target": {"kind": "line", "start": [-4.0, -1.0], "velocity": [0.0495, 0.0495]},
}

# Sampler settings (documented in the env docstring).
SPEED_RANGE_M_S = (0.03, 0.08)
CLOSEST_APPROACH_TIME_S = (45.0, 80.0)
START_OUTSIDE_RWS_M = 0.3  # the target starts at least this far outside the RWS
CASE_MARGIN_M = 0.1  # distance kept from every workspace boundary, so the case is unambiguous
MIN_MISS_DISTANCE_M = 0.9  # Case A paths keep clear of the base (half-diagonal 0.71 m)
JOINT1_START_MARGIN_DEG = 10.0  # θ1 starts at least this far inside its limits
ELBOW_RANGE_DEG = (30.0, 150.0)  # |θ2| at the start: away from the θ2 = 0, π singularities
CASE_D_EXTRA_M = (0.2, 1.0)  # Case D: closest approach this far outside the RWS
TURN_MARGIN_S = 25.0  # time beyond the base's fastest turn, for the arm to settle onto the target
END_MARGIN_S = 40.0  # the closest approach comes at least this long before the time limit
RANDOM_MIX = (("A", 0.25), ("B", 0.25), ("C", 0.25), ("arc", 0.15), ("D", 0.10))
ARC_TURN_RATE_DEG_S = (0.1, 0.5)
RANDOM_ACCEL_STD = 1e-4  # m/s², small perturbations on Random-v1's curved paths
SAMPLED_CASES = ("A", "B", "C", "D")
FEASIBILITY_PROBE_SEED = 0  # any fixed seed: the probe only asks whether a case can be drawn at all
ARC_MAX_TRIES = 1000  # curved-path draws before sample_random gives up
TURN_TORQUE_SHARE = 2.0 / 3.0  # samplers budget base turns at this share of the wheel torque


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario in SI units (rad, rad/s, N·m·s)."""

    base_attitude: float
    joint_angles: tuple[float, float]
    target: TargetMotion
    base_rate: float = 0.0
    joint_rates: tuple[float, float] = (0.0, 0.0)
    label: str = "custom"


def _pair(owner: str, name: str, value: Any, lo: float, hi: float, unit: str) -> tuple[float, float]:
    return check_range(owner, name, value, lo, hi, unit, length=2)


def parse_scenario(spec: Mapping[str, Any], limits: ActuatorLimits, label: str = "custom") -> Scenario:
    """Validate a scenario dict (see module docstring) and convert it to SI units.

    Raises ``ValueError`` (or :class:`~spacecapture_env.config.InputTypeError`,
    also a ``TypeError``, for a wrong type or shape) naming the key and its
    allowed range.
    """
    reject_unknown_keys("scenario", spec, SCENARIO_KEYS)
    for key in ("base_attitude_deg", "joint_angles_deg", "target"):
        if key not in spec:
            raise ValueError(f"scenario is missing required key {key!r}")
    attitude_limit = BASE_ATTITUDE_LIMIT_DEG
    base_attitude = check_range(
        "scenario", "base_attitude_deg", spec["base_attitude_deg"], -attitude_limit, attitude_limit, "deg"
    )
    lo, hi = limits.joint_angle_min_deg, limits.joint_angle_max_deg
    joints = _pair("scenario", "joint_angles_deg", spec["joint_angles_deg"], -180.0, 180.0, "deg")
    for i in range(2):
        check_range("scenario", f"joint_angles_deg[{i}]", joints[i], lo[i], hi[i], "deg (joint limits)")
    base_rate = check_range(
        "scenario", "base_rate_deg_s", spec.get("base_rate_deg_s", 0.0), -RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S, "deg/s"
    )
    # The base cannot start faster than a rate command may ask, nor a joint faster than its motor's speed
    # limit: the wheel takes up their momentum, and these bounds keep it within capacity for the default
    # robot (worst case 8.7 of 12 N·m·s) instead of tripping the physics guard at the first step.
    top = math.degrees(limits.base_rate_max)
    check_range("scenario", "base_rate_deg_s", base_rate, -top, top, "deg/s (limits.base_rate_max)")
    rates = spec.get("joint_rates_deg_s", (0.0, 0.0))
    joint_rates = _pair("scenario", "joint_rates_deg_s", rates, -RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S, "deg/s")
    for i in range(2):
        top = math.degrees(limits.joint_rate_max[i])
        check_range("scenario", f"joint_rates_deg_s[{i}]", joint_rates[i], -top, top, "deg/s (joint speed limits)")

    target = spec["target"]
    reject_unknown_keys("scenario.target", target, TARGET_KEYS)
    kind = check_choice("scenario.target", "kind", target.get("kind", "line"), TARGET_KINDS)
    for key in ("start", "velocity"):
        if key not in target:
            raise ValueError(f"scenario.target is missing required key {key!r}")
    start = _pair("scenario.target", "start", target["start"], -POSITION_LIMIT_M, POSITION_LIMIT_M, "m")
    velocity = _pair("scenario.target", "velocity", target["velocity"], -SPEED_LIMIT_M_S, SPEED_LIMIT_M_S, "m/s")
    turn = check_range(
        "scenario.target",
        "turn_rate_deg_s",
        target.get("turn_rate_deg_s", 0.0),
        -TURN_RATE_LIMIT_DEG_S,
        TURN_RATE_LIMIT_DEG_S,
        "deg/s",
    )
    if kind == "line" and turn != 0.0:
        raise ValueError("scenario.target.turn_rate_deg_s applies to kind 'arc' only; a line has none")
    accel = check_range(
        "scenario.target", "accel_std_m_s2", target.get("accel_std_m_s2", 0.0), 0.0, ACCEL_STD_LIMIT, "m/s²"
    )
    motion = TargetMotion(np.array(start), np.array(velocity), math.radians(turn), accel)
    return Scenario(
        base_attitude=math.radians(base_attitude),
        joint_angles=(math.radians(joints[0]), math.radians(joints[1])),
        target=motion,
        base_rate=math.radians(base_rate),
        joint_rates=(math.radians(joint_rates[0]), math.radians(joint_rates[1])),
        label=label,
    )


# --- samplers -------------------------------------------------------------------------------
def _line_distance(center: np.ndarray, point: np.ndarray, direction: np.ndarray) -> float:
    rel = center - point
    return abs(rel[0] * direction[1] - rel[1] * direction[0])


class ScenarioSamplingError(ValueError):
    """No scenario of the asked-for case fits this robot, these limits and this time limit.

    A ``ValueError``: it is the configuration (``robot``, ``limits``,
    ``time_limit_s``) that is wrong, and the message names what to change.
    """


def _sample_robot(rng: np.random.Generator, limits: ActuatorLimits) -> tuple[float, float, float]:
    theta0 = rng.uniform(-math.pi, math.pi)
    margin = math.radians(JOINT1_START_MARGIN_DEG)
    lo, hi = limits.joint_angle_min[0] + margin, limits.joint_angle_max[0] - margin
    if lo > hi:
        raise ScenarioSamplingError(
            f"limits.joint_angle_min_deg[0]={limits.joint_angle_min_deg[0]!r} and joint_angle_max_deg[0]="
            f"{limits.joint_angle_max_deg[0]!r} leave joint 1 less than {2 * JOINT1_START_MARGIN_DEG:g} deg: "
            f"random scenarios start it at least {JOINT1_START_MARGIN_DEG:g} deg inside each limit"
        )
    theta1 = rng.uniform(lo, hi)
    mag = rng.uniform(*np.radians(ELBOW_RANGE_DEG))
    theta2 = mag if rng.random() < 0.5 else -mag
    theta2 = float(np.clip(theta2, limits.joint_angle_min[1], limits.joint_angle_max[1]))
    return float(theta0), float(theta1), theta2


def _workspace_text(vm: VirtualManipulator) -> str:
    return f"RWS radius {vm.rws_radius:.3f} m, GWS radius {vm.gws_radius:.3f} m, CWS radius {vm.cws_radius:.3f} m"


def _miss_distance_range(case: str, vm: VirtualManipulator) -> tuple[float, float]:
    m = CASE_MARGIN_M
    if case == "A":
        lo, hi = MIN_MISS_DISTANCE_M, vm.gws_radius - m
    elif case == "B":
        lo, hi = vm.gws_radius + m, vm.cws_radius + vm.b0_hat - m
    elif case == "C":
        lo, hi = vm.cws_radius - vm.b0_hat + m, vm.rws_radius - m
    elif case == "D":
        lo, hi = vm.rws_radius + CASE_D_EXTRA_M[0], vm.rws_radius + CASE_D_EXTRA_M[1]
    else:
        raise ValueError(f"case must be one of 'A', 'B', 'C', 'D', got {case!r}")
    if lo > hi:  # numpy's uniform would say only "high - low < 0"
        raise ScenarioSamplingError(
            f"the robot's geometry leaves no Case {case} paths: their distance from the CoM must lie in "
            f"[{lo:.3f}, {hi:.3f}] m ({_workspace_text(vm)}, {m:g} m margin); change robot.base_to_joint1, "
            "robot.joint_to_com or robot.com_to_next"
        )
    return lo, hi


def sample_case(
    case: str,
    rng: np.random.Generator,
    vm: VirtualManipulator,
    limits: ActuatorLimits,
    horizon_s: float,
    turn_rate: float = 0.0,
    accel_std: float = 0.0,
    max_tries: int = 1000,
    turn_time: Callable[[float, tuple[float, float, float]], float] | None = None,
) -> Scenario:
    """Draw a scenario whose nominal target path, over ``horizon_s`` seconds, is in ``case``.

    A path is accepted only if :meth:`VirtualManipulator.classify_points` on
    its sampled positions gives exactly ``case`` for the drawn base attitude,
    its distances from every workspace boundary exceed ``CASE_MARGIN_M``, and
    its start lies outside the RWS.  Raises :class:`ScenarioSamplingError`
    (a ``ValueError``) naming the parameters to change when the case cannot
    be drawn.
    """
    lo, hi = _miss_distance_range(case, vm)
    m = CASE_MARGIN_M
    too_late = 0  # tries rejected because the base's turn leaves no time before the horizon
    for _ in range(max_tries):
        theta0, theta1, theta2 = _sample_robot(rng, limits)
        heading = rng.uniform(-math.pi, math.pi)
        direction = np.array([math.cos(heading), math.sin(heading)])
        normal = np.array([-direction[1], direction[0]])
        miss = rng.uniform(lo, hi)
        closest = miss * normal
        speed = rng.uniform(*SPEED_RANGE_M_S)
        t_lo, t_hi = CLOSEST_APPROACH_TIME_S
        if turn_time is not None and case != "D":
            # Optimal rendezvous attitude points at the path's closest point (eq 28).
            turn = abs(math.remainder(math.atan2(closest[1], closest[0]) - theta0, 2.0 * math.pi))
            shift = max(0.0, turn_time(turn, (theta0, theta1, theta2)) + TURN_MARGIN_S - t_lo)
            t_lo, t_hi = t_lo + shift, t_hi + shift
            if t_lo > horizon_s - END_MARGIN_S:
                too_late += 1
                continue
            t_hi = min(t_hi, horizon_s - END_MARGIN_S)
        t_ca = rng.uniform(t_lo, t_hi)
        start = closest - direction * speed * t_ca
        if np.hypot(*start) < vm.rws_radius + START_OUTSIDE_RWS_M:
            continue
        cws_gap = _line_distance(vm.cws_center(theta0), closest, direction) - vm.cws_radius
        if case == "B" and cws_gap > -m:
            continue
        if case == "C" and cws_gap < m:
            continue
        motion = TargetMotion(start, direction * speed, turn_rate, accel_std)
        path = motion.nominal_path(horizon_s, 0.5)
        if vm.classify_points(path, theta0) != case:
            continue
        return Scenario(theta0, (theta1, theta2), motion, label=case)
    if too_late > max_tries // 2:
        raise ScenarioSamplingError(
            f"could not sample a Case {case} scenario in {max_tries} tries: with limits.wheel_torque_max="
            f"{limits.wheel_torque_max!r} N·m the base's fastest turn to the rendezvous attitude "
            f"(turn_time) plus {TURN_MARGIN_S:g} s ends after time_limit_s − "
            f"{END_MARGIN_S:g} s = {horizon_s - END_MARGIN_S:g} s in {too_late} of them; raise "
            "limits.wheel_torque_max or time_limit_s (or lower robot.base_inertia)"
        )
    raise ScenarioSamplingError(
        f"could not sample a Case {case} scenario in {max_tries} tries: this robot's workspaces "
        f"({_workspace_text(vm)}) and joint limits leave (almost) no Case {case} paths starting "
        f"{START_OUTSIDE_RWS_M:g} m outside the RWS; change robot geometry or limits.joint_angle_*_deg"
    )


def check_sampling_feasible(
    mode: str,
    vm: VirtualManipulator,
    limits: ActuatorLimits,
    horizon_s: float,
    turn_time: Callable[[float, tuple[float, float, float]], float] | None = None,
) -> None:
    """Draw each case that scenario ``mode`` samples once, so an infeasible configuration fails now.

    Uses its own fixed-seed generator (the env's ``np_random`` is untouched).
    Raises :class:`ScenarioSamplingError` naming the parameter to change; a
    mode that samples nothing ("paper", a fixed dict) passes at once.
    """
    rng = np.random.default_rng(FEASIBILITY_PROBE_SEED)
    cases = [name for name, _ in RANDOM_MIX if name != "arc"] if mode == "random" else [mode]
    for case in cases:
        if case in SAMPLED_CASES:
            sample_case(case, rng, vm, limits, horizon_s, turn_time=turn_time)


def sample_random(
    rng: np.random.Generator,
    vm: VirtualManipulator,
    limits: ActuatorLimits,
    horizon_s: float,
    turn_time: Callable[[float, tuple[float, float, float]], float] | None = None,
) -> Scenario:
    """Random-v1's mix: Cases A, B, C on lines, curved paths (any of A–C), and a few Case D."""
    names = [name for name, _ in RANDOM_MIX]
    weights = np.array([w for _, w in RANDOM_MIX])
    choice = names[rng.choice(len(names), p=weights / weights.sum())]
    if choice != "arc":
        return sample_case(choice, rng, vm, limits, horizon_s, turn_time=turn_time)
    for _ in range(ARC_MAX_TRIES):
        case = ("A", "B", "C")[rng.integers(3)]
        turn = math.radians(rng.uniform(*ARC_TURN_RATE_DEG_S)) * (1 if rng.random() < 0.5 else -1)
        # Draw on a line, then bend it; keep it only if the bent path still reaches the RWS.
        line = sample_case(case, rng, vm, limits, horizon_s, turn_time=turn_time)
        motion = TargetMotion(line.target.position, line.target.velocity, turn, RANDOM_ACCEL_STD)
        path = motion.nominal_path(horizon_s, 0.5)
        label = vm.classify_points(path, line.base_attitude)
        if label != "D" and np.hypot(*motion.position) >= vm.rws_radius + START_OUTSIDE_RWS_M:
            return dataclasses.replace(line, target=motion, label=label)
    raise ScenarioSamplingError(
        f"could not sample a curved scenario in {ARC_MAX_TRIES} tries: bent paths never reach the RWS "
        f"({_workspace_text(vm)}); change robot geometry"
    )


def sample_scenario(
    mode: str,
    rng: np.random.Generator,
    vm: VirtualManipulator,
    limits: ActuatorLimits,
    horizon_s: float,
    turn_time: Callable[[float, tuple[float, float, float]], float] | None = None,
) -> Scenario:
    """One episode's scenario for a sampled ``mode``: Random-v1's mix for "random", else Case ``mode``."""
    if mode == "random":
        return sample_random(rng, vm, limits, horizon_s, turn_time)
    return sample_case(mode, rng, vm, limits, horizon_s, turn_time=turn_time)


def balancing_wheel_momentum(scenario: Scenario, model: FreeFloatingModel, limits: ActuatorLimits) -> float:
    """Wheel momentum (N·m·s) that keeps the total at zero under the scenario's initial rates; else ``ValueError``."""
    q = (scenario.base_attitude, *scenario.joint_angles)
    wheel_momentum = -model.angular_momentum(q, (scenario.base_rate, *scenario.joint_rates), 0.0)
    if abs(wheel_momentum) > limits.wheel_momentum_max:
        raise ValueError(
            f"scenario base_rate_deg_s / joint_rates_deg_s need {abs(wheel_momentum):.3g} N·m·s of wheel "
            f"momentum to keep the total at zero, beyond limits.wheel_momentum_max="
            f"{limits.wheel_momentum_max!r} N·m·s: start slower or with a bigger wheel"
        )
    return wheel_momentum


def fastest_turn_time(
    model: FreeFloatingModel, limits: ActuatorLimits, angle: float, configuration: tuple[float, float, float]
) -> float:
    """Fastest rest-to-rest base turn by ``angle`` (rad) with the arm locked, at 2/3 of the wheel torque (s)."""
    locked_inertia = model.relative_mass_matrix(configuration)[0, 0]
    accel = TURN_TORQUE_SHARE * limits.wheel_torque_max / locked_inertia
    return 2.0 * math.sqrt(abs(angle) / accel)
