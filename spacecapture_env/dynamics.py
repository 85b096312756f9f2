"""Reduced-coordinate dynamics of the free-floating robot — independent of pymunk.

Translation is eliminated by linear-momentum conservation (the system CoM stays
at the origin), leaving four coordinates: the absolute angles
φ = [φ0, φ1, φ2] of base and links and the wheel rotor angle φw.  Every CoM is
a fixed linear combination of unit vectors, r_i = Σ_k C[i, k]·u(φ_k), so the
kinetic energy is T = ½ φ̇ᵀ M(φ) φ̇ + ½ I_w φ̇w² with

    M[k, l] = D[k, l]·cos(φ_k − φ_l) + δ_kl·I_k,   D = Cᵀ diag(m) C,

and Lagrange's equations read M φ̈ + D∘sin(φ_k − φ_l)·φ̇_l² = Q.  Actuator
torques enter as Q = [−τ_w − τ1, τ1 − τ2, τ2] on the bodies and +τ_w on the
rotor (τ_w: torque on the rotor; the base receives −τ_w).

The model is used by the expert for prediction and feed-forward, and by the
tests to check the pymunk world.  User-facing coordinates are relative:
q = [θ0, θ1, θ2] with φ = T q, T lower-triangular ones.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from .kinematics import VirtualManipulator
from .params import RobotParams

# φ = T·q maps relative joint coordinates to absolute body angles.
REL_TO_ABS = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]])


@dataclasses.dataclass(frozen=True)
class FreeFloatingModel:
    """Lagrangian model of base + 2 links + wheel rotor with the CoM fixed at the origin."""

    params: RobotParams
    com_coeffs: np.ndarray  # C: r_i = Σ_k C[i,k] u(φ_k)  (m), 3×3
    ee_coeffs: np.ndarray  # p_e = Σ_k c_e[k] u(φ_k)  (m), 3
    coupling: np.ndarray  # D = Cᵀ diag(m) C  (kg·m²), 3×3
    body_inertias: np.ndarray  # [I_base_body, I1, I2] (kg·m²); base without rotor
    rotor_inertia: float  # I_w (kg·m²)

    @classmethod
    def from_params(cls, params: RobotParams) -> FreeFloatingModel:
        m = np.array(params.masses)
        a, b = params.joint_to_com, params.com_to_next
        # CoM positions relative to the base CoM, as coefficients of u(φ0), u(φ1), u(φ2).
        rel = np.array(
            [
                [0.0, 0.0, 0.0],
                [params.base_to_joint1, a[0], 0.0],
                [params.base_to_joint1, a[0] + b[0], a[1]],
            ]
        )
        shift = (m @ rel) / m.sum()  # system CoM relative to the base CoM
        com = rel - shift
        ee = com[2] + np.array([0.0, 0.0, b[1]])
        inertias = np.array(
            [params.base_inertia - params.wheel_rotor_inertia, params.link_inertias[0], params.link_inertias[1]]
        )
        return cls(params, com, ee, com.T @ np.diag(m) @ com, inertias, params.wheel_rotor_inertia)

    @functools.cached_property
    def virtual_manipulator(self) -> VirtualManipulator:
        """The same robot's virtual-manipulator kinematics (built once: GJM asks for it every step)."""
        return VirtualManipulator.from_params(self.params)

    # --- kinematic quantities ------------------------------------------------------
    def body_positions(self, abs_angles: Sequence[float]) -> np.ndarray:
        """CoM positions of base, link 1, link 2 (m, 3×2)."""
        u = np.column_stack([np.cos(abs_angles), np.sin(abs_angles)])
        return self.com_coeffs @ u

    def end_effector(self, abs_angles: Sequence[float]) -> np.ndarray:
        """End-effector position (m)."""
        u = np.column_stack([np.cos(abs_angles), np.sin(abs_angles)])
        return self.ee_coeffs @ u

    def mass_matrix(self, abs_angles: Sequence[float]) -> np.ndarray:
        """M(φ) of the three bodies in absolute angles (kg·m²); the rotor adds I_w on its own coordinate."""
        phi = np.asarray(abs_angles, dtype=float)
        diff = phi[:, None] - phi[None, :]
        mm = self.coupling * np.cos(diff)
        mm[np.diag_indices(3)] += self.body_inertias
        return mm

    def relative_mass_matrix(self, rel_angles: Sequence[float]) -> np.ndarray:
        """Generalized inertia in q = [θ0, θ1, θ2] with the wheel locked to the base (kg·m²)."""
        mm = self.mass_matrix(REL_TO_ABS @ np.asarray(rel_angles, dtype=float))
        mm[0, 0] += self.rotor_inertia
        return REL_TO_ABS.T @ mm @ REL_TO_ABS

    def momentum_coefficients(self, rel_angles: Sequence[float]) -> tuple[float, np.ndarray]:
        """(H_b, H_Θ): angular momentum of the bodies = H_b·ω0 + H_Θ·Θ̇ + (rotor spin) (kg·m²).

        H_b includes the rotor locked to the base; the wheel's own momentum
        relative to the base, h_w = I_w·(φ̇w − ω0), adds on top.
        """
        mm = self.relative_mass_matrix(rel_angles)
        return float(mm[0, 0]), mm[0, 1:].copy()

    def angular_momentum(self, rel_angles: Sequence[float], rel_rates: Sequence[float], wheel_momentum: float) -> float:
        """Total angular momentum about the system CoM (N·m·s)."""
        h_b, h_theta = self.momentum_coefficients(rel_angles)
        return h_b * rel_rates[0] + float(h_theta @ np.asarray(rel_rates[1:])) + wheel_momentum

    def generalized_jacobian(
        self, rel_angles: Sequence[float], initial_momentum: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Free-floating (wheel idle) generalized Jacobian J_g (Umetani & Yoshida).

        With the rotor spinning freely, the bodies' momentum H_b·ω0 + H_Θ·Θ̇ is
        conserved, so ω0 = (L − H_Θ·Θ̇)/H_b and v_e = J_g·Θ̇ + v_drift.  Returns
        (J_g (2×2, m/rad), v_drift (2, m/s)); v_drift is zero when L = 0.
        """
        vm = self.virtual_manipulator
        h_b, h_theta = self.momentum_coefficients(rel_angles)
        j_b, j_m = vm.jacobians(rel_angles[0], rel_angles[1:])
        j_g = j_m - np.outer(j_b, h_theta) / h_b
        return j_g, j_b * (initial_momentum / h_b)

    # --- dynamics ---------------------------------------------------------------------
    def accelerations(
        self, abs_angles: np.ndarray, abs_rates: np.ndarray, torques: Sequence[float]
    ) -> tuple[np.ndarray, float]:
        """(φ̈ of the bodies, φ̈w of the rotor) for torques [τ_w on rotor, τ1, τ2] (N·m)."""
        tau_w, tau1, tau2 = torques
        diff = abs_angles[:, None] - abs_angles[None, :]
        mm = self.coupling * np.cos(diff)
        mm[np.diag_indices(3)] += self.body_inertias
        centrifugal = (self.coupling * np.sin(diff)) @ (abs_rates * abs_rates)
        q = np.array([-tau_w - tau1, tau1 - tau2, tau2])
        return np.linalg.solve(mm, q - centrifugal), tau_w / self.rotor_inertia

    def wheel_torque_for_base_acceleration(
        self,
        rel_angles: Sequence[float],
        rel_rates: Sequence[float],
        joint_torques: Sequence[float],
        base_acceleration: float,
    ) -> float:
        """Torque on the base from the wheel (N·m) that gives ``base_acceleration`` (rad/s²).

        This is the coordinated controller's feed-forward: it cancels the
        reaction of the arm's joint torques [τ1, τ2] (N·m) and of its
        centrifugal coupling on the base.  The rotor receives the opposite.
        """
        phi = REL_TO_ABS @ np.asarray(rel_angles, dtype=float)
        rates = REL_TO_ABS @ np.asarray(rel_rates, dtype=float)
        mm = self.mass_matrix(phi)
        diff = phi[:, None] - phi[None, :]
        centrifugal = (self.coupling * np.sin(diff)) @ (rates * rates)
        q = np.array([-joint_torques[0], joint_torques[0] - joint_torques[1], joint_torques[1]])
        inv = np.linalg.inv(mm)
        free_accel = float((inv @ (q - centrifugal))[0])
        # φ̈0 = free_accel + inv[0,0]·τ_base  (τ_base enters the base row only)
        return (base_acceleration - free_accel) / float(inv[0, 0])

    def simulate(
        self,
        rel_angles: Sequence[float],
        rel_rates: Sequence[float],
        wheel_momentum: float,
        torque_profile: Callable[[float], Sequence[float]],
        duration: float,
        sample_times: np.ndarray,
        rtol: float = 1e-11,
        atol: float = 1e-12,
        max_step: float = np.inf,
    ) -> dict[str, np.ndarray]:
        """Integrate tightly (DOP853) from a relative state under ``torque_profile(t) -> [τ_w, τ1, τ2]``.

        τ_w is the torque on the rotor (the base feels −τ_w).  Returns arrays
        sampled at ``sample_times``: rel_angles (n×3), rel_rates (n×3),
        wheel_momentum (n), end_effector (n×2), base_position (n×2).
        """
        phi0 = REL_TO_ABS @ np.asarray(rel_angles, dtype=float)
        rates0 = REL_TO_ABS @ np.asarray(rel_rates, dtype=float)
        wheel_abs_rate = rates0[0] + wheel_momentum / self.rotor_inertia
        y0 = np.concatenate([phi0, [0.0], rates0, [wheel_abs_rate]])

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            acc, acc_w = self.accelerations(y[:3], y[4:7], torque_profile(t))
            return np.concatenate([y[4:8], acc, [acc_w]])

        sol = solve_ivp(
            rhs, (0.0, duration), y0, method="DOP853", t_eval=sample_times, rtol=rtol, atol=atol, max_step=max_step
        )
        if not sol.success:
            raise RuntimeError(f"model integration failed: {sol.message}")
        inv = np.linalg.inv(REL_TO_ABS)
        phi = sol.y[:3].T
        rates = sol.y[4:7].T
        return {
            "t": sol.t,
            "rel_angles": phi @ inv.T,
            "rel_rates": rates @ inv.T,
            "wheel_momentum": self.rotor_inertia * (sol.y[7] - sol.y[4]),
            "end_effector": np.array([self.end_effector(p) for p in phi]),
            "base_position": np.array([self.body_positions(p)[0] for p in phi]),
        }
