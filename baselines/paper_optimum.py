"""The noise-free optimum of the paper's §4 case: θ0_bst (eq 28) and Θ_bst (eqs 29–34) on the exact line.

    python -m baselines.paper_optimum

The paper's §4 reports θ0_bst = 135.02° and Θ_bst = [34.93°, −65.64°] from noisy,
predicted paths; this prints what the same planner gives on the exact line of
eqs 58–60, on the arm's starting (elbow-down) branch within the joint limits.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from spacecapture_env.kinematics import VirtualManipulator
from spacecapture_env.params import ActuatorLimits, RobotParams
from spacecapture_env.scenario import PAPER_SCENARIO

from . import planning


def noise_free_optimum() -> dict[str, float | list[float]]:
    """θ0_bst (deg); Θ at the foot M (deg) and its D; the N = 100 grid's Θ_bst (deg), p_bst (m), D, time (s)."""
    vm = VirtualManipulator.from_params(RobotParams())
    limits = ActuatorLimits()
    target = PAPER_SCENARIO["target"]
    start, velocity = np.array(target["start"], float), np.array(target["velocity"], float)
    elbow = math.copysign(1.0, PAPER_SCENARIO["joint_angles_deg"][1])  # the branch the arm starts on
    attitude, foot = planning.rendezvous_attitude(start, velocity)
    # D depends on θ2 alone and is largest where the elbow bends most: at the chord point nearest the CWS
    # centre, i.e. the perpendicular's foot M (eq 27) — the optimum the N-point grid approximates.
    m1, m2, _ = vm.inverse_kinematics_batch(foot[None, :], attitude, elbow)
    best = planning.best_capture_configuration(
        vm, attitude, start, velocity, elbow, limits.joint_angle_min, limits.joint_angle_max
    )
    if best is None:  # pragma: no cover - the paper's line crosses the CWS at θ0_bst
        raise RuntimeError("no feasible chord point on the paper's line")
    config, point, dexterity, time_to_point, _ = best
    return {
        "rendezvous_attitude_deg": math.degrees(attitude),
        "optimum_at_foot_deg": [math.degrees(float(m1[0])), math.degrees(float(m2[0]))],
        "optimum_dexterity": float(vm.dexterity_batch(m2)[0]),
        "capture_configuration_deg": [math.degrees(a) for a in config],
        "capture_point_m": [float(x) for x in point],
        "dexterity": dexterity,
        "time_to_capture_point_s": time_to_point,
    }


def main(argv: list[str] | None = None) -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    o = noise_free_optimum()
    m1, m2 = o["optimum_at_foot_deg"]
    t1, t2 = o["capture_configuration_deg"]
    x, y = o["capture_point_m"]
    print(
        f"noise-free optimum: θ0_bst {o['rendezvous_attitude_deg']:.2f}°, Θ_bst [{m1:.2f}°, {m2:.2f}°] "
        f"at the chord's midpoint M, dexterity {100 * o['optimum_dexterity']:.1f} %"
    )
    print(
        f"on the paper's N = {planning.CHORD_POINTS} chord points: Θ_bst [{t1:.2f}°, {t2:.2f}°], "
        f"p_bst ({x:.3f}, {y:.3f}) m, dexterity {100 * o['dexterity']:.1f} %, "
        f"target reaches p_bst at {o['time_to_capture_point_s']:.1f} s"
    )


if __name__ == "__main__":
    main()
