"""Aggregation of learned-agent results: IQM, stratified bootstrap, best-run shipping."""

import json

import numpy as np
import pytest

from agents.learned import iqm, ship_best, stratified_bootstrap_iqm


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm(np.arange(8.0)) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))
    # n = 6: the middle half covers 3 samples, the 2nd and 5th with weight 1/2.
    assert iqm(np.array([0.0, 1.0, 2.0, 3.0, 4.0, 100.0])) == pytest.approx((0.5 * 1 + 2 + 3 + 0.5 * 4) / 3.0)
    assert iqm(np.array([7.0])) == 7.0


def test_stratified_bootstrap_is_deterministic_and_brackets_the_point():
    scores = {"A": [0.1, 0.4, 0.3], "B": [0.9, 0.7, 0.8], "C": [0.0, 0.0, 0.2]}
    first, second = stratified_bootstrap_iqm(scores), stratified_bootstrap_iqm(scores)
    assert first == second
    assert first["ci_low"] <= first["iqm"] <= first["ci_high"]
    assert first["runs"] == 9
    constant = stratified_bootstrap_iqm({"A": [0.5, 0.5], "B": [0.5, 0.5]})
    assert constant["ci_low"] == constant["iqm"] == constant["ci_high"] == 0.5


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
