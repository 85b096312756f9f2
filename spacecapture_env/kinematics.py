"""Virtual-manipulator kinematics and workspaces of the free-floating robot.

Linear-momentum conservation pins the system centre of mass at the origin, so
the end effector is a fixed-length chain of *virtual links* from the origin
(paper eqs 3–6, 14):  p_e = b̂0·u(θ0) + L̂1·u(θ0+θ1) + L̂2·u(θ0+θ1+θ2), with
u(φ) = [cos φ, sin φ].  Everything here is plain geometry of that chain:
Jacobians (eqs 15–18), the base-frame inverse with its damped form (eqs 45–46,
eq 46 corrected as below), inverse kinematics, and the workspaces and
capture cases of §3.1 (eqs 23–26).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from .params import RobotParams

CASE_DESCRIPTIONS = {
    "A": "path crosses the guaranteed workspace (GWS)",
    "B": "path misses the GWS but crosses the current attitude's constrained workspace (CWS)",
    "C": "path misses the current CWS but crosses the reachable workspace (RWS)",
    "D": "path misses the RWS: unreachable without moving the base's centre (thrusters)",
}


@dataclasses.dataclass(frozen=True)
class VirtualManipulator:
    """Virtual link lengths (m) of a robot, from eq 6."""

    b0_hat: float
    a_hat: tuple[float, float]
    b_hat: tuple[float, float]

    @classmethod
    def from_params(cls, params: RobotParams) -> VirtualManipulator:
        m = params.masses
        total = params.total_mass
        a_hat = tuple(sum(m[: i + 1]) / total * params.joint_to_com[i] for i in range(2))
        b_hat = tuple(sum(m[: i + 2]) / total * params.com_to_next[i] for i in range(2))
        return cls(b0_hat=m[0] / total * params.base_to_joint1, a_hat=a_hat, b_hat=b_hat)  # type: ignore[arg-type]

    @property
    def L1_hat(self) -> float:
        """L̂1 = â1 + b̂1 (m)."""
        return self.a_hat[0] + self.b_hat[0]

    @property
    def L2_hat(self) -> float:
        """L̂2 = â2 + b̂2 (m)."""
        return self.a_hat[1] + self.b_hat[1]

    # --- workspaces (eqs 23–26) -------------------------------------------------------
    @property
    def rws_radius(self) -> float:
        """Reachable workspace radius, centred on the system CoM (m)."""
        return self.b0_hat + self.L1_hat + self.L2_hat

    @property
    def cws_radius(self) -> float:
        """Attitude-constrained workspace radius (m)."""
        return self.L1_hat + self.L2_hat

    @property
    def gws_radius(self) -> float:
        """Guaranteed workspace radius, centred on the system CoM (m)."""
        return abs(self.L1_hat + self.L2_hat - self.b0_hat)

    def cws_center(self, base_attitude: float) -> np.ndarray:
        """Centre of the CWS for a base held at ``base_attitude`` (rad): b̂0·u(θ0)."""
        return self.b0_hat * np.array([math.cos(base_attitude), math.sin(base_attitude)])

    # --- forward kinematics and Jacobians ------------------------------------------
    def end_effector(self, base_attitude: float, joint_angles: Sequence[float]) -> np.ndarray:
        """End-effector position p_e (m, inertial frame at the system CoM), eq 14."""
        phi1 = base_attitude + joint_angles[0]
        phi2 = phi1 + joint_angles[1]
        return np.array(
            [
                self.b0_hat * math.cos(base_attitude) + self.L1_hat * math.cos(phi1) + self.L2_hat * math.cos(phi2),
                self.b0_hat * math.sin(base_attitude) + self.L1_hat * math.sin(phi1) + self.L2_hat * math.sin(phi2),
            ]
        )

    def jacobians(self, base_attitude: float, joint_angles: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """(Ĵ_b2, Ĵ_m2) of eqs 16–17: v_e = Ĵ_b2·ω0 + Ĵ_m2·Θ̇ (inertial frame)."""
        phi1 = base_attitude + joint_angles[0]
        phi2 = phi1 + joint_angles[1]
        s01, c01, s012, c012 = math.sin(phi1), math.cos(phi1), math.sin(phi2), math.cos(phi2)
        p = self.end_effector(base_attitude, joint_angles)
        j_b = np.array([-p[1], p[0]])
        j_m = np.array(
            [
                [-self.L1_hat * s01 - self.L2_hat * s012, -self.L2_hat * s012],
                [self.L1_hat * c01 + self.L2_hat * c012, self.L2_hat * c012],
            ]
        )
        return j_b, j_m

    def base_frame_inverse(self, joint_angles: Sequence[float], damping: float = 0.0) -> np.ndarray:
        """(⁰Ĵ_m2)⁻¹ of eq 45; with ``damping`` λ_s > 0 the damped reciprocal of eq 46.

        The damped form replaces 1/k_s by k_s/(k_s² + λ_s²) with k_s = sin θ2,
        keeping eq 45's matrix (the printed eq 46 has c12/s12 where c1/s1 belong
        and drops the k_s factor: inverting eq 45's matrix shows both misprints).
        """
        scale, rows = self.base_frame_inverse_factors(joint_angles, damping)
        return scale * np.array(rows)

    def base_frame_inverse_factors(
        self, joint_angles: Sequence[float], damping: float = 0.0
    ) -> tuple[float, tuple[tuple[float, float], tuple[float, float]]]:
        """:meth:`base_frame_inverse` as (scale, rows) in Python floats: the matrix is scale · rows.

        For callers that apply it to a vector in floats (the planner's joint rates, once per decision).
        """
        t1, t2 = float(joint_angles[0]), float(joint_angles[1])
        s1, c1 = math.sin(t1), math.cos(t1)
        s12, c12 = math.sin(t1 + t2), math.cos(t1 + t2)
        k_s = math.sin(t2)
        recip = k_s / (k_s * k_s + damping * damping) if damping > 0.0 else 1.0 / k_s
        scale = recip / (self.L1_hat * self.L2_hat)
        l1, l2 = self.L1_hat, self.L2_hat
        return scale, ((l2 * c12, l2 * s12), (-l1 * c1 - l2 * c12, -l1 * s1 - l2 * s12))

    def dexterity(self, base_attitude: float, joint_angles: Sequence[float]) -> float:
        """D = 1/cond(Ĵ_m2) in [0, 1] (eqs 32–33; the paper prints it in %)."""
        _, j_m = self.jacobians(base_attitude, joint_angles)
        sv = np.linalg.svd(j_m, compute_uv=False)
        return float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0

    def inverse_kinematics(
        self, point: Sequence[float], base_attitude: float, elbow_sign: float
    ) -> tuple[float, float] | None:
        """Joint angles [θ1, θ2] (rad) that put the end effector at ``point`` with the base at ``base_attitude``.

        ``elbow_sign`` picks the branch: sign of θ2 (negative: elbow down, the
        branch the paper's arm starts on).  Returns None when out of reach.
        """
        rel = np.asarray(point, dtype=float) - self.cws_center(base_attitude)
        r2 = float(rel @ rel)
        l1, l2 = self.L1_hat, self.L2_hat
        c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        if c2 > 1.0 or c2 < -1.0:
            return None
        t2 = math.copysign(math.acos(c2), elbow_sign if elbow_sign != 0 else 1.0)
        phi = math.atan2(rel[1], rel[0]) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
        t1 = wrap_angle(phi - base_attitude)
        return t1, t2

    def dexterity_batch(self, elbow_angles: np.ndarray) -> np.ndarray:
        """Vectorized D = 1/cond(Ĵ_m2): it depends on θ2 alone (the base and θ1 only rotate Ĵ_m2).

        From ‖Ĵ‖_F² = L̂1² + 2L̂2² + 2L̂1L̂2·cos θ2 and det Ĵ = L̂1L̂2·sin θ2, the singular values are
        σ² = (F ± √(F² − 4·det²))/2.
        """
        l1, l2 = self.L1_hat, self.L2_hat
        frob = l1 * l1 + 2.0 * l2 * l2 + 2.0 * l1 * l2 * np.cos(elbow_angles)
        det = l1 * l2 * np.sin(elbow_angles)
        root = np.sqrt(np.maximum(frob * frob - 4.0 * det * det, 0.0))
        return np.sqrt(np.maximum(frob - root, 0.0) / (frob + root))

    def inverse_kinematics_batch(
        self, points: np.ndarray, base_attitude: float, elbow_sign: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorized :meth:`inverse_kinematics` over N×2 points: (θ1, θ2, reachable mask)."""
        rel = np.asarray(points, dtype=float) - self.cws_center(base_attitude)
        r2 = np.einsum("ij,ij->i", rel, rel)
        l1, l2 = self.L1_hat, self.L2_hat
        c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        reachable = np.abs(c2) <= 1.0
        t2 = np.arccos(np.clip(c2, -1.0, 1.0)) * (1.0 if elbow_sign >= 0 else -1.0)
        phi = np.arctan2(rel[:, 1], rel[:, 0]) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
        t1 = (phi - base_attitude + np.pi) % (2.0 * np.pi) - np.pi
        return t1, t2, reachable

    # --- capture cases ----------------------------------------------------------------
    def classify_points(self, path_points: np.ndarray, base_attitude: float) -> str:
        """Capture case ("A"–"D") of a sampled path (N×2, m) for the current base attitude (rad)."""
        pts = np.asarray(path_points, dtype=float)
        r = np.hypot(pts[:, 0], pts[:, 1])
        if np.any(r <= self.gws_radius):
            return "A"
        if np.any(np.hypot(*(pts - self.cws_center(base_attitude)).T) <= self.cws_radius):
            return "B"
        if np.any(r <= self.rws_radius):
            return "C"
        return "D"


def wrap_angle(angle: float) -> float:
    """Wrap an angle (rad) into [-π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def line_chord(
    point: Sequence[float], direction: Sequence[float], center: Sequence[float], radius: float
) -> tuple[float, float] | None:
    """Parameters (s1, s2), s1 ≤ s2, where the line point + s·direction meets a circle; None if it misses."""
    p = np.asarray(point, dtype=float) - np.asarray(center, dtype=float)
    d = np.asarray(direction, dtype=float)
    a = float(d @ d)
    if a == 0.0:
        return None
    b = float(p @ d)
    c = float(p @ p) - radius * radius
    disc = b * b - a * c
    if disc < 0.0:
        return None
    root = math.sqrt(disc)
    return (-b - root) / a, (-b + root) / a
