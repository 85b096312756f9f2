"""Smoke tests of the measuring commands users run (their numbers are benchmarks, not tests)."""

import json

import pytest

from baselines import bench as policy_bench
from spacecapture_env import bench


def test_env_bench_reports_both_envs_and_their_ratio(tmp_path):
    out = tmp_path / "bench.json"
    result = bench.main(["--steps", "200", "--repeats", "1", "--num-envs", "2", "--json", str(out)])
    assert result["steps_per_s"] > 0 and result["acrobot_v1_steps_per_s"] > 0
    # Rates are printed rounded to whole steps/s, the ratio to 3 decimals: compare to that precision.
    assert abs(result["ratio_to_acrobot"] - result["steps_per_s"] / result["acrobot_v1_steps_per_s"]) < 2e-3
    assert json.loads(out.read_text())["env"] == "SpaceCapture-Paper-v1"
    for n in (8, 16):  # the native env at both physics-thread counts, beside sync and Acrobot-v1
        assert result[f"native_vector_{n}_env_steps_per_s"] > 0
        assert result[f"native_vector_{n}_threads_2_env_steps_per_s"] > 0
        assert result[f"native_{n}_threads_2_over_sync"] > 0
    with pytest.raises(SystemExit):
        bench.main(["--steps", "200", "--physics-threads", "0"])


def test_policy_bench_times_every_call():
    times = policy_bench.predict_times("SpaceCapture-Paper-v1", "gjm", episodes=1)
    assert len(times) == 2400  # gjm does not capture the paper target: the full 120 s at 20 Hz
    assert (times > 0).all()


def test_policy_bench_cpc_off_switches_reach_cpc_alone(monkeypatch, tmp_path, short_env_id):
    made = []
    real = policy_bench.make_policy

    def recording(name, env, **switches):
        made.append((name, switches))
        return real(name, env, **switches)

    monkeypatch.setattr(policy_bench, "make_policy", recording)
    out = tmp_path / "bench.json"
    argv = ["--env", short_env_id, "--episodes", "1", "--policies", "cpc", "gjm", "--batch", "2", "--batch-calls", "3"]
    result = policy_bench.main([*argv, "--cpc-off", "collision_aware", "--json", str(out)])
    # cpc single and batched without the addition; gjm as it is
    assert made == [("cpc", {"collision_aware": False}), ("gjm", {}), ("cpc", {"collision_aware": False})]
    assert json.loads(out.read_text())["cpc_off"] == ["collision_aware"] == result["cpc_off"]
    with pytest.raises(SystemExit):
        policy_bench.main([*argv, "--cpc-off", "no_such_addition"])


# --------------------------------------------------------------------------- spacecapture benchmark
SHORT_ID = "SpaceCapture-TestBenchmarkShort-v1"  # the paper's case cut to 5 s (100 decisions)


@pytest.fixture
def short_env_id():
    import gymnasium as gym

    import spacecapture_env

    gym.register(SHORT_ID, entry_point=spacecapture_env.ENTRY_POINT, kwargs={"scenario": "paper", "time_limit_s": 5.0})
    yield SHORT_ID
    del gym.envs.registry[SHORT_ID]


def test_benchmark_command_writes_its_table_json_and_figure(tmp_path, short_env_id, capsys):
    from agents.cli import main

    out = tmp_path / "bench"
    argv = ["benchmark", "--episodes", "1", "--policies", "cpc", "zero", "--envs", short_env_id, "--jobs", "1"]
    assert main([*argv, "--out", str(out)]) == 0
    summary = json.loads((out / "benchmark.json").read_text())
    assert summary["command"] == ["spacecapture", *argv, "--out", str(out)]
    assert summary["episodes"] == 1 and summary["seed"] == 0
    assert [(r["env_id"], r["policy"]) for r in summary["reports"]] == [(short_env_id, "cpc"), (short_env_id, "zero")]
    for report in summary["reports"]:
        assert report["seeds"] == [1_000_000] and len(report["per_episode"]) == 1
        assert (
            report["per_episode"][0]["steps"] == 100 and report["per_episode"][0]["termination_reason"] == "time limit"
        )
        assert report["aggregate"]["success_rate"]["mean"] == 0.0 and report["wall_time_s"] >= 0
    table = (out / "benchmark.md").read_text()
    assert table.startswith("Command: `spacecapture benchmark --episodes 1")
    assert f"| {short_env_id} | cpc | 0 [0, 0] |" in table and f"| {short_env_id} | zero | 0 [0, 0] |" in table
    assert (out / "success_rates.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert sorted(p.name for p in out.iterdir()) == ["benchmark.json", "benchmark.md", "success_rates.png"]
    assert f"wrote {out / 'benchmark.json'}" in capsys.readouterr().out
