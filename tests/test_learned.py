"""Aggregation of learned-agent results: IQM, stratified bootstrap, profiles (rliable), best-run shipping."""

import json

import numpy as np
import pytest
import scipy.stats

from agents.learned import ship_best
from agents.robust_stats import iqm, performance_profile, stratified_bootstrap_iqm


def test_iqm_is_rliables_quarter_trimmed_mean():
    assert iqm(np.arange(8.0)) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))
    # n = 7: ⌊7/4⌋ = 1 score cut at each end, so the outlier 100 is dropped.
    assert iqm(np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 100.0])) == pytest.approx(3.0)
    assert iqm(np.array([7.0])) == 7.0
    assert np.isnan(iqm([]))


def _replicated_bootstrap(scores, reps, statistic):
    """The stratified bootstrap written out: each task's runs resampled with replacement, rliable's draw order."""
    np.random.seed(0)
    tasks = [np.asarray(v, dtype=float) for v in scores.values()]
    draws = [np.concatenate([t[np.random.choice(len(t), (len(t), 1))][:, 0] for t in tasks]) for _ in range(reps)]
    return np.array([statistic(x) for x in draws])


def test_stratified_bootstrap_matches_the_method_written_out():
    scores = {"A": [0.1, 0.4, 0.3], "B": [0.9, 0.7, 0.8], "C": [0.0, 0.0, 0.2, 0.6]}  # unequal runs per task
    got = stratified_bootstrap_iqm(scores, reps=200)
    boots = _replicated_bootstrap(scores, 200, lambda x: scipy.stats.trim_mean(x, 0.25))
    low, high = np.percentile(boots, [2.5, 97.5])
    assert got["iqm"] == pytest.approx(scipy.stats.trim_mean(np.concatenate(list(scores.values())), 0.25))
    assert (got["ci_low"], got["ci_high"]) == (pytest.approx(low), pytest.approx(high))
    assert got["runs"] == 10 and got["ci_low"] < got["iqm"] < got["ci_high"]


def test_stratified_bootstrap_is_deterministic_and_leaves_the_global_rng_alone():
    scores = {"A": [0.1, 0.4, 0.3], "B": [0.9, 0.7, 0.8], "C": [0.0, 0.0, 0.2]}
    np.random.seed(123)
    expected_next = np.random.random()
    np.random.seed(123)
    first, second = stratified_bootstrap_iqm(scores), stratified_bootstrap_iqm(scores)
    assert first == second and np.random.random() == expected_next
    assert first["ci_low"] <= first["iqm"] <= first["ci_high"] and first["runs"] == 9
    constant = stratified_bootstrap_iqm({"A": [0.5, 0.5], "B": [0.5, 0.5]})
    assert constant["ci_low"] == constant["iqm"] == constant["ci_high"] == 0.5
    assert stratified_bootstrap_iqm({})["runs"] == 0


def test_performance_profile_on_a_small_example():
    scores = {"A": [0.1, 0.4, 0.3], "B": [0.9, 0.7, 0.8], "C": [0.0, 0.0, 0.2]}
    prof = performance_profile(scores, thresholds=[0.0, 0.25, 0.5, 0.95], reps=200)
    # Scores above τ: 7 of 9 above 0, 5 above 0.25, 3 above 0.5 (all of B), none above 0.95.
    assert prof["fraction"] == pytest.approx([7 / 9, 5 / 9, 3 / 9, 0.0])
    boots = _replicated_bootstrap(scores, 200, lambda x: np.mean(x > 0.25))
    assert prof["ci_low"][1] == pytest.approx(np.percentile(boots, 2.5))
    assert prof["ci_high"][1] == pytest.approx(np.percentile(boots, 97.5))
    # Every B run is above 0.5 and no A or C run is: resampling within tasks cannot change that fraction.
    assert prof["ci_low"][2] == prof["ci_high"][2] == pytest.approx(3 / 9)
    assert len(performance_profile(scores, reps=10)["tau"]) == 101


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: stratified_bootstrap_iqm([0.1, 0.2]), TypeError, "scores_by_task"),
        (lambda: stratified_bootstrap_iqm({"A": [0.1, float("nan")]}), ValueError, r"scores_by_task\['A'\]"),
        (lambda: stratified_bootstrap_iqm({"A": ["x"]}), TypeError, r"scores_by_task\['A'\]"),
        (lambda: stratified_bootstrap_iqm({"A": [0.1]}, reps=0), ValueError, "reps"),
        (lambda: stratified_bootstrap_iqm({"A": [0.1]}, confidence=1.5), ValueError, "confidence"),
        (lambda: performance_profile({"A": [0.1]}, thresholds=[]), ValueError, "thresholds"),
    ],
)
def test_robust_stats_bad_input(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_ship_best_copies_the_best_run_with_sidecars(tmp_path):
    reports = []
    for seed, success in enumerate([0.2, 0.6, 0.4]):
        run = tmp_path / f"ppo-CaseB-s{seed}"
        run.mkdir()
        (run / "model.zip").write_bytes(f"model {seed}".encode())
        (run / "model.json").write_text(json.dumps({"algo": "ppo", "env_id": "SpaceCapture-CaseB-v1", "seed": seed}))
        (run / "command.txt").write_text(f"spacecapture train --seed {seed}\n")
        info = {"run": str(run), "algo": "ppo", "env_id": "SpaceCapture-CaseB-v1", "variant": "", "frame_stack": 4}
        aggregate = {"success_rate": {"mean": success}, "episode_return": {"mean": 0.0}}
        reports.append({"info": info, "aggregate": aggregate})
    shipped = ship_best(reports, tmp_path / "pretrained")
    assert [p.name for p in shipped] == ["ppo-CaseB.zip"]
    assert (tmp_path / "pretrained" / "ppo-CaseB.zip").read_bytes() == b"model 1"
    assert "--seed 1" in (tmp_path / "pretrained" / "ppo-CaseB.command.txt").read_text()


def test_run_info_tells_behaviour_cloned_runs_apart(tmp_path):
    from agents.learned import run_info

    for name, demos in (("plain", 0), ("cloned", 10)):
        run = tmp_path / name
        run.mkdir()
        (run / "model.json").write_text(json.dumps({"algo": "ppo", "env_id": "SpaceCapture-CaseB-v1", "seed": 0}))
        (run / "config.yml").write_text(f"bc_demos: {demos}\nrun:\n  bc_demos: null\n")
    assert run_info(tmp_path / "plain")["variant"] == ""
    assert run_info(tmp_path / "cloned")["variant"] == "bc"
