"""The shipped hyper-parameter files are rl-baselines3-zoo files: rl_zoo3 runs them, the project reads them the same
way without eval, and strings it cannot read safely are refused."""

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import spacecapture_env  # noqa: F401  (registers the ids)
from agents.algorithm_hyperparams import SB3_DEFAULTS, SB3_POLICY_DEFAULTS
from agents.algorithms import ALGORITHMS, algorithm_class
from agents.hyperparam_schema import (
    ALGOS,
    default_hyperparams_path,
    load_hyperparams,
    model_kwargs,
    normalize_kwargs,
    validate_hyperparams,
)
from agents.zoo_literal import parse_zoo_expression, zoo_activation

ENV_ID = "SpaceCapture-CaseB-v1"
REPO = Path(__file__).resolve().parents[1]
PPO_SCALARS = ("n_steps", "batch_size", "n_epochs", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm")
OFF_POLICY_SCALARS = ("buffer_size", "batch_size", "learning_starts", "tau", "gradient_steps", "train_freq")
TD3_SCALARS = ("policy_delay", "target_policy_noise", "target_noise_clip")
TQC_SCALARS = ("top_quantiles_to_drop_per_net",)
SMOKE_LIMIT_S = 60  # the smoke runs take ~5 s each here; the limit only stops a hung subprocess


def _summary(model):
    """What a hyper-parameter file decides about a built SB3 model (not its random weights)."""
    import torch

    policy = model.policy
    out = {
        "n_envs": model.n_envs,
        "gamma": model.gamma,
        "lr": (model.lr_schedule(1.0), model.lr_schedule(0.0)),
        "obs_shape": model.observation_space.shape,
        "net_arch": policy.net_arch,
        "activation": policy.activation_fn if hasattr(policy, "activation_fn") else policy.actor.activation_fn,
    }
    scalars = PPO_SCALARS if hasattr(model, "n_epochs") else OFF_POLICY_SCALARS + TD3_SCALARS + TQC_SCALARS
    out.update({name: getattr(model, name) for name in scalars if hasattr(model, name)})
    critic = getattr(policy, "critic", None)
    if hasattr(critic, "n_quantiles"):  # TQC's quantile critics
        out["quantiles"] = (critic.n_quantiles, critic.n_critics)
    if hasattr(policy, "lstm_actor"):  # RecurrentPPO's LSTMs
        lstm = policy.lstm_actor
        out["lstm"] = (lstm.hidden_size, lstm.num_layers, policy.lstm_critic is not None, policy.shared_lstm)
    if hasattr(model, "clip_range"):
        out["clip_range"] = model.clip_range(1.0)
        out["log_std"] = policy.log_std.detach().numpy().tolist()
        out["ortho_init"] = policy.ortho_init
    if getattr(model, "log_ent_coef", None) is not None:
        out["ent_coef_start"] = float(torch.exp(model.log_ent_coef.detach()))
    if getattr(model, "action_noise", None) is not None:
        out["noise_sigma"] = model.action_noise._sigma.tolist()
    return out


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_file_builds_the_same_model_in_rl_zoo3_and_in_spacecapture(tmp_path, algo):
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.exp_manager import ExperimentManager

    from agents.train import make_training_env

    path = default_hyperparams_path(algo)
    # rl_zoo3's own path: yaml.safe_load of the file, its eval of the strings, its wrappers and constructor.
    manager = ExperimentManager(
        argparse.Namespace(), algo, ENV_ID, str(tmp_path), config=str(path), n_timesteps=64, eval_freq=-1,
        verbose=0, device="cpu", seed=0,
    )  # fmt: skip
    zoo_model, _ = manager.setup_experiment()

    hp = load_hyperparams(path, algo, ENV_ID)
    norm = normalize_kwargs(hp["normalize"], hp["gamma"])
    frame_stack = hp.get("frame_stack", 1)  # RecurrentPPO's LSTM replaces the frame stack
    assert (manager.frame_stack or 1) == frame_stack == (1 if ALGORITHMS[algo].recurrent else 4)
    assert (manager.normalize_kwargs if manager.normalize else None) == norm
    venv, _ = make_training_env(ENV_ID, None, hp["n_envs"], 0, frame_stack, norm)
    try:
        ours = algorithm_class(algo)(hp["policy"], venv, seed=0, device="cpu", **model_kwargs(hp, algo, 3))
        assert _summary(ours) == _summary(zoo_model)
    finally:
        venv.close()
        zoo_model.get_env().close()


# A hundred-odd steps with updates and small networks: rl_zoo3's -params, as a user would shrink a smoke run.
ZOO_TINY = {
    "sac": {"learning_starts": 64, "batch_size": 32, "policy_kwargs": "dict(net_arch=[64, 64])"},
    "td3": {"learning_starts": 64, "batch_size": 32, "policy_kwargs": "dict(net_arch=[64, 64])"},
    "tqc": {"learning_starts": 64, "batch_size": 32, "policy_kwargs": "dict(net_arch=[64, 64], n_quantiles=10)"},
    "ppo_lstm": {"n_envs": 1, "n_steps": 64, "batch_size": 32, "n_epochs": 1,
                 "policy_kwargs": "dict(net_arch=dict(pi=[32], vf=[32]), lstm_hidden_size=16)"},
}  # fmt: skip


@pytest.fixture
def one_torch_thread():
    """Torch on one thread, as spacecapture train runs it: on a busy 2-core machine more threads only contend."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.parametrize("algo", sorted(ZOO_TINY))  # ppo: the subprocess test below
def test_rl_zoo3_learns_with_the_shipped_files(tmp_path, one_torch_thread, algo):
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.exp_manager import ExperimentManager

    # rl_zoo3.train's own steps (read, build, learn) in process: a subprocess would double the test's time.
    manager = ExperimentManager(
        argparse.Namespace(), algo, ENV_ID, str(tmp_path), config=str(default_hyperparams_path(algo)),
        n_timesteps=128, eval_freq=-1, hyperparams=dict(ZOO_TINY[algo]), log_interval=-1, verbose=0, device="cpu",
        seed=0,
    )  # fmt: skip
    model, _ = manager.setup_experiment()
    try:
        manager.learn(model)
        assert model.num_timesteps >= 128 and model._n_updates > 0  # it trained, on the file's env wrappers
    finally:
        model.get_env().close()


def test_the_recorded_sb3_defaults_are_the_installed_ones():
    import inspect

    for algo, defaults in SB3_DEFAULTS.items():
        parameters = inspect.signature(algorithm_class(algo).__init__).parameters
        assert {key: parameters[key].default for key in defaults} == defaults, algo
    for algo, defaults in SB3_POLICY_DEFAULTS.items():
        policy = algorithm_class(algo).policy_aliases[ALGORITHMS[algo].default_policy]
        parameters = inspect.signature(policy.__init__).parameters
        assert {key: parameters[key].default for key in defaults} == defaults, algo


def _zoo(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin", "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    env.update({key: os.environ[key] for key in ("HOME", "TMPDIR") if key in os.environ})
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=SMOKE_LIMIT_S
    )


def test_rl_zoo3_trains_and_replays_the_shipped_ppo_file(tmp_path):
    pytest.importorskip("rl_zoo3")
    logs = tmp_path / "logs"
    common = ["--algo", "ppo", "--env", "SpaceCapture-Paper-v1", "--gym-packages", "spacecapture_env"]
    # A tiny budget: one 64-step rollout of one env (-params overrides the file as a user would).
    trained = _zoo(
        "rl_zoo3.train", *common, "--conf-file", str(default_hyperparams_path("ppo")), "-n", "64",
        "--eval-freq", "-1", "-f", str(logs), "-params", "n_envs:1", "n_steps:64", "batch_size:32", "n_epochs:1",
        cwd=REPO,
    )  # fmt: skip
    assert trained.returncode == 0, trained.stderr[-2000:]
    run = logs / "ppo" / "SpaceCapture-Paper-v1_1"
    assert (run / "SpaceCapture-Paper-v1.zip").is_file()
    assert (run / "SpaceCapture-Paper-v1" / "vecnormalize.pkl").is_file()
    replayed = _zoo("rl_zoo3.enjoy", *common, "-f", str(logs), "--exp-id", "1", "-n", "20", "--no-render", cwd=REPO)
    assert replayed.returncode == 0, replayed.stderr[-2000:]
    assert "Stacking 4 frames" in replayed.stdout


# --------------------------------------------------------------------------- expressions
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("dict(net_arch=[256, 256], activation_fn=nn.Tanh)", {"net_arch": [256, 256], "activation_fn": "tanh"}),
        ("dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=th.nn.ReLU, log_std_init=-2, ortho_init=False)",
         {"net_arch": {"pi": [64], "vf": [64]}, "activation_fn": "relu", "log_std_init": -2, "ortho_init": False}),
        ("{'norm_obs': True, 'norm_reward': False}", {"norm_obs": True, "norm_reward": False}),
        ("dict(activation_fn=torch.nn.ELU, net_arch=(32, 32))", {"activation_fn": "elu", "net_arch": [32, 32]}),
        ("dict()", {}),
    ],
)  # fmt: skip
def test_zoo_expressions_are_read_as_literals(text, expected):
    assert parse_zoo_expression(text, "policy_kwargs") == expected


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("__import__('os').system('true')", "the only call allowed is dict"),
        ("dict(activation_fn=nn.Module)", "activation classes"),
        ("dict(net_arch=os.environ)", "activation classes"),
        ("dict(**{'a': 1})", "the only call allowed is dict"),
        ("[x for x in range(3)]", "not a literal"),
        ("lambda: 0", "not a literal"),
        ("dict(gamma=1 + 1)", "not a literal"),
        ("dict(activation_fn='tanh')", "activation_fn must be one of"),
        ("{1: 2}", "dict keys must be quoted strings"),
        ("dict(net_arch=[64,", "not a Python literal expression"),
        ("[" * 20 + "]" * 20, "nested more than"),
        ("1" * 5000, "more than the 4096 allowed"),
    ],
)
def test_zoo_expressions_beyond_literals_are_refused(text, match):
    with pytest.raises(ValueError, match=match):
        parse_zoo_expression(text, "policy_kwargs")


def test_zoo_expression_bad_types_and_activation_names():
    with pytest.raises(TypeError, match="policy_kwargs"):
        parse_zoo_expression(3, "policy_kwargs")
    assert zoo_activation("tanh") == "nn.Tanh"
    with pytest.raises(ValueError, match="activation_fn"):
        zoo_activation("gelu")
    # The validator reads rl_zoo3's string forms too, e.g. from --set.
    out = validate_hyperparams(
        {"policy_kwargs": "dict(net_arch=[8], activation_fn=nn.ELU)", "normalize": "{'norm_obs': True}"}, "sac"
    )
    assert out["policy_kwargs"] == {"net_arch": [8], "activation_fn": "elu"} and out["normalize"] == {"norm_obs": True}


# --------------------------------------------------------------------------- what a zoo file may hold
GOOD = "default:\n  n_timesteps: !!float 1e4\n  n_envs: 1\n"


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ("  bc_epochs: 5\n", "use --bc-epochs"),
        ("  env_wrapper: gymnasium.wrappers.TimeAwareObservation\n", "imports a wrapper class"),
        ("  learning_rate: 3e-4\n", r"3\.0e-4"),
        ("  policy_kwargs: {net_arch: [64], activation_fn: tanh}\n", "rl_zoo3's form"),
        ("  policy_kwargs: \"dict(net_arch=[64], activation_fn=__import__('os'))\"\n", "policy_kwargs"),
        ("  normalize: \"dict(norm_obs=True, norm_reward=open('x'))\"\n", "normalize"),
        ("  n_timesteps: 1.5\n", "n_timesteps"),
    ],
)
def test_a_zoo_file_rl_zoo3_could_not_run_or_that_needs_eval_is_refused(tmp_path, extra, match):
    path = tmp_path / "bad.yml"
    text = GOOD + extra if "n_timesteps" not in extra else GOOD.replace("  n_timesteps: !!float 1e4\n", extra)
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_hyperparams(path, "ppo", ENV_ID)


def test_td3_noise_needs_its_type_and_every_section_its_run_length(tmp_path):
    noise = tmp_path / "noise.yml"
    noise.write_text(GOOD + "  noise_std: 0.2\n")
    with pytest.raises(ValueError, match="'noise_std' and 'noise_type' go together"):
        load_hyperparams(noise, "td3", ENV_ID)
    missing = tmp_path / "missing.yml"
    missing.write_text(GOOD + f"{ENV_ID}:\n  gamma: 0.9\n")
    with pytest.raises(ValueError, match=r"\[SpaceCapture-CaseB-v1\]: 'n_timesteps' is missing"):
        load_hyperparams(missing, "td3", ENV_ID)


def test_an_env_section_replaces_default_as_in_rl_zoo3(tmp_path):
    path = tmp_path / "sections.yml"
    path.write_text(GOOD + "  gamma: 0.9\n" + f"{ENV_ID}:\n  n_timesteps: 2000\n  n_envs: 2\n")
    own = load_hyperparams(path, "ppo", ENV_ID)
    assert own == {"n_timesteps": 2000, "n_envs": 2}  # no gamma from default: sections are not merged
    other = load_hyperparams(path, "ppo", "SpaceCapture-CaseA-v1")
    assert other == {"n_timesteps": 10_000, "n_envs": 1, "gamma": 0.9}
    assert np.isclose(other["gamma"], 0.9)
