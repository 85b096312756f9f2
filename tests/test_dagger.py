"""DAgger after behaviour cloning (``spacecapture train --dagger-rounds``) and BC's per-dimension normalization (fast).

Episodes are 20 s of the learner's Paper id (100 decisions at 5 Hz) and the
networks are tiny; the file takes well under a minute.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

import agents.dagger as dagger_module
from agents.algorithms import algorithm_class
from agents.bc import collect_demonstrations, pretrain, scale_actor_output
from agents.cli import main
from agents.dagger import ShadowExpertMixture, check_dagger_options, collect_round, dagger_betas
from agents.eval_seeds import EVALUATION_SEED_BASE
from agents.evaluate import make_env
from agents.imitation_seeds import MAX_DAGGER_EPISODES, MAX_DEMO_EPISODES, dagger_seeds, demonstration_seeds
from agents.run_folder import restartable
from agents.train import make_training_env
from baselines import make_policy

ENV_ID = "SpaceCapture-Paper-Learn-v1"
SHORT = {"time_limit_s": 20.0}  # 100 decisions at 5 Hz
BETA_RANGE = r"--dagger-beta must be a number in \[0, 1\]"
TINY_PPO = ["n_steps=64", "batch_size=32", "n_epochs=1", "policy_kwargs.net_arch=[32,32]"]


def _args(run_dir: Path, *extra: str, timesteps: int = 128) -> list[str]:
    return [
        "train", "--algo", "ppo", "--env", ENV_ID, "--env-kwargs", json.dumps(SHORT), "--timesteps", str(timesteps),
        "--n-envs", "2", "--set", *TINY_PPO, "--run-dir", str(run_dir), "--eval-every", "0",
        "--checkpoint-every", "64", "--bc-epochs", "2", "--no-progress", *extra,
    ]  # fmt: skip


# --------------------------------------------------------------------------- seeds
def test_seed_blocks_are_disjoint_from_behaviour_cloning_and_evaluation():
    for seed in (0, 1, 998, 999):
        demos = set(demonstration_seeds(MAX_DEMO_EPISODES, seed))
        rounds, episodes = 4, MAX_DAGGER_EPISODES // 4
        dagger = [s for r in range(1, rounds + 1) for s in dagger_seeds(r, episodes, seed)]
        assert len(set(dagger)) == len(dagger) == MAX_DAGGER_EPISODES  # no two rounds share an episode
        assert not demos & set(dagger)
        assert max(demos | set(dagger)) < EVALUATION_SEED_BASE
        if seed < 999:  # the next training seed's block starts above
            assert max(dagger) < min(demonstration_seeds(1, seed + 1))
    assert dagger_seeds(1, 3, 2) == [2500, 2501, 2502] and dagger_seeds(2, 3, 2) == [2503, 2504, 2505]
    assert dagger_seeds(1, 5, 0) == [500, 501, 502, 503, 504]  # round 1 is the same whatever R is
    with pytest.raises(ValueError, match="≤ 500"):
        dagger_seeds(101, 5, 0)
    with pytest.raises(ValueError, match="evaluation"):
        dagger_seeds(1, 1, 1000)
    with pytest.raises(ValueError, match=r"\[1, 500\]"):
        demonstration_seeds(MAX_DEMO_EPISODES + 1, 0)


# --------------------------------------------------------------------------- labels
def _zero_learner(env):
    return make_policy("zero", env)


def test_with_beta_one_the_round_is_the_behaviour_cloning_demonstrations():
    env = make_env(ENV_ID, SHORT)
    seeds = demonstration_seeds(2, 3)
    try:
        obs, labels, stats = collect_round(env, _zero_learner(env), seeds, 1.0, np.random.default_rng(0), 2)
    finally:
        env.close()
    demo_obs, demo_actions, demo_stats = collect_demonstrations(ENV_ID, 2, 3, 2, env_kwargs=SHORT)
    np.testing.assert_array_equal(obs, demo_obs)
    np.testing.assert_array_equal(labels, demo_actions)
    assert stats["steps"] == demo_stats["steps"] and stats["expert_fraction"] == 1.0
    assert stats["successes"] == demo_stats["successes"]


@pytest.mark.parametrize("beta", [0.0, 0.5])
def test_labels_are_cpc_on_the_visited_observations(beta):
    """cpc in shadow labels the states the learner visits; a fresh cpc replayed on them says the same."""
    env = make_env(ENV_ID, SHORT)
    seeds = [123_500, 123_501]
    try:
        obs, labels, stats = collect_round(env, _zero_learner(env), seeds, beta, np.random.default_rng(7), 1)
        own_obs, _, _ = collect_round(env, _zero_learner(env), seeds[:1], 1.0, np.random.default_rng(7), 1)
        expert = make_policy("cpc", env)
    finally:
        env.close()
    assert obs.shape == (stats["steps"], env.observation_space.shape[0]) and labels.shape == (stats["steps"], 3)
    if beta == 0.0:
        assert stats["expert_steps"] == 0
    else:
        assert 0.3 < stats["expert_fraction"] < 0.7
    # Episode starts: the first frame of each episode; the zero learner never captures in 20 s, so each episode runs
    # its full 100 decisions.
    lengths = [stats["steps"] // len(seeds)] * len(seeds)
    assert sum(lengths) == stats["steps"] and stats["termination_reasons"] == {"time limit": len(seeds)}
    replayed = []
    for start in np.cumsum([0, *lengths[:-1]]):
        expert.reset()
        for t in range(lengths[0]):
            action, _ = expert.predict(obs[start + t], None, np.array([t == 0]), True)
            replayed.append(np.clip(action, -1.0, 1.0))
    np.testing.assert_array_equal(labels, np.asarray(replayed, dtype=np.float32))
    assert np.abs(labels).max() > 0.05  # the labels are cpc's commands, not the executed zeros
    n = min(len(own_obs), lengths[0])
    assert not np.array_equal(obs[:n], own_obs[:n])  # and the episode played is not cpc's own on that seed


def test_the_mixture_asks_both_policies_every_decision_and_resets_the_expert():
    calls = []

    class Spy:
        def __init__(self, name, value):
            self.name, self.value = name, value

        def reset(self):
            calls.append((self.name, "reset"))

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            calls.append((self.name, bool(np.asarray(episode_start).reshape(-1)[0]), deterministic))
            return np.full(3, self.value, dtype=np.float32), state

    mixture = ShadowExpertMixture(Spy("learner", 0.1), Spy("expert", 0.9), 0.0, np.random.default_rng(0))
    mixture.reset()
    first, _ = mixture.predict(np.zeros(12), None, np.array([True]))
    second, _ = mixture.predict(np.zeros(12), None, np.array([False]))
    assert calls == [
        ("learner", "reset"), ("expert", "reset"),
        ("expert", True, True), ("learner", True, True), ("expert", False, True), ("learner", False, True),
    ]  # fmt: skip
    assert np.allclose(first, 0.1) and np.allclose(second, 0.1) and np.allclose(mixture.expert_action, 0.9)
    assert dagger_betas(3, 0.5) == [0.5, 0.25, 0.125]


# --------------------------------------------------------------------------- options
@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--dagger-rounds", "2"], "--dagger-rounds requires --bc-demos"),
        (["--bc-demos", "1", "--dagger-rounds", "0"], "argument --dagger-rounds: expected an integer ≥ 1"),
        (["--bc-demos", "1", "--dagger-rounds", "1", "--dagger-episodes", "0"], "argument --dagger-episodes"),
        (["--bc-demos", "1", "--dagger-rounds", "1", "--dagger-beta", "1.5"], BETA_RANGE),
        (["--bc-demos", "1", "--dagger-rounds", "1", "--dagger-beta", "-0.1"], BETA_RANGE),
        (["--bc-demos", "1", "--dagger-rounds", "1", "--dagger-beta", "nan"], BETA_RANGE),
        (["--bc-demos", "1", "--dagger-beta", "0.5"], "--dagger-beta needs --dagger-rounds"),
        (["--bc-demos", "1", "--dagger-rounds", "11", "--dagger-episodes", "50"], "≤ 500"),
    ],
)  # fmt: skip
def test_bad_dagger_flags_are_rejected_before_anything_is_written(tmp_path, capsys, extra, match):
    import re

    with pytest.raises(SystemExit) as exc:
        main(_args(tmp_path / "r", *extra))
    assert exc.value.code == 2 and re.search(match, capsys.readouterr().err)
    assert not (tmp_path / "r").exists()


def test_dagger_options_resolve_with_defaults():
    assert check_dagger_options(0, None, None, 0) is None
    assert check_dagger_options(3, None, None, 10) == {"rounds": 3, "episodes": 5, "beta": 0.5}
    assert check_dagger_options(1, 2, 0, 1) == {"rounds": 1, "episodes": 2, "beta": 0.0}
    with pytest.raises(ValueError, match="--dagger-beta"):
        check_dagger_options(1, 2, True, 1)


# --------------------------------------------------------------------------- a run
def test_a_dagger_run_aggregates_writes_its_files_and_is_not_repeated_by_a_resume(tmp_path, monkeypatch, capsys):
    fitted_sizes = []
    real_fit = dagger_module.fit_actor

    def spy_fit(model, vecnorm, obs, actions, bc, scale_output=True):
        fitted_sizes.append((len(obs), len(actions), scale_output))
        return real_fit(model, vecnorm, obs, actions, bc, scale_output)

    monkeypatch.setattr(dagger_module, "fit_actor", spy_fit)
    run_dir = tmp_path / "run"
    assert main(_args(run_dir, "--bc-demos", "1", "--dagger-rounds", "2", "--dagger-episodes", "1")) == 0
    out = capsys.readouterr().out
    assert "dagger round 1/2" in out and "dagger round 2/2" in out

    log = json.loads((run_dir / "dagger.json").read_text())
    meta = json.loads((run_dir / "meta.json").read_text())
    assert log["complete"] and [r["round"] for r in log["rounds"]] == [1, 2] and log["betas"] == [0.5, 0.25]
    assert log["demonstration_samples"] == meta["bc"]["samples"] > 0
    sizes = [log["demonstration_samples"]] + [r["dataset_size"] for r in log["rounds"]]
    assert [b - a for a, b in itertools.pairwise(sizes)] == [r["steps"] for r in log["rounds"]]
    assert all(r["steps"] == 100 for r in log["rounds"])  # one 20 s episode per round, every decision labelled
    assert fitted_sizes == [(n, n, False) for n in sizes[1:]]  # each refit sees the whole aggregate
    assert log["dataset_size"] == sizes[-1] == meta["dagger"]["dataset_size"]
    assert [r["seeds"] for r in log["rounds"]] == [[500], [501]]
    for r in log["rounds"]:
        assert 0.0 <= r["success_rate"] <= 1.0 and r["mean_final_capture_error_m"] >= 0.0
    for name in ("model.zip", "model_vecnormalize.json", "checkpoints/step_0000000000.zip", "config.yml"):
        assert (run_dir / name).is_file(), name
    import yaml

    config = yaml.safe_load((run_dir / "config.yml").read_text())
    assert config["dagger"] == {"rounds": 2, "episodes": 1, "beta": 0.5}

    # A folder stopped before checkpoint 0 (during DAgger) may be started over: dagger.json is a run file.
    stranded = tmp_path / "stranded"
    stranded.mkdir()
    for name in ("config.yml", "command.txt", "meta.json", "dagger.json"):
        (stranded / name).write_bytes((run_dir / name).read_bytes())
    assert restartable(stranded, normalizes=True)

    # A resume continues from the checkpoint: neither behaviour cloning nor DAgger runs again.
    before = (run_dir / "dagger.json").read_bytes()
    config["total_timesteps"] = 256
    (run_dir / "config.yml").write_text(yaml.safe_dump(config))

    def refuse(*args, **kwargs):
        raise AssertionError("a resume re-ran behaviour cloning or DAgger")

    monkeypatch.setattr(dagger_module, "run_dagger", refuse)
    monkeypatch.setattr("agents.bc.collect_demonstrations", refuse)
    assert main(["train", "--resume", str(run_dir), "--no-progress"]) == 0
    assert "dagger round" not in capsys.readouterr().out
    assert (run_dir / "dagger.json").read_bytes() == before
    meta = json.loads((run_dir / "meta.json").read_text())
    assert len(meta["resumes"]) == 1 and meta["final_timesteps"] >= 256 and meta["dagger"]["dataset_size"] == sizes[-1]
    with pytest.raises(SystemExit) as exc:
        main(["train", "--resume", str(run_dir), "--dagger-rounds", "1"])
    assert exc.value.code == 2 and "--dagger-rounds" in capsys.readouterr().err


# --------------------------------------------------------------------------- per-dimension action normalization
def test_per_dimension_normalization_fits_a_small_action_dimension():
    """Expert commands 0.9 / 0.004 / 0.5 of scale: the plain MSE ignores the small one, the normalized fit does not."""
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(512, 12)).astype(np.float32)
    weights = rng.normal(size=(12, 3)) / np.sqrt(12)
    actions = (np.tanh(obs @ weights) * np.array([0.9, 0.004, 0.5]) + np.array([0.0, 0.002, -0.1])).astype(np.float32)
    venv, _ = make_training_env("SpaceCapture-Paper-v1", {"time_limit_s": 5.0}, 1, 5, 1, None)

    def relative_error(normalize: bool) -> np.ndarray:
        model = algorithm_class("td3")("MlpPolicy", venv, seed=5, device="cpu", buffer_size=100,
                                       policy_kwargs={"net_arch": [32, 32]})  # fmt: skip
        if normalize:
            scale_actor_output(model, actions)
        pretrain(model, obs, actions, epochs=30, batch_size=64, lr=3e-3, normalize_actions=normalize)
        predicted, _ = model.predict(obs, deterministic=True)
        return ((predicted - actions) ** 2).mean(axis=0) / actions.var(axis=0)

    plain, normalized = relative_error(False), relative_error(True)
    venv.close()
    assert plain[1] > 1.0  # worse than predicting the mean on the 0.004-scale dimension
    assert normalized[1] < 0.2 and np.all(normalized < 0.2)


def test_benchmark_tables_tell_dagger_runs_from_behaviour_cloning(tmp_path):
    from agents.learned import run_info

    for name, body in (("bc", "bc_demos: 10\ndagger: null\n"), ("dagger", "bc_demos: 10\ndagger: {rounds: 3}\n")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "model.json").write_text(json.dumps({"algo": "ppo", "env_id": ENV_ID, "seed": 0}))
        (tmp_path / name / "config.yml").write_text(body)
    assert run_info(tmp_path / "bc")["variant"] == "bc"
    assert run_info(tmp_path / "dagger")["variant"] == "bc+dagger"
