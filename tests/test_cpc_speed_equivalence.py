"""cpc's decisions pinned on fixed short episodes, so that a speed-up cannot silently change them.

The references were recorded with the expert as it was before its planner was made faster (two
``best_capture_configuration`` calls per decision, every path sample measured): outcomes,
termination reasons, capture times, the last plan, and the actions (sums over the episode and a
dozen sampled steps).  The faster planner gives the same actions bit for bit on the recording
machine; the tolerances here only leave room for another platform's last-bit rounding.  The
paper's own variant (cpc-paper) has its actions unpinned: its plain argmax lets that rounding pick
the chord point (see its entry).

The faster pieces are also checked against the plain computations they replace, on random inputs.
"""

from __future__ import annotations

import json
import math
from typing import NamedTuple

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from baselines import chord, clearance, make_policy
from spacecapture_env.dynamics import FreeFloatingModel
from spacecapture_env.kinematics import VirtualManipulator
from spacecapture_env.params import ActuatorLimits, RobotParams

ACTION_ATOL = 1e-6
GRID_ATOL_RAD = 1e-12  # numpy's SIMD transcendental functions against libm's: a few ulp of angles ≤ 2π
TIME_ATOL_S = 1e-6


class Pinned(NamedTuple):
    env: str
    seed: int
    policy: str
    switches: dict
    steps: int
    reason: str | None
    t: float
    case: str
    config: tuple[float, float] | None  # the last plan's Θ_bst (rad)
    action_sum: tuple[float, float, float]
    action_abs_sum: tuple[float, float, float]
    sampled_steps: tuple[int, ...]
    sampled_actions: tuple[tuple[float, float, float], ...]
    # The actions' tolerance per sampled step, and times the steps on the sums (None: the actions are not
    # pinned, only the outcome, the time, the case and the last plan).
    action_atol: float | None = ACTION_ATOL


PINNED = (
    Pinned(
        "SpaceCapture-CaseA-Learn-v1",
        1,
        "cpc",
        {},
        steps=274,
        reason="captured",
        t=54.735,
        case="A",
        config=(1.8549322319040424, -2.2951285691750005),
        action_sum=(30.209070888813585, -40.27110831444588, -79.40335964411497),
        action_abs_sum=(31.309860459063202, 53.8672940538454, 79.40335964411497),
        sampled_steps=(0, 24, 49, 74, 99, 124, 148, 173, 198, 223, 248, 273),
        sampled_actions=(
            (0.026199599727988243, 0.0, 0.0),
            (0.13488437235355377, 0.1803216189146042, -0.6613215804100037),
            (0.11946045607328415, 0.08813655376434326, -0.478384792804718),
            (0.12268107384443283, 0.02723332867026329, -0.4062115252017975),
            (0.1289985626935959, -0.025643566623330116, -0.3626447319984436),
            (0.12659011781215668, -0.07786303758621216, -0.31724828481674194),
            (0.1238754615187645, -0.14254724979400635, -0.2713809907436371),
            (0.11921268701553345, -0.20663301646709442, -0.22715725004673004),
            (0.12285640835762024, -0.29390981793403625, -0.17093169689178467),
            (0.13337258994579315, -0.3897174894809723, -0.11188498139381409),
            (0.13764359056949615, -0.445347398519516, -0.031143803149461746),
            (-0.17441466450691223, -0.6909437775611877, -0.31640031933784485),
        ),
    ),
    Pinned(
        "SpaceCapture-CaseA-Learn-v1",
        3,
        "cpc",
        {},
        steps=189,
        reason="collision",
        t=37.800000000000004,
        case="A",
        config=(1.8422725191800602, -2.287228248893825),
        action_sum=(150.462248794036, 124.86953336931765, -41.4841928386013),
        action_abs_sum=(150.462248794036, 124.86953336931765, 41.4841928386013),
        sampled_steps=(0, 17, 34, 51, 68, 85, 102, 119, 136, 153, 170, 188),
        sampled_actions=(
            (0.003866031067445874, 0.0, 0.0),
            (0.750762403011322, 0.7234209775924683, -0.020348453894257545),
            (0.8629591464996338, 0.8304133415222168, -0.023243751376867294),
            (0.8393336534500122, 0.853452205657959, -0.025710444897413254),
            (0.8563714623451233, 0.8565148711204529, -0.02328990399837494),
            (0.8732081651687622, 0.8556507229804993, -0.017056191340088844),
            (0.7388202548027039, 0.15092585980892181, -0.7365158796310425),
            (0.8647593855857849, 0.17688201367855072, -0.7811169028282166),
            (0.8932637572288513, 0.6215851902961731, -0.6508700847625732),
            (0.8645309805870056, 0.8735495805740356, -0.21658985316753387),
            (0.8797186613082886, 0.8944912552833557, -0.09942521899938583),
            (0.8838723301887512, 0.8998129963874817, -0.018346115946769714),
        ),
    ),
    Pinned(
        "SpaceCapture-CaseA-Learn-v1",
        3,
        "cpc",
        {"collision_aware": True},
        steps=188,
        reason="collision",
        t=37.6,
        case="A",
        config=(1.8429660387067335, -2.287664416681203),
        action_sum=(149.7946011342574, 124.43159870244563, -41.32761892460985),
        action_abs_sum=(149.7946011342574, 124.43159870244563, 41.32761892460985),
        sampled_steps=(0, 17, 34, 51, 68, 85, 102, 119, 136, 153, 170, 187),
        sampled_actions=(
            (0.003866031067445874, 0.0, 0.0),
            (0.6825489401817322, 0.7220908403396606, -0.02055218629539013),
            (0.8642850518226624, 0.8275031447410583, -0.02367338538169861),
            (0.8405179381370544, 0.8506150245666504, -0.026196256279945374),
            (0.857592761516571, 0.8536413908004761, -0.02377636358141899),
            (0.8744396567344666, 0.852672278881073, -0.01753796450793743),
            (0.7402145862579346, 0.14954984188079834, -0.739595353603363),
            (0.8663252592086792, 0.18012680113315582, -0.7810644507408142),
            (0.8942042589187622, 0.6257128715515137, -0.6469029188156128),
            (0.8657954335212708, 0.8736544251441956, -0.21616657078266144),
            (0.8809510469436646, 0.8946490287780762, -0.09799537807703018),
            (0.891546905040741, 0.899728536605835, -0.02210339345037937),
        ),
    ),
    Pinned(
        "SpaceCapture-CaseA-Learn-v1",
        1,
        "cpc-paper",
        {},
        # The paper's plain argmax of D (no tie band) chooses between chord points whose D agree to the last
        # bits, so the machine's rounding of sin/cos/arccos (numpy's SIMD functions with AVX-512, libm's
        # without) picks the point on some steps, and the arm's path with it.  Recorded on an AVX-512 machine;
        # an AVX2 machine (numpy 2.4.6, the code as recorded) gave the same steps, outcome and case, with the
        # sums of |action| up to 2.7 (of 155) off and sampled actions up to 0.030 off.  The actions are
        # pinned on the cpc entries, whose tie band absorbs such rounding.
        action_atol=None,
        steps=750,
        reason=None,
        t=150.0,
        case="D",
        config=None,
        action_sum=(29.933170514865196, -152.96127549814992, -20.280668724910356),
        action_abs_sum=(33.040537848268286, 173.6886777963955, 155.33573602873366),
        sampled_steps=(0, 68, 136, 204, 272, 340, 408, 476, 544, 612, 680, 749),
        sampled_actions=(
            (0.0, 0.0, 0.0),
            (0.12331335246562958, 0.033097755163908005, -0.4089553952217102),
            (0.13672742247581482, -0.14757491648197174, -0.2623535096645355),
            (0.1399514228105545, -0.4000975489616394, -0.0712154358625412),
            (-0.0006960571627132595, -0.7229224443435669, -0.3232946991920471),
            (-0.021263642236590385, -0.8061680793762207, 0.4001162052154541),
            (-0.0460025854408741, -0.5298019051551819, 0.7275369167327881),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
        ),
    ),
    Pinned(
        "SpaceCapture-Paper-v1",
        1,
        "cpc",
        {},
        steps=1022,
        reason="captured",
        t=51.1,
        case="B",
        config=(0.5695948882404287, -1.1365152528099474),
        action_sum=(-22.22276014604722, -1.8111851259254763, -0.7716877422651578),
        action_abs_sum=(68.38562438145163, 5.846619008503694, 1.6768712660089022),
        sampled_steps=(0, 92, 185, 278, 371, 464, 556, 649, 742, 835, 928, 1021),
        sampled_actions=(
            (0.014614252373576164, -0.005312546622008085, -0.000567237613722682),
            (0.011247862130403519, -0.007603081874549389, -0.0018164056818932295),
            (0.1071479395031929, 0.005444926675409079, 0.0006172651774249971),
            (0.003966900520026684, -0.0011478136293590069, 0.0010492056608200073),
            (-0.07869736850261688, -0.004625406116247177, 0.0011722106719389558),
            (0.04570784047245979, 0.0007421696791425347, -0.0003198324120603502),
            (-0.034563951194286346, -0.0023083065170794725, -0.0022306866012513638),
            (-0.00680605648085475, 0.005585818085819483, -0.002058990066871047),
            (-0.019827088341116905, -0.000419134070398286, -0.0005026383441872895),
            (0.14777785539627075, 0.008729607798159122, -0.0020264266058802605),
            (0.13280992209911346, 0.004838213324546814, -0.00100057409144938),
            (0.009825833141803741, 0.0032536701764911413, -0.0044326139613986015),
        ),
    ),
)


# cpc's switches when the references were recorded (its defaults then): later additions off, so a change of
# the defaults does not move the pins — they guard the planner's arithmetic, not its strategy.
PINNED_CPC_SWITCHES = {
    "collision_aware": False,
    "arrive_early": False,
    "tip_first": False,
    "terminal_integral": False,
    "both_elbows": False,
}


def _run(pinned: Pinned, play_episode) -> tuple[np.ndarray, dict, bool, object]:
    switches = {**PINNED_CPC_SWITCHES, **pinned.switches} if pinned.policy == "cpc" else pinned.switches
    actions, info, truncated, policy = play_episode(pinned.env, pinned.seed, pinned.policy, **switches)
    return actions, info, truncated, policy.plan


@pytest.mark.parametrize(
    "pinned", PINNED, ids=lambda p: f"{p.env}-{p.seed}-{p.policy}{'-' if p.switches else ''}" + "-".join(p.switches)
)
def test_cpc_outcome_and_actions_are_pinned(pinned, play_episode):
    actions, info, truncated, plan = _run(pinned, play_episode)
    assert len(actions) == pinned.steps
    assert info["termination_reason"] == pinned.reason
    assert truncated == (pinned.reason is None)
    assert info["t"] == pytest.approx(pinned.t, abs=TIME_ATOL_S)
    assert plan.case == pinned.case
    if pinned.config is None:
        assert plan.capture_configuration is None
    else:
        np.testing.assert_allclose(plan.capture_configuration, pinned.config, atol=1e-9)
    wide = actions.astype(np.float64)
    if pinned.action_atol is None:
        return
    sum_atol = pinned.action_atol * pinned.steps
    np.testing.assert_allclose(wide.sum(axis=0), pinned.action_sum, atol=sum_atol)
    np.testing.assert_allclose(np.abs(wide).sum(axis=0), pinned.action_abs_sum, atol=sum_atol)
    np.testing.assert_allclose(wide[list(pinned.sampled_steps)], pinned.sampled_actions, atol=pinned.action_atol)


# --- the faster pieces against the computations they replace ------------------------------------------------
@pytest.fixture(scope="module")
def robot():
    params = RobotParams()
    return params, FreeFloatingModel.from_params(params), VirtualManipulator.from_params(params)


def test_arm_clears_path_equals_measuring_every_sample(robot):
    params, model, _ = robot
    rng = np.random.default_rng(11)
    clear_m = 0.05 + params.link_radius + 0.05
    for trial in range(3000):
        n = int(rng.integers(1, 9))
        t1, t2 = rng.uniform(-3.0, 3.0, n), rng.uniform(-3.0, 3.0, n)
        angle = rng.uniform(-math.pi, math.pi)
        direction = np.array([math.cos(angle), math.sin(angle)])
        start = -direction * rng.uniform(0.0, 6.0) + rng.normal(0.0, 0.7, 2)
        capture_s = rng.uniform(-0.5, 9.0, n)
        if trial % 4 == 0:  # capture points on the sample grid's edge
            capture_s = np.round(capture_s / 0.05) * 0.05 + clear_m + 0.15
        attitude = rng.uniform(-math.pi, math.pi)
        args = (model, attitude, t1, t2, capture_s, start, direction, clear_m, 0.15, 0.05)
        np.testing.assert_array_equal(
            clearance.arm_clears_path(*args), clearance._arm_clears_path_every_sample(*args), err_msg=f"trial {trial}"
        )


def test_classify_equals_testing_every_sample():
    env = gym.make("SpaceCapture-Paper-v1")
    policy = make_policy("cpc", env)
    env.close()
    rng = np.random.default_rng(12)
    vm = policy.vm
    radii = (vm.gws_radius, vm.cws_radius, vm.rws_radius)
    for trial in range(3000):
        angle = rng.uniform(-math.pi, math.pi)
        speed = 10 ** rng.uniform(-4.0, -0.5)
        direction = np.array([math.cos(angle), math.sin(angle)])
        p = rng.uniform(-8.0, 8.0, 2)
        if trial % 2 == 0:  # lines grazing a workspace's edge
            p = np.array([-direction[1], direction[0]]) * (radii[trial % 3] + rng.normal(0.0, 1e-3))
            p -= direction * rng.uniform(0.0, 300.0 * speed)
        attitude = rng.uniform(-math.pi, math.pi)
        v = speed * direction
        assert policy.classify(p, v, attitude) == policy._classify_all_samples(p, v, attitude), trial


def _keep_only(kept_t1: np.ndarray):
    """An admissibility check keeping the points whose θ1 is among ``kept_t1``."""
    return lambda t1, t2, s: np.isin(t1, kept_t1)


def test_best_capture_point_equals_the_whole_array_search(robot):
    """The ranked search gives :meth:`best_by_arrays`'s answer (numpy's argsort and argmax over the grid)."""
    _, _, vm = robot
    limits = ActuatorLimits()
    rng = np.random.default_rng(13)
    tight = (np.radians([-100.0, -150.0]), np.radians([100.0, -20.0]))
    asked = 0
    for trial in range(1500):
        angle = rng.uniform(-math.pi, math.pi)
        direction = np.array([math.cos(angle), math.sin(angle)])
        point = np.array([-direction[1], direction[0]]) * rng.uniform(0.0, 2.2) - direction * rng.uniform(-1.0, 5.0)
        velocity = direction * rng.uniform(0.01, 0.1)
        jmin, jmax = tight if trial % 3 == 0 else (limits.joint_angle_min, limits.joint_angle_max)
        elbow = -1.0 if trial % 2 else 1.0
        candidates = chord.chord_candidates(vm, rng.uniform(-math.pi, math.pi), point, velocity, elbow, jmin, jmax)
        if candidates is None:
            continue
        reference = chord.ChordCandidates(
            **{f: getattr(candidates, f) for f in ("speed", "s_values", "points", "t1", "t2", "ok", "dexterity")}
        )
        prefer = None if trial % 5 == 0 else rng.uniform(-2.0, 2.0, 2)
        drop = rng.uniform() < 0.5
        keep = rng.uniform(size=len(candidates.t1)) < 0.6
        check = _keep_only(candidates.t1[keep]) if drop else None
        for earliest in (0.0, rng.uniform(0.0, 60.0)):
            fast = candidates.best(earliest, prefer, None if check is None else candidates.memo(check))
            slow = reference.best_by_arrays(earliest, prefer, None if check is None else reference.memo(check))
            asked += 1
            if slow is None:
                assert fast is None
                continue
            assert fast is not None
            np.testing.assert_array_equal(fast[0], slow[0])
            np.testing.assert_array_equal(fast[1], slow[1])
            assert fast[2:] == slow[2:]
    assert asked > 1000


def test_chord_grid_equals_the_kinematics_batch_functions(robot):
    """chord_candidates computes inverse kinematics and D as vm's batch functions do.

    Bit for bit where numpy's sin, cos, arccos and arctan2 are libm's (the compiled grid calls libm);
    numpy's SIMD versions (with AVX-512) may differ in the last bits, hence the 1e-12 (rad) tolerance and
    the limit tests' margin.
    """
    _, _, vm = robot
    limits = ActuatorLimits()
    rng = np.random.default_rng(14)
    for _ in range(300):
        angle = rng.uniform(-math.pi, math.pi)
        direction = np.array([math.cos(angle), math.sin(angle)])
        point = np.array([-direction[1], direction[0]]) * rng.uniform(0.0, 2.0) - direction * 4.0
        velocity = direction * rng.uniform(0.01, 0.1)
        attitude = rng.uniform(-math.pi, math.pi)
        elbow = -1.0 if rng.uniform() < 0.5 else 1.0
        c = chord.chord_candidates(vm, attitude, point, velocity, elbow, limits.joint_angle_min, limits.joint_angle_max)
        if c is None:
            continue
        np.testing.assert_array_equal(c.s_values, np.linspace(c.s_values[0], c.s_values[-1], len(c.s_values)))
        np.testing.assert_array_equal(c.points, point[None, :] + (velocity / c.speed)[None, :] * c.s_values[:, None])
        t1, t2, reachable = vm.inverse_kinematics_batch(c.points, attitude, elbow)
        np.testing.assert_allclose(c.t1, t1, rtol=0.0, atol=GRID_ATOL_RAD)
        np.testing.assert_allclose(c.t2, t2, rtol=0.0, atol=GRID_ATOL_RAD)
        np.testing.assert_allclose(c.dexterity, vm.dexterity_batch(t2), rtol=0.0, atol=GRID_ATOL_RAD)
        lo, hi = limits.joint_angle_min, limits.joint_angle_max
        in_limits = (t1 >= lo[0]) & (t1 <= hi[0]) & (t2 >= lo[1]) & (t2 <= hi[1])
        edges = np.concatenate([t1 - lo[0], hi[0] - t1, t2 - lo[1], hi[1] - t2]).reshape(4, -1)
        clear_of_edges = np.all(np.abs(edges) > GRID_ATOL_RAD, axis=0)
        np.testing.assert_array_equal(c.ok[clear_of_edges], (reachable & in_limits)[clear_of_edges])


def test_policy_dynamics_equal_the_model(robot):
    """The mass matrix and feed-forward the policy computes once per decision equal the model's own.

    To rounding: the policy's compiled kernels sum in their own order and take M⁻¹'s first row from
    cofactors, the model calls numpy's matmul and LAPACK.
    """
    env = gym.make("SpaceCapture-Paper-v1")
    policy = make_policy("cpc", env)
    env.close()
    model = policy.model
    rng = np.random.default_rng(15)
    for _ in range(200):
        q = tuple(float(x) for x in rng.uniform(-math.pi, math.pi, 3))
        qd = tuple(float(x) for x in rng.normal(0.0, 0.05, 3))
        tau = rng.normal(0.0, 1.0, 2)
        relative = model.relative_mass_matrix(q)  # kg·m², entries up to ≈ 400
        np.testing.assert_allclose(policy.relative_mass_matrix(q), relative, rtol=1e-13, atol=1e-12)
        none, full = policy.wheel_torques_for_base_acceleration(q, qd, ((0.0, 0.0), tau), 0.0)
        for torque, joint_torques in ((none, (0.0, 0.0)), (full, tau)):  # N·m
            reference = model.wheel_torque_for_base_acceleration(q, qd, joint_torques, 0.0)
            assert torque == pytest.approx(reference, rel=1e-10, abs=1e-14)


def test_bench_reports_single_and_batched_cost_beside_the_env_step(tmp_path):
    from baselines import bench

    out = tmp_path / "bench.json"
    result = bench.main(
        ["--episodes", "1", "--policies", "cpc", "--batch", "2", "--batch-calls", "60", "--json", str(out)]
    )
    single = result["policies"]["cpc"]
    assert single["predict"]["calls"] == single["env_step"]["calls"] > 0
    assert single["decision_per_env_step"] == pytest.approx(
        single["predict"]["median_ms"] / single["env_step"]["median_ms"]
    )
    batched = result["batched"]
    assert batched["rows"] == 2 and batched["per_row"]["calls"] == 60 and batched["env_step"]["calls"] == 120
    assert batched["decision_per_env_step"] > 0
    assert json.loads(out.read_text())["env"] == "SpaceCapture-Paper-v1"


def test_unchecked_best_handles_ties_as_the_whole_array_search():
    """The compiled unchecked search on made-up grids: equal D, a preference equidistant from two points,
    a single near-best point, nothing reached in time: each answer is :meth:`best_by_arrays`'s."""
    s = np.linspace(0.0, 0.9, 10)
    t1, t2 = np.linspace(-1.0, 1.0, 10), np.linspace(0.5, 1.4, 10)
    dexterity = np.array([0.2, 0.9, 0.5, 0.9, 0.1, 0.8995, 0.3, 0.9, 0.2, 0.4])
    ok = np.array([True, True, True, True, True, True, True, True, False, True])
    points = np.stack([s, s], axis=1)
    grid = chord.ChordCandidates(0.1, s, points, t1, t2, ok, dexterity)
    midway = np.array([0.5 * (t1[1] + t1[3]), 0.5 * (t2[1] + t2[3])])  # as near to point 1 as to point 3
    for earliest, prefer in [
        (0.0, None),  # equal D at 1, 3, 7: the first
        (3.5, None),  # from s ≥ 0.35 on: 7
        (0.0, np.array([t1[7], t2[7]])),  # near-best 1, 3, 5, 7: the nearest, 7
        (0.0, midway),  # 1 and 3 equally near: numpy's argmin (the first)
        (7.5, np.array([0.0, 0.0])),  # only 9 is left
        (9.5, None),  # nothing is reached in time
    ]:
        fast = grid.best(earliest, prefer)
        slow = chord.ChordCandidates(0.1, s, points, t1, t2, ok, dexterity).best_by_arrays(earliest, prefer)
        if slow is None:
            assert fast is None
            continue
        np.testing.assert_array_equal(fast[0], slow[0])
        np.testing.assert_array_equal(fast[1], slow[1])
        assert fast[2:] == slow[2:], (earliest, prefer)
    assert grid.best(0.0, midway)[0].tolist() == [t1[1], t2[1]]
