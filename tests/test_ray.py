"""``spacecapture benchmark --backend ray`` and ``spacecapture sweep`` (Ray Tune): same numbers, normal run folders.

One local Ray of one CPU serves the whole module (started once, shut down at its
end); the episodes are 5 s (100 decisions) and the trainings a few hundred steps.
"""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

import pytest

from agents.cli import main

SHORT_ID = "SpaceCapture-TestRayShort-v1"  # the paper's case cut to 5 s (100 decisions), registered here only
ENV_ID = "SpaceCapture-Paper-v1"
SHORT_JSON = json.dumps({"time_limit_s": 5.0})
TINY_PPO = ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs.net_arch=[16,16]"]
RAY_HINT = 'pip install -e ".[ray]"'


# --------------------------------------------------------------------------- without Ray (no session needed)
@pytest.mark.parametrize(
    "argv",
    [
        ["benchmark", "--backend", "ray", "--episodes", "1"],
        ["sweep", "--algos", "ppo", "--seeds", "0"],
    ],
)
def test_without_ray_the_commands_name_the_install(monkeypatch, tmp_path, capsys, argv):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails as if it were not installed
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and RAY_HINT in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_address_needs_the_ray_backend_and_excludes_jobs(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["benchmark", "--address", "auto", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "--address needs --backend ray" in capsys.readouterr().err
    pytest.importorskip("ray")
    with pytest.raises(SystemExit) as exc:
        main(["benchmark", "--backend", "ray", "--address", "auto", "--jobs", "2", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "with --address the cluster's resources decide" in capsys.readouterr().err


def test_local_ray_takes_the_machines_cpus_unless_told():
    import os

    from agents.ray_backend import init_kwargs

    assert init_kwargs() == {"num_cpus": os.cpu_count() or 1, "include_dashboard": False}
    assert init_kwargs(num_cpus=3)["num_cpus"] == 3
    assert init_kwargs("HEAD:6379") == {"address": "HEAD:6379"}
    with pytest.raises(ValueError, match="not both"):
        init_kwargs("auto", 2)


def test_search_spaces_are_data_never_code(tmp_path):
    pytest.importorskip("yaml")
    from agents.hyperparam_schema import parse_overrides
    from agents.sweep_space import candidate_points, load_space_file, override_items, parse_space_item, yaml_literal

    dim = parse_space_item("learning_rate=loguniform(1e-5, 1e-3)")
    assert dim == {"key": "learning_rate", "dist": "loguniform", "args": [1e-5, 1e-3]}
    assert parse_space_item("n_epochs=randint(5,20)")["args"] == [5, 20]
    arch = parse_space_item("policy_kwargs.net_arch=choice([64,64],[256,256])")
    assert arch["args"] == [[64, 64], [256, 256]]
    for bad, match in [
        ("learning_rate=__import__('os')", "KEY=DIST"),
        ("learning_rate=eval(1,2)", "unknown distribution"),
        ("learning_rate=loguniform(0,1)", "0 < LOW"),
        ("learning_rate=uniform(1e-3,1e-5)", "LOW < HIGH"),
        ("learning_rate=uniform(a,b)", "expected a number"),
        ("learning_rate", "KEY=DIST"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_space_item(bad)
    # Values travel as --set items and come back as the same values (1e-05 would be a YAML string).
    points = candidate_points([dim, arch])
    assert [parse_overrides(override_items(p)) for p in points] == [
        {"learning_rate": 1e-5, "policy_kwargs.net_arch": [64, 64]},
        {"learning_rate": 1e-3, "policy_kwargs.net_arch": [64, 64]},
        {"learning_rate": 1e-5, "policy_kwargs.net_arch": [256, 256]},
    ]
    assert yaml_literal(1e-5) == "1.0e-05"
    space = tmp_path / "space.yml"
    space.write_text("learning_rate: loguniform(1e-5, 1e-3)\ngamma: [0.98, 0.99]\n")
    assert load_space_file(space) == [dim, {"key": "gamma", "dist": "choice", "args": [0.98, 0.99]}]
    space.write_text("learning_rate: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ValueError):
        load_space_file(space)


def test_a_search_point_that_is_not_a_hyperparameter_is_a_usage_error(tmp_path, capsys):
    pytest.importorskip("ray.tune")
    pytest.importorskip("stable_baselines3")
    argv = ["sweep", "--algos", "ppo", "--search", "random", "--trials", "2", "--out", str(tmp_path / "s")]
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--space", "lerning_rate=uniform(0.1,0.2)"])
    assert exc.value.code == 2 and "lerning_rate" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--space", "n_epochs=choice(1,-3)"])  # every choice is checked, not only the first
    assert exc.value.code == 2 and "n_epochs" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--algos", "ppo", "--eval-seed", "0", "--out", str(tmp_path / "s")])  # the reported block
    assert exc.value.code == 2
    assert not (tmp_path / "s").exists()


# --------------------------------------------------------------------------- on a local Ray
@pytest.fixture(scope="module")
def ray_cpu():
    pytest.importorskip("ray")
    from agents.ray_backend import ray_session

    with ray_session(num_cpus=1):  # ray.init(num_cpus=1, include_dashboard=False), shut down at the module's end
        yield


@pytest.fixture
def short_env_id():
    import gymnasium as gym

    import spacecapture_env

    gym.register(
        SHORT_ID,
        entry_point=spacecapture_env.ENTRY_POINT,
        vector_entry_point=spacecapture_env.VECTOR_ENTRY_POINT,  # the evaluator's vectorized engine serves it
        kwargs={"scenario": "paper", "time_limit_s": 5.0},
    )
    yield SHORT_ID
    del gym.envs.registry[SHORT_ID]


def _without_wall_times(summary: dict) -> dict:
    summary = dict(summary)
    summary.pop("command")
    summary["reports"] = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in summary["reports"]]
    return summary


def test_ray_backend_gives_the_local_backends_numbers(ray_cpu, tmp_path, short_env_id):
    # The env id exists in this process only: the Ray workers get it from the backend, as a forked pool would.
    argv = ["benchmark", "--episodes", "2", "--policies", "cpc", "zero", "--envs", short_env_id]
    assert main([*argv, "--jobs", "2", "--out", str(tmp_path / "local")]) == 0
    assert main([*argv, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    local = json.loads((tmp_path / "local" / "benchmark.json").read_text())
    on_ray = json.loads((tmp_path / "ray" / "benchmark.json").read_text())
    assert on_ray["command"][-4:-2] == ["--backend", "ray"]
    seeds = [1_000_000, 1_000_001]
    assert [(r["policy"], r["seeds"]) for r in on_ray["reports"]] == [("cpc", seeds), ("zero", seeds)]
    assert _without_wall_times(on_ray) == _without_wall_times(local)
    # Both ran the vectorized engine (2 episodes, 2 rows); the single-env loop gives the same numbers.
    assert main([*argv, "--jobs", "1", "--vec-envs", "1", "--out", str(tmp_path / "single")]) == 0
    single = json.loads((tmp_path / "single" / "benchmark.json").read_text())
    assert _without_wall_times(single) == _without_wall_times(local)

    def table(name: str) -> str:  # benchmark.md without its command line
        return (tmp_path / name / "benchmark.md").read_text().split("\n", 2)[2]

    assert table("ray") == table("local")


def _sweep_args(out: Path, *extra: str) -> list[str]:
    return [
        "sweep", "--algos", "ppo", "--envs", ENV_ID, "--timesteps", "300", "--n-envs", "1", "--set", *TINY_PPO,
        "--env-kwargs", SHORT_JSON, "--eval-every", "128", "--eval-episodes", "1", "--checkpoint-every", "128",
        "--out", str(out), *extra,
    ]  # fmt: skip


def test_sweep_trials_are_normal_run_folders(ray_cpu, tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.evaluate import evaluate

    out = tmp_path / "sweep"
    handlers = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]
    assert main(_sweep_args(out, "--seeds", "0", "1")) == 0
    assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == handlers  # Tune's and Ray's removed
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["mode"] == "grid" and summary["eval_seed_block"] == 1 and len(summary["trials"]) == 2
    for seed in (0, 1):
        run = out / f"ppo-Paper-s{seed}"
        for name in ("config.yml", "command.txt", "meta.json", "eval_log.json", "model.zip", "model.json"):
            assert (run / name).is_file(), name
        command = (run / "command.txt").read_text()
        assert command.startswith(f"spacecapture train --algo ppo --env {ENV_ID} --seed {seed} --run-dir ")
        log = json.loads((run / "eval_log.json").read_text())
        assert log["eval_seed_block"] == 1 and json.loads((run / "meta.json").read_text())["completed"]
        report = evaluate(ENV_ID, str(run / "model.zip"), 1, seed=1, env_kwargs={"time_limit_s": 5.0}, progress=False)
        assert report["policy_details"]["kind"] == "sb3"
        [trial] = [t for t in summary["trials"] if t["config"]["seed"] == seed]
        assert trial["error"] is None and trial["runs"][0]["run_dir"] == str(run)
        assert trial["success_rate"] == log["rows"][-1]["success_rate"] == report["aggregate"]["success_rate"]["mean"]
        assert trial["mean_return"] == pytest.approx(report["aggregate"]["episode_return"]["mean"], abs=1e-9)
    assert "| ppo-Paper-s0 |" in capsys.readouterr().out
    # The same sweep again would train into finished run folders: refused before any trial.
    with pytest.raises(SystemExit) as exc:
        main(_sweep_args(out, "--seeds", "0"))
    assert exc.value.code == 2


def test_search_draws_hyperparameters_and_maximises_the_training_side_evaluation(ray_cpu, tmp_path):
    pytest.importorskip("optuna")
    import yaml

    from agents.hyperparam_schema import parse_overrides

    out = tmp_path / "search"
    space = ["--search", "optuna", "--trials", "2", "--space", "learning_rate=loguniform(1e-4,1e-3)"]
    assert main(_sweep_args(out, "--seeds", "0", "--metric", "mean_return", *space)) == 0
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["mode"] == "search" and summary["search"] == "optuna" and len(summary["trials"]) == 2
    rates = []
    for trial in summary["trials"]:
        assert trial["error"] is None
        [run] = trial["runs"]
        config = yaml.safe_load((Path(run["run_dir"]) / "config.yml").read_text())
        rates.append(config["hyperparams"]["learning_rate"])
        assert config["eval_seed"] == 1 and parse_overrides(trial["overrides"]) == {"learning_rate": rates[-1]}
        assert 1e-4 <= rates[-1] <= 1e-3 and trial["config"]["learning_rate"] == rates[-1]
        rows = json.loads((Path(run["run_dir"]) / "eval_log.json").read_text())["rows"]
        assert trial["mean_return"] == rows[-1]["mean_return"]
    assert rates[0] != rates[1]
    best = max(summary["trials"], key=lambda t: t["mean_return"])
    assert summary["best"]["overrides"] == best["overrides"]
