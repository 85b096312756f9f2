"""Physics validation against the independent reduced-coordinate model.

    python -m spacecapture_env.validation [--substeps-ms 1 2 2.5 5] [--json FILE]

Prints, per physics sub-step:
* the end effector of the pymunk world against the virtual-manipulator formula (eq 14);
* the world against ``FreeFloatingModel`` (DOP853, rtol 1e-11) after 60 s of a held
  (zero-order-hold, 50 ms) smooth torque profile inside the actuator limits;
* the largest |angular momentum| and |linear momentum| over 60 s of random held torques
  (seeded), with the joint pivots' ``error_bias`` at 0 (ours) and at pymunk's default.
The tests check the same quantities against fixed tolerances; this prints the numbers.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pymunk

from .dynamics import FreeFloatingModel
from .kinematics import VirtualManipulator
from .params import ActuatorLimits, RobotParams
from .world import RobotWorld

DECISION_S = 0.05
DURATION_S = 60.0
START_DEG = (120.0, 100.0, -90.0)  # keeps the smooth profile inside the joint limits and speed limits
DEFAULT_ERROR_BIAS = pow(1.0 - 0.1, 60.0)  # pymunk's documented default


def smooth_torques(k: int) -> tuple[float, float, float]:
    """Held profile at decision step k: (torque on the base, τ1, τ2) in N·m."""
    t = k * DECISION_S
    return 0.1 * math.cos(0.3 * t), 0.1 * math.sin(0.4 * t + 0.3), 0.05 * math.sin(0.7 * t + 1.0)


def world_vs_model(substep: float) -> dict[str, float]:
    params, limits = RobotParams(), ActuatorLimits()
    model = FreeFloatingModel.from_params(params)
    vm = VirtualManipulator.from_params(params)
    q0 = np.radians(START_DEG)
    world = RobotWorld(params, limits, substep, 0.05)
    world.set_state(q0[0], q0[1:])
    n = round(DURATION_S / DECISION_S)
    eq14_err = 0.0
    for k in range(n):
        tau_b, tau1, tau2 = smooth_torques(k)
        world.set_torques(tau_b, (tau1, tau2))
        world.step(DECISION_S)
        s = world.sense()
        eq14_err = max(eq14_err, float(np.hypot(*(np.array(s[7:9]) - vm.end_effector(s[0], s[2:4])))))

    def profile(t: float) -> tuple[float, float, float]:
        tau_b, tau1, tau2 = smooth_torques(min(int(t / DECISION_S + 1e-9), n - 1))
        return -tau_b, tau1, tau2  # the model's first entry is the torque on the rotor

    ref = model.simulate(q0, [0.0, 0.0, 0.0], 0.0, profile, DURATION_S, np.array([DURATION_S]), max_step=DECISION_S / 4)
    s = world.sense()
    return {
        "ee_vs_eq14_max_m": eq14_err,
        "ee_vs_model_60s_m": float(np.hypot(*(np.array(s[7:9]) - ref["end_effector"][-1]))),
        "attitude_vs_model_60s_deg": abs(math.degrees(s[0] - ref["rel_angles"][-1][0])),
        "wheel_momentum_vs_model_60s": abs(s[6] - ref["wheel_momentum"][-1]),
    }


def random_torque_momenta(substep: float, error_bias: float, seed: int = 0) -> dict[str, float]:
    params, limits = RobotParams(), ActuatorLimits()
    world = RobotWorld(params, limits, substep, 0.05)
    for pivot in (world.pivot1, world.pivot2):
        pivot.error_bias = error_bias
    world.set_state(math.radians(120.0), np.radians([100.0, -90.0]))
    rng = np.random.default_rng(seed)
    scale = np.array([limits.wheel_torque_max, *limits.joint_torque_max])
    worst_l = worst_p = 0.0
    for _ in range(round(DURATION_S / DECISION_S)):
        a = rng.uniform(-1.0, 1.0, 3) * scale
        world.set_torques(a[0], a[1:])
        world.step(DECISION_S)
        s = world.sense()
        worst_l = max(worst_l, abs(s[11]))
        worst_p = max(worst_p, math.hypot(s[12], s[13]))
    return {"max_abs_angular_momentum": worst_l, "max_abs_linear_momentum": worst_p}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--substeps-ms", type=float, nargs="+", default=[1.0, 2.0, 2.5, 5.0])
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args(argv)
    if any(not (0.1 <= h <= 10.0) for h in args.substeps_ms):
        parser.error("--substeps-ms values must lie in [0.1, 10] ms")
    results = {}
    for h_ms in args.substeps_ms:
        h = h_ms / 1000.0
        row = world_vs_model(h)
        row.update({f"{k}_error_bias_0": v for k, v in random_torque_momenta(h, 0.0).items()})
        row.update({f"{k}_error_bias_default": v for k, v in random_torque_momenta(h, DEFAULT_ERROR_BIAS).items()})
        results[f"{h_ms:g} ms"] = row
        print(f"sub-step {h_ms:g} ms")
        for key, value in row.items():
            print(f"  {key:>52}: {value:.3e}")
    print(f"(pymunk {pymunk.version}; 60 s at 20 Hz decisions; random torques over the full actuator ranges)")
    if args.json:
        from .io import atomic_write_text

        atomic_write_text(args.json, json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
