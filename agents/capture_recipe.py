"""PPO (or RecurrentPPO) on the learner's interface, from scratch or as a residual on cpc, with checkpoint selection.

    spacecapture recipe --env SpaceCapture-Paper-Learn-v1 --seed 0 \\
        --timesteps 1000000 --run-dir runs/recipe-ppo-Paper-s0 [--resume] [--algo ppo_lstm]
    spacecapture recipe --env SpaceCapture-CaseA-Learn-v1 --seed 0 --residual-on cpc \\
        --timesteps 300000 --select-episodes 20 --run-dir runs/recipe-residual-CaseA-s0

(``python -m agents.capture_recipe`` takes the same options.)

The recipe (its measurements: ``results/learner/report.md``):

* the learner's env (rate commands at 5 Hz, sub-step capture test, the
  expert's filter estimate in the observation — ``spacecapture_env.LEARNER_KWARGS``);
* :class:`spacecapture_env.curriculum.ToleranceCurriculum` on the training
  envs, one schedule shared by all (0.10 m → 0.05 → 0.02 → the strict 0.01 m,
  0.02 m/s); ``--path-curriculum`` uses its path stages instead
  (:data:`~spacecapture_env.curriculum.PATH_STAGES`: the paper's path first,
  the env's own paths mixed in as the learner succeeds, then the tolerances);
* PPO (:data:`PPO_KWARGS`), VecNormalize on observations and rewards;
  ``--algo ppo_lstm`` is sb3-contrib's RecurrentPPO with the same update
  settings and network widths, an LSTM (:data:`LSTM_HIDDEN`) before the
  actor and critic heads — the same recipe, so the two compare on memory alone;
* expert-guided (``--residual-on cpc``): the agent's action is a correction
  added to cpc's (:mod:`agents.residual`; observation ⊕ cpc's action in,
  ``clip(cpc + scale · correction)`` out), trained on the strict test from
  the start — no curriculum — since cpc already captures under it;
* every ``--select-every`` steps a deterministic evaluation under the strict
  test on training-side seeds (:data:`SELECTION_SEED_BASE`, below the
  evaluation seeds), on an env without the curriculum, with the training
  normalization frozen; the best checkpoint by (strict captures, then the
  closest mean approach; later wins ties) is kept as ``best.zip``.  PPO on this
  task is unstable (strict success comes and goes within 50 k steps), so the
  final model is not the one to score.

Run folder: ``latest.zip`` / ``best.zip`` with their ``_vecnormalize.json``
and ``.json`` sidecars (what ``spacecapture evaluate --policy`` reads),
``selection.csv`` (every selection evaluation), ``state.json`` (the curriculum's state, the best
checkpoint's key and the next selection point).  Every
file is written atomically; ``--resume`` continues from ``latest``.  Score the
result with the shared evaluator on the evaluation seeds::

    spacecapture evaluate --policy runs/recipe-ppo-Paper-s0/best.zip --env SpaceCapture-Paper-Learn-v1 --episodes 100
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import spacecapture_env
from spacecapture_env.curriculum import DEFAULT_STAGES, PATH_STAGES, CurriculumSchedule, ToleranceCurriculum
from spacecapture_env.io import atomic_write_bytes, atomic_write_text

from .residual import (
    DEFAULT_SCALE,
    RESIDUAL_EXPERTS,
    SCALE_RANGE,
    ExpertResidualEnv,
    check_residual_settings,
    recorded_switches,
)

PPO_KWARGS: dict[str, Any] = {
    "n_steps": 256,  # × 8 envs = 2048 samples per update ≈ 3.4 Paper episodes at 5 Hz
    "batch_size": 256,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,  # a 20 s horizon at 5 Hz
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "target_kl": 0.02,
}
NET_ARCH = [256, 256]
LSTM_HIDDEN = 256  # ppo_lstm: one LSTM layer of this width for the actor and one for the critic, then NET_ARCH[1:]
RECIPE_ALGOS = ("ppo", "ppo_lstm")  # names of agents.algorithms.ALGORITHMS
DEFAULT_OBS_MODE = spacecapture_env.LEARNER_KWARGS["obs_mode"]  # the learner ids' own
RECIPE_OBS_MODES = ("estimate", "estimate_body")  # flat observations of the expert's filter estimate
LOG_STD_INIT = -1.0  # σ ≈ 0.37 of the rate range
N_ENVS = 8
CLIP_OBS = 10.0
SELECTION_SEED_BASE = 500_000  # selection episodes: training side (< the evaluator's 1 000 000)
SELECTION_SEED_STRIDE = 10_000  # per training seed, so no two seeds select on the same episodes
TRAIN_SEED_STRIDE = 1_000  # vec env seeds: seed × stride + env index, far below the selection seeds
SELECTION_CSV_FIELDS = ("timesteps", "strict_successes", "episodes", "mean_closest_m", "stage", "wall_s", "best")


def learner_env(env_id: str, residual: dict[str, Any] | None, obs_mode: str = DEFAULT_OBS_MODE) -> gym.Env:
    """The env the agent acts in: the learner's id in ``obs_mode``, a correction on the expert with ``residual``."""
    env = gym.make(env_id, obs_mode=obs_mode)
    return (
        env
        if residual is None
        else ExpertResidualEnv(env, residual["expert"], residual["scale"], residual.get("switches"))
    )


def training_envs(
    env_id: str,
    seed: int,
    n_envs: int,
    schedule: CurriculumSchedule,
    residual: dict[str, Any] | None = None,
    obs_mode: str = DEFAULT_OBS_MODE,
) -> Any:
    """DummyVecEnv of learner envs under VecNormalize (observations and rewards).

    From scratch each env carries the tolerance curriculum; a residual learner
    trains on the strict test from the start (the expert already captures
    under it, and a loose tolerance would end its episodes before the strict
    capture the correction must learn to keep).
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    def make(i: int) -> Any:
        def thunk() -> gym.Env:
            env = learner_env(env_id, residual, obs_mode)
            if residual is None:
                env = ToleranceCurriculum(env, schedule)
            return Monitor(env, info_keywords=("is_success",))

        return thunk

    venv = DummyVecEnv([make(i) for i in range(n_envs)])
    venv.seed(seed * TRAIN_SEED_STRIDE)
    return VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=PPO_KWARGS["gamma"], clip_obs=CLIP_OBS)


def strict_selection(
    model: Any,
    vecnorm: Any,
    env_id: str,
    seeds: list[int],
    residual: dict[str, Any] | None = None,
    obs_mode: str = DEFAULT_OBS_MODE,
) -> tuple[int, float]:
    """(strict captures, mean closest approach in m) of the deterministic policy on ``seeds``."""
    env = learner_env(env_id, residual, obs_mode)  # no curriculum: the benchmark's test
    mean, var = vecnorm.obs_rms.mean.copy(), vecnorm.obs_rms.var.copy()
    scale = 1.0 / np.sqrt(var + vecnorm.epsilon)
    successes, closest = 0, []
    for s in seeds:
        obs, info = env.reset(seed=s)
        best = info["capture_error"]
        state, start = None, np.ones(1, dtype=bool)  # a recurrent policy's memory, reset at each episode
        while True:
            normalized = np.clip((obs - mean) * scale, -vecnorm.clip_obs, vecnorm.clip_obs)
            action, state = model.predict(
                normalized.astype(np.float32), state=state, episode_start=start, deterministic=True
            )
            start = np.zeros(1, dtype=bool)
            obs, _, terminated, truncated, info = env.step(action)
            best = min(best, info["capture_error"])
            if terminated or truncated:
                break
        successes += int(info["is_success"])
        closest.append(best)
    env.close()
    return successes, float(np.mean(closest))


def _save(run_dir: Path, name: str, model: Any, vecnorm: Any, sidecar: dict[str, Any]) -> None:
    import io

    from agents.normalization import normalization_text

    buffer = io.BytesIO()
    model.save(buffer)
    # Statistics and sidecar first: a zip on disk always has its companions.
    atomic_write_text(run_dir / f"{name}_vecnormalize.json", normalization_text(vecnorm))
    atomic_write_text(run_dir / f"{name}.json", json.dumps(sidecar, indent=2))
    atomic_write_bytes(run_dir / f"{name}.zip", buffer.getvalue())


def _selection_callback(run: dict[str, Any]) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Selection(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_at = run["next_select_at"]

        def _on_step(self) -> bool:
            if self.num_timesteps < self.next_at:
                return True
            self.next_at = self.num_timesteps + run["select_every"]
            _select(run, self.model, self.num_timesteps)
            return True

    return Selection()


def _select(run: dict[str, Any], model: Any, timesteps: int) -> None:
    seeds = [run["selection_seed0"] + k for k in range(run["select_episodes"])]
    wins, closest = strict_selection(model, run["vecnorm"], run["env_id"], seeds, run["residual"], run["obs_mode"])
    key = (wins, -closest)
    is_best = run["best_key"] is None or tuple(key) >= tuple(run["best_key"])
    sidecar = {**run["sidecar"], "timesteps": timesteps}
    schedule: CurriculumSchedule = run["schedule"]
    if is_best:
        run["best_key"] = list(key)
        _save(run["dir"], "best", model, run["vecnorm"], {**sidecar, "selection": {"strict": wins, "closest": closest}})
    row = {
        "timesteps": timesteps,
        "strict_successes": wins,
        "episodes": len(seeds),
        "mean_closest_m": round(closest, 5),
        "stage": schedule.stage,
        "wall_s": round(time.perf_counter() - run["start"] + run["wall_before"], 1),
        "best": int(is_best),
    }
    run["rows"].append(row)
    run["last_selected"] = timesteps
    state = {
        "curriculum": schedule.state(),
        "best_key": run["best_key"],
        "timesteps": timesteps,
        "next_select_at": timesteps + run["select_every"],
        "wall_s": row["wall_s"],
    }
    lines = [",".join(SELECTION_CSV_FIELDS)] + [",".join(str(r[f]) for f in SELECTION_CSV_FIELDS) for r in run["rows"]]
    # The selection row, the curriculum and the latest checkpoint are written together, rows first.
    atomic_write_text(run["dir"] / "selection.csv", "\n".join(lines) + "\n")
    atomic_write_text(run["dir"] / "state.json", json.dumps(state, indent=2))
    _save(run["dir"], "latest", model, run["vecnorm"], sidecar)
    print(f"[{timesteps:>8}] stage {schedule.stage} strict {wins}/{len(seeds)} closest {closest:.4f} m"
          f"{'  best' if is_best else ''}", flush=True)  # fmt: skip


def add_recipe_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the recipe (``python -m agents.capture_recipe`` and ``spacecapture recipe``)."""
    learner_ids = sorted(spacecapture_env.LEARNER_ENV_IDS)
    parser.add_argument("--env", default="SpaceCapture-Paper-Learn-v1", choices=learner_ids)
    parser.add_argument("--algo", default="ppo", choices=RECIPE_ALGOS,
                        help="ppo or ppo_lstm (RecurrentPPO: the same recipe with an LSTM)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=int, default=1_000_000)
    parser.add_argument("--run-dir", type=Path, required=True)
    parser.add_argument("--select-every", type=int, default=25_000)
    parser.add_argument("--select-episodes", type=int, default=5)
    parser.add_argument("--resume", action="store_true", help="continue from the run folder's latest checkpoint")
    parser.add_argument("--obs-mode", default=DEFAULT_OBS_MODE, choices=RECIPE_OBS_MODES,
                        help="the learner's observation (evaluate with --env-kwargs '{\"obs_mode\": ...}' "
                             "for estimate_body: the same information in the base's axes)")  # fmt: skip
    parser.add_argument("--path-curriculum", action="store_true",
                        help="from scratch: the paper's path first, the env's own paths mixed in as the learner "
                             "succeeds (spacecapture_env.curriculum.PATH_STAGES)")  # fmt: skip
    parser.add_argument("--residual-on", choices=RESIDUAL_EXPERTS, default=None,
                        help="learn a correction added to this scripted expert's action (expert-guided)")  # fmt: skip
    parser.add_argument("--residual-scale", type=float, default=DEFAULT_SCALE,
                        help=f"correction scale in action units, [{SCALE_RANGE[0]}, {SCALE_RANGE[1]}] "
                             f"(default: {DEFAULT_SCALE})")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.capture_recipe``: parse ``argv`` and run the recipe."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_recipe_arguments(parser)
    args = parser.parse_args(argv)
    command = ["python", "-m", "agents.capture_recipe", *(argv if argv is not None else sys.argv[1:])]
    return run_recipe(args, parser, command)


def expert_switches(expert: str, args: argparse.Namespace) -> dict[str, bool]:
    """The expert's addition switches for this run: a resumed run's own (its latest sidecar), else the defaults.

    Recorded in every sidecar, so the expert a model was trained on survives later changes of the defaults.
    """
    latest = args.run_dir / "latest.json"
    if args.resume and latest.is_file():
        saved = json.loads(latest.read_text(encoding="utf-8")).get("residual") or {}
        if saved.get("switches") is not None:
            return recorded_switches(expert, saved["switches"])  # later additions off: the run's own expert
    from baselines import POLICIES

    return dict(POLICIES[expert].defaults)


def run_recipe(args: argparse.Namespace, parser: argparse.ArgumentParser, command: list[str]) -> int:
    """Train (or ``--resume``) one recipe run; ``command`` is recorded in the model sidecars."""
    if not 0 <= args.seed < SELECTION_SEED_BASE // SELECTION_SEED_STRIDE:
        parser.error(f"--seed must lie in [0, {SELECTION_SEED_BASE // SELECTION_SEED_STRIDE - 1}]")
    if args.timesteps < 1 or args.select_every < 1 or not 1 <= args.select_episodes <= SELECTION_SEED_STRIDE:
        parser.error("--timesteps and --select-every must be ≥ 1, --select-episodes in [1, 10000]")
    residual = None
    if args.path_curriculum and (args.residual_on is not None or args.env == "SpaceCapture-Paper-Learn-v1"):
        parser.error("--path-curriculum trains from scratch on an env with its own paths (not Paper, no --residual-on)")
    if args.residual_on is not None:
        try:
            expert, scale = check_residual_settings(args.residual_on, args.residual_scale)
        except ValueError as exc:
            parser.error(f"--residual-scale: {exc}")
        residual = {"expert": expert, "scale": scale, "switches": expert_switches(expert, args)}

    import torch

    from agents.algorithms import algorithm_class, training_policy
    from agents.normalization import apply_normalization, read_normalization
    from agents.safe_load import load_sb3_model

    torch.set_num_threads(1)
    run_dir: Path = args.run_dir
    state_path = run_dir / "state.json"
    if args.resume and not state_path.is_file():
        parser.error(f"--resume: {str(run_dir)!r} has no state.json yet; start it without --resume")
    if not args.resume and state_path.is_file():
        parser.error(f"{str(run_dir)!r} holds a run already; pass --resume to continue it")
    run_dir.mkdir(parents=True, exist_ok=True)
    algo, obs_mode = args.algo, args.obs_mode
    stages = PATH_STAGES if args.path_curriculum else DEFAULT_STAGES
    state: dict[str, Any] = {}
    if args.resume:  # a resumed run keeps its own algorithm, observation and curriculum
        latest = run_dir / "latest.json"
        if latest.is_file():  # keys absent from older sidecars and states: what the recipe had then
            sidecar = json.loads(latest.read_text(encoding="utf-8"))
            algo, obs_mode = sidecar.get("algo", "ppo"), sidecar.get("obs_mode", DEFAULT_OBS_MODE)
        if algo not in RECIPE_ALGOS:
            parser.error(f"--resume: {str(run_dir)!r} holds a {algo!r} run; the recipe trains {list(RECIPE_ALGOS)}")
        state = json.loads(state_path.read_text(encoding="utf-8"))
        saved = state["curriculum"].get("stages")
        stages = DEFAULT_STAGES if saved is None else [tuple(stage) for stage in saved]
    model_class = algorithm_class(algo)
    schedule = CurriculumSchedule(stages)
    vecnorm = training_envs(args.env, args.seed, N_ENVS, schedule, residual, obs_mode)
    run: dict[str, Any] = {
        "dir": run_dir,
        "env_id": args.env,
        "vecnorm": vecnorm,
        "schedule": schedule,
        "select_every": args.select_every,
        "select_episodes": args.select_episodes,
        "selection_seed0": SELECTION_SEED_BASE + SELECTION_SEED_STRIDE * args.seed,
        "best_key": None,
        "next_select_at": args.select_every,
        "rows": [],
        "wall_before": 0.0,
        "last_selected": None,
        "residual": residual,
        "obs_mode": obs_mode,
        "sidecar": {"algo": algo, "frame_stack": 1, "env_id": args.env, "obs_mode": obs_mode, "vecnormalize": True,
                    "seed": args.seed,
                    **({"residual": residual} if residual else {}),
                    "recipe": "agents.capture_recipe", "command": command},
    }  # fmt: skip
    policy_kwargs = {"net_arch": {"pi": NET_ARCH, "vf": NET_ARCH}, "activation_fn": torch.nn.Tanh,
                     "log_std_init": LOG_STD_INIT}  # fmt: skip
    policy = "MlpPolicy"
    if algo == "ppo_lstm":  # the LSTM takes the first layer's place: the same widths, memory added
        policy = "MlpLstmPolicy"
        policy_kwargs.update(net_arch={"pi": NET_ARCH[1:], "vf": NET_ARCH[1:]}, lstm_hidden_size=LSTM_HIDDEN,
                             n_lstm_layers=1, enable_critic_lstm=True)  # fmt: skip
    if args.resume:
        schedule.load_state(state["curriculum"])
        apply_normalization(vecnorm, read_normalization(run_dir / "latest_vecnormalize.json"))
        model = load_sb3_model(
            run_dir / "latest.zip", algo, vecnorm.observation_space, vecnorm.action_space, env=vecnorm,
            training={"learning_rate": PPO_KWARGS["learning_rate"], "clip_range": PPO_KWARGS["clip_range"]},
        )  # fmt: skip
        run.update(best_key=state["best_key"], next_select_at=state["next_select_at"], wall_before=state["wall_s"])
        lines = (run_dir / "selection.csv").read_text(encoding="utf-8").splitlines()[1:]
        run["rows"] = [dict(zip(SELECTION_CSV_FIELDS, line.split(","), strict=True)) for line in lines]
        done = int(state["timesteps"])
        run["last_selected"] = done
    else:
        model = model_class(
            training_policy(algo, policy),
            vecnorm,
            seed=args.seed,
            policy_kwargs=policy_kwargs,
            device="cpu",
            **PPO_KWARGS,
        )
        done = 0
    run["start"] = time.perf_counter()
    remaining = args.timesteps - done
    if remaining > 0:
        try:
            model.learn(remaining, callback=_selection_callback(run), reset_num_timesteps=not args.resume)
        except KeyboardInterrupt:
            print("interrupted: the latest selection checkpoint is on disk; --resume continues", file=sys.stderr)
            return 130
    if run["last_selected"] != model.num_timesteps:  # the end of the run is a selection point too
        _select(run, model, model.num_timesteps)
    print(f"done: {run_dir / 'best.zip'} (spacecapture evaluate --policy {run_dir / 'best.zip'} --env {args.env})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
