"""The compiled decision kernels against the Python code they replaced, bit for bit, on random inputs.

``baselines.decision_kernels`` promises the same floating-point operations in the same order as the
scalar Python it replaced (README, "The full scripted benchmark": identical records).  The references
below are that Python, kept here as the specification; every comparison is ``==``, not a tolerance.
"""

from __future__ import annotations

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import chord, clearance, decision_kernels, kernels, make_policy, planning
from baselines.capture import (
    BASE_KP,
    BASE_TIME_CONSTANT_S,
    CLASSIFY_STEP_S,
    HORIZON_S,
    JOINT_KP,
    JOINT_TIME_CONSTANT_S,
)
from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.estimation import Reading, decode
from spacecapture_env.kinematics import VirtualManipulator, wrap_angle
from spacecapture_env.params import ActuatorLimits, RobotParams

SAMPLES = 400


@pytest.fixture(scope="module")
def robot():
    params = RobotParams()
    return VirtualManipulator.from_params(params), FreeFloatingModel.from_params(params), ActuatorLimits()


# --- the references: the Python code the kernels replaced ------------------------------------------------
def reference_joint_rates(vm, base_attitude, joint_angles, v_ed, omega0_d):
    phi1 = base_attitude + joint_angles[0]
    phi2 = phi1 + joint_angles[1]
    b0, l1, l2 = vm.b0_hat, vm.L1_hat, vm.L2_hat
    p_x = b0 * math.cos(base_attitude) + l1 * math.cos(phi1) + l2 * math.cos(phi2)
    p_y = b0 * math.sin(base_attitude) + l1 * math.sin(phi1) + l2 * math.sin(phi2)
    c, s = math.cos(base_attitude), math.sin(base_attitude)
    inertial_x = v_ed[0] - -p_y * omega0_d
    inertial_y = v_ed[1] - p_x * omega0_d
    in_x, in_y = c * inertial_x + s * inertial_y, -s * inertial_x + c * inertial_y
    damping = planning.damped_reciprocal_damping(math.sin(float(joint_angles[1])))
    scale, ((a, b), (c2, d)) = vm.base_frame_inverse_factors(joint_angles, damping)
    return np.array([scale * (a * in_x + b * in_y), scale * (c2 * in_x + d * in_y)])


def reference_gjm_rates(vm, mass, q, v_ed, lam2):
    h_b, h1, h2 = mass[0].tolist()
    (jb0, jb1), ((m00, m01), (m10, m11)) = (a.tolist() for a in vm.jacobians(q[0], q[1:]))
    g00, g01 = m00 - jb0 * h1 / h_b, m01 - jb0 * h2 / h_b
    g10, g11 = m10 - jb1 * h1 / h_b, m11 - jb1 * h2 / h_b
    a00, a01, a11 = g00 * g00 + g01 * g01 + lam2, g00 * g10 + g01 * g11, g10 * g10 + g11 * g11 + lam2
    vx, vy = v_ed.tolist()
    det = a00 * a11 - a01 * a01
    y0, y1 = (a11 * vx - a01 * vy) / det, (a00 * vy - a01 * vx) / det
    return np.array([g00 * y0 + g10 * y1, g01 * y0 + g11 * y1])


def reference_limit_joint_rates(rates, rate_max, h_theta, momentum_max):
    h_norm = math.sqrt(float(h_theta @ h_theta))
    limit = min(rate_max, momentum_max / h_norm) if h_norm > 0 else rate_max
    norm = math.sqrt(float(rates @ rates))
    return rates * (limit / norm) if norm > limit else rates


def reference_base_rate_limit(omega0_d, h_base, torque, momentum_max, rate_top, error, previous, dt):
    accel = torque / h_base
    top = momentum_max / h_base
    if rate_top is not None:
        top = min(top, rate_top)
    if error is not None:
        top = min(top, math.sqrt(2.0 * accel * abs(error)))
    omega0_d = float(min(max(omega0_d, -top), top))
    step = accel * dt
    return float(min(max(omega0_d, previous - step), previous + step))


def reference_slew(rates, previous, h_theta, step):
    new, old = float(h_theta @ rates), float(h_theta @ previous)
    if abs(new - old) > step:
        target = old + math.copysign(step, new - old)
        denom = new - old
        frac = (target - old) / denom if denom != 0.0 else 0.0
        rates = previous + frac * (rates - previous)
    return rates


def reference_plan(vm, r, p, v, mass, goal, config, t_left, gain, memory, on, c):
    """CapturePolicy.act from eq 36 to the momentum slew, as it was in Python; ``memory`` updated in place."""
    rel_integral, rates_prev, omega0_d_prev = memory[0:2].copy(), memory[2:4].copy(), float(memory[4])
    h_theta = mass[0, 1:]
    rel = p - r.end_effector
    v_ed = planning.end_effector_velocity(rel, v, t_left, gain)
    if on["terminal_integral"] and on["terminal"]:
        if math.sqrt(float(rel @ rel)) < c["terminal_integral_band_m"]:
            rel_integral = rel_integral + rel * c["decision_period_s"]
        v_ed = v_ed + gain * rel_integral / c["terminal_integral_s"]
    turn_time = min(t_left, c["early_turn_time_s"]) if on["arrive_early"] else t_left
    omega0_d = planning.base_rate(goal, r.base_attitude, turn_time, gain) if goal is not None else 0.0
    error = None if goal is None else wrap_angle(goal - r.base_attitude)
    if on["base_rate_limit"]:
        top = None if math.isinf(c["base_rate_top"]) else c["base_rate_top"]
        omega0_d = reference_base_rate_limit(
            omega0_d, mass[0, 0], c["wheel_torque"], c["momentum_max"], top, error, omega0_d_prev,
            c["decision_period_s"],
        )  # fmt: skip
    base = r.base_rate if on["terminal"] else omega0_d
    if on["generalized_jacobian"]:
        rates = reference_gjm_rates(
            vm, mass, (r.base_attitude, *r.joint_angles.tolist()), v_ed, c["jg_damping_squared"]
        )
    else:
        rates = reference_joint_rates(vm, r.base_attitude, r.joint_angles, v_ed, base)
    if on["joint_limit_guard"] and not on["terminal"] and float(rates @ (config - r.joint_angles)) < 0.0:
        rates = gain * (config - r.joint_angles) / t_left
    if on["arrive_early"] and not on["terminal"]:
        gap = config - r.joint_angles
        largest = max(abs(e) for e in gap.tolist())
        if largest > c["approach_switch_rad"]:
            rates = gain * c["joint_rate_max"] * gap / largest
    rates = reference_limit_joint_rates(rates, c["joint_rate_max"], h_theta, c["momentum_max"])
    if on["arm_momentum_slew"]:
        rates = reference_slew(rates, rates_prev, h_theta, c["wheel_torque"] * c["decision_period_s"])
        rates_prev = rates.copy()
    memory[0:2], memory[2:4] = rel_integral, rates_prev
    return omega0_d, error, rates


def reference_torques(model, relative, state, planned, omega0_d, dt, limits, uses_wheel, cut):
    """CapturePolicy.control's eq 53 after §3.6's yield, as it was in Python."""
    joint_kp, joint_time, base_kp, base_time = JOINT_KP, JOINT_TIME_CONSTANT_S, BASE_KP, BASE_TIME_CONSTANT_S
    attitude, rate, a1, a2, w1, w2 = state.tolist()
    torque_limits = (limits.joint_torque_max[0], limits.joint_torque_max[1])
    angles, measured = [a1, a2], [w1, w2]
    tau_m = []
    for j, torque_max in enumerate(torque_limits):
        kd = float(relative[j + 1, j + 1]) / joint_time
        joint_d = angles[j] + planned[j] * dt
        tau = joint_kp * (joint_d - angles[j]) + kd * (planned[j] - measured[j])
        tau_m.append(min(max(tau, -torque_max), torque_max))
    if not uses_wheel:
        return np.array([0.0, *(t / m for t, m in zip(tau_m, torque_limits, strict=True))]), None
    kd0 = relative[0, 0] / base_time
    attitude_d = attitude + omega0_d * dt
    pd = base_kp * (attitude_d - attitude) + kd0 * (omega0_d - rate)
    _, mm, diff = kernels.mass_matrices(model.coupling, model.body_inertias, model.rotor_inertia, attitude, a1, a2)
    rates = np.array([rate, rate + w1, rate + w1 + w2])
    ff_none, ff_full = kernels.wheel_torques(model.coupling, diff, mm, rates, np.array([[0.0, 0.0], tau_m]), 0.0)
    tau_max = limits.wheel_torque_max
    scale = 1.0
    if cut and abs(pd + ff_full) > tau_max:
        base, slope = pd + ff_none, ff_full - ff_none
        if abs(base) >= tau_max or slope == 0.0:
            scale = 0.0
        else:
            scale = min(max((math.copysign(tau_max, slope) - base) / slope, 0.0), 1.0)
    tau_m = [t * scale for t in tau_m]
    tau_b = pd + ff_none + scale * (ff_full - ff_none)
    arm = (t / m for t, m in zip(tau_m, torque_limits, strict=True))
    return np.array([min(max(tau_b / tau_max, -1.0), 1.0), *arm]), attitude_d


# --- random inputs -------------------------------------------------------------------------------------
def random_state(rng):
    """[θ0, ω0, θ1, θ2, θ̇1, θ̇2], with θ2 in and out of the damped reciprocal's singular band."""
    t2 = rng.choice([rng.uniform(-math.pi, math.pi), rng.uniform(-0.15, 0.15)])
    return np.array(
        [rng.uniform(-math.pi, math.pi), rng.normal(0, 0.02), rng.uniform(-3, 3), t2, rng.normal(0, 0.05),
         rng.normal(0, 0.05)]
    )  # fmt: skip


def reading_of(vm, state):
    ee = vm.end_effector(state[0], state[2:4])
    return Reading(float(state[0]), float(state[1]), state[2:4].copy(), state[4:6].copy(), 0.0, ee, ee + 0.3)


def plan_constants(policy):
    return dict(zip(decision_kernels.CONSTANTS, policy._plan_constants.tolist(), strict=True))


def test_torque_action_is_the_python_control_law(robot):
    _, model, limits = robot
    rng = np.random.default_rng(5)
    dt = 0.05  # s, the benchmark ids' decision period
    gains = np.array([JOINT_KP, JOINT_TIME_CONSTANT_S, BASE_KP, BASE_TIME_CONSTANT_S, dt])
    torque_limits = np.array([*limits.joint_torque_max, limits.wheel_torque_max])
    actions = {}
    cut_samples = 0
    for _ in range(SAMPLES):
        state = random_state(rng)
        relative, mm, diff = kernels.mass_matrices(
            model.coupling, model.body_inertias, model.rotor_inertia, *state[[0, 2, 3]].tolist()
        )
        planned = rng.normal(0.0, rng.choice([0.05, 2.0]), 2)  # large ones saturate the joints and cut the arm
        omega0_d = float(rng.normal(0.0, 0.05))
        for uses_wheel, cut in itertools.product((True, False), (True, False)):
            action, attitude_d = decision_kernels.torque_action(
                relative, mm, diff, model.coupling, state, planned, omega0_d, gains, torque_limits, uses_wheel, cut
            )
            expected, expected_attitude = reference_torques(
                model, relative, state, planned, omega0_d, dt, limits, uses_wheel, cut
            )
            assert action.tolist() == expected.tolist()
            if uses_wheel:
                assert attitude_d == expected_attitude
            else:
                assert math.isnan(attitude_d)
            actions[uses_wheel, cut] = action.tolist()
        cut_samples += actions[True, True] != actions[True, False]
    assert cut_samples > SAMPLES // 20  # the wheel's torque cut is exercised, not only the plain law


@pytest.mark.parametrize("policy_name,env_id", [("cpc", "SpaceCapture-CaseA-v1"), ("gjm", "SpaceCapture-CaseA-v1"),
                                                ("cpc", "SpaceCapture-CaseA-Learn-v1")])  # fmt: skip
def test_plan_rates_is_the_python_plan_with_every_switch(robot, policy_name, env_id):
    vm, model, _ = robot
    env = gym.make(env_id)
    policy = make_policy(policy_name, env)
    env.close()
    c = plan_constants(policy)
    rng = np.random.default_rng(6)
    names = decision_kernels.SWITCHES
    for values in itertools.product((False, True), repeat=len(names) - 1):
        on = dict(zip(names[:-1], values, strict=True))
        on["generalized_jacobian"] = policy.JG_DAMPING is not None
        switches = np.array([on[key] for key in names])
        for _ in range(SAMPLES // 40):
            state = random_state(rng)
            r = reading_of(vm, state)
            mass, _, _ = kernels.mass_matrices(
                model.coupling, model.body_inertias, model.rotor_inertia, *state[[0, 2, 3]].tolist()
            )
            target = np.array([*rng.normal(0, 1.5, 2), *rng.normal(0, 0.05, 2)])
            if rng.random() < 0.3:  # near the hand: the integral's band
                target[:2] = r.end_effector + rng.normal(0, 0.01, 2)
            goal = None if rng.random() < 0.2 else float(rng.uniform(-4, 4))
            config = rng.uniform(-3, 3, 2)
            t_left, gain = float(rng.uniform(2.0, 60.0)), float(rng.choice([1.0, rng.uniform(0, 1)]))
            memory = np.array([*rng.normal(0, 0.01, 2), *rng.normal(0, 0.05, 2), rng.normal(0, 0.02)])
            expected_memory = memory.copy()
            expected = reference_plan(vm, r, target[:2], target[2:], mass, goal, config, t_left, gain,
                                      expected_memory, on, c)  # fmt: skip
            got = decision_kernels.plan_rates(
                state, r.end_effector, target, mass, math.nan if goal is None else goal, *config.tolist(), t_left,
                gain, memory, switches, policy._plan_constants,
            )  # fmt: skip
            assert got[0] == expected[0]
            assert (math.isnan(got[1]) and expected[1] is None) or got[1] == expected[1]
            assert [got[2], got[3]] == expected[2].tolist()
            assert memory[:4].tolist() == expected_memory[:4].tolist()


def test_python_entry_points_call_the_same_kernels(robot):
    """planning.joint_rates / limit_joint_rates, gjm's plan_joint_rates and the policy's two limits."""
    vm, _, limits = robot
    env = gym.make("SpaceCapture-CaseA-v1")
    gjm, cpc = make_policy("gjm", env), make_policy("cpc", env)
    env.close()
    rng = np.random.default_rng(7)
    for _ in range(SAMPLES):
        state = random_state(rng)
        v_ed, omega0_d = rng.normal(0, 0.05, 2), float(rng.normal(0, 0.02))
        expected = reference_joint_rates(vm, state[0], state[2:4], v_ed, omega0_d)
        assert planning.joint_rates(vm, state[0], state[2:4], v_ed, omega0_d).tolist() == expected.tolist()
        rates, h_theta = rng.normal(0, 0.2, 2), rng.normal(0, 50, 2)
        expected = reference_limit_joint_rates(rates, 0.09, h_theta, 8.0)
        assert planning.limit_joint_rates(rates, 0.09, h_theta, 8.0).tolist() == expected.tolist()
        q = tuple(state[[0, 2, 3]].tolist())
        r = Reading(q[0], 0.0, state[2:4].copy(), np.zeros(2), 0.0, np.zeros(2), np.zeros(2))
        gjm.relative_mass_matrix(q)
        expected = reference_gjm_rates(vm, gjm.decision_mass_matrix(q), q, v_ed, gjm.JG_DAMPING**2)
        assert gjm.plan_joint_rates(r, v_ed, 0.0).tolist() == expected.tolist()
        cpc._attitude_error = None if rng.random() < 0.3 else float(rng.normal(0, 0.5))
        cpc._omega0_d_prev = float(rng.normal(0, 0.01))
        h_base = float(rng.uniform(50, 400))
        expected = reference_base_rate_limit(
            omega0_d, h_base, limits.wheel_torque_max / planning.WHEEL_SAFETY_FACTOR, cpc.momentum_max, None,
            cpc._attitude_error, cpc._omega0_d_prev, cpc.dt,
        )  # fmt: skip
        assert cpc.limit_base_rate(omega0_d, h_base, h_theta) == expected
        cpc._rates_prev = rng.normal(0, 0.05, 2)
        expected = reference_slew(
            rates, cpc._rates_prev, h_theta, limits.wheel_torque_max / planning.WHEEL_SAFETY_FACTOR * cpc.dt
        )
        assert cpc.limit_arm_momentum_change(rates, h_theta).tolist() == expected.tolist()


def test_one_question_chord_search_is_the_ranked_search(robot):
    vm, _, limits = robot
    rng = np.random.default_rng(8)
    lims = (limits.joint_angle_min, limits.joint_angle_max)
    answered = 0
    for _ in range(SAMPLES * 3):
        attitude = float(rng.uniform(-math.pi, math.pi))
        point, velocity = rng.normal(0, 1.2, 2), rng.normal(0, 0.05, 2)
        elbow = float(rng.choice([-1.0, 1.0]))
        earliest = float(rng.choice([0.0, rng.uniform(0, 40)]))
        prefer = None if rng.random() < 0.3 else rng.uniform(-3, 3, 2)
        candidates = chord.chord_candidates(vm, attitude, point, velocity, elbow, *lims)
        expected = None if candidates is None else candidates.best(earliest, prefer)
        got = chord.best_unchecked_capture(vm, attitude, point, velocity, elbow, *lims, earliest_s=earliest,
                                           prefer=prefer)  # fmt: skip
        assert (got is None) == (expected is None)
        if got is not None:
            answered += 1
            assert got[0].tolist() == expected[0].tolist()
            assert got[1].tolist() == expected[1].tolist()
            assert got[2:] == expected[2:]
    assert answered > SAMPLES  # most lines meet the CWS: the comparison is not vacuous


def reference_decode(obs, vm, wheel_momentum_max):
    """estimation.decode as it was in Python: (θ0, ω0, Θ, Θ̇, h_w, p_e, target)."""
    o = np.asarray(obs, dtype=float).tolist()
    th0, th1, th2 = math.atan2(o[1], o[0]), math.atan2(o[4], o[3]), math.atan2(o[6], o[5])
    ee_x, ee_y = vm.end_effector(th0, (th1, th2)).tolist()
    hand = th0 + th1 + th2
    c, s = math.cos(hand), math.sin(hand)
    target = [ee_x + (c * o[10] - s * o[11]), ee_y + (s * o[10] + c * o[11])]
    return [th0, o[2], th1, th2, o[7], o[8], o[9] * wheel_momentum_max, ee_x, ee_y, *target]


def reference_gws_aim(p, v, radius):
    speed = float(np.linalg.norm(v))
    if speed < 1e-9:
        return None
    d = v / speed
    chord_s = planning.line_chord(p, d, (0.0, 0.0), radius)
    s = 0.5 * (chord_s[0] + chord_s[1]) if chord_s is not None else -float(p @ d)
    s = max(s, 0.0)
    return (p + d * s).tolist(), s / speed


def test_decode_and_gjm_aim_are_the_python_ones(robot):
    vm, _, limits = robot
    rng = np.random.default_rng(9)
    radius = vm.gws_radius
    misses = 0
    for _ in range(SAMPLES * 3):
        angles = rng.uniform(-math.pi, math.pi, 3)
        obs = np.concatenate([[math.cos(angles[0]), math.sin(angles[0])], rng.normal(0, 0.1, 1),
                              [math.cos(angles[1]), math.sin(angles[1]), math.cos(angles[2]), math.sin(angles[2])],
                              rng.normal(0, 0.1, 3), rng.normal(0, 1.5, 2)]).astype(np.float32)  # fmt: skip
        r = decode(obs, vm, limits.wheel_momentum_max)
        expected = reference_decode(obs, vm, limits.wheel_momentum_max)
        got = [r.base_attitude, r.base_rate, *r.joint_angles.tolist(), *r.joint_rates.tolist(), r.wheel_momentum,
               *r.end_effector.tolist(), *r.target_position.tolist()]  # fmt: skip
        assert got == expected
        p, v = rng.normal(0, 2.0, 2), rng.normal(0, 0.05, 2) * rng.choice([1.0, 1e-12])
        expected = reference_gws_aim(p, v, radius)
        found, x, y, time_to_point = decision_kernels.gws_aim(*p.tolist(), *v.tolist(), radius)
        assert found == (expected is not None)
        if found:
            assert ([x, y], time_to_point) == expected
            misses += planning.line_chord(p, v, (0.0, 0.0), radius) is None
    assert misses > 10  # lines that miss the GWS take the nearest point: both branches are compared
    with pytest.raises(ValueError, match="shape"):
        decode(np.zeros(11), vm, limits.wheel_momentum_max)


def reference_within(p0, p1, v0, v1, c0, c1, radius, n, step):
    """clearance.samples_within_circle as it was in Python (CPython's math.hypot)."""
    a = v0 * v0 + v1 * v1
    if not a > 1e-12:
        return None
    r0, r1 = p0 - c0, p1 - c1
    k = -(r0 * v0 + r1 * v1) / a / step
    k = 0 if k <= 0.0 else (n - 1 if k >= n - 1 else math.floor(k))
    nearest = math.inf
    for j in (k, k + 1 if k < n - 1 else k):
        t = j * step
        gap = math.hypot(r0 + t * v0, r1 + t * v1)
        if gap < nearest:
            nearest = gap
    if abs(nearest - radius) <= clearance.EDGE_MARGIN_M:
        return None
    return nearest < radius


def test_capture_case_and_rendezvous_are_the_python_ones(robot):
    """The compiled case test gives the Python one's verdicts, the full sampled test where it hands back."""
    vm, _, _ = robot
    env = gym.make("SpaceCapture-CaseA-v1")
    policy = make_policy("attitude-hold", env)
    env.close()
    rng = np.random.default_rng(10)
    radii = (vm.gws_radius, vm.cws_radius, vm.rws_radius)
    samples = round(HORIZON_S / CLASSIFY_STEP_S)
    seen = set()
    for _ in range(SAMPLES * 5):
        p, v = rng.normal(0, 3.0, 2), rng.normal(0, 0.05, 2)
        if rng.random() < 0.05:  # a line grazing the GWS: the edge's hand-back
            normal = np.array([-v[1], v[0]]) / np.linalg.norm(v)
            p = normal * (radii[0] + float(rng.choice([0.0, 1e-10, -1e-10]))) - v * rng.uniform(0, 100)
        attitude = float(rng.uniform(-math.pi, math.pi))
        centres = ((0.0, 0.0), tuple(vm.cws_center(attitude).tolist()), (0.0, 0.0))
        expected = "D"
        for case, centre, radius in zip("ABC", centres, radii, strict=True):
            inside = reference_within(*p.tolist(), *v.tolist(), *centre, radius, samples, CLASSIFY_STEP_S)
            if inside is None:
                times = np.arange(samples) * CLASSIFY_STEP_S
                expected = vm.classify_points(p[None, :] + times[:, None] * v[None, :], attitude)
                break
            if inside:
                expected = case
                break
        assert policy.classify(p, v, attitude) == expected
        seen.add(expected)
        theta, foot = planning.rendezvous_attitude(p, v)
        d = v / math.sqrt(float(v @ v))
        expected_foot = p - (p @ d) * d
        assert (theta, foot.tolist()) == (math.atan2(expected_foot[1], expected_foot[0]), expected_foot.tolist())
    assert seen == set("ABCD")


def _episode_actions(env, policy, seed):
    """Every action of one episode, and the plan's record at its end."""
    obs, _ = env.reset(seed=seed)
    policy.reset()
    actions, done = [], False
    while not done:
        action, _ = policy.predict(obs)
        actions.append(action.tolist())
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    plan = policy.plan
    config = None if plan.capture_configuration is None else plan.capture_configuration.tolist()
    point = None if plan.capture_point is None else plan.capture_point.tolist()
    record = (plan.case, plan.rendezvous_attitude, config, point, plan.dexterity, plan.t_left, plan.feasible_points,
              plan.replans, plan.mode, policy.terminal, policy.replans)  # fmt: skip
    return actions, record


@pytest.mark.parametrize("name", ["attitude-hold", "gjm", "cpc-paper", "cpc"])
def test_compiled_decision_is_the_python_decision(name, monkeypatch):
    """Whole episodes: the compiled decision, the Python one, and the compiled one handing random decisions
    back to the Python one (as it does at an edge or a tie) give the same actions and plans, bit for bit."""
    from baselines import compiled_decision

    rng = np.random.default_rng(11)
    original = compiled_decision.decide

    def handing_back(*args):
        out = original(*args)  # run it, so that any change it made before answering would show
        return (compiled_decision.FALLBACK, *out[1:]) if rng.random() < 0.3 else out

    outcomes = set()

    def recording(*args):
        out = original(*args)
        outcomes.add(out[0])
        return out

    for env_id, seed in (("SpaceCapture-CaseA-v1", 1_000_000), ("SpaceCapture-CaseC-v1", 1_000_001),
                         ("SpaceCapture-Random-v1", 1_000_003)):  # fmt: skip
        env = gym.make(env_id)
        python = make_policy(name, env)
        python.compiled_kind = None  # the reference: the Python decision only
        expected = _episode_actions(env, python, seed)
        compiled = make_policy(name, env)
        assert compiled.compiled_kind is not None
        with monkeypatch.context() as mp:
            mp.setattr(compiled_decision, "decide", recording)
            assert _episode_actions(env, compiled, seed) == expected
        with monkeypatch.context() as mp:
            mp.setattr(compiled_decision, "decide", handing_back)
            assert _episode_actions(env, make_policy(name, env), seed) == expected
        env.close()
    # the outcomes these episodes reach (attitude-hold's Case C: no point, too; cpc's episodes end before Case D;
    # its NEEDS_CHOICE: its compiled search handing a branch back)
    wanted = {compiled_decision.HOLD, compiled_decision.CAPTURE}
    wanted.add(compiled_decision.NEEDS_CHOICE if name == "cpc" else compiled_decision.CASE_D)
    assert wanted <= outcomes


def test_compiled_decision_serves_only_what_it_has():
    """cpc with its admissibility checks finds its capture point by its own search, compiled inside the decision
    where a check or the reach-in-time question is on (else by its Python search); rate mode keeps the Python
    decision."""
    from baselines import compiled_decision

    env = gym.make("SpaceCapture-CaseA-v1")
    assert make_policy("cpc", env).compiled_kind == compiled_decision.GIVEN_CHOICE
    assert make_policy("cpc", env)._search[0] and not make_policy("cpc-paper", env)._search[0]
    unchecked = {"tip_first": False, "avoid_arm_in_path": False, "collision_aware": False, "reach_in_time": False}
    both_elbows_only = make_policy("cpc", env, **unchecked)
    assert both_elbows_only.compiled_kind == compiled_decision.GIVEN_CHOICE and not both_elbows_only._search[0]
    assert make_policy("cpc-paper", env, avoid_arm_in_path=True).compiled_kind == compiled_decision.GIVEN_CHOICE
    assert make_policy("cpc-paper", env, terminal_tracking=True).compiled_kind == compiled_decision.RENDEZVOUS
    assert make_policy("cpc-paper", env).compiled_kind == compiled_decision.RENDEZVOUS
    env.close()
    env = gym.make("SpaceCapture-CaseA-Learn-v1")
    assert all(make_policy(name, env).compiled_kind is None for name in ("attitude-hold", "gjm", "cpc-paper", "cpc"))
    env.close()


def test_combined_admissibility_is_the_checks_in_turn(robot):
    """cpc's one-call admissibility keeps exactly the chord points its three closures, asked in turn, keep."""
    from baselines.admissibility import CombinedCheck

    vm, _, limits = robot
    env = gym.make("SpaceCapture-CaseA-v1")
    rng = np.random.default_rng(12)
    lims = (limits.joint_angle_min, limits.joint_angle_max)
    kept = dropped = 0
    for on in itertools.product((False, True), repeat=3):
        if not any(on):
            continue
        policy = make_policy("cpc", env, tip_first=on[0], avoid_arm_in_path=on[1], collision_aware=on[2])
        for _ in range(SAMPLES // 8):
            state = random_state(rng)
            r = reading_of(vm, state)
            p, v = rng.normal(0, 1.0, 2) * 1.5, rng.normal(0, 0.05, 2)
            attitude = float(rng.uniform(-math.pi, math.pi))
            candidates = chord.chord_candidates(vm, attitude, p, v, 1.0 if state[3] >= 0 else -1.0, *lims)
            if candidates is None:
                continue
            t1, t2, s = candidates.t1, candidates.t2, candidates.s_values
            for in_limit in (False, True):
                combined = policy.admissibility(r, p, v, attitude, in_limit)
                assert isinstance(combined, CombinedCheck)
                plain = policy.plain_admissibility(r, p, v, attitude, in_limit)
                expected = np.asarray(plain(t1, t2, s), dtype=bool)
                assert combined(t1, t2, s).tolist() == expected.tolist()
                kept, dropped = kept + int(expected.sum()), dropped + int((~expected).sum())
    env.close()
    assert kept > 1000 and dropped > 1000  # both verdicts are compared, not one


def test_compiled_checked_search_is_the_ranked_search(robot, monkeypatch):
    """cpc's questions with admissibility checks: the compiled search answers as the ranked search does.

    Random lines and preferences on the real grid, and the same grids with D rounded to a few values,
    which makes equal D across a block's edge and equal-D ties (where the compiled search hands back).
    """
    vm, _, limits = robot
    env = gym.make("SpaceCapture-CaseA-v1")
    policy = make_policy("cpc", env)
    env.close()
    rng = np.random.default_rng(13)
    lims = (limits.joint_angle_min, limits.joint_angle_max)
    answered = handed_back = 0
    original = chord.ChordCandidates._best_compiled

    def counting(self, *args):
        nonlocal answered, handed_back
        out = original(self, *args)
        handed_back += out is kernels.UNSURE
        answered += out is not kernels.UNSURE
        return out

    for trial in range(SAMPLES):
        state = random_state(rng)
        r = reading_of(vm, state)
        p, v = rng.normal(0, 1.5, 2), rng.normal(0, 0.05, 2)
        attitude = float(rng.uniform(-math.pi, math.pi))
        elbow = 1.0 if state[3] >= 0 else -1.0
        prefer = None if rng.random() < 0.3 else rng.uniform(-3, 3, 2)
        earliest = float(rng.choice([0.0, rng.uniform(0, 30)]))
        answers = []
        for compiled in (True, False):
            candidates = chord.chord_candidates(vm, attitude, p, v, elbow, *lims)
            if candidates is None:
                break
            if trial % 3 == 0:  # made-up ties
                candidates.dexterity = np.round(candidates.dexterity * 4) / 4
                candidates.ranked = None
            memo = candidates.memo(policy.admissibility(r, p, v, attitude))
            with monkeypatch.context() as mp:
                if compiled:
                    mp.setattr(chord.ChordCandidates, "_best_compiled", counting)
                else:
                    mp.setattr(chord.ChordCandidates, "_best_compiled", lambda self, *a: kernels.UNSURE)
                answer = candidates.best(earliest, prefer, memo)
            answers.append(None if answer is None else (answer[0].tolist(), answer[1].tolist(), *answer[2:]))
        if len(answers) == 2:
            assert answers[0] == answers[1]
    assert answered > SAMPLES // 3 and handed_back > 10  # both ways are exercised
