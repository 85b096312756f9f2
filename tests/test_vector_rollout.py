"""The evaluator's vectorized engine (:mod:`agents.vector_rollout`) plays the single-env loop's episodes exactly.

Every comparison is exact (``==`` on the JSON-ready records): a row of the native vector env is the
single env for its seed, and each row has its own policy object reset as the single loop resets its
one, so not a bit of any metric, plan, return or step count may differ.  Fewer rows than episodes
make rows play several episodes (reset in place with the next seed, then parked at the end).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import spacecapture_env
from agents.evaluate import evaluate, evaluate_recorded, validate_arguments
from agents.vector_rollout import RowInfo, serves_vectorized, vector_rows

CASE_A, RANDOM, PAPER = "SpaceCapture-CaseA-v1", "SpaceCapture-Random-v1", "SpaceCapture-Paper-v1"
SHORTEST = {"time_limit_s": 85.0}  # the least a random scenario allows: cpc captures well before it


def _without_command(report: dict) -> dict:
    return {key: value for key, value in report.items() if key != "command"}


@pytest.mark.parametrize(
    ("env_id", "policy", "episodes", "rows"),
    [(CASE_A, "cpc", 3, 2), (RANDOM, "cpc", 3, 2), (CASE_A, "zero", 5, 2), (RANDOM, "gjm", 4, 3)],
)
def test_vectorized_episodes_equal_the_single_loops(env_id, policy, episodes, rows):
    single = evaluate(env_id, policy, episodes, env_kwargs=SHORTEST, progress=False, vec_envs=1)
    vector = evaluate(env_id, policy, episodes, env_kwargs=SHORTEST, progress=False, vec_envs=rows)
    assert vector_rows(env_id, policy, rows, episodes) == rows  # the engine did run vectorized
    assert vector["per_episode"] == single["per_episode"]  # every field: metrics, reason, plan, return, steps
    assert _without_command(vector) == _without_command(single)


def test_physics_threads_give_the_same_report():
    """``physics_threads=2`` (two pymunk spaces in two threads) evaluates the same episodes as one thread."""
    one = evaluate(CASE_A, "attitude-hold", 4, env_kwargs=SHORTEST, progress=False, vec_envs=4)
    two = evaluate(CASE_A, "attitude-hold", 4, env_kwargs=SHORTEST, progress=False, vec_envs=4, physics_threads=2)
    assert two["per_episode"] == one["per_episode"] and _without_command(two) == _without_command(one)
    with pytest.raises(ValueError, match=r"physics_threads=0 is outside the allowed range \[1, 64\]"):
        validate_arguments(CASE_A, "cpc", 1, 0, None, 4, 0)


def test_time_limit_cuts_and_seed_blocks_match_through_reused_rows():
    """Seed block 3, a TimeLimit cut at 150 decisions: 7 episodes on 3 rows, records in seed order."""
    kwargs = {"time_limit_s": 10.0, "max_episode_steps": 150}  # TimeLimit's cut, through the vector env too
    for policy in ("cpc", "zero", "attitude-hold"):
        single = evaluate(PAPER, policy, 7, seed=3, env_kwargs=kwargs, progress=False, vec_envs=1)
        vector = evaluate(PAPER, policy, 7, seed=3, env_kwargs=kwargs, progress=False, vec_envs=3)
        assert [e["seed"] for e in vector["per_episode"]] == [1_003_000 + i for i in range(7)]
        assert vector["per_episode"] == single["per_episode"]
        assert vector["max_episode_steps"] == single["max_episode_steps"] == 150


def test_a_recorded_evaluation_records_episode_0_and_vectorizes_the_rest():
    kwargs = {"time_limit_s": 3.0}
    report, first = evaluate_recorded(PAPER, "cpc", 4, env_kwargs=kwargs, progress=False, vec_envs=2)
    single = evaluate(PAPER, "cpc", 4, env_kwargs=kwargs, progress=False, vec_envs=1)
    assert report["per_episode"] == single["per_episode"]
    assert first.record is not None and first.metrics() == single["per_episode"][0]


def test_the_single_loop_serves_what_the_vector_env_cannot_play_alike(tmp_path):
    assert serves_vectorized(CASE_A, "cpc") and serves_vectorized("SpaceCapture-CaseA-Learn-v1", "gjm")
    assert not serves_vectorized(CASE_A, "random")  # one random stream across episodes
    assert not serves_vectorized(CASE_A, str(tmp_path / "model.zip"))  # saved models: the single loop
    gym.register("SpaceCapture-TestNoVector-v1", entry_point=spacecapture_env.ENTRY_POINT, kwargs={"scenario": "A"})
    try:
        assert not serves_vectorized("SpaceCapture-TestNoVector-v1", "cpc")  # no vector entry point
    finally:
        del gym.envs.registry["SpaceCapture-TestNoVector-v1"]
    assert vector_rows(CASE_A, "cpc", 16, 5) == 5 and vector_rows(CASE_A, "cpc", 16, 1) == 1
    assert vector_rows(CASE_A, "cpc", 1, 100) == 1 and vector_rows(CASE_A, "random", 16, 100) == 1


@pytest.mark.parametrize("bad", [0, -3, 1001, 2.5, True, "4", None])
def test_bad_vec_envs_is_a_value_error_naming_the_field_and_range(bad):
    with pytest.raises(ValueError, match=r"vec_envs must be an int in \[1, 1000\]"):
        validate_arguments(CASE_A, "cpc", 1, 0, None, bad)
    with pytest.raises(ValueError, match=r"vec_envs must be an int in \[1, 1000\]"):
        evaluate(CASE_A, "cpc", 1, progress=False, vec_envs=bad)


@pytest.mark.parametrize("command", ["evaluate", "benchmark"])
def test_cli_vec_envs_out_of_range_is_a_usage_error(command, tmp_path, capsys):
    from agents.cli import main

    with pytest.raises(SystemExit) as exc:
        main([command, "--episodes", "1", "--vec-envs", "1001", *(["--out", str(tmp_path)] * (command == "benchmark"))])
    assert exc.value.code == 2 and "vec_envs must be an int in [1, 1000]" in capsys.readouterr().err


def test_row_info_reads_one_row_and_honours_the_masks():
    infos = {"t": np.array([0.5, 1.0]), "_t": np.array([True, False]), "case": np.array(["A", None], dtype=object)}
    infos["_case"] = np.array([True, True])
    row0, row1 = RowInfo(infos, 0), RowInfo(infos, 1)
    assert dict(row0) == {"t": 0.5, "case": "A"} and len(row0) == 2
    assert "t" not in row1 and row1.get("t", "absent") == "absent" and row1["case"] is None


def test_parked_rows_leave_the_physics_and_a_seeded_reset_brings_them_back():
    """Park row 0; rows 1–2 go on as single envs; row 0 later starts the episode of a chosen seed."""
    native = gym.make_vec(PAPER, num_envs=3, vectorization_mode="vector_entry_point", time_limit_s=2.0)
    singles = [gym.make(PAPER, time_limit_s=2.0) for _ in range(3)]
    obs, _ = native.reset(seed=[4, 5, 6])
    for i, env in enumerate(singles):
        assert np.array_equal(obs[i], env.reset(seed=4 + i)[0])
    actions = np.random.default_rng(2).uniform(-1, 1, size=(30, 3, 3)).astype(np.float32)
    for k, action in enumerate(actions):
        if k == 5:
            native.unwrapped.park(np.array([True, False, False]))
            parked_obs = obs[0].copy()
        obs, rewards, terminated, truncated, infos = native.step(action)
        for i in range(3) if k < 5 else (1, 2):
            single = singles[i].step(action[i])
            assert np.array_equal(obs[i], single[0]) and rewards[i] == single[1], (k, i)
            assert RowInfo(infos, i)["t"] == single[4]["t"]
        if k >= 5:  # parked: its last observation, no reward, no flags, no info
            assert np.array_equal(obs[0], parked_obs) and rewards[0] == 0.0
            assert not terminated[0] and not truncated[0] and not any(infos[key][0] for key in infos if key[0] == "_")
    obs, infos = native.reset(seed=[9, None, None], options={"reset_mask": np.array([True, False, False])})
    assert np.array_equal(obs[0], singles[0].reset(seed=9)[0]) and infos["_t"].tolist() == [True, False, False]
    for action in actions[:10]:
        obs, rewards, *_ = native.step(action)
        for i in range(3):
            assert np.array_equal(obs[i], singles[i].step(action[i])[0])
    with pytest.raises(ValueError, match=r"park mask must be a bool array of shape \(3,\)"):
        native.unwrapped.park(np.array([1, 0, 0]))
    native.unwrapped.park(np.ones(3, dtype=bool))  # every row parked: a step moves nothing
    obs_after, rewards, terminated, truncated, infos = native.step(actions[0])
    assert np.array_equal(obs_after, obs) and not rewards.any() and not (terminated | truncated).any()
    native.close()
