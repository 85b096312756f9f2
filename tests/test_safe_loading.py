"""Loading models and statistics runs no code from the files; bad files and bad options are clear errors.

The malicious files carry a pickle whose ``__reduce__`` calls ``exec`` to write
a marker file: if anything unpickles them, the marker appears.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import shutil
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.cli import main
from agents.evaluate import load_policy, make_env
from agents.normalization import read_normalization, stats_paths
from agents.safe_load import PickleRefusedError, load_sb3_model, read_model_data
from agents.safe_yaml import MAX_YAML_BYTES, load_yaml
from agents.train import load_hyperparams, parse_overrides, validate_hyperparams

PRETRAINED = Path(__file__).resolve().parents[1] / "agents" / "pretrained"
SOURCE = PRETRAINED / "ppo-recipe-Paper-Learn.zip"  # the shipped model with its sidecar and plain statistics
ENV_ID = "SpaceCapture-Paper-Learn-v1"  # its env


class _Payload:
    """Unpickling this writes ``marker``: the proof that a loader executed the file's code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('pwned')",))


def _copy_model(folder: Path, name: str = "model", stats: bool = True) -> Path:
    path = folder / f"{name}.zip"
    shutil.copyfile(SOURCE, path)
    shutil.copyfile(SOURCE.with_suffix(".json"), folder / f"{name}.json")
    if stats:
        shutil.copyfile(stats_paths(SOURCE)[0], stats_paths(path)[0])
    return path


def _rewrite_zip(path: Path, data_update: dict | None = None, entries: dict | None = None) -> None:
    """Rewrite the zip at ``path`` with ``data`` fields and whole entries replaced."""
    with zipfile.ZipFile(path) as archive:
        contents = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(contents["data"])
    data.update(data_update or {})
    contents["data"] = json.dumps(data).encode()
    contents.update(entries or {})
    with zipfile.ZipFile(path, "w") as archive:
        for name, blob in contents.items():
            archive.writestr(name, blob)


def _serialized(obj: object) -> dict:
    return {":type:": "<class 'object'>", ":serialized:": base64.b64encode(pickle.dumps(obj)).decode()}


@pytest.fixture
def env():
    env = make_env(ENV_ID)
    yield env
    env.close()


# --------------------------------------------------------------------------- model zips
def test_a_pickled_field_that_can_be_rebuilt_is_replaced_not_run(tmp_path, env):
    marker = tmp_path / "marker"
    model = _copy_model(tmp_path)
    _rewrite_zip(model, {"lr_schedule": _serialized(_Payload(marker)), "_last_obs": _serialized(_Payload(marker))})
    policy = load_policy(str(model), env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (3,) and policy.normalized
    assert not marker.exists()


def test_an_unknown_pickled_field_is_refused_unless_trusted(tmp_path, env, capsys):
    marker = tmp_path / "marker"
    model = _copy_model(tmp_path)
    _rewrite_zip(model, {"evil": _serialized(_Payload(marker))})
    with pytest.raises(PickleRefusedError, match=r"evil.*--trust-pickle"):
        load_policy(str(model), env)
    assert not marker.exists()
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--policy", str(model), "--env", ENV_ID, "--episodes", "1", "--no-progress"])
    assert exc.value.code == 2 and "--trust-pickle" in capsys.readouterr().err
    assert not marker.exists()
    # The flag restores SB3's own loading, which runs the payload: the test above could fail.
    load_policy(str(model), env, trust_pickle=True)
    assert marker.read_text() == "pwned"


def test_a_pickle_in_a_tensor_entry_is_refused(tmp_path, env):
    import torch

    marker = tmp_path / "marker"
    model = _copy_model(tmp_path)
    buffer = io.BytesIO()
    torch.save({"state": _Payload(marker)}, buffer)
    _rewrite_zip(model, entries={"policy.optimizer.pth": buffer.getvalue()})
    with pytest.raises(PickleRefusedError, match=r"policy\.optimizer\.pth"):
        load_policy(str(model), env)
    assert not marker.exists()


def test_a_foreign_policy_class_is_refused(tmp_path, env):
    model = _copy_model(tmp_path)
    with zipfile.ZipFile(model) as archive:
        data = json.loads(archive.read("data"))
    data["policy_class"]["__module__"] = "evil.policies"
    _rewrite_zip(model, data)
    with pytest.raises(PickleRefusedError, match="policy class"):
        load_policy(str(model), env)


def test_oversized_network_in_a_model_is_refused_before_allocation(tmp_path, env):
    model = _copy_model(tmp_path)
    with zipfile.ZipFile(model) as archive:
        data = json.loads(archive.read("data"))
    data["policy_kwargs"]["net_arch"] = {"pi": [10**9], "vf": [64]}
    _rewrite_zip(model, data)
    with pytest.raises(ValueError, match=r"net_arch.*\[1, 4096\]"):
        load_policy(str(model), env)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "bad-data-json"])
def test_a_damaged_model_zip_is_a_clear_error(tmp_path, env, capsys, damage):
    model = _copy_model(tmp_path)
    if damage == "truncate":
        model.write_bytes(model.read_bytes()[: model.stat().st_size // 2])
    elif damage == "garbage":
        model.write_bytes(b"not a zip at all")
    else:
        _rewrite_zip(model, entries={"data": b"{not json"})
    with pytest.raises(ValueError, match="damaged"):
        read_model_data(model)
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--policy", str(model), "--env", ENV_ID, "--episodes", "1", "--no-progress"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "damaged" in err and "Traceback" not in err


def test_a_model_zip_of_the_wrong_algorithm_is_a_clear_error(tmp_path):
    from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

    env = make_env(ENV_ID)
    space = StackedObservations(1, 4, env.observation_space).stacked_observation_space
    with pytest.raises(ValueError, match="policy class"):
        load_sb3_model(SOURCE, "sac", space, env.action_space)
    env.close()


# --------------------------------------------------------------------------- normalization statistics
def test_a_pickled_normalization_file_beside_a_model_runs_nothing(tmp_path, env, capsys):
    marker = tmp_path / "marker"
    model = _copy_model(tmp_path, stats=False)
    stats_paths(model)[1].write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ValueError, match=r"pickle.*--trust-pickle"):
        load_policy(str(model), env)
    assert not marker.exists()
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--policy", str(model), "--env", ENV_ID, "--episodes", "1", "--no-progress"])
    assert exc.value.code == 2 and "--trust-pickle" in capsys.readouterr().err
    assert not marker.exists()
    with pytest.raises(AttributeError):  # the payload returns None, not a VecNormalize: it ran
        load_policy(str(model), env, trust_pickle=True)
    assert marker.read_text() == "pwned"


def test_missing_statistics_of_a_normalized_model_is_an_error(tmp_path, env):
    model = _copy_model(tmp_path, stats=False)
    with pytest.raises(ValueError, match=r"VecNormalize.*missing"):
        load_policy(str(model), env)


def test_statistics_round_trip_and_damage(tmp_path):
    stats = read_normalization(stats_paths(SOURCE)[0])
    assert stats["obs_rms"]["mean"].shape == (19,) and stats["norm_obs"] and stats["clip_obs"] == 10.0
    bad = tmp_path / "m_vecnormalize.json"
    text = stats_paths(SOURCE)[0].read_text()
    bad.write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match="not valid JSON"):
        read_normalization(bad)
    doc = json.loads(text)
    doc["obs_rms"]["var"][0] = -1.0
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="var"):
        read_normalization(bad)


def test_shipped_models_have_plain_statistics_only():
    assert not list(PRETRAINED.glob("*.pkl"))
    zips = sorted(PRETRAINED.glob("*.zip"))
    assert zips and all(stats_paths(z)[0].is_file() for z in zips)


def test_wheel_package_data_ships_the_statistics():
    tomllib = pytest.importorskip("tomllib")  # Python ≥ 3.11

    config = tomllib.loads((PRETRAINED.parents[1] / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["agents"]
    for path in PRETRAINED.iterdir():
        if path.suffix in (".zip", ".json"):
            assert any(path.relative_to(PRETRAINED.parent).match(p) for p in patterns), path.name


# --------------------------------------------------------------------------- YAML and hyper-parameters
BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 9)}]\n" for i in range(8)
)


def test_a_yaml_alias_bomb_is_refused_at_once(tmp_path):
    assert len(BOMB.encode()) < 500
    path = tmp_path / "bomb.yml"
    path.write_text("default:\n  n_envs: 1\n" + BOMB)
    start = time.perf_counter()
    with pytest.raises(ValueError, match="aliases") as exc:
        load_hyperparams(path, "ppo", ENV_ID)
    assert time.perf_counter() - start < 1.0
    assert len(str(exc.value)) < 300 and "x, x, x, x, x, x, x, x, x, x" not in str(exc.value)
    with pytest.raises(ValueError, match="aliases"):
        parse_overrides(["gamma=[&a [1, 1], *a]"])
    with pytest.raises(ValueError, match="bytes"):
        load_yaml("x" * (MAX_YAML_BYTES + 1), "big.yml")


@pytest.mark.parametrize(
    ("item", "field", "bound"),
    [
        ("learning_rate=1e6", "learning_rate", "(0, 1]"),
        ("n_steps=1000000000", "n_steps", "[1, 4194304]"),
        ("policy_kwargs.net_arch=[100000000, 64]", "net_arch", "[1, 4096]"),
        ("policy_kwargs.net_arch={pi: [64], vf: [10000000]}", "net_arch.vf", "[1, 4096]"),
        ("batch_size=10000000000", "batch_size", "[2, 1048576]"),
    ],
)
def test_huge_hyperparameters_are_rejected_up_front(tmp_path, capsys, item, field, bound):
    run_dir = tmp_path / "r"
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--timesteps", "64", "--set", item, "--run-dir", str(run_dir)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and field in err and bound in err and "Traceback" not in err
    assert not run_dir.exists()


def test_sac_buffer_size_is_bounded():
    with pytest.raises(ValueError, match=r"'buffer_size'.*\[1, 10000000\]"):
        validate_hyperparams({"buffer_size": 10**12}, "sac")


def test_a_huge_bad_value_is_not_echoed_whole():
    with pytest.raises(ValueError) as exc:
        validate_hyperparams({"gamma": list(range(100_000))}, "ppo")
    assert len(str(exc.value)) < 500 and "characters" in str(exc.value)


@pytest.mark.parametrize("device", ["cuda:64", "tpu", "nonsense"])
def test_an_unavailable_device_is_a_clear_error(tmp_path, capsys, device):
    run_dir = tmp_path / "r"
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "ppo", "--timesteps", "64", "--device", device, "--run-dir", str(run_dir)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--device" in err and "Traceback" not in err
    assert not run_dir.exists()


def test_cuda_without_a_gpu_is_refused():
    import torch

    from agents.devices import check_device

    assert check_device("cpu") == "cpu" and check_device("auto") == "auto"
    if torch.cuda.is_available():
        assert check_device("cuda") == "cuda"
    else:
        with pytest.raises(ValueError, match="no CUDA GPU"):
            check_device("cuda")


def test_npz_replay_buffer_round_trip_refuses_pickles(tmp_path):
    from stable_baselines3 import SAC

    from agents.safe_load import load_replay_buffer, replay_buffer_bytes

    env = make_env(ENV_ID, {"time_limit_s": 2.0})
    model = SAC("MlpPolicy", env, buffer_size=200, learning_starts=50, batch_size=16, device="cpu", seed=0)
    model.learn(60)
    path = tmp_path / "buffer.npz"
    path.write_bytes(replay_buffer_bytes(model.replay_buffer))
    other = SAC("MlpPolicy", env, buffer_size=200, device="cpu", seed=1)
    other._setup_learn(1)
    load_replay_buffer(other, path)
    assert other.replay_buffer.pos == model.replay_buffer.pos == 60
    np.testing.assert_array_equal(other.replay_buffer.observations[:60], model.replay_buffer.observations[:60])
    marker = tmp_path / "marker"
    (tmp_path / "buffer.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(PickleRefusedError, match="--trust-pickle"):
        load_replay_buffer(other, tmp_path / "buffer.pkl")
    assert not marker.exists()
    env.close()


# --------------------------------------------------------------------------- sb3-contrib zips: TQC, RecurrentPPO
CONTRIB_MODELS = {  # tiny models of each sb3-contrib algorithm, trained a few updates
    "tqc": {"buffer_size": 200, "learning_starts": 16, "batch_size": 8,
            "policy_kwargs": {"net_arch": [16], "n_quantiles": 5, "n_critics": 2}},
    "ppo_lstm": {"n_steps": 16, "batch_size": 8, "n_epochs": 1,
                 "policy_kwargs": {"net_arch": [16], "lstm_hidden_size": 8, "enable_critic_lstm": True}},
}  # fmt: skip
CONTRIB_STEPS = 32


@pytest.fixture(scope="module")
def contrib_models(tmp_path_factory):
    """{algo: (model.zip with its sidecar, the model it was saved from)} for TQC and RecurrentPPO."""
    from agents.algorithms import ALGORITHMS, algorithm_class
    from agents.train import write_model

    folder = tmp_path_factory.mktemp("contrib")
    env = make_env(ENV_ID, {"time_limit_s": 2.0})
    out = {}
    for algo, kwargs in CONTRIB_MODELS.items():
        policy = ALGORITHMS[algo].default_policy
        model = algorithm_class(algo)(policy, env, device="cpu", seed=0, **kwargs)
        model.learn(CONTRIB_STEPS)
        path = folder / algo / "model.zip"
        path.parent.mkdir()
        write_model(model, None, path, {"algo": algo, "frame_stack": 1, "env_id": ENV_ID})
        out[algo] = (path, model)
    env.close()
    return out


def _copy_contrib(contrib_models, algo: str, folder: Path, sidecar: bool = True) -> Path:
    source = contrib_models[algo][0]
    path = folder / "model.zip"
    shutil.copyfile(source, path)
    if sidecar:
        shutil.copyfile(source.with_suffix(".json"), folder / "model.json")
    return path


@pytest.mark.parametrize("algo", sorted(CONTRIB_MODELS))
def test_a_contrib_model_loads_with_its_pickled_fields_replaced_not_run(tmp_path, env, contrib_models, algo):
    marker = tmp_path / "marker"
    path = _copy_contrib(contrib_models, algo, tmp_path)
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    replaced = {key: _serialized(_Payload(marker)) for key in ("lr_schedule", "_last_obs", "ep_info_buffer")}
    if "target_entropy" in data:  # TQC's numpy value computed from "auto"
        replaced["target_entropy"] = _serialized(_Payload(marker))
    _rewrite_zip(path, replaced)
    policy = load_policy(str(path), env)
    assert not marker.exists() and policy.algo == algo
    original = contrib_models[algo][1]
    obs, _ = env.reset(seed=3)
    state = expected_state = None
    for step in range(5):  # the same actions as the model it was saved from, LSTM state carried on both sides
        start = np.array([step == 0])
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        expected, expected_state = original.predict(obs, state=expected_state, episode_start=start, deterministic=True)
        np.testing.assert_allclose(action, expected, rtol=0, atol=1e-6)
        obs, *_ = env.step(action)
    if algo == "tqc":
        assert policy.model.target_entropy == -3.0  # −dim(action), what "auto" gave at training
        assert policy.model.top_quantiles_to_drop_per_net == original.top_quantiles_to_drop_per_net
    else:
        assert policy.model.policy.lstm_actor.hidden_size == 8 and policy.model.policy.lstm_critic is not None


@pytest.mark.parametrize("algo", sorted(CONTRIB_MODELS))
def test_a_contrib_model_without_a_sidecar_is_recognized_by_its_policy_module(tmp_path, env, contrib_models, algo):
    from agents.safe_load import guess_algo

    path = _copy_contrib(contrib_models, algo, tmp_path, sidecar=False)
    assert guess_algo(read_model_data(path)) == algo
    assert load_policy(str(path), env).algo == algo


@pytest.mark.parametrize("algo", sorted(CONTRIB_MODELS))
def test_a_contrib_model_with_an_unknown_pickle_or_a_foreign_policy_is_refused(tmp_path, env, contrib_models, algo):
    marker = tmp_path / "marker"
    path = _copy_contrib(contrib_models, algo, tmp_path)
    _rewrite_zip(path, {"evil": _serialized(_Payload(marker))})
    with pytest.raises(PickleRefusedError, match=r"evil.*--trust-pickle"):
        load_policy(str(path), env)
    path = _copy_contrib(contrib_models, algo, tmp_path)
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    data["policy_class"]["__module__"] = "evil.policies"
    _rewrite_zip(path, data)
    with pytest.raises(PickleRefusedError, match="policy class"):
        load_policy(str(path), env)
    assert not marker.exists()


@pytest.mark.parametrize(
    ("algo", "key", "value", "match"),
    [
        ("tqc", "n_quantiles", 10**7, r"n_quantiles \(quantiles per critic\) must be an int in \[1, 4096\]"),
        ("tqc", "n_critics", 10**4, r"n_critics \(critics\) must be an int in \[1, 16\]"),
        ("ppo_lstm", "lstm_hidden_size", 10**8, r"lstm_hidden_size \(LSTM units\) must be an int in \[1, 4096\]"),
        ("ppo_lstm", "n_lstm_layers", 10**3, r"n_lstm_layers \(LSTM layers\) must be an int in \[1, 16\]"),
    ],
)
def test_oversized_contrib_networks_are_refused_up_front(tmp_path, env, contrib_models, algo, key, value, match):
    path = _copy_contrib(contrib_models, algo, tmp_path)
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    data["policy_kwargs"][key] = value
    _rewrite_zip(path, data)
    with pytest.raises(ValueError, match=match):
        load_policy(str(path), env)


def test_the_algorithm_table_matches_the_installed_classes():
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from agents.algorithms import ALGORITHMS, algorithm_class

    for name, spec in ALGORITHMS.items():
        cls = algorithm_class(name)
        assert issubclass(cls, OffPolicyAlgorithm) == spec.off_policy, name
        for alias in spec.policies:
            policy = cls.policy_aliases[alias]
            assert policy.__module__ == spec.policy_module, name  # what guess_algo reads from a zip
            assert issubclass(policy, RecurrentActorCriticPolicy) == spec.recurrent, name
