"""The classical capture baselines: attitude hold, and free-floating control with the generalized Jacobian.

* ``"attitude-hold"`` — the wheel holds the initial attitude; the arm uses
  resolved-rate control in that attitude's fixed CWS.
* ``"gjm"`` — Umetani & Yoshida's resolved motion rate control with the
  generalized Jacobian (the paper's eq 2); wheel idle (free-floating).  It aims
  where it is sure to reach whatever the base does: the chord of the path with the GWS.
"""

from __future__ import annotations

import numpy as np

from . import compiled_decision, decision_kernels, planning
from .capture import CaptureChoice, CapturePolicy
from .robot_model import Reading


class AttitudeHoldPolicy(CapturePolicy):
    """Wheel holds the initial attitude; resolved-rate arm control in that fixed CWS."""

    name = "attitude-hold"
    compiled_law = compiled_decision.HOLD_ATTITUDE

    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        return self.initial_attitude

    def capture_target(self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float) -> CaptureChoice | None:
        lim = self.knowledge.limits
        elbow = 1.0 if r.joint_angles[1] >= 0 else -1.0
        return planning.best_capture_configuration(
            self.vm,
            attitude,
            p,
            v,
            elbow,
            lim.joint_angle_min,
            lim.joint_angle_max,
            prefer=self.preferred_configuration(r),
        )


class GJMPolicy(CapturePolicy):
    """Free-floating resolved motion rate control with the generalized Jacobian (wheel idle)."""

    name = "gjm"
    uses_wheel = False
    compiled_law = compiled_decision.GWS_AIM
    JG_DAMPING = 0.05  # m: damped least squares on J_g near singularity

    def attitude_goal(self, r: Reading, p: np.ndarray, v: np.ndarray) -> float | None:
        return None

    def capture_target(self, r: Reading, p: np.ndarray, v: np.ndarray, attitude: float) -> CaptureChoice | None:
        # Aim inside the GWS, reachable whatever the base turns to; else at the path's closest point to the CoM.
        (p_x, p_y), (v_x, v_y) = p.tolist(), v.tolist()
        found, x, y, time_to_point = decision_kernels.gws_aim(p_x, p_y, v_x, v_y, self.vm.gws_radius)
        if not found:
            return None
        return np.array(r.joint_angles), np.array([x, y]), 0.0, time_to_point, 1

    def plan_joint_rates(self, r: Reading, v_ed: np.ndarray, omega0_d: float) -> np.ndarray:
        """Θ̇d = J_gᵀ (J_g J_gᵀ + λ² I)⁻¹ v_ed, damped least squares on the generalized Jacobian.

        J_g = Ĵ_m2 − Ĵ_b2 H_Θ / H_b is the model's ``generalized_jacobian``, built from this decision's
        locked inertia (the policy's mass matrix, already computed); one compiled call
        (:func:`baselines.decision_kernels.generalized_joint_rates`, the 2×2 solve written out).
        """
        q = (r.base_attitude, *r.joint_angles.tolist())
        h_b, h1, h2 = self.decision_mass_matrix(q)[0].tolist()
        vm, (v_x, v_y) = self.vm, v_ed.tolist()
        rates = decision_kernels.generalized_joint_rates(
            vm.b0_hat, vm.L1_hat, vm.L2_hat, q[0], q[1], q[2], h_b, h1, h2, v_x, v_y, self.JG_DAMPING**2
        )
        return np.array(rates)
