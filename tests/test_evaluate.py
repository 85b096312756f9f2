"""The evaluator, its figures and the ``spacecapture evaluate`` command line (fast: tiny episodes)."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from agents import plots
from agents.cli import main
from agents.evaluate import (
    EVALUATION_SEED_BASE,
    METRIC_UNITS,
    SB3Policy,
    bootstrap_ci,
    evaluate,
    evaluation_seeds,
    load_policy,
    load_sb3_policy,
    make_env,
    run_episode,
    sidecar_paths,
    summarize,
    validate_arguments,
)
from agents.normalization import normalization_text

ENV_ID = "SpaceCapture-Paper-v1"
SHORT = {"time_limit_s": 5.0, "max_episode_steps": 100}  # 100 decisions at 20 Hz
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FRAME_STACK = 2


def _train_ppo(env, path, timesteps=64):
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=timesteps)
    model.save(str(path))
    return model


@pytest.fixture(scope="module")
def plain_model(tmp_path_factory):
    """A PPO trained for 64 steps on the raw env, saved without sidecars (the algorithm is inferred)."""
    env = make_env(ENV_ID, SHORT)
    path = tmp_path_factory.mktemp("plain") / "ppo_plain.zip"
    _train_ppo(env, path)
    env.close()
    return path


@pytest.fixture(scope="module")
def wrapped_model(tmp_path_factory):
    """A PPO trained on VecFrameStack(VecNormalize(DummyVecEnv)), saved with its JSON and VecNormalize sidecars."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

    folder = tmp_path_factory.mktemp("wrapped")
    path = folder / "ppo_stack.zip"
    norm = VecNormalize(DummyVecEnv([lambda: make_env(ENV_ID, SHORT)]), norm_reward=False)
    venv = VecFrameStack(norm, FRAME_STACK)
    _train_ppo(venv, path)
    json_path, norm_path = sidecar_paths(path)
    json_path.write_text(json.dumps({"algo": "ppo", "frame_stack": FRAME_STACK, "vecnormalize": True}))
    norm_path.write_text(normalization_text(norm))  # the plain format training writes (agents.normalization)
    return path, venv, norm


# --------------------------------------------------------------------------- seeds and arguments
def test_evaluation_seeds_are_fixed_and_disjoint_from_training():
    assert EVALUATION_SEED_BASE == 1_000_000
    assert evaluation_seeds(3) == [1_000_000, 1_000_001, 1_000_002]
    assert evaluation_seeds(2, seed=3) == [1_003_000, 1_003_001]
    blocks = [set(evaluation_seeds(1000, seed=s)) for s in range(3)]
    assert not (blocks[0] & blocks[1]) and not (blocks[1] & blocks[2])
    assert min(min(b) for b in blocks) >= EVALUATION_SEED_BASE
    report = evaluate(ENV_ID, "zero", 2, seed=1, env_kwargs=SHORT, progress=False)
    assert report["seeds"] == [1_001_000, 1_001_001]
    assert [ep["seed"] for ep in report["per_episode"]] == report["seeds"]


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"episodes": 0}, "episodes"),
        ({"episodes": 1001}, "episodes"),
        ({"episodes": 2.0}, "episodes"),
        ({"seed": -1}, "seed"),
        ({"env_id": "SpaceCapture-Papr-v0"}, "env_id"),
        ({"policy_spec": "cpcc"}, "policy"),
        ({"policy_spec": "missing/model.zip"}, "policy"),
        ({"env_kwargs": [1, 2]}, "env_kwargs"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(kwargs, name):
    args = {"env_id": ENV_ID, "policy_spec": "zero", "episodes": 1, "seed": 0, "env_kwargs": None, **kwargs}
    with pytest.raises(ValueError, match=name):
        evaluate(**args, progress=False)


def test_bad_env_kwargs_are_value_errors():
    with pytest.raises(ValueError, match="env_kwargs"):
        evaluate(ENV_ID, "zero", 1, env_kwargs={"time_limit": 5.0}, progress=False)
    with pytest.raises(ValueError, match="env_kwargs"):
        evaluate(ENV_ID, "zero", 1, env_kwargs={"time_limit_s": -1.0}, progress=False)


def test_load_policy_bad_name_lists_valid_names():
    env = make_env(ENV_ID, SHORT)
    with pytest.raises(ValueError, match="cpc") as excinfo:
        load_policy("not-a-policy", env)
    for name in ("gjm", "attitude-hold", "zero", "random"):
        assert name in str(excinfo.value)
    env.close()
    validate_arguments(ENV_ID, "cpc", 1, 0, None)  # a good set passes


# --------------------------------------------------------------------------- evaluator
def test_evaluate_is_deterministic():
    first = evaluate(ENV_ID, "zero", 3, env_kwargs=SHORT, progress=False)
    second = evaluate(ENV_ID, "zero", 3, env_kwargs=SHORT, progress=False)
    assert first["aggregate"] == second["aggregate"]
    assert first["per_episode"] == second["per_episode"]
    assert json.loads(json.dumps(first)) == first  # JSON-serializable as is
    # The random policy's own generator is seeded, so it repeats too.
    assert (
        evaluate(ENV_ID, "random", 2, env_kwargs=SHORT, progress=False)["aggregate"]
        == evaluate(ENV_ID, "random", 2, env_kwargs=SHORT, progress=False)["aggregate"]
    )


def test_report_schema_and_zero_policy_metrics():
    report = evaluate(ENV_ID, "zero", 2, env_kwargs=SHORT, progress=False)
    env = make_env(ENV_ID, SHORT)
    capacity = env.unwrapped.limits.wheel_momentum_max  # N·m·s
    env.close()
    for key in ("env_id", "policy", "episodes", "seeds", "per_episode", "aggregate", "command", "version"):
        assert key in report
    assert report["episodes"] == 2 and report["max_episode_steps"] == 100
    for ep in report["per_episode"]:
        assert set(ep) == set(METRIC_UNITS)
        assert ep["termination_reason"] == "time limit" and not ep["success"]
        assert ep["steps"] == 100 and math.isclose(ep["duration"], 5.0)
        assert ep["joint_effort"] == 0.0  # no torque
        assert ep["time_to_capture"] is None and ep["dexterity_at_capture"] is None
        assert ep["base_attitude_change"] < 1e-6  # at rest and nothing acts
        assert math.isclose(ep["peak_wheel_momentum_fraction"], ep["peak_wheel_momentum"] / capacity)
        # The case is that of the nominal path over the episode: within 5 s the target cannot reach the RWS.
        assert ep["case"] == "D" and ep["plan"] is None
    agg = report["aggregate"]
    assert agg["success_rate"]["mean"] == 0.0 and agg["success_rate"]["n"] == 2
    assert agg["time_to_capture"] == {"mean": None, "std": None, "ci_low": None, "ci_high": None, "n": 0}
    assert agg["termination_reasons"] == {"captured": 0, "collision": 0, "time limit": 2}
    assert agg["per_case"] == {"D": {"episodes": 2, "successes": 0, "success_rate": 0.0}}


def test_time_limit_alone_sets_max_episode_steps_and_rate_mode_has_no_joint_effort():
    report = evaluate(ENV_ID, "zero", 1, env_kwargs={"time_limit_s": 2.0, "control_mode": "rate"}, progress=False)
    assert report["max_episode_steps"] == 40
    assert report["per_episode"][0]["steps"] == 40
    assert report["per_episode"][0]["joint_effort"] is None
    assert report["aggregate"]["joint_effort"]["n"] == 0


def test_summarize_and_bootstrap():
    episodes = [
        {k: None for k in METRIC_UNITS} | {"success": s, "termination_reason": r, "case": c, "steps": n}
        for s, r, c, n in [(True, "captured", "A", 10), (False, "collision", "A", 20), (True, "captured", "C", 30)]
    ]
    for ep in episodes:
        ep.update(final_capture_error=0.01, episode_return=1.0, time_to_capture=5.0 if ep["success"] else None)
    agg = summarize(episodes)
    assert math.isclose(agg["success_rate"]["mean"], 2 / 3)
    assert agg["time_to_capture"]["n"] == 2
    assert agg["per_case"]["A"] == {"episodes": 2, "successes": 1, "success_rate": 0.5}
    assert agg["termination_reasons"] == {"captured": 2, "collision": 1, "time limit": 0}
    low, high = bootstrap_ci([0.0, 1.0, 1.0, 1.0, 0.0])
    assert 0.0 <= low <= 0.6 <= high <= 1.0
    assert bootstrap_ci([0.0, 1.0, 1.0, 1.0, 0.0]) == (low, high)
    assert bootstrap_ci([3.0]) == (3.0, 3.0)


def test_run_episode_observers_see_the_reset_and_every_step():
    from agents.rollout import EpisodeObserver

    class Counter(EpisodeObserver):
        def __init__(self):
            self.resets, self.steps, self.done = 0, [], []

        def on_reset(self, obs, info):
            self.resets += 1

        def on_step(self, step, action, obs, reward, info, done):
            self.steps.append(step)
            self.done.append(done)

    env = make_env(ENV_ID, SHORT)
    policy = load_policy("cpc", env)
    counter = Counter()
    watched = run_episode(env, policy, 1_000_000, observers=[counter])
    plain = run_episode(env, policy, 1_000_000)
    env.close()
    assert counter.resets == 1 and counter.steps == list(range(1, watched.steps + 1))
    assert counter.done == [False] * (watched.steps - 1) + [True]
    assert watched.metrics() == plain.metrics()  # an observer does not change the episode


def test_demonstrations_are_episodes_of_the_evaluators_loop():
    """agents.bc records the expert through run_episode's loop: same steps, return and actions."""
    from agents.bc import collect_demonstrations, demonstration_seeds
    from agents.rollout import EpisodeObserver

    class Actions(EpisodeObserver):
        def __init__(self):
            self.actions = []

        def on_step(self, step, action, obs, reward, info, done):
            self.actions.append(np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0))

    obs, actions, stats = collect_demonstrations(ENV_ID, 1, seed=2, frame_stack=1, env_kwargs=SHORT)
    env = make_env(ENV_ID, SHORT)
    logged = Actions()
    result = run_episode(env, load_policy("cpc", env), demonstration_seeds(1, 2)[0], observers=[logged])
    env.close()
    assert stats["episode_steps"] == [result.steps] and stats["mean_return"] == result.episode_return
    np.testing.assert_array_equal(actions, np.asarray(logged.actions))
    assert obs.shape == (result.steps, 12)


def test_episode_metrics_are_declared_once():
    import dataclasses

    from agents.eval_stats import AGGREGATED_METRICS, METRICS
    from agents.rollout import EpisodeResult

    fields = {f.name for f in dataclasses.fields(EpisodeResult)} - {"record", "frames"}
    assert fields == {m.key for m in METRICS} == set(METRIC_UNITS)
    assert all(key in METRIC_UNITS for _, key, _ in AGGREGATED_METRICS)


def test_train_does_not_import_the_cli():
    import subprocess
    import sys

    code = "import sys, agents.train, agents.train_cli; print('agents.cli' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_run_episode_record():
    env = make_env(ENV_ID, SHORT)
    policy = load_policy("cpc", env)
    result = run_episode(env, policy, 1_000_000, record=True, snapshot_every=30)
    env.close()
    rec = result.record
    n = result.steps + 1
    assert rec.t.shape == (n,) and rec.base_attitude.shape == (n,) and rec.joint_angles.shape == (n, 2)
    assert rec.target_relative.shape == (n, 2) and rec.wheel_momentum.shape == (n,)
    np.testing.assert_allclose(rec.target_relative, rec.target_position - rec.ee_position)
    assert rec.snapshot_steps == [0, 30, 60, 90, 100]
    assert math.isclose(rec.snapshots[-1].t, result.duration)
    assert rec.plan is not None and "rendezvous_attitude" in rec.plan
    assert math.isclose(
        result.base_attitude_change, np.degrees(np.max(np.abs(rec.base_attitude - rec.base_attitude[0])))
    )


# --------------------------------------------------------------------------- SB3 models
def test_sb3_model_has_the_same_metric_keys_as_a_scripted_policy(plain_model, wrapped_model):
    scripted = evaluate(ENV_ID, "cpc", 1, env_kwargs=SHORT, progress=False)
    plain = evaluate(ENV_ID, str(plain_model), 1, env_kwargs=SHORT, progress=False)
    stacked = evaluate(ENV_ID, str(wrapped_model[0]), 1, env_kwargs=SHORT, progress=False)
    for report in (plain, stacked):
        assert set(report["per_episode"][0]) == set(scripted["per_episode"][0])
        assert set(report["aggregate"]) == set(scripted["aggregate"])
        assert report["per_episode"][0]["plan"] is None
        assert report["per_episode"][0]["steps"] == 100
    assert plain["policy_details"] == {
        "kind": "sb3",
        "algo": "ppo",
        "path": str(plain_model),
        "frame_stack": 1,
        "vecnormalize": False,
    }
    assert stacked["policy_details"]["frame_stack"] == FRAME_STACK and stacked["policy_details"]["vecnormalize"]
    again = evaluate(ENV_ID, str(wrapped_model[0]), 1, env_kwargs=SHORT, progress=False)
    assert again["per_episode"] == stacked["per_episode"]


def test_sb3_adapter_matches_vecnormalize_and_vecframestack(wrapped_model):
    path, venv, norm = wrapped_model
    env = make_env(ENV_ID, SHORT)
    policy = load_sb3_policy(path, env)
    env.close()
    assert isinstance(policy, SB3Policy) and policy.frame_stack == FRAME_STACK and policy.normalized
    np.testing.assert_array_equal(policy.obs_mean, norm.obs_rms.mean)
    norm.training = False
    venv.seed(7)
    stacked = venv.reset()
    policy.reset()
    start = True
    zero = np.zeros((1, 3), dtype=np.float32)
    for _ in range(110):  # crosses the 100-step episode end (DummyVecEnv auto-resets)
        ours = policy.prepare(norm.get_original_obs()[0], np.array([start]))
        np.testing.assert_allclose(ours, stacked[0], rtol=1e-6, atol=1e-6)
        stacked, _, dones, _ = venv.step(zero)
        start = bool(dones[0])


def test_sb3_wrong_frame_stack_is_reported(tmp_path, plain_model):
    model = tmp_path / "model.zip"
    model.write_bytes(plain_model.read_bytes())
    sidecar_paths(model)[0].write_text(json.dumps({"frame_stack": 4}))
    env = make_env(ENV_ID, SHORT)
    with pytest.raises(ValueError, match="frame_stack"):
        load_policy(str(model), env)
    sidecar_paths(model)[0].write_text(json.dumps({"algo": "dqn"}))
    with pytest.raises(ValueError, match="algo"):
        load_policy(str(model), env)
    env.close()


# --------------------------------------------------------------------------- command line and figures
def test_cli_evaluate_json(tmp_path, capsys):
    out = tmp_path / "report.json"
    argv = ["evaluate", "--policy", "zero", "--episodes", "2", "--seed", "0", "--no-progress"]
    argv += ["--env-kwargs", json.dumps(SHORT), "--json", str(out)]
    assert main(argv) == 0
    report = json.loads(out.read_text())
    assert report["command"] == ["spacecapture", *argv]
    assert report["seeds"] == [1_000_000, 1_000_001]
    assert report == json.loads(
        json.dumps(evaluate(ENV_ID, "zero", 2, env_kwargs=SHORT, progress=False) | {"command": report["command"]})
    )
    printed = capsys.readouterr().out
    assert "success rate" in printed and "termination: captured 0, collision 0, time limit 2" in printed


def test_cli_plot_and_video(tmp_path, capsys):
    folder = tmp_path / "figs"
    video = tmp_path / "episode.gif"
    argv = ["evaluate", "--policy", "cpc", "--episodes", "1", "--no-progress", "--env-kwargs", json.dumps(SHORT)]
    assert main([*argv, "--plot", str(folder), "--video", str(video), "--video-stride", "10"]) == 0
    for name in ("fig6.png", "fig7.png", "fig8.png"):
        data = (folder / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 1000
    assert video.read_bytes()[:6] == b"GIF89a"
    printed = capsys.readouterr()
    assert "plan of episode 0" in printed.out and "rendezvous attitude" in printed.out
    assert "differs" not in printed.err


def _count_resets(monkeypatch) -> list:
    """Patch the env's reset to log each seed it is called with (every env the command makes)."""
    from spacecapture_env.env import SpaceCaptureEnv

    seeds = []
    original = SpaceCaptureEnv.reset

    def reset(self, *, seed=None, options=None):
        seeds.append(seed)
        return original(self, seed=seed, options=options)

    monkeypatch.setattr(SpaceCaptureEnv, "reset", reset)
    return seeds


def test_cli_plot_and_video_record_episode_0_of_the_evaluation_itself(tmp_path, monkeypatch):
    argv = ["evaluate", "--policy", "cpc", "--episodes", "2", "--no-progress", "--env-kwargs", json.dumps(SHORT)]
    seeds = _count_resets(monkeypatch)
    assert main([*argv, "--json", str(tmp_path / "plain.json")]) == 0
    assert seeds == [1_000_000, 1_000_001]
    seeds.clear()
    recorded = [*argv, "--json", str(tmp_path / "recorded.json"), "--plot", str(tmp_path / "figs")]
    assert main([*recorded, "--video", str(tmp_path / "episode.gif"), "--video-stride", "25"]) == 0
    assert seeds == [1_000_000, 1_000_001]  # each episode once: episode 0 was recorded as it ran
    plain, with_plot = (json.loads((tmp_path / name).read_text()) for name in ("plain.json", "recorded.json"))
    assert with_plot["per_episode"] == plain["per_episode"] and with_plot["aggregate"] == plain["aggregate"]
    assert (tmp_path / "figs" / "fig8.png").read_bytes().startswith(PNG_MAGIC)
    assert (tmp_path / "episode.gif").read_bytes()[:6] == b"GIF89a"


def test_evaluate_recorded_returns_the_evaluation_and_its_episode_0():
    from agents.evaluate import evaluate_recorded

    report, first = evaluate_recorded(
        ENV_ID, "cpc", 2, env_kwargs=SHORT, progress=False, frame_stride=50, frame_size=(96, 64)
    )
    assert report == evaluate(ENV_ID, "cpc", 2, env_kwargs=SHORT, progress=False)
    assert first.metrics() == report["per_episode"][0] and first.record.t.shape == (first.steps + 1,)
    assert len(first.frames) == 3 and first.frames[0].shape == (64, 96, 3)  # steps 0, 50, 100 (the last)
    with pytest.raises(ValueError, match="frame_size"):
        evaluate_recorded(ENV_ID, "cpc", 1, env_kwargs=SHORT, progress=False, frame_stride=1, frame_size=(5, 5))
    with pytest.raises(ValueError, match="frame_stride"):
        evaluate_recorded(ENV_ID, "cpc", 1, env_kwargs=SHORT, progress=False, frame_stride=0)


def test_frames_of_a_non_rendering_env_equal_those_of_an_rgb_array_env():
    rendering = make_env(ENV_ID, SHORT, render_mode="rgb_array", render_size=(128, 96))
    plain = make_env(ENV_ID, SHORT)
    try:
        drawn = run_episode(rendering, load_policy("cpc", rendering), 1_000_000, frame_stride=40)
        filmed = run_episode(plain, load_policy("cpc", plain), 1_000_000, frame_stride=40, frame_size=(128, 96))
    finally:
        rendering.close()
        plain.close()
    assert drawn.metrics() == filmed.metrics() and len(drawn.frames) == len(filmed.frames) == 4
    assert all(np.array_equal(a, b) for a, b in zip(drawn.frames, filmed.frames, strict=True))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--episodes", "0"], "--episodes"),
        (["--policy", "nope"], "unknown policy"),
        (["--env", "NoSuchEnv-v0"], "env_id"),
        (["--env-kwargs", "{bad json"], "--env-kwargs"),
        (["--env-kwargs", '{"scenario": "Z"}'], "env_kwargs"),
        (["--video", "out.avi"], "--video"),
    ],
)
def test_cli_bad_arguments_exit_2(extra, message, capsys):
    with pytest.raises(SystemExit) as excinfo:
        main(["evaluate", "--no-progress", *extra])
    assert excinfo.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_needs_a_subcommand(capsys):
    with pytest.raises(SystemExit) as excinfo:
        main([])
    assert excinfo.value.code == 2


def test_write_video_gif_and_mp4(tmp_path, monkeypatch):
    frames = [np.full((64, 64, 3), v, dtype=np.uint8) for v in (0, 120, 240)]
    gif = plots.write_video(frames, tmp_path / "a.gif", fps=10)
    assert gif.read_bytes()[:6] == b"GIF89a"
    if plots.ffmpeg_available():
        mp4 = plots.write_video(frames, tmp_path / "m.mp4", fps=10)
        assert mp4 == tmp_path / "m.mp4" and mp4.read_bytes()[4:8] == b"ftyp"  # an MP4 container, not a GIF
    monkeypatch.setattr(plots, "ffmpeg_available", lambda: False)
    with pytest.raises(ValueError, match="imageio-ffmpeg"):
        plots.write_video(frames, tmp_path / "b.mp4", fps=10)
    assert not (tmp_path / "b.mp4").exists() and not (tmp_path / "b.gif").exists()
    with pytest.raises(ValueError, match="frames"):
        plots.write_video([], tmp_path / "c.gif", fps=10)
    with pytest.raises(ValueError, match="fps"):
        plots.write_video(frames, tmp_path / "c.gif", fps=0)


def test_figures_from_a_run_episode(tmp_path):
    env = gym.make(ENV_ID, **SHORT)
    result = run_episode(env, load_policy("zero", env), 1_000_000, record=True)
    env.close()
    for fn, name in (
        (plots.fig6_attitude_and_joints, "f6.png"),
        (plots.fig7_target_relative, "f7.png"),
        (plots.fig8_snapshots, "f8.png"),
    ):
        written = fn(result.record, tmp_path / name)
        assert written.read_bytes().startswith(PNG_MAGIC)
    assert plots.pick_snapshots(list(range(20))) == [0, 4, 8, 11, 15, 19]
