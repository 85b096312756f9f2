"""Smoke tests of the measuring commands users run (their numbers are benchmarks, not tests)."""

import json

from baselines import bench as policy_bench
from spacecapture_env import bench


def test_env_bench_reports_both_envs_and_their_ratio(tmp_path):
    out = tmp_path / "bench.json"
    result = bench.main(["--steps", "200", "--repeats", "1", "--num-envs", "2", "--json", str(out)])
    assert result["steps_per_s"] > 0 and result["acrobot_v1_steps_per_s"] > 0
    # Rates are printed rounded to whole steps/s, the ratio to 3 decimals: compare to that precision.
    assert abs(result["ratio_to_acrobot"] - result["steps_per_s"] / result["acrobot_v1_steps_per_s"]) < 2e-3
    assert json.loads(out.read_text())["env"] == "SpaceCapture-Paper-v1"


def test_policy_bench_times_every_call():
    times = policy_bench.predict_times("SpaceCapture-Paper-v1", "gjm", episodes=1)
    assert len(times) == 2400  # gjm does not capture the paper target: the full 120 s at 20 Hz
    assert (times > 0).all()
