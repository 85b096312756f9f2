"""The scripted policies of ``baselines``: the CP&C planner's pieces, the Kalman filter, the expert on the paper case.

Hand-computed reference values come from the noise-free paper path (method-notes §5): the line through
(−4, −1) m with velocity (0.0495, 0.0495) m/s, i.e. x − y + 3 = 0, 2.1213 m from the system CoM.
"""

import copy
import gc
import math
import time
import types
import weakref

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import POLICIES, RobotKnowledge, decision_kernels, make_policy, planning
from baselines.policies import WARMUP_STEPS, CPCPolicy
from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.estimation import TargetKalmanFilter
from spacecapture_env.kinematics import VirtualManipulator
from spacecapture_env.params import ActuatorLimits, RobotParams
from spacecapture_env.target import TargetMotion

PATH_START = np.array([-4.0, -1.0])
PATH_VELOCITY = np.array([0.0495, 0.0495])
SPEED = float(np.linalg.norm(PATH_VELOCITY))
THETA0_BST = math.radians(135.0)
CONFIG_BST_DEG = np.array([33.0, -65.2])  # method-notes §5, noise-free, elbow-down branch
DT = 0.05
L_MAX = 12.0 / 1.5  # eq 48: the wheel's 12 N·m·s over the safety factor


@pytest.fixture(scope="module")
def vm():
    return VirtualManipulator.from_params(RobotParams())


@pytest.fixture(scope="module")
def limits():
    return ActuatorLimits()


def _make_paper_env():
    return gym.make("SpaceCapture-Paper-v1")


# --- 1. planner pieces against hand-computed values -------------------------------------------------
def test_virtual_link_lengths_match_method_notes(vm):
    assert vm.b0_hat == pytest.approx(0.47619, abs=1e-5)
    assert vm.L1_hat == pytest.approx(0.96429, abs=1e-5)
    assert vm.L2_hat == pytest.approx(0.98810, abs=1e-5)


def test_rendezvous_attitude_of_paper_path():
    theta, foot = planning.rendezvous_attitude(PATH_START, PATH_VELOCITY)
    assert math.degrees(theta) == pytest.approx(135.0, abs=0.01)
    np.testing.assert_allclose(foot, [-1.5, 1.5], atol=1e-12)
    # The foot is on the line x − y + 3 = 0 and perpendicular to it from the origin.
    assert foot[0] - foot[1] + 3.0 == pytest.approx(0.0, abs=1e-12)
    assert float(foot @ PATH_VELOCITY) == pytest.approx(0.0, abs=1e-12)
    # Independent of where on the line the point is and of the speed along it.
    theta2, foot2 = planning.rendezvous_attitude(np.array([1.0, 4.0]), 3.0 * PATH_VELOCITY)
    assert theta2 == pytest.approx(theta, abs=1e-12)
    np.testing.assert_allclose(foot2, foot, atol=1e-12)


def _hand_computed_midpoint_configuration(vm):
    """IK at the chord midpoint M = (−1.5, 1.5), by hand (law of cosines), base at 135°."""
    rel = np.array([-1.5, 1.5]) - vm.b0_hat * np.array([math.cos(THETA0_BST), math.sin(THETA0_BST)])
    r = float(np.hypot(*rel))
    l1, l2 = vm.L1_hat, vm.L2_hat
    t2 = -math.acos((r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    t1 = math.atan2(rel[1], rel[0]) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2)) - THETA0_BST
    return np.array([t1, t2]), r


def test_best_capture_configuration_of_paper_path(vm, limits):
    best = planning.best_capture_configuration(
        vm, THETA0_BST, PATH_START, PATH_VELOCITY, -1.0, limits.joint_angle_min, limits.joint_angle_max
    )
    assert best is not None
    config, point, dexterity, time_to_point, feasible = best
    assert feasible == planning.CHORD_POINTS == 100
    # D depends on θ2 only and grows with the elbow bend up to |θ2| ≈ 131°; along the chord the bend is largest
    # where the chord is closest to the CWS centre, i.e. at the midpoint M, so Θ_bst sits next to M.
    hand, r_m = _hand_computed_midpoint_configuration(vm)
    np.testing.assert_allclose(np.degrees(hand), CONFIG_BST_DEG, atol=0.1)
    # The 100 chord points are spaced chord/99 apart and M falls between two of them, so the chosen point is up
    # to half a spacing from M: θ1 (a rotation about the CWS centre) moves by up to that over r_M; θ2 is flat there.
    chord = planning.line_chord(PATH_START, PATH_VELOCITY / SPEED, vm.cws_center(THETA0_BST), vm.cws_radius)
    half_spacing = 0.5 * (chord[1] - chord[0]) / (planning.CHORD_POINTS - 1)
    assert np.linalg.norm(point - np.array([-1.5, 1.5])) <= half_spacing + 1e-9
    theta1_tol = math.degrees(half_spacing / r_m) + 0.01
    assert math.degrees(config[0]) == pytest.approx(math.degrees(hand[0]), abs=theta1_tol)
    assert math.degrees(config[0]) == pytest.approx(CONFIG_BST_DEG[0], abs=max(0.3, theta1_tol + 0.05))
    assert math.degrees(config[1]) == pytest.approx(CONFIG_BST_DEG[1], abs=0.3)
    assert dexterity == pytest.approx(0.249, abs=0.005)
    assert dexterity == pytest.approx(vm.dexterity(THETA0_BST, config), abs=1e-12)
    # Time to p_bst from the start point: |M − p_t0| / |v| = 2.5·√2 / 0.07 = 50.505 s, ± half a spacing.
    assert time_to_point == pytest.approx(50.5, abs=0.5)
    assert time_to_point == pytest.approx(50.50505, abs=half_spacing / SPEED + 1e-6)
    # The capture configuration really puts the end effector at p_bst, which is on the path.
    np.testing.assert_allclose(vm.end_effector(THETA0_BST, config), point, atol=1e-9)
    assert point[0] - point[1] + 3.0 == pytest.approx(0.0, abs=1e-12)
    # No chord point is more dexterous (the planner returned the max over the feasible ones).
    s = np.linspace(chord[0], chord[1], 1001)[1:-1]
    _, t2, ok = vm.inverse_kinematics_batch(PATH_START + np.outer(s, PATH_VELOCITY / SPEED), THETA0_BST, -1.0)
    assert ok.all()
    assert vm.dexterity_batch(t2).max() <= dexterity + 1e-4  # a finer grid gains only the half-spacing's D slope


def test_best_capture_configuration_elbow_up_mirrors(vm, limits):
    up = planning.best_capture_configuration(
        vm, THETA0_BST, PATH_START, PATH_VELOCITY, 1.0, limits.joint_angle_min, limits.joint_angle_max
    )
    down = planning.best_capture_configuration(
        vm, THETA0_BST, PATH_START, PATH_VELOCITY, -1.0, limits.joint_angle_min, limits.joint_angle_max
    )
    assert up[0][1] == pytest.approx(-down[0][1], abs=1e-12)
    assert up[2] == pytest.approx(down[2], abs=1e-12)


def test_best_capture_configuration_respects_tight_joint_limits(vm, limits):
    jmin = (limits.joint_angle_min[0], math.radians(-60.0))
    jmax = (limits.joint_angle_max[0], 0.0)
    best = planning.best_capture_configuration(vm, THETA0_BST, PATH_START, PATH_VELOCITY, -1.0, jmin, jmax)
    assert best is not None
    config, point, dexterity, _, feasible = best
    assert 0 < feasible < planning.CHORD_POINTS
    assert jmin[0] <= config[0] <= jmax[0]
    assert jmin[1] <= config[1] <= jmax[1]
    # The unconstrained optimum (θ2 ≈ −65°) is excluded, so the result is less dexterous but still on the path.
    assert dexterity < 0.249
    np.testing.assert_allclose(vm.end_effector(THETA0_BST, config), point, atol=1e-9)
    # θ1 limits bite too: a window that excludes every chord point leaves nothing.
    none = planning.best_capture_configuration(
        vm, THETA0_BST, PATH_START, PATH_VELOCITY, -1.0, (math.radians(100.0), -math.pi), (math.radians(110.0), 0.0)
    )
    assert none is None


def test_best_capture_configuration_none_when_line_misses_cws(vm, limits):
    # y = 4: 4 m from the CoM, more than the CWS centre's 0.476 m plus the 1.952 m radius (and the RWS).
    result = planning.best_capture_configuration(
        vm,
        THETA0_BST,
        np.array([-6.0, 4.0]),
        np.array([0.05, 0.0]),
        -1.0,
        limits.joint_angle_min,
        limits.joint_angle_max,
    )
    assert result is None
    # Crossing the RWS but missing this attitude's CWS (Case C geometry) also gives None for this attitude.
    result = planning.best_capture_configuration(
        vm, math.radians(-45.0), PATH_START, PATH_VELOCITY, -1.0, limits.joint_angle_min, limits.joint_angle_max
    )
    assert result is None
    # A target at rest has no line.
    assert (
        planning.best_capture_configuration(
            vm, THETA0_BST, PATH_START, np.zeros(2), -1.0, limits.joint_angle_min, limits.joint_angle_max
        )
        is None
    )


def test_best_capture_configuration_is_stable_on_an_exact_line(vm, limits):
    prefer = np.radians([150.0, -90.0])  # the paper's start configuration
    arrivals = []
    for k in range(0, 960):  # until ~2 s before the target reaches M
        t = k * DT
        best = planning.best_capture_configuration(
            vm,
            THETA0_BST,
            PATH_START + PATH_VELOCITY * t,
            PATH_VELOCITY,
            -1.0,
            limits.joint_angle_min,
            limits.joint_angle_max,
            prefer=prefer,
        )
        prefer = best[0]
        arrivals.append(t + best[3])
    # Nothing about the line changes, so neither should the capture point: at most a grid spacing (2.1 cm, 0.3 s).
    chord = planning.line_chord(PATH_START, PATH_VELOCITY / SPEED, vm.cws_center(THETA0_BST), vm.cws_radius)
    spacing_s = (chord[1] - chord[0]) / (planning.CHORD_POINTS - 1) / SPEED
    assert max(arrivals) - min(arrivals) <= spacing_s + 1e-6


def test_dexterity_batch_equals_svd_dexterity(vm):
    elbows = np.concatenate([np.linspace(-math.pi, math.pi, 2001), [0.0, math.pi, -math.pi, 1e-3, -1e-3]])
    batch = vm.dexterity_batch(elbows)
    for base, shoulder in [(0.0, 0.0), (1.3, -2.0), (-2.5, 0.7)]:  # D must not depend on θ0 or θ1
        svd = np.array([vm.dexterity(base, (shoulder, t2)) for t2 in elbows])
        np.testing.assert_allclose(batch, svd, rtol=0, atol=1e-12)
    assert np.all((batch >= 0.0) & (batch <= 1.0))
    assert batch[elbows == 0.0][0] == pytest.approx(0.0, abs=1e-12)


def test_inverse_kinematics_batch_matches_scalar_and_round_trips(vm):
    rng = np.random.default_rng(7)
    lo, hi = abs(vm.L1_hat - vm.L2_hat), vm.L1_hat + vm.L2_hat
    for base in (0.0, THETA0_BST, -2.0):
        for elbow in (-1.0, 1.0):
            radius = rng.uniform(lo + 0.02, hi - 0.02, 200)
            angle = rng.uniform(-math.pi, math.pi, 200)
            pts = vm.cws_center(base) + np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
            far = vm.cws_center(base) + np.array([[hi + 0.01, 0.0], [0.0, -(hi + 0.5)]])
            pts = np.vstack([pts, far])
            t1, t2, ok = vm.inverse_kinematics_batch(pts, base, elbow)
            assert ok[:-2].all() and not ok[-2:].any()
            for i, p in enumerate(pts):
                scalar = vm.inverse_kinematics(p, base, elbow)
                if not ok[i]:
                    assert scalar is None
                    continue
                assert scalar[0] == pytest.approx(t1[i], abs=1e-12)
                assert scalar[1] == pytest.approx(t2[i], abs=1e-12)
                assert math.copysign(1.0, t2[i]) == elbow
                np.testing.assert_allclose(vm.end_effector(base, (t1[i], t2[i])), p, rtol=0, atol=1e-9)


# --- 2. ramp gain -------------------------------------------------------------------------------------
def test_ramp_gain_is_smooth_and_monotone():
    k0, ts = 1.7, planning.RAMP_TIME_S
    assert ts == 2.0
    assert planning.ramp_gain(0.0, k0) == 0.0
    assert planning.ramp_gain(-1.0, k0) == 0.0
    for t in (ts, ts + 1e-9, 5.0, 1e3):
        assert planning.ramp_gain(t, k0) == k0
    assert planning.ramp_gain(ts / 2, k0) == pytest.approx(k0 / 2, abs=1e-12)  # cubic smoothstep is symmetric
    t = np.linspace(-0.5, ts + 0.5, 5001)
    k = np.array([planning.ramp_gain(x, k0) for x in t])
    assert np.all(np.diff(k) >= 0.0)
    assert np.all((k >= 0.0) & (k <= k0))
    # Continuous: k' ≤ 1.5·k0/t_s (the smoothstep's peak slope), so a step of h changes k by at most that · h.
    h = t[1] - t[0]
    assert np.max(np.abs(np.diff(k))) <= 1.5 * k0 / ts * h + 1e-12
    # Zero slope at both ends: one-sided finite differences ~ k''·h/2 = 3·k0·h/t_s² → 0.
    for h in (1e-3, 1e-5):
        assert planning.ramp_gain(h, k0) / h <= 3.0 * k0 * h / ts**2 + 1e-12
        assert (k0 - planning.ramp_gain(ts - h, k0)) / h <= 3.0 * k0 * h / ts**2 + 1e-12
    # and the slope just outside is zero on both sides
    assert planning.ramp_gain(ts + 1e-4, k0) - planning.ramp_gain(ts, k0) == 0.0


# --- 3. damped inverse ----------------------------------------------------------------------------------
def test_base_frame_inverse_equals_matrix_inverse_far_from_singularity(vm):
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(300):
        q = rng.uniform(-math.pi, math.pi, 2)
        if abs(math.sin(q[1])) < 0.2:
            continue
        _, j_m = vm.jacobians(0.0, q)  # θ0 = 0: the inertial frame is the base frame
        inv = vm.base_frame_inverse(q, 0.0)
        np.testing.assert_allclose(inv, np.linalg.inv(j_m), rtol=0, atol=1e-10)
        assert planning.damped_reciprocal_damping(math.sin(q[1])) == 0.0  # outside the band: the exact inverse
        checked += 1
    assert checked > 200


def _damped_inverse_bound(vm):
    """‖(⁰Ĵ_m2)⁻¹_damped‖₂ ≤ max|k/(k² + λ(k)²)| · ‖eq 45's matrix‖_F / (L̂1·L̂2).

    With λ² = λ0²(1 − k²/ε²): k/(a·k² + λ0²), a = 1 − λ0²/ε², peaks at 1/(2·λ0·√a); outside the band 1/|k| ≤ 1/ε.
    The matrix's Frobenius norm is at most √(L̂2² + (L̂1 + L̂2)²).
    """
    lam0, eps = planning.SINGULARITY_DAMPING, planning.SINGULARITY_BAND
    peak = max(1.0 / (2.0 * lam0 * math.sqrt(1.0 - lam0**2 / eps**2)), 1.0 / eps)
    return peak * math.hypot(vm.L2_hat, vm.L1_hat + vm.L2_hat) / (vm.L1_hat * vm.L2_hat)


def test_damped_inverse_is_bounded_at_singularities(vm):
    bound = _damped_inverse_bound(vm)
    for t2 in (0.0, math.pi, -math.pi, 1e-9, math.pi - 1e-9):
        for t1 in np.linspace(-math.pi, math.pi, 13):
            inv = vm.base_frame_inverse((t1, t2), planning.damped_reciprocal_damping(math.sin(t2)))
            assert np.all(np.isfinite(inv))
            assert np.linalg.norm(inv, 2) <= bound
    # Through the whole singular band and beyond.
    for t2 in np.concatenate([np.linspace(-0.3, 0.3, 601), math.pi + np.linspace(-0.3, 0.3, 601)]):
        inv = vm.base_frame_inverse((0.4, t2), planning.damped_reciprocal_damping(math.sin(t2)))
        assert np.all(np.isfinite(inv)) and np.linalg.norm(inv, 2) <= bound
    # And the undamped inverse really is unbounded there (the damping is what makes the difference).
    assert np.linalg.norm(vm.base_frame_inverse((0.4, 1e-9), 0.0), 2) > 1e6


def test_damped_reciprocal_damping_shape():
    lam0, eps = planning.SINGULARITY_DAMPING, planning.SINGULARITY_BAND
    assert eps == 0.1
    for k in (0.1, -0.1, 0.2, -0.5, 1.0, -1.0):
        assert planning.damped_reciprocal_damping(k) == 0.0
    assert planning.damped_reciprocal_damping(0.0) == pytest.approx(lam0)
    k = np.linspace(-0.2, 0.2, 400001)
    lam = np.array([planning.damped_reciprocal_damping(x) for x in k])
    np.testing.assert_array_equal(lam, [planning.damped_reciprocal_damping(-x) for x in k])  # even in k_s
    assert np.all((lam >= 0.0) & (lam <= lam0))
    # Continuous (Hölder-½ at the band edge): |λ(k+h) − λ(k)| ≤ λ0·√(|Δ(k²)|)/ε ≤ λ0·√(2h·ε)/ε.
    h = k[1] - k[0]
    assert np.max(np.abs(np.diff(lam))) <= lam0 * math.sqrt(2.0 * h * eps) / eps + 1e-15
    for h in (1e-4, 1e-8, 1e-12):
        # (+1e-15 under the root: the rounding of 1 − (k/ε)² next to 1)
        assert planning.damped_reciprocal_damping(eps - h) <= lam0 * math.sqrt(2.0 * h / eps + 1e-15)


# --- 4. rate and momentum limits ---------------------------------------------------------------------------
def test_limit_joint_rates_bounds_keeps_direction_and_small_rates():
    rng = np.random.default_rng(11)
    for _ in range(2000):
        rates = rng.normal(0.0, 0.2, 2) * 10 ** rng.uniform(-3, 1)
        h_theta = rng.normal(0.0, 30.0, 2)
        rate_max, l_max = rng.uniform(0.01, 0.2), rng.uniform(0.5, 10.0)
        limit = min(rate_max, l_max / np.linalg.norm(h_theta))
        out = planning.limit_joint_rates(rates, rate_max, h_theta, l_max)
        assert np.linalg.norm(out) <= limit * (1 + 1e-12)
        assert abs(float(h_theta @ out)) <= l_max * (1 + 1e-12)  # eq 48 follows from eq 49 (Cauchy–Schwarz)
        if np.linalg.norm(rates) <= limit:
            np.testing.assert_array_equal(out, rates)
        else:
            assert np.linalg.norm(out) == pytest.approx(limit, rel=1e-12)
            cos = float(out @ rates) / (np.linalg.norm(out) * np.linalg.norm(rates))
            assert cos == pytest.approx(1.0, abs=1e-12)
    # No arm momentum coupling: the rate limit alone.
    out = planning.limit_joint_rates(np.array([0.3, 0.4]), 0.1, np.zeros(2), 1.0)
    np.testing.assert_allclose(out, [0.06, 0.08], atol=1e-15)


# --- the expert on the paper case (shared runs) -----------------------------------------------------------
def _run_episode(env, policy, seed, record=None, options=None, max_steps=None):
    obs, info = env.reset(seed=seed, options=options)
    policy.reset()
    steps = []
    n = 0
    while True:
        action, _ = policy.predict(obs)
        if record is not None:
            record.append((obs.copy(), action.copy()))
        obs, _, terminated, truncated, info = env.step(action)
        steps.append({k: info[k] for k in ("t", "base_attitude", "joint_angles", "joint_rates", "termination_reason")})
        n += 1
        if terminated or truncated or (max_steps is not None and n >= max_steps):
            return info, steps


@pytest.fixture(scope="module")
def paper_runs():
    """cpc on SpaceCapture-Paper-v1, seeds 0–2, with every planned Θ̇d (eqs 47–51's output) recorded.

    The rates of a decision with a capture point come from the compiled plan (``decision_kernels.plan_rates``,
    eqs 47–51 then the arm-momentum slew); those of a decision without one from ``planning.limit_joint_rates``.
    The policy runs its Python decision, where both are called from Python and can be recorded (the compiled
    decision, which calls plan_rates inside one kernel, gives the same actions: tests/test_decision_kernels.py).
    """
    planned = []
    original = planning.limit_joint_rates
    original_plan = decision_kernels.plan_rates
    rate_max_at = decision_kernels.CONSTANTS.index("joint_rate_max")
    momentum_max_at = decision_kernels.CONSTANTS.index("momentum_max")

    def spy(rates, rate_max, h_theta, momentum_max):
        out = original(rates, rate_max, h_theta, momentum_max)
        planned.append((out.copy(), np.array(h_theta), rate_max, momentum_max))
        return out

    def plan_spy(state, end_effector, target, mass, *args):
        out = original_plan(state, end_effector, target, mass, *args)
        constants = args[-1]
        planned.append((np.array(out[2:]), mass[0, 1:].copy(), constants[rate_max_at], constants[momentum_max_at]))
        return out

    runs = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(planning, "limit_joint_rates", spy)
        mp.setattr(decision_kernels, "plan_rates", plan_spy)
        for seed in (0, 1, 2):
            env = _make_paper_env()
            policy = make_policy("cpc", env)
            policy.compiled_kind = None  # the Python decision, whose plan_rates calls the spy sees
            planned.clear()
            info, steps = _run_episode(env, policy, seed)
            runs[seed] = {"info": info, "steps": steps, "plan": copy.deepcopy(policy.plan), "planned": list(planned)}
            env.close()
    return runs


def test_cpc_planned_rates_respect_rate_and_momentum_limits(paper_runs, limits):
    run = paper_runs[0]
    assert len(run["planned"]) > 500
    for rates, h_theta, rate_max, l_max in run["planned"]:
        assert l_max == pytest.approx(L_MAX)
        assert rate_max <= min(limits.joint_rate_max)
        assert np.linalg.norm(rates) <= rate_max * (1 + 1e-12)
        assert abs(float(h_theta @ rates)) <= L_MAX * (1 + 1e-12)


def test_cpc_measured_rates_and_arm_momentum_stay_within_limits(paper_runs, limits):
    from spacecapture_env.dynamics import FreeFloatingModel

    model = FreeFloatingModel.from_params(RobotParams())
    for seed in (0, 1, 2):
        steps = paper_runs[seed]["steps"]
        rates = np.array([s["joint_rates"] for s in steps])
        assert np.abs(rates).max() <= limits.joint_rate_max[0] + 1e-6  # the motors' 0.1 rad/s
        for s in steps:
            _, h_theta = model.momentum_coefficients((s["base_attitude"], *s["joint_angles"]))
            assert abs(float(h_theta @ s["joint_rates"])) <= 1.1 * L_MAX


def test_cpc_captures_paper_case(paper_runs):
    for seed in (0, 1, 2):
        run = paper_runs[seed]
        info, plan = run["info"], run["plan"]
        assert info["is_success"], (seed, info["termination_reason"], info["t"])
        assert info["termination_reason"] == "captured"
        assert info["t"] < 60.0
        assert plan.case == "B"
        assert math.degrees(abs(plan.rendezvous_attitude - THETA0_BST)) < 1.0
        assert abs(math.degrees(plan.capture_configuration[1]) - CONFIG_BST_DEG[1]) < 3.0
        # The final base attitude is near θ0_bst too (the base got there).
        assert abs(math.degrees(info["base_attitude"]) - 135.0) < 1.0
        # §3.6: the arm yields while the base is out of its bounds.  The early approach (arrive_early) jolts
        # the base out of them on 17 of seed 0's 1 032 decisions; the timed one never (test_cpc_additions).
        assert plan.replans < REPLAN_FRACTION_MAX * info["t"] / DT


def test_cpc_final_plan_matches_paper_capture_configuration(paper_runs):
    for seed in (0, 1, 2):
        plan = paper_runs[seed]["plan"]
        np.testing.assert_allclose(np.degrees(plan.capture_configuration), CONFIG_BST_DEG, atol=3.0)


# --- 7. the expert runs on observations alone ---------------------------------------------------------------
def test_robot_knowledge_reads_configuration_only():
    env = gym.make("SpaceCapture-Paper-v1", limits={"wheel_torque_max": 0.5}, decision_rate_hz=10.0)  # never reset
    knowledge = RobotKnowledge.from_env(env)
    base = env.unwrapped
    assert knowledge.params == base.robot_params
    assert knowledge.limits == base.limits and knowledge.limits.wheel_torque_max == 0.5
    assert knowledge.noise == base.noise
    assert knowledge.decision_period == pytest.approx(0.1)
    assert knowledge.control_mode == "torque"
    assert knowledge.target_radius == base.target_radius
    # Exactly these six configuration attributes suffice: nothing else (no state) is read.
    stub = types.SimpleNamespace(
        robot_params=base.robot_params,
        limits=base.limits,
        noise=base.noise,
        decision_period=0.05,
        control_mode="rate",
        target_radius=0.05,
    )
    assert RobotKnowledge.from_env(stub).control_mode == "rate"
    CPCPolicy(RobotKnowledge.from_env(stub))
    with pytest.raises(ValueError, match="noise"):
        RobotKnowledge.from_env(types.SimpleNamespace(robot_params=1, limits=2, decision_period=3, control_mode=4))
    env.close()


def test_cpc_replayed_on_recorded_observations_gives_identical_actions():
    env = _make_paper_env()
    knowledge = RobotKnowledge.from_env(env)  # before any reset
    record = []
    _run_episode(env, make_policy("cpc", env), seed=4, record=record, max_steps=600)
    env_ref = weakref.ref(env.unwrapped)
    env.close()
    del env
    gc.collect()
    assert env_ref() is None  # nothing (knowledge included) keeps the env alive: the replay has no env to read

    policy = CPCPolicy(knowledge)
    replay = [policy.predict(obs)[0] for obs, _ in record]
    np.testing.assert_array_equal(np.array(replay), np.array([a for _, a in record]))
    assert policy.plan.case == "B" and policy.plan.capture_configuration is not None


# --- 8. predict interface -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(POLICIES))
def test_predict_shapes_dtype_and_range(name):
    env = _make_paper_env()
    policy = make_policy(name, env)
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        action, state = policy.predict(obs)
        assert action.shape == (3,) and action.dtype == np.float32
        assert np.all(np.abs(action) <= 1.0) and state is None
        obs, *_ = env.step(action)
    batch, _ = policy.predict(np.stack([obs] * 4))
    assert batch.shape == (4, 3) and batch.dtype == np.float32 and np.all(np.abs(batch) <= 1.0)
    for bad in (np.zeros(11), np.zeros((4, 11)), np.zeros((2, 3, 12)), np.zeros(24)):
        with pytest.raises(ValueError, match="shape"):
            policy.predict(bad)
    env.close()


def test_make_policy_rejects_unknown_name():
    env = _make_paper_env()
    with pytest.raises(ValueError) as err:
        make_policy("nope", env)
    for name in POLICIES:
        assert name in str(err.value)
    assert set(POLICIES) == {"cpc", "cpc-paper", "gjm", "attitude-hold", "zero", "random"}
    env.close()


def test_batched_predict_matches_single_runs_and_resets_only_marked_copies():
    n_env, n_steps, reset_at, reset_index = 4, 80, 20, 2  # planning starts ~33 steps after a reset
    envs = [_make_paper_env() for _ in range(n_env)]
    obs = [env.reset(seed=seed)[0] for seed, env in enumerate(envs)]
    batch_policy = make_policy("cpc", envs[0])
    singles = [make_policy("cpc", env) for env in envs]
    for step in range(n_steps):
        starts = np.zeros(n_env, bool)
        if step == reset_at:
            obs[reset_index] = envs[reset_index].reset(seed=100)[0]
            starts[reset_index] = True
        batch_actions, _ = batch_policy.predict(np.stack(obs), episode_start=starts)
        single_actions = [singles[i].predict(obs[i], episode_start=starts[i])[0] for i in range(n_env)]
        np.testing.assert_array_equal(batch_actions, np.stack(single_actions), err_msg=f"step {step}")
        obs = [env.step(a)[0] for env, a in zip(envs, batch_actions, strict=True)]
    copies = batch_policy._copies
    assert [c.steps for c in copies] == [n_steps, n_steps, n_steps - reset_at, n_steps]
    assert copies[reset_index].plan.case == "B"  # past the warm-up (filter converged) again after the reset
    for env in envs:
        env.close()


def test_single_predict_episode_start_resets():
    env = _make_paper_env()
    policy = make_policy("cpc", env)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(policy.predict(obs)[0])
    assert policy.steps == 20
    policy.predict(obs, episode_start=np.array([True]))
    assert policy.steps == 1
    env.close()


def test_random_policy_batch_rows_are_independent():
    env = _make_paper_env()
    policy = make_policy("random", env)
    actions = np.stack([policy.predict(np.zeros((4, 12)))[0] for _ in range(3)])  # (step, row, 3)
    assert np.all((actions >= -1.0) & (actions <= 1.0))
    for step in actions:
        assert len({tuple(row) for row in step}) == 4, step
    env.close()


def test_plan_is_exposed_in_si_units():
    env = _make_paper_env()
    policy = make_policy("cpc", env)
    obs, _ = env.reset(seed=0)
    n_steps = 100  # 5 s: past the warm-up, with the filter's line settled to ~1°
    for _ in range(n_steps):
        obs, *_ = env.step(policy.predict(obs)[0])
    plan = policy.plan
    assert plan.case == "B"
    assert isinstance(plan.rendezvous_attitude, float)
    assert abs(plan.rendezvous_attitude - THETA0_BST) < math.radians(3.0)  # rad, not deg
    config = np.asarray(plan.capture_configuration)
    assert config.shape == (2,)
    np.testing.assert_allclose(config, np.radians(CONFIG_BST_DEG), atol=math.radians(8.0))
    point = np.asarray(plan.capture_point)
    assert point.shape == (2,)
    vm = policy.vm
    assert np.linalg.norm(point - vm.cws_center(plan.rendezvous_attitude)) <= vm.cws_radius + 1e-9  # m
    assert abs(point[0] - point[1] + 3.0) / math.sqrt(2.0) < 0.05  # on the (estimated) path
    np.testing.assert_allclose(vm.end_effector(plan.rendezvous_attitude, config), point, atol=1e-9)
    # t_left: seconds until the target reaches p_bst (eq 35); the target left (−4, −1) 5 s ago.
    expected = np.linalg.norm(point - PATH_START) / SPEED - n_steps * DT
    assert plan.t_left == pytest.approx(expected, abs=2.0)
    assert plan.t_left >= planning.T_LEFT_FLOOR_S
    assert plan.dexterity == pytest.approx(vm.dexterity(0.0, config), abs=1e-12)
    assert 0 < plan.feasible_points <= planning.CHORD_POINTS
    env.close()


# --- 5. Kalman filter ------------------------------------------------------------------------------------------
def _run_filter(motion, noise_sigma, seed, seconds=20.0):
    rng = np.random.default_rng(seed)
    kf = TargetKalmanFilter(dt=DT, camera_sigma=0.005, angle_sigma=math.radians(0.1))
    m = motion.copy()
    gains = []
    for k in range(round(seconds / DT) + 1):
        z = m.position + rng.normal(0.0, noise_sigma, 2)
        if k > 0:  # the filter's gain K (4×2) at this update, by finite differences (the update is linear in z)
            probes = []
            for e in np.eye(2):
                probe = copy.deepcopy(kf)
                probe.update(z + 1e-6 * e)
                probes.append(probe.x)
            probe = copy.deepcopy(kf)
            probe.update(z)
            gains.append(np.column_stack([(p - probe.x) / 1e-6 for p in probes]))
        kf.update(z)
        if k < round(seconds / DT):
            m.step(DT, None)
    return kf, m, gains


def _predicted_noise_covariance(kf, gains, sigma):
    """Covariance of the estimate's error due to white measurement noise σ, through the filter's own gains."""
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 1] = 1.0
    cov = np.zeros((4, 4))
    cov[:2, :2] = np.eye(2) * sigma**2  # the first update takes the measurement as the position
    for k in gains:
        a = (np.eye(4) - k @ h) @ kf.F
        cov = a @ cov @ a.T + sigma**2 * k @ k.T
    return cov


def test_kalman_filter_on_straight_line():
    sigma = 0.005
    line = TargetMotion(PATH_START.copy(), PATH_VELOCITY.copy())
    kf, truth, gains = _run_filter(line, sigma, seed=0)
    kf0, _, _ = _run_filter(line, 0.0, seed=0)  # noise-free: the model's deterministic error (the v=0 start)
    cov = _predicted_noise_covariance(kf, gains, sigma)
    pos_err = float(np.linalg.norm(kf.position - truth.position))
    vel_err = float(np.linalg.norm(kf.velocity - truth.velocity))
    bias_p = float(np.linalg.norm(kf0.position - truth.position))
    bias_v = float(np.linalg.norm(kf0.velocity - truth.velocity))
    assert bias_p < 1e-5 and bias_v < 1e-5  # the line is exact for a constant-velocity model
    # 5 σ of the predicted error norm (per-axis σ from the propagated covariance).
    tol_p = bias_p + 5.0 * math.sqrt(cov[0, 0] + cov[1, 1])
    tol_v = bias_v + 5.0 * math.sqrt(cov[2, 2] + cov[3, 3])
    assert tol_p < 0.005 and tol_v < 0.002  # the model itself promises the brief's 5 mm and 2 mm/s
    assert pos_err <= tol_p
    assert vel_err <= tol_v
    # The filter's own P is conservative: it assumes camera noise plus angle noise × lever arm.
    assert kf.P[0, 0] >= cov[0, 0] and kf.P[2, 2] >= cov[2, 2]


def test_kalman_filter_on_arc():
    sigma = 0.005
    arc = TargetMotion(PATH_START.copy(), PATH_VELOCITY.copy(), turn_rate=math.radians(0.5))
    kf, truth, gains = _run_filter(arc, sigma, seed=0)
    kf0, _, _ = _run_filter(arc, 0.0, seed=0)
    cov = _predicted_noise_covariance(kf, gains, sigma)
    # The constant-velocity model lags a turning target. Steady-state α–β filter with a constant acceleration a:
    # position error a·Δt²·(1 − α)/β, α = K[0,0], β = K[2,0]·Δt; here a = |v|·ω (centripetal).
    k_ss = gains[-1]
    alpha, beta = k_ss[0, 0], k_ss[2, 0] * DT
    accel = SPEED * math.radians(0.5)
    lag_theory = accel * DT**2 * (1.0 - alpha) / beta
    lag = float(np.linalg.norm(kf0.position - truth.position))
    assert lag == pytest.approx(lag_theory, rel=0.25)
    pos_err = float(np.linalg.norm(kf.position - truth.position))
    tol = lag + 5.0 * math.sqrt(cov[0, 0] + cov[1, 1])
    assert tol < 0.02
    assert pos_err <= tol


def test_kalman_filter_update_is_the_textbook_update():
    """The compiled update equals x⁻ = F x, P⁻ = F P Fᵀ + Q, K = P⁻ Hᵀ S⁻¹ in numpy's matrix form, to rounding."""
    rng = np.random.default_rng(21)
    kf = TargetKalmanFilter(dt=DT, camera_sigma=0.005, angle_sigma=math.radians(0.1))
    h = np.eye(2, 4)
    kf.update(np.array([-4.0, -1.0]))
    for _ in range(300):
        x, p = kf.x.copy(), kf.P.copy()
        z = x[:2] + rng.normal(0.0, 0.02, 2)
        r_var = kf.camera_var + 3.0 * kf.angle_var * float(z @ z)
        prior = kf.F @ p @ kf.F.T + kf.Q
        gain = prior @ h.T @ np.linalg.inv(h @ prior @ h.T + r_var * np.eye(2))
        kf.update(z)
        predicted = kf.F @ x
        np.testing.assert_allclose(kf.x, predicted + gain @ (z - h @ predicted), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(kf.P, prior - gain @ h @ prior, rtol=1e-9, atol=1e-15)


# --- 9. Case D: report "can't" and do no harm ------------------------------------------------------------------
CASE_D_SCENARIO = {
    "base_attitude_deg": 0.0,
    "joint_angles_deg": [30.0, -60.0],
    "target": {"kind": "line", "start": [-6.0, 4.0], "velocity": [0.05, 0.0]},  # y = 4: 1.57 m outside the RWS
}


@pytest.fixture(scope="module")
def case_d_run():
    env = gym.make("SpaceCapture-v1")
    policy = make_policy("cpc", env)
    obs, info0 = env.reset(seed=0, options={"scenario": CASE_D_SCENARIO})
    cases, infos, ended = [], [], False
    for _ in range(300):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        cases.append((policy.plan.case, policy.plan.capture_configuration is not None))
        infos.append(info)
        ended |= terminated or truncated
    env.close()
    return {"info0": info0, "cases": cases, "infos": infos, "ended": ended, "plan": policy.plan}


def test_cpc_case_d_does_no_harm(case_d_run):
    info0, infos = case_d_run["info0"], case_d_run["infos"]
    assert info0["case"] == "D"
    assert not case_d_run["ended"]
    assert all(info["termination_reason"] != "collision" for info in infos)
    # Once the filter's line has settled (3 s), the expert reports Case D and plans nothing.
    assert {case for case, _ in case_d_run["cases"][60:]} == {"D"}
    for info in infos:
        assert abs(math.degrees(info["base_attitude"] - info0["base_attitude"])) < 1.0
        assert np.max(np.abs(np.degrees(info["joint_angles"] - info0["joint_angles"]))) < 2.0


def test_cpc_case_d_reported_from_the_end_of_warmup(case_d_run):
    assert {case for case, _ in case_d_run["cases"][WARMUP_STEPS:]} == {"D"}


def test_cpc_case_d_plan_carries_no_capture_plan(case_d_run):
    assert not any(has_plan for case, has_plan in case_d_run["cases"] if case == "D")
    assert case_d_run["plan"].capture_configuration is None


# --- 10. the classical baselines -----------------------------------------------------------------------------------
def test_planned_joint_rates_realize_the_commanded_hand_velocity():
    """Away from θ2's singular band, Ĵ_b2·ω0d + Ĵ_m2·Θ̇d = v_ed (eqs 42–45), and inside it the damped
    reciprocal of eq 46 (the matrix of ``base_frame_inverse``) gives the rates."""
    vm = VirtualManipulator.from_params(RobotParams())
    rng = np.random.default_rng(23)
    for _ in range(300):
        attitude, omega0_d = rng.uniform(-math.pi, math.pi), rng.normal(0.0, 0.01)
        joints = rng.uniform(-math.pi, math.pi, 2)
        v_ed = rng.normal(0.0, 0.05, 2)
        rates = planning.joint_rates(vm, attitude, joints, v_ed, omega0_d)
        j_b, j_m = vm.jacobians(attitude, joints)
        k_s = math.sin(joints[1])
        if abs(k_s) >= planning.SINGULARITY_BAND:
            np.testing.assert_allclose(j_b * omega0_d + j_m @ rates, v_ed, rtol=1e-9, atol=1e-12)
        c, s = math.cos(attitude), math.sin(attitude)
        inertial = v_ed - j_b * omega0_d
        in_base = np.array([c * inertial[0] + s * inertial[1], -s * inertial[0] + c * inertial[1]])
        damped = vm.base_frame_inverse(joints, planning.damped_reciprocal_damping(k_s))
        np.testing.assert_allclose(rates, damped @ in_base, rtol=1e-12, atol=1e-13)  # rad/s


def test_gjm_joint_rates_are_the_damped_generalized_jacobian_solution():
    """gjm's Θ̇d = J_gᵀ (J_g J_gᵀ + λ² I)⁻¹ v_ed with the model's own J_g, to rounding."""
    from spacecapture_env.estimation import Reading

    env = _make_paper_env()
    policy = make_policy("gjm", env)
    env.close()
    rng = np.random.default_rng(22)
    lam2 = policy.JG_DAMPING**2
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 3)
        v_ed = rng.normal(0.0, 0.05, 2)
        r = Reading(float(q[0]), 0.0, q[1:].copy(), np.zeros(2), 0.0, np.zeros(2), np.zeros(2))
        j_g, _ = policy.model.generalized_jacobian(tuple(q.tolist()))
        expected = j_g.T @ np.linalg.solve(j_g @ j_g.T + lam2 * np.eye(2), v_ed)
        np.testing.assert_allclose(policy.plan_joint_rates(r, v_ed, 0.0), expected, rtol=1e-9, atol=1e-13)


def test_gjm_never_uses_the_wheel():
    env = _make_paper_env()
    policy = make_policy("gjm", env)
    obs, _ = env.reset(seed=0)
    arm_used = False
    for _ in range(800):
        action = policy.predict(obs)[0]
        assert action[0] == 0.0
        arm_used |= bool(np.any(action[1:] != 0.0))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert arm_used
    env.close()


def test_attitude_hold_keeps_the_base_attitude():
    env = _make_paper_env()
    policy = make_policy("attitude-hold", env)
    info, steps = _run_episode(env, policy, seed=0)
    assert info["is_success"]  # Case B: the path crosses the initial attitude's CWS, so holding it suffices
    theta0 = math.radians(120.0)
    worst = max(abs(math.degrees(math.remainder(s["base_attitude"] - theta0, 2 * math.pi))) for s in steps)
    assert worst < 3.0
    env.close()


# --- 11. speed ----------------------------------------------------------------------------------------------------
def test_cpc_predict_is_fast():
    env = _make_paper_env()
    policy = make_policy("cpc", env)
    obs, _ = env.reset(seed=0)
    times = []
    for _ in range(500):
        t0 = time.perf_counter()
        action = policy.predict(obs)[0]
        times.append(time.perf_counter() - t0)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert len(times) == 500
    assert float(np.median(times)) < 5e-3
    env.close()


def test_arm_clears_path_rejects_an_arm_lying_across_the_incoming_path():
    """A link across the target's path before the capture point fails the check; one off the path passes."""
    params = RobotParams()
    model = FreeFloatingModel.from_params(params)
    vm = VirtualManipulator.from_params(params)
    # Arm stretched along +x from the base (θ0 = 0, Θ = 0): the links cover x ≈ 0.5 … 2.4 m at y ≈ 0.
    t1, t2 = np.array([0.0]), np.array([0.0])
    ee = vm.end_effector(0.0, (0.0, 0.0))
    clearance = 0.05 + params.link_radius + 0.05
    # Incoming along y = 0 from the far side of the base: it crosses both links before reaching the EE.
    start, direction = np.array([-5.0, 0.0]), np.array([1.0, 0.0])
    s_capture = np.array([ee[0] - start[0]])
    assert not planning.arm_clears_path(model, 0.0, t1, t2, s_capture, start, direction, clearance, 0.15)[0]
    # Incoming head-on toward the gripper from beyond the hand: the links are never on its way.
    start, direction = np.array([5.0, ee[1]]), np.array([-1.0, 0.0])
    s_capture = np.array([5.0 - ee[0]])
    assert planning.arm_clears_path(model, 0.0, t1, t2, s_capture, start, direction, clearance, 0.15)[0]


# --- 12. rate mode (issue 9): the base turns at the rate its plan wants ------------------------------------------
REPLAN_FRACTION_MAX = 0.05  # paper case: the arm yields on fewer than 5 % of the decisions
RATE_MODE_SEED = 101  # Case C, captured at ≈ 68 s in rate mode
SLEW_STEP_TOLERANCE = 0.05
SLEW_STEPS_MIN = 20  # the old code's command never got past one slew step (≈ 6e-4 rad/s)
RATE_TRACKING_RMS_MAX = 1.5e-3  # rad/s, base rate vs planned ω0d over the episode


@pytest.fixture(scope="module")
def rate_mode_case_c_run():
    """cpc on SpaceCapture-CaseC-v1 in rate mode to the end, with every action and the planned ω0d recorded."""
    env = gym.make("SpaceCapture-CaseC-v1", control_mode="rate")
    policy = make_policy("cpc", env)
    obs, info0 = env.reset(seed=RATE_MODE_SEED)
    actions, planned, infos = [], [], []
    while True:
        action = policy.predict(obs)[0]
        actions.append(action)
        planned.append(policy._omega0_d_prev)  # the ω0d this decision planned (the slew limit's reference)
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    limits = env.unwrapped.limits
    model = FreeFloatingModel.from_params(env.unwrapped.robot_params)
    h_b, _ = model.momentum_coefficients((info0["base_attitude"], *info0["joint_angles"]))
    env.close()
    return {
        "info0": info0,
        "actions": np.array(actions),
        "planned": np.array(planned),
        "infos": infos,
        "plan": policy.plan,
        "limits": limits,
        "slew_step": limits.wheel_torque_max / planning.WHEEL_SAFETY_FACTOR / h_b * DT,  # rad/s per decision
    }


def test_cpc_rate_mode_base_rate_command_is_not_pinned_at_one_slew_step(rate_mode_case_c_run):
    """The slew limit steps from the last planned ω0d, so the command builds up (it was pinned at one step)."""
    run = rate_mode_case_c_run
    commanded = run["actions"][:, 0] * run["limits"].base_rate_max
    assert run["info0"]["case"] == "C"
    assert np.abs(run["planned"]).max() > SLEW_STEPS_MIN * run["slew_step"]
    assert np.abs(commanded).max() > SLEW_STEPS_MIN * run["slew_step"]
    # Each decision's planned ω0d still moves at most one slew step (H_b, hence the step, varies a little with Θ).
    assert np.abs(np.diff(run["planned"])).max() <= run["slew_step"] * (1 + SLEW_STEP_TOLERANCE)


def test_cpc_rate_mode_turns_base_to_rendezvous_attitude_and_captures(rate_mode_case_c_run):
    run = rate_mode_case_c_run
    info, goal = run["infos"][-1], run["plan"].rendezvous_attitude
    assert info["termination_reason"] == "captured", (info["termination_reason"], info["t"])
    start_error = abs(math.degrees(math.remainder(goal - run["info0"]["base_attitude"], 2 * math.pi)))
    assert start_error > 45.0  # Case C: the base has to turn a long way
    assert abs(math.degrees(math.remainder(goal - info["base_attitude"], 2 * math.pi))) < 1.0
    # 20 s in (ramp and all), the base has covered a good part of the turn.
    at_20s = run["infos"][round(20.0 / DT)]["base_attitude"]
    remaining = abs(math.degrees(math.remainder(goal - at_20s, 2 * math.pi)))
    assert start_error - remaining > 15.0


def test_cpc_rate_mode_base_follows_its_planned_rate(rate_mode_case_c_run):
    """The env's loop τ = H_b·(ω_cmd − ω0)/0.5 s lags; cpc leads it by the planned acceleration and arm reaction."""
    run = rate_mode_case_c_run
    measured = np.array([info["base_rate"] for info in run["infos"]])
    error = measured - run["planned"]
    # Measured on this seed: 1.23 mrad/s with the lead, 1.77 mrad/s commanding ω0d alone (with the timed
    # approach, arrive_early off: 0.43 and 1.17 mrad/s).
    assert np.sqrt(np.mean(error**2)) < RATE_TRACKING_RMS_MAX
