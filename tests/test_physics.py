"""The pymunk world against independent physics: eq 14, the reduced-coordinate model, conservation laws.

Measured at the default 2.5 ms sub-steps: world vs eq 14 ≤ 4e-6 m after 60 s of random torques; world vs
model ≤ 5.8e-5 m and ≤ 0.0016° over 60 s of held smooth torques; |L| ≤ 1.4e-6 N·m·s, |P| ≤ 2e-14 kg·m/s
and the CoM within 2e-15 m of the origin under random torques.  The tolerances below are set from the
physics (a sub-millimetre, centi-degree world), not from these numbers.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

from spacecapture_env.dynamics import REL_TO_ABS, FreeFloatingModel
from spacecapture_env.world import RobotWorld

DT = 0.05
STEPS_60_S = 1200


@pytest.fixture(scope="module")
def model(params):
    return FreeFloatingModel.from_params(params)


def fresh_world(params, limits, substep=0.0025):
    return RobotWorld(params, limits, substep, target_radius=0.05)


# --- kinematics: eq 14 ---------------------------------------------------------------------------
CONFIGS_DEG = [
    (120.0, 150.0, -90.0),
    (0.0, 0.0, 0.0),
    (-170.0, -169.0, 169.0),
    (45.0, 90.0, 45.0),
    (-90.0, -30.0, 120.0),
]


@pytest.mark.parametrize("config", CONFIGS_DEG)
def test_end_effector_matches_eq14_after_set_state(params, limits, vm, config):
    world = fresh_world(params, limits)
    th0, th1, th2 = np.radians(config)
    world.set_state(th0, (th1, th2))
    np.testing.assert_allclose(world.end_effector(), vm.end_effector(th0, [th1, th2]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(world.center_of_mass(), [0.0, 0.0], atol=1e-12)
    sensed = world.state()
    np.testing.assert_allclose(sensed[:4], [th0, 0.0, th1, th2], atol=1e-12)


@pytest.mark.parametrize(("env_id", "seed"), [("SpaceCapture-Paper-v1", 0), ("SpaceCapture-Random-v1", 1)])
def test_end_effector_matches_eq14_under_random_torques(vm, env_id, seed):
    env = gym.make(env_id)
    _, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed + 100)
    worst = 0.0
    for _ in range(STEPS_60_S):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 3))
        assert not (terminated or truncated)
        eq14 = vm.end_effector(info["base_attitude"], info["joint_angles"])
        worst = max(worst, float(np.hypot(*(info["ee_position"] - eq14))))
        # The world's own reading agrees with the info it reported.
        np.testing.assert_array_equal(info["ee_position"], env.unwrapped.world.end_effector())
    assert worst < 1e-4  # 0.1 mm; measured ≈ 4e-6 m


# --- dynamics: the world against the reduced-coordinate model ------------------------------------
def smooth_torques(k):
    """[τ_base, τ1, τ2] (N·m) held over decision step k: realistic, well inside speed and angle limits."""
    t = k * DT
    return 0.1 * math.cos(0.3 * t), 0.1 * math.sin(0.4 * t + 0.3), 0.05 * math.sin(0.7 * t + 1.0)


@pytest.fixture(scope="module")
def world_and_model_runs(params, limits, model):
    q0 = np.radians([120.0, 100.0, -90.0])
    world = fresh_world(params, limits)
    world.set_state(q0[0], q0[1:])
    world_samples = []
    for k in range(STEPS_60_S):
        tau_base, tau1, tau2 = smooth_torques(k)
        world.set_torques(tau_base, (tau1, tau2))
        world.step(DT)
        world_samples.append(world.sense())
    # The model integrates each zero-order-hold interval on its own (DOP853, rtol 1e-11), so no
    # integrator step straddles a torque jump. Its first torque is the one on the rotor: −τ_base.
    q, q_dot, h_w = q0, np.zeros(3), 0.0
    model_samples = []
    for k in range(STEPS_60_S):
        tau_base, tau1, tau2 = smooth_torques(k)
        torques = [-tau_base, tau1, tau2]
        out = model.simulate(q, q_dot, h_w, lambda t, torques=torques: torques, DT, np.array([DT]), max_step=0.0125)
        q, q_dot, h_w = out["rel_angles"][-1], out["rel_rates"][-1], float(out["wheel_momentum"][-1])
        model_samples.append((q, q_dot, h_w, out["end_effector"][-1]))
    return np.array(world_samples), model_samples


def test_world_matches_model_over_60_s(world_and_model_runs):
    world, model = world_and_model_runs
    m_angles = np.array([s[0] for s in model])
    m_rates = np.array([s[1] for s in model])
    m_wheel = np.array([s[2] for s in model])
    m_ee = np.array([s[3] for s in model])
    # The comparison is valid only if the world's speed and angle limits never acted.
    assert np.abs(m_rates[:, 1:]).max() < 0.1
    assert np.abs(np.degrees(m_angles[:, 1:])).max() < 170.0
    ee_err = np.hypot(*(world[:, 7:9] - m_ee).T)
    att_err_deg = np.degrees(np.abs(world[:, 0] - m_angles[:, 0]))
    joint_err_deg = np.degrees(np.abs(world[:, 2:4] - m_angles[:, 1:]))
    assert ee_err.max() <= 1e-3  # 1 mm; measured 5.8e-5 m max, 1.7e-5 m at 60 s
    assert att_err_deg[-1] <= 0.01  # measured 0.0008°
    assert att_err_deg.max() <= 0.01
    assert joint_err_deg.max() <= 0.01
    np.testing.assert_allclose(world[:, 6], m_wheel, rtol=0, atol=1e-6)  # measured 7e-9 N·m·s
    assert m_wheel[-1] == pytest.approx(0.2497, abs=1e-3)  # the wheel really worked
    np.testing.assert_allclose(world[:, 4:6], m_rates[:, 1:], rtol=0, atol=1e-5)
    # Sanity: the run moved the robot a lot, so the agreement is not trivial.
    assert np.ptp(m_angles[:, 1]) > math.radians(30.0)
    assert np.ptp(m_ee[:, 0]) > 0.1


def test_world_angular_momentum_reading_matches_model(params, limits, model):
    """A state with rates and wheel momentum: Σ m r×v + Iω from the bodies equals the model's H_b ω0 + H_Θ Θ̇ + h_w."""
    world = fresh_world(params, limits)
    q, q_dot, h_w = [0.3, 1.1, -0.7], [0.02, 0.05, -0.08], 1.5
    world.set_state(q[0], q[1:], q_dot[0], q_dot[1:], h_w)
    assert world.angular_momentum() == pytest.approx(model.angular_momentum(q, q_dot, h_w), abs=1e-12)
    np.testing.assert_allclose(world.linear_momentum(), [0.0, 0.0], atol=1e-12)
    # The wheel can cancel it exactly: that is how a zero-momentum start with rates is built.
    world.set_state(q[0], q[1:], q_dot[0], q_dot[1:], h_w - model.angular_momentum(q, q_dot, h_w))
    assert world.angular_momentum() == pytest.approx(0.0, abs=1e-12)


def test_reset_with_initial_rates_has_zero_momentum(paper_scenario):
    paper_scenario.update(base_rate_deg_s=1.0, joint_rates_deg_s=[2.0, -1.0])
    env = gym.make("SpaceCapture-v1")
    _, info = env.reset(seed=0, options={"scenario": paper_scenario})
    assert info["base_rate"] == pytest.approx(math.radians(1.0))
    assert abs(info["angular_momentum"]) < 1e-9


# --- conservation in the env ---------------------------------------------------------------------
@pytest.mark.parametrize(("env_id", "seed"), [("SpaceCapture-Paper-v1", 0), ("SpaceCapture-CaseB-v1", 0)])
def test_momentum_and_com_conserved_under_random_torques(env_id, seed):
    """60 s of random held torques (hitting the speed limits and joint stops): nothing external acts."""
    env = gym.make(env_id)
    _, info = env.reset(seed=seed)
    world = env.unwrapped.world
    rng = np.random.default_rng(12345)
    max_l = max_p = max_c = 0.0
    for _ in range(STEPS_60_S):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 3))
        assert not (terminated or truncated)
        max_l = max(max_l, abs(info["angular_momentum"]))
        max_p = max(max_p, float(np.abs(info["linear_momentum"]).max()))
        max_c = max(max_c, float(np.abs(world.center_of_mass()).max()))
    assert max_l <= 1e-5  # measured ≈ 1.1e-6 (Paper) and 8e-7 (CaseB)
    assert max_p <= 1e-9  # measured ≈ 2e-14
    assert max_c <= 1e-9  # measured ≈ 1.5e-15
    assert abs(info["wheel_momentum"]) > 0.1  # the wheel took momentum that the base would otherwise have


def test_pivots_have_no_position_correction(params, limits):
    """Design guard: pymunk's default pivot error_bias pushes anchors together with forces applied at
    different points, which injects angular momentum; the world turns it off."""
    world = fresh_world(params, limits)
    for pivot in (world.pivot1, world.pivot2, world.wheel_axle):
        assert pivot.error_bias == 0.0


# --- workspaces, IK, classification (§3.1, eqs 6, 23–26) -----------------------------------------
def test_virtual_link_lengths_and_workspace_radii(vm):
    assert vm.b0_hat == pytest.approx(0.47619, abs=1e-5)
    assert vm.L1_hat == pytest.approx(0.96429, abs=1e-5)
    assert vm.L2_hat == pytest.approx(0.98810, abs=1e-5)
    assert vm.rws_radius == pytest.approx(2.42857, abs=1e-5)
    assert vm.cws_radius == pytest.approx(1.95238, abs=1e-5)
    assert vm.gws_radius == pytest.approx(1.47619, abs=1e-5)


def test_paper_path_is_case_b(vm, paper_scenario):
    from spacecapture_env.target import TargetMotion

    target = TargetMotion(np.array([-4.0, -1.0]), np.array([0.0495, 0.0495]))
    path = target.nominal_path(120.0, 0.5)
    assert vm.classify_points(path, math.radians(120.0)) == "B"
    r = np.hypot(*path.T)
    assert r.min() > vm.gws_radius  # misses the GWS ...
    assert np.hypot(*(path - vm.cws_center(math.radians(120.0))).T).min() < vm.cws_radius  # ... crosses the CWS


def test_classification_of_single_points(vm):
    th0 = 0.7
    u = np.array([math.cos(th0), math.sin(th0)])
    assert vm.classify_points(np.array([[0.0, 0.0]]), th0) == "A"
    assert vm.classify_points(np.array([2.0 * u]), th0) == "B"  # 1.52 m from the CWS centre
    assert vm.classify_points(np.array([-2.0 * u]), th0) == "C"  # 2.48 m from it, inside the RWS
    assert vm.classify_points(np.array([3.0 * u]), th0) == "D"


def test_inverse_kinematics_of_the_paper_capture_point(vm):
    th0 = math.radians(135.0)
    down = vm.inverse_kinematics((-1.5, 1.5), th0, elbow_sign=-1.0)
    np.testing.assert_allclose(np.degrees(down), [33.03, -65.17], atol=0.01)
    up = vm.inverse_kinematics((-1.5, 1.5), th0, elbow_sign=1.0)
    assert up[1] > 0.0
    for joints in (down, up):
        np.testing.assert_allclose(vm.end_effector(th0, joints), [-1.5, 1.5], atol=1e-12)
    assert vm.inverse_kinematics((3.0, 0.0), th0, elbow_sign=-1.0) is None  # outside this attitude's CWS


# --- the model on its own --------------------------------------------------------------------------
def test_model_conserves_energy_and_momentum(model, params):
    """Zero torques, initial rates: T = ½φ̇ᵀMφ̇ + ½I_wφ̇w² and L (from Σ m r×v + Iω, computed here) stay put."""
    q0, q_dot0, h_w0 = np.radians([30.0, 100.0, -60.0]), [0.01, 0.08, -0.05], 0.3
    times = np.linspace(0.0, 20.0, 201)
    out = model.simulate(q0, q_dot0, h_w0, lambda t: [0.0, 0.0, 0.0], 20.0, times)
    masses = np.array(params.masses)
    energies, momenta = [], []
    for q, q_dot, h_w in zip(out["rel_angles"], out["rel_rates"], out["wheel_momentum"], strict=True):
        phi, phi_dot = REL_TO_ABS @ q, REL_TO_ABS @ q_dot
        rotor_rate = phi_dot[0] + h_w / model.rotor_inertia
        u = np.column_stack([np.cos(phi), np.sin(phi)])
        du = np.column_stack([-np.sin(phi), np.cos(phi)]) * phi_dot[:, None]
        pos, vel = model.com_coeffs @ u, model.com_coeffs @ du
        kinetic = 0.5 * phi_dot @ model.mass_matrix(phi) @ phi_dot + 0.5 * model.rotor_inertia * rotor_rate**2
        kinetic_direct = 0.5 * np.sum(masses * np.sum(vel**2, axis=1)) + 0.5 * model.body_inertias @ phi_dot**2
        kinetic_direct += 0.5 * model.rotor_inertia * rotor_rate**2
        assert kinetic == pytest.approx(kinetic_direct, rel=1e-12)
        ang = np.sum(masses * (pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0])) + model.body_inertias @ phi_dot
        ang += model.rotor_inertia * rotor_rate
        assert ang == pytest.approx(model.angular_momentum(q, q_dot, h_w), abs=1e-12)
        np.testing.assert_allclose(masses @ vel, [0.0, 0.0], atol=1e-12)  # CoM at rest
        energies.append(kinetic)
        momenta.append(ang)
    energies, momenta = np.array(energies), np.array(momenta)
    assert np.ptp(energies) / energies[0] < 1e-9  # measured 1.4e-12
    assert np.ptp(momenta) / abs(momenta[0]) < 1e-9  # measured 1.2e-11
    assert np.ptp(out["rel_angles"][:, 2]) > 1.0  # it moved


# --- damped base-frame inverse (eqs 45–46) ---------------------------------------------------------
def base_frame_jacobian(vm, base_attitude, joints):
    _, j_m = vm.jacobians(base_attitude, joints)
    c, s = math.cos(base_attitude), math.sin(base_attitude)
    return np.array([[c, s], [-s, c]]) @ j_m  # ⁰Ĵ_m2 = R(−θ0)·Ĵ_m2, a function of Θ only


@pytest.mark.parametrize("joints", [(0.7, 1.2), (-2.0, -0.9), (2.6, -1.57)])
def test_base_frame_inverse_is_the_inverse(vm, joints):
    for th0 in (0.0, 0.4, -2.5):
        expected = np.linalg.inv(base_frame_jacobian(vm, th0, joints))
        np.testing.assert_allclose(vm.base_frame_inverse(joints, 0.0), expected, rtol=1e-12, atol=1e-12)
    # A small damping changes it only slightly far from the singularity.
    damped = vm.base_frame_inverse(joints, 1e-4)
    np.testing.assert_allclose(damped, vm.base_frame_inverse(joints, 0.0), rtol=1e-6)


@pytest.mark.parametrize("damping", [0.1, 0.01])
def test_damped_inverse_stays_bounded_at_the_singularity(vm, damping):
    # k/(k² + λ²) ≤ 1/(2λ) and the matrix rows have norms L̂2 and ≤ L̂1 + L̂2, so
    # ‖J⁻¹‖_F ≤ √(L̂2² + (L̂1 + L̂2)²) / (2λ·L̂1·L̂2), reached near k = λ (checked below).
    bound = math.hypot(vm.L2_hat, vm.L1_hat + vm.L2_hat) / (2.0 * damping * vm.L1_hat * vm.L2_hat)
    for t2 in (0.0, 1e-12, 1e-6, 1e-3, damping / 2, damping, 2 * damping, math.pi, math.pi - 1e-9):
        for t1 in (0.0, 1.0, -2.5):
            inv = vm.base_frame_inverse((t1, t2), damping)
            assert np.all(np.isfinite(inv))
            assert np.linalg.norm(inv) <= bound * (1 + 1e-12)
    assert np.linalg.norm(vm.base_frame_inverse((1.0, damping), damping)) > 0.5 * bound
