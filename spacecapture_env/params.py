"""Physical parameters of the robot, its actuators and its sensors (SI units).

The robot is Table 1 of Xu et al. (2009): a 400 kg base and two 10 kg links, all
vectors along each body's own x axis.  A reaction-wheel rotor is carved out of
the base (same total mass and *locked* inertia), so the base plus wheel
assembly keeps Table 1's 400 kg and 30 kg·m².

Actuator defaults and what they are based on
--------------------------------------------
* Reaction wheel: 12 N·m·s momentum capacity, 1.0 N·m torque, rotor 0.02 kg·m²
  (capacity reached at 600 rad/s ≈ 5700 rpm).  The capacity is that of the
  12 N·m·s class of commercial wheels flown on small and medium satellites
  (Honeywell's HR12 data sheet: 12 N·m·s at 6000 rpm); the paper's case needs
  1–3 N·m·s of it.  Their torque, ~0.2 N·m, is too little for this arm: the
  wheel must cancel the reaction of the arm's starts and stops, which reach
  ~1 N·m, and with 0.2 N·m the expert's capture rate fell (measured, README
  "Choice of wheel torque").  1 N·m is the torque of the largest wheels or of
  a small control-moment gyro; both ``limits`` values are configurable.
* Joints: 10 N·m torque and 0.1 rad/s (5.7 °/s) speed.  Space arms are slow
  and geared: the joint speeds of flown manipulators are a few degrees per
  second (the SSRMS and JEMRMS are specified at 4–6 °/s with no payload), and
  10 N·m moves a 10 kg, 1 m link with ~0.1 rad/s² — ample for 0.1 rad/s.
* Joint limits ±170° on both joints (cable wraps stop full turns), so the
  paper's start [150°, −90°] and its capture configuration are both allowed.

Sensor noise defaults are the paper's eqs 54–56.
"""

from __future__ import annotations

import dataclasses
import math

from .config import spec, validate_fields


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Mass properties and geometry of the free-floating robot (Table 1 plus wheel rotor)."""

    base_mass: float = spec(400.0, 10.0, 1e4, "kg", "base + wheel assembly mass (Table 1: 400)")
    base_inertia: float = spec(30.0, 0.1, 1e4, "kg·m²", "base + wheel locked inertia (Table 1: 30)")
    base_to_joint1: float = spec(0.5, 0.05, 1.0, "m", "b0: base CoM to joint 1 along the base x axis")
    base_half_size: float = spec(0.5, 0.05, 5.0, "m", "half side of the square base (collision and drawing)")
    link_masses: tuple[float, float] = spec((10.0, 10.0), 0.1, 1e3, "kg", "m1, m2")
    link_inertias: tuple[float, float] = spec((1.2, 1.2), 1e-4, 1e3, "kg·m²", "I1, I2 about each link CoM")
    joint_to_com: tuple[float, float] = spec((0.5, 0.5), 0.01, 5.0, "m", "a1, a2: joint i to CoM of link i")
    com_to_next: tuple[float, float] = spec((0.5, 0.5), 0.01, 5.0, "m", "b1, b2: link i CoM to joint i+1 (or gripper)")
    link_radius: float = spec(0.04, 0.001, 0.5, "m", "half thickness of a link (collision and drawing)")
    gripper_length: float = spec(0.15, 0.01, 0.5, "m", "distal part of link 2 that may touch the target")
    wheel_rotor_mass: float = spec(4.0, 0.01, 100.0, "kg", "rotor mass, part of base_mass")
    wheel_rotor_inertia: float = spec(0.02, 1e-4, 10.0, "kg·m²", "rotor spin inertia, part of base_inertia")

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.wheel_rotor_mass >= self.base_mass:
            raise ValueError("RobotParams.wheel_rotor_mass must be below base_mass")
        if self.wheel_rotor_inertia >= self.base_inertia:
            raise ValueError("RobotParams.wheel_rotor_inertia must be below base_inertia")
        if self.gripper_length >= self.joint_to_com[1] + self.com_to_next[1]:
            raise ValueError("RobotParams.gripper_length must be shorter than link 2")

    @property
    def masses(self) -> tuple[float, float, float]:
        """[m0, m1, m2] (kg)."""
        return (self.base_mass, self.link_masses[0], self.link_masses[1])

    @property
    def total_mass(self) -> float:
        """M = Σ m_i (kg)."""
        return sum(self.masses)


@dataclasses.dataclass(frozen=True)
class ActuatorLimits:
    """Torque, speed, momentum and angle limits of the wheel and the joints."""

    wheel_torque_max: float = spec(1.0, 1e-3, 100.0, "N·m", "reaction wheel maximum torque")
    wheel_momentum_max: float = spec(12.0, 1e-2, 1e3, "N·m·s", "wheel momentum capacity, relative to base")
    joint_torque_max: tuple[float, float] = spec((10.0, 10.0), 1e-2, 100.0, "N·m", "joint torque limits")
    joint_rate_max: tuple[float, float] = spec((0.1, 0.1), 1e-2, 1.0, "rad/s", "joint motor speed limits")
    joint_angle_min_deg: tuple[float, float] = spec((-170.0, -170.0), -180.0, 180.0, "deg", "θ1, θ2 lower limits")
    joint_angle_max_deg: tuple[float, float] = spec((170.0, 170.0), -180.0, 180.0, "deg", "θ1, θ2 upper limits")
    base_rate_max: float = spec(0.05, 1e-4, 1.0, "rad/s", "largest base rate a rate command may ask for")

    def __post_init__(self) -> None:
        validate_fields(self)
        for i in range(2):
            if self.joint_angle_min_deg[i] >= self.joint_angle_max_deg[i]:
                raise ValueError(f"ActuatorLimits.joint_angle_min_deg[{i}] must be below joint_angle_max_deg[{i}]")

    @property
    def joint_angle_min(self) -> tuple[float, float]:
        """Lower joint limits (rad)."""
        return tuple(math.radians(v) for v in self.joint_angle_min_deg)  # type: ignore[return-value]

    @property
    def joint_angle_max(self) -> tuple[float, float]:
        """Upper joint limits (rad)."""
        return tuple(math.radians(v) for v in self.joint_angle_max_deg)  # type: ignore[return-value]


@dataclasses.dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the zero-mean white sensor noise (paper eqs 54–56)."""

    angle_deg: float = spec(0.1, 0.0, 10.0, "deg", "base attitude and joint angle encoders")
    rate_deg_s: float = spec(0.1, 0.0, 10.0, "deg/s", "base gyro and joint tachometers")
    camera_m: float = spec(0.005, 0.0, 1.0, "m", "hand-eye camera, per axis")
    wheel_momentum: float = spec(0.0, 0.0, 10.0, "N·m·s", "wheel tachometer (noise-free by default)")

    def __post_init__(self) -> None:
        validate_fields(self)
