"""The recipe report: one row per run, one IQM per kind of agent (never pooling kinds), refused mismatches."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents import recipe_report
from agents.capture_recipe import SELECTION_CSV_FIELDS

ENV_ID = "SpaceCapture-Paper-Learn-v1"
SEEDS = [1_000_000, 1_000_001, 1_000_002, 1_000_003]


def _run(tmp_path: Path, name: str, algo: str, successes: list[int], residual: bool = False) -> Path:
    run = tmp_path / name
    run.mkdir()
    sidecar = {"algo": algo, **({"residual": {"expert": "cpc", "scale": 0.2}} if residual else {})}
    (run / "best.json").write_text(json.dumps(sidecar))
    rows = [f"{25000 * (k + 1)},{s},5,0.1,0,1.0,{int(s == max(successes))}" for k, s in enumerate(successes)]
    (run / "selection.csv").write_text(",".join(SELECTION_CSV_FIELDS) + "\n" + "\n".join(rows) + "\n")
    return run


def _report(tmp_path: Path, name: str, captured: int, seeds: list[int] = SEEDS) -> Path:
    episodes = [{"termination_reason": "captured" if i < captured else "time limit"} for i in range(len(seeds))]
    rate = captured / len(seeds)
    report = {
        "env_id": ENV_ID,
        "seeds": seeds,
        "episodes": len(seeds),
        "per_episode": episodes,
        "aggregate": {
            "success_rate": {"mean": rate, "ci_low": rate, "ci_high": rate, "n": len(seeds)},
            "time_to_capture": {"mean": 50.0 if captured else None},  # none captured: no mean (as evaluate writes)
        },
    }
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(report))
    return path


def test_kinds_are_named_by_algorithm_and_never_pooled(tmp_path: Path) -> None:
    runs = [
        _run(tmp_path, "ppo-s0", "ppo", [1, 4, 5]),
        _run(tmp_path, "lstm-s0", "ppo_lstm", [0, 2, 3]),
        _run(tmp_path, "res-s0", "ppo", [5, 5, 5], residual=True),
    ]
    evals = [_report(tmp_path, "ppo", 4), _report(tmp_path, "lstm", 1), _report(tmp_path, "res", 0)]
    out = tmp_path / "out"
    argv = ["--runs", *map(str, runs), "--evals", *map(str, evals), "--expert", str(_report(tmp_path, "cpc", 4))]
    assert recipe_report.main([*argv, "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "| PPO recipe, ppo-s0 | 75000 of 75000 | 100 [100, 100] | captured 4 | 50.0 | 50000 |" in text  # 4/5: 80 %
    lstm_row = "| RecurrentPPO recipe, lstm-s0 | 75000 of 75000 | 25 [25, 25] | captured 1, time limit 3 | 50.0 |"
    assert f"{lstm_row} not reached |" in text
    assert "| PPO residual on cpc (scale 0.2), res-s0 | 75000 of 75000 | 0 [0, 0] | time limit 4 | – |" in text
    for kind in ("PPO recipe: IQM", "RecurrentPPO recipe: IQM", "PPO residual on cpc (scale 0.2): IQM"):
        assert kind in text  # one aggregate per kind
    assert (out / "sample_efficiency.png").stat().st_size > 0


def test_reports_on_other_seeds_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = _run(tmp_path, "ppo-s0", "ppo", [1])
    other = _report(tmp_path, "cpc", 4, seeds=[2_000_000 + i for i in range(4)])
    argv = ["--runs", str(run), "--evals", str(_report(tmp_path, "ppo", 1)), "--expert", str(other)]
    with pytest.raises(SystemExit) as exc:
        recipe_report.main([*argv, "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and "same evaluation seeds" in capsys.readouterr().err
