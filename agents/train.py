"""``spacecapture train``: PPO, SAC, TD3, TQC or RecurrentPPO on a SpaceCapture env, with runs that survive a kill.

    spacecapture train --algo {ppo,sac,td3,tqc,ppo_lstm} --env SpaceCapture-CaseB-v1 [--timesteps N] --seed S
        [--n-envs K] [--hyperparams FILE] [--set KEY=VALUE ...] [--run-dir DIR] [--resume RUN_DIR]
        [--eval-every STEPS] [--eval-episodes E] [--eval-seed B] [--checkpoint-every STEPS]
        [--bc-demos [EPISODES]] [--bc-epochs N] [--bc-batch-size B] [--bc-lr LR] [--vec {dummy,subproc,native}]
        [--physics-threads T] [--dagger-rounds R [--dagger-episodes K] [--dagger-beta B]]
        [--env-kwargs JSON] [--device DEV] [--torch-threads T] [--no-progress] [--trust-pickle]

Hyper-parameters
----------------
``agents/hyperparams/<algo>.yml`` (or ``--hyperparams FILE``): rl-baselines3-zoo
files that ``python -m rl_zoo3.train --conf-file`` runs as they are; read,
checked and turned into SB3 objects without ``eval`` by
:mod:`agents.hyperparam_schema` (the env's own section, else ``default``;
then the ``--set KEY=VALUE`` overrides).  Unknown keys, wrong types and
ranges are ``ValueError`` naming the key.  ``--timesteps`` defaults to the
file's ``n_timesteps``.  Behaviour cloning settings are flags
(``--bc-epochs``, ``--bc-batch-size``, ``--bc-lr``), stored as ``bc`` in
``config.yml``; rl_zoo3 would pass file keys to the SB3 constructor.  DAgger
after behaviour cloning (``--dagger-rounds``, :mod:`agents.dagger`) is stored as ``dagger``.

Algorithms
----------
rl_zoo3's names, from :mod:`agents.algorithms`: ``ppo``, ``sac``, ``td3``
(Stable-Baselines3) and, from sb3-contrib, ``tqc`` (TQC: SAC with quantile
critics; its replay buffer is checkpointed like SAC's) and ``ppo_lstm``
(RecurrentPPO, ``MlpLstmPolicy``: the evaluator carries its LSTM state
through an episode and resets it at each episode start).  Behaviour cloning
(``--bc-demos``) knows the actors of PPO, SAC and TD3 only.  SAC and TQC
also learn the goal observation (``--env-kwargs '{"obs_mode": "goal"}'``, a
``Dict``) with ``agents/hyperparams/her.yml``: ``MultiInputPolicy`` and
rl_zoo3's ``replay_buffer_class: HerReplayBuffer`` (its buffer, episode
bookkeeping included, is checkpointed as arrays), one frame, no
``VecNormalize`` (:func:`check_observation_settings`).

Environments
------------
``make_vec_env`` (``DummyVecEnv``, or ``SubprocVecEnv`` with ``--vec
subproc``; ``--vec native``: :mod:`agents.native_vec`, its physics in
``--physics-threads`` threads) of :func:`agents.evaluate.make_env` (so a ``time_limit_s`` in
``--env-kwargs`` is the episodes' one limit, as in the evaluator), env seeds
``S + rank`` at the first reset, then ``VecFrameStack(frame_stack)`` when
frame_stack > 1, then ``VecNormalize`` when ``normalize``.  The statistics are
therefore of the whole stack (12·k values): SB3's off-policy algorithms store
``VecNormalize.get_original_obs()`` in the replay buffer, which must have the
stacked shape, and the evaluator's :class:`~agents.evaluate.SB3Policy` knows
this order from the statistics' size.  Training env seeds, and the behaviour
cloning seeds ``S·1000 + i``, must stay below
:data:`~agents.evaluate.EVALUATION_SEED_BASE` (1 000 000).

Run directory (default ``runs/<algo>-<env short name>-s<seed>-<YYYYmmdd-HHMMSS>``)
----------------------------------------------------------------------------
::

    config.yml                 resolved hyper-parameters, run settings and every CLI argument
    command.txt                the exact command line (one line per start: the first, then each --resume)
    meta.json                  versions, git commit, machine, times, fps, behaviour cloning results, resumes
    dagger.json                with --dagger-rounds: per-round statistics and the aggregated dataset's size
    tb/<algo>_1/               TensorBoard event files (SB3's, plus eval/*; a resume appends to the same folder)
    checkpoints/
        step_<N>.zip           model after N env steps ...
        step_<N>.json          ... its evaluator sidecar (algo, frame_stack, ...)
        step_<N>_vecnormalize.json   normalization statistics, plain JSON (agents.normalization)
        step_<N>_replay_buffer.npz   (SAC/TD3/TQC; arrays, no pickle; only the latest is kept)
        latest.json            pointer to the newest complete checkpoint, written last
    eval_log.csv, eval_log.json    periodic deterministic evaluations on fixed evaluation seeds
    model.zip, model.json, model_vecnormalize.json   the final model: ``spacecapture evaluate --policy RUN/model.zip``
    .lock, .owner.json         the writer's OS lock (agents.run_folder) and who holds it

Every file is written to a temporary file and renamed
(:func:`spacecapture_env.io.atomic_write_bytes`), and ``latest.json`` only
after the files it names, so a run killed at any moment leaves the previous
complete checkpoint loadable.  A checkpoint is also written at step 0 (after
behaviour cloning).  An evaluation is written before the checkpoint of the
same step, so no kill loses an evaluation point.  One process writes a run
folder at a time (its lock); a folder left without a checkpoint (killed or
failed early) is started over by ``train`` or ``--resume``.

Evaluation during training
--------------------------
Every ``--eval-every`` steps (default 10 % of the run, and then only once the
policy has been updated: after the first rollout of PPO / RecurrentPPO or
the ``learning_starts`` of SAC / TD3 / TQC, with no evaluation at step 0
unless behaviour cloning trained the policy; 0: never) the
in-memory model is wrapped in the evaluator's :class:`~agents.evaluate.SB3Policy`
with a *copy* of the current normalization statistics and run through
:func:`agents.evaluate.run_episode` / :func:`agents.evaluate.summarize` on the
fixed seeds :func:`agents.evaluate.evaluation_seeds` (``--eval-episodes``,
``--eval-seed``) — the code :func:`agents.evaluate.evaluate` runs, on a fresh
env, deterministically.  The default seed block is 1: the benchmark reports
block 0, and a learning curve read to pick checkpoints should not be drawn on
the reported test episodes.

Resuming
--------
``--resume RUN_DIR`` takes every setting from ``RUN_DIR/config.yml``, loads
the newest *sound* checkpoint's model, statistics and (off-policy) replay buffer
(a damaged one is skipped with a warning naming it), without unpickling
anything (:mod:`agents.safe_load`; ``--trust-pickle`` for old runs), and
continues with ``reset_num_timesteps=False`` to the original total.  Rows of
``eval_log`` after the checkpoint (from the lost part of the run) are dropped,
so the log stays that of the model's own history.  A run with no sound
checkpoint starts over from step 0.  The k-th resume
seeds its envs with ``S + k·n_envs + rank`` (wrapped below 1 000 000), so it
does not replay the episodes the run began with.  Behaviour cloning and DAgger
run only in a fresh session (before checkpoint 0): a resume never repeats them.

Modules
-------
This module starts a run (:func:`train`) or continues one (:func:`resume`);
the session itself is :mod:`agents.training_session`, its envs and scoring
:mod:`agents.training_env`, its records :mod:`agents.run_metadata`, the
command line :mod:`agents.train_cli`.  Names tests and callers import from
here are re-exported.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from spacecapture_env.io import atomic_write_text

from .algorithms import ALGORITHMS, BEHAVIOUR_CLONING
from .eval_seeds import SEED_BLOCK
from .exit_cleanup import sweep_temp_files
from .hyperparam_checks import is_int as _is_int
from .hyperparam_schema import (
    ALGOS,
    apply_overrides,
    check_algo,
    default_hyperparams_path,
    first_update_step,
    load_hyperparams,
    model_kwargs,
    parse_overrides,
    run_defaults,
    validate_hyperparams,
)
from .run_folder import (
    RunLock,
    RunLockedError,
    check_free_for_train,
    clear_for_restart,
    locked_by_other,
    read_latest_checkpoint,
    restartable,
    sound_checkpoints,
)
from .run_metadata import _now, _yaml_text, default_run_dir, git_state, run_metadata, write_model
from .safe_load import refuse_pickled_checkpoint
from .safe_yaml import load_yaml_file
from .training_env import check_training_seed, check_vec_options, evaluate_model, make_training_env
from .training_session import Run, _train_session

DEFAULT_ENV = "SpaceCapture-CaseB-v1"
DEFAULT_EVAL_EPISODES = 5
DEFAULT_EVAL_SEED = 1  # evaluation seed block of the learning curve (the benchmark reports block 0)
DEFAULT_BC_DEMOS = 20  # episodes for a bare --bc-demos: the expert ends most at capture, ~1600 decisions each
DEFAULT_FRACTION = 0.1  # --eval-every and --checkpoint-every default to 10 % of the run
# Behaviour cloning (--bc-demos): epochs over the demonstrations, minibatch size, Adam learning rate.  Options,
# not hyper-parameters: rl_zoo3 would hand file keys to the SB3 constructor.
DEFAULT_BC_EPOCHS = 20
DEFAULT_BC_BATCH_SIZE = 256
DEFAULT_BC_LR = 1.0e-3
MAX_BC_EPOCHS = 10_000
MAX_BC_BATCH_SIZE = 1 << 20
LEGACY_BC_KEYS = {"bc_epochs": "epochs", "bc_batch_size": "batch_size", "bc_lr": "lr"}  # config.yml before v1


def check_bc_options(epochs: Any, batch_size: Any, lr: Any) -> dict[str, Any]:
    """Behaviour cloning settings as config.yml's ``bc`` entry; ``ValueError`` naming the flag and its range."""
    if not _is_int(epochs) or not 1 <= epochs <= MAX_BC_EPOCHS:
        raise ValueError(f"--bc-epochs must be an int in [1, {MAX_BC_EPOCHS}], got {epochs!r}")
    if not _is_int(batch_size) or not 1 <= batch_size <= MAX_BC_BATCH_SIZE:
        raise ValueError(f"--bc-batch-size must be an int in [1, {MAX_BC_BATCH_SIZE}], got {batch_size!r}")
    if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not (math.isfinite(lr) and 0 < lr <= 1):
        raise ValueError(f"--bc-lr must be a finite number in (0, 1], got {lr!r}")
    return {"epochs": int(epochs), "batch_size": int(batch_size), "lr": float(lr)}


def check_observation_settings(
    params: Mapping[str, Any], dict_obs: bool, has_goal_reward: bool, env_kwargs: Mapping[str, Any] | None
) -> None:
    """``ValueError`` unless the policy fits the env's observation: ``MultiInputPolicy`` exactly for a Dict one.

    A Dict observation (``obs_mode="goal"``) is used unstacked and
    unnormalized; ``HerReplayBuffer`` needs it and the env's ``compute_reward``.
    """
    mode = (env_kwargs or {}).get("obs_mode", "sensors")
    multi = params.get("policy") == "MultiInputPolicy"
    if dict_obs and not multi:
        raise ValueError(
            f"obs_mode {mode!r} gives a Dict observation: set 'policy: MultiInputPolicy' (SAC or TQC; "
            "agents/hyperparams/her.yml)"
        )
    if multi and not dict_obs:
        raise ValueError(
            f"'policy' MultiInputPolicy reads a Dict observation; obs_mode {mode!r} gives an array: "
            '--env-kwargs \'{"obs_mode": "goal"}\' or policy MlpPolicy'
        )
    if dict_obs and params.get("frame_stack", 1) != 1:
        raise ValueError(f"'frame_stack' must be 1 for the Dict observation of obs_mode {mode!r}")
    if dict_obs and params.get("normalize", False) is not False:
        raise ValueError(
            f"'normalize' must be false for the Dict observation of obs_mode {mode!r} (the run's statistics files "
            "and the evaluator's adapter hold one observation array)"
        )
    if params.get("replay_buffer_class") == "HerReplayBuffer" and not has_goal_reward:
        raise ValueError("'replay_buffer_class' HerReplayBuffer needs an env with compute_reward (obs_mode 'goal')")


@dataclasses.dataclass
class TrainOptions:
    """Everything ``spacecapture train`` needs to start a run (the CLI's arguments, resolved)."""

    algo: str
    timesteps: int | None  # env steps in all (over every env); None: the hyper-parameters' n_timesteps
    env_id: str = DEFAULT_ENV
    seed: int = 0
    n_envs: int | None = None  # None: the hyper-parameters' n_envs
    hyperparams: str | None = None  # YAML file; None: agents/hyperparams/<algo>.yml
    overrides: list[str] = dataclasses.field(default_factory=list)  # --set KEY=VALUE items
    run_dir: str | None = None
    eval_every: int | None = None  # env steps; None: 10 % of timesteps; 0: no evaluation
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    eval_seed: int = DEFAULT_EVAL_SEED
    checkpoint_every: int | None = None  # env steps; None: 10 % of timesteps
    bc_demos: int = 0  # expert episodes for behaviour cloning; 0: none
    bc_epochs: int = DEFAULT_BC_EPOCHS
    bc_batch_size: int = DEFAULT_BC_BATCH_SIZE
    bc_lr: float = DEFAULT_BC_LR
    dagger_rounds: int = 0  # DAgger rounds after behaviour cloning (agents.dagger); 0: none
    dagger_episodes: int | None = None  # None: agents.dagger.DEFAULT_DAGGER_EPISODES
    dagger_beta: float | None = None  # None: agents.dagger.DEFAULT_DAGGER_BETA
    vec: str = "dummy"
    physics_threads: int = 1  # --vec native: its physics in this many threads (a speed knob; same episodes)
    curriculum: bool = False  # spacecapture_env.curriculum's tolerance curriculum on the training envs
    env_kwargs: dict[str, Any] | None = None
    device: str = "cpu"
    torch_threads: int = 1
    progress: bool = True
    command: list[str] | None = None
    cli_args: dict[str, Any] | None = None


def prepare_training(options: TrainOptions) -> dict[str, Any]:
    """Validate ``options`` and resolve them into the run's ``config.yml`` content; nothing is written.

    Raises ``ValueError`` naming the first bad option or hyper-parameter.
    """
    from .evaluate import make_env, validate_arguments

    check_algo(options.algo)
    if options.timesteps is not None and (not _is_int(options.timesteps) or options.timesteps < 1):
        raise ValueError(f"--timesteps must be an int ≥ 1, got {options.timesteps!r}")
    validate_arguments(options.env_id, "zero", 1, 0, options.env_kwargs)
    probe = make_env(options.env_id, options.env_kwargs)  # bad env kwargs fail now, not in a worker
    try:
        dict_obs = isinstance(probe.observation_space, gym.spaces.Dict)
        has_goal_reward = callable(getattr(probe.unwrapped, "compute_reward", None))
        settable_test = callable(getattr(probe.unwrapped, "set_capture_test", None))
    finally:
        probe.close()
    path = Path(options.hyperparams) if options.hyperparams else default_hyperparams_path(options.algo)
    params = load_hyperparams(path, options.algo, options.env_id)
    overrides = parse_overrides(options.overrides)
    if options.n_envs is not None:
        overrides["n_envs"] = options.n_envs
    params = apply_overrides(params, overrides, options.algo)
    resolved = {**run_defaults(options.algo), **params}
    check_observation_settings(resolved, dict_obs, has_goal_reward, options.env_kwargs)
    timesteps = options.timesteps if options.timesteps is not None else resolved.get("n_timesteps")
    if timesteps is None:
        raise ValueError(f"--timesteps is required: {path.name} sets no n_timesteps for {options.env_id}")
    bc = check_bc_options(options.bc_epochs, options.bc_batch_size, options.bc_lr)
    n_envs = resolved["n_envs"]
    check_training_seed(options.seed, n_envs)
    if options.bc_demos:
        if options.algo not in BEHAVIOUR_CLONING:
            raise ValueError(
                f"--bc-demos: behaviour cloning (agents.bc) fits the actor of {', '.join(BEHAVIOUR_CLONING)}, not "
                f"{ALGORITHMS[options.algo].class_name} ({options.algo})"
            )
        from .bc import demonstration_seeds

        demonstration_seeds(options.bc_demos, options.seed)
    from .dagger import check_dagger_options

    dagger = check_dagger_options(options.dagger_rounds, options.dagger_episodes, options.dagger_beta, options.bc_demos)
    if options.eval_every is not None and (not _is_int(options.eval_every) or options.eval_every < 0):
        raise ValueError(f"--eval-every must be an int ≥ 0 (env steps; 0: none), got {options.eval_every!r}")
    if not _is_int(options.eval_episodes) or not 1 <= options.eval_episodes <= SEED_BLOCK:
        raise ValueError(f"--eval-episodes must be an int in [1, {SEED_BLOCK}], got {options.eval_episodes!r}")
    if not _is_int(options.eval_seed) or options.eval_seed < 0:
        raise ValueError(f"--eval-seed must be an int ≥ 0, got {options.eval_seed!r}")
    if options.checkpoint_every is not None and (not _is_int(options.checkpoint_every) or options.checkpoint_every < 1):
        raise ValueError(f"--checkpoint-every must be an int ≥ 1 (env steps), got {options.checkpoint_every!r}")
    check_vec_options(options.vec, options.curriculum, settable_test, options.env_id, options.physics_threads)
    if not _is_int(options.torch_threads) or options.torch_threads < 1:
        raise ValueError(f"--torch-threads must be an int ≥ 1, got {options.torch_threads!r}")
    from .devices import check_device

    check_device(options.device)
    default_step = max(1, round(DEFAULT_FRACTION * timesteps))
    # Under the default schedule, evaluations wait for the first update: before it, the policy is the initial
    # one (a 4 000-step PPO run once spent 103 of 114 s evaluating it).  An explicit --eval-every is kept as is.
    eval_after = first_update_step(options.algo, resolved) if options.eval_every is None else 0
    run_dir = Path(options.run_dir) if options.run_dir else default_run_dir(options.algo, options.env_id, options.seed)
    check_free_for_train(run_dir, resolved["normalize"] is not False)
    return {
        "algo": options.algo,
        "env_id": options.env_id,
        "env_kwargs": options.env_kwargs,
        "total_timesteps": int(timesteps),
        "seed": int(options.seed),
        "hyperparams_file": str(path),
        "overrides": list(options.overrides),
        "hyperparams": resolved,
        "eval_every": default_step if options.eval_every is None else int(options.eval_every),
        "eval_after": int(eval_after),
        "eval_episodes": int(options.eval_episodes),
        "eval_seed": int(options.eval_seed),
        "checkpoint_every": default_step if options.checkpoint_every is None else int(options.checkpoint_every),
        "bc_demos": int(options.bc_demos),
        "bc": bc,
        "dagger": dagger,
        "vec": options.vec,
        "physics_threads": int(options.physics_threads),
        "curriculum": options.curriculum,
        "device": options.device,
        "torch_threads": int(options.torch_threads),
        "run_dir": str(run_dir),
        "cli_args": options.cli_args or {},
    }


def train(options: TrainOptions) -> Path:
    """Start a run: validate, write the run directory, optionally clone the expert, train; returns the run dir.

    The folder's lock is held from before the first file is written to the
    end; a folder a run left without a checkpoint is started over.
    """
    config = prepare_training(options)
    run_dir = Path(config["run_dir"])
    with RunLock(run_dir):
        # Checked again under the lock: another process may have started the same folder meanwhile.
        check_free_for_train(run_dir, config["hyperparams"]["normalize"] is not False, probe_lock=False)
        stale = clear_for_restart(run_dir)
        if stale:
            print(f"note: {run_dir} had no checkpoint (a run stopped early): starting it over", flush=True)
        sweep_temp_files(run_dir)
        command = [str(c) for c in (options.command or sys.argv)]
        atomic_write_text(run_dir / "config.yml", _yaml_text(config))
        atomic_write_text(run_dir / "command.txt", shlex.join(command) + "\n")
        meta = run_metadata()
        meta.update(
            {
                "command": command,
                "run_dir": str(run_dir),
                "algo": config["algo"],
                "env_id": config["env_id"],
                "seed": config["seed"],
                "total_timesteps": config["total_timesteps"],
                "bc_demos": 0,
                "completed": False,
                "resumes": [],
            }
        )
        run = Run(run_dir, config, meta)
        run.write_meta()
        print(f"run directory: {run_dir}", flush=True)
        return _train_session(run, fresh=True, progress=options.progress)


def _read_run(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(config, meta) of the run folder ``folder``, validated; ``ValueError`` naming the problem."""
    from .devices import check_device

    if not (folder / "config.yml").is_file():
        raise ValueError(f"--resume {str(folder)!r}: not a run directory (no config.yml)")
    config = load_yaml_file(folder / "config.yml", f"--resume {str(folder)!r}: config.yml")
    if not isinstance(config, dict) or config.get("algo") not in ALGOS:
        raise ValueError(f"--resume {str(folder)!r}: config.yml is not a training configuration")
    hp = dict(config.get("hyperparams") or {})
    legacy = {LEGACY_BC_KEYS[key]: hp.pop(key) for key in list(hp) if key in LEGACY_BC_KEYS}
    config.setdefault("bc", {"epochs": DEFAULT_BC_EPOCHS, "batch_size": DEFAULT_BC_BATCH_SIZE, "lr": DEFAULT_BC_LR})
    config["bc"].update(legacy)  # older runs kept behaviour cloning settings among the hyper-parameters
    config["hyperparams"] = validate_hyperparams(hp, config["algo"], "config.yml hyperparams")
    check_device(config.get("device", "cpu"), f"--resume {str(folder)!r}: config.yml device")
    meta_path = folder / "meta.json"
    meta: dict[str, Any] = {}
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except ValueError:
            meta = {}  # a meta.json cut short by an old version: start a fresh record
    return config, (meta if isinstance(meta, dict) and meta else run_metadata())


def prepare_resume(run_dir: str | os.PathLike) -> tuple[dict[str, Any], dict[str, Any]]:
    """(config, meta) of ``run_dir`` for ``--resume``; ``ValueError`` if it is not a run or another process has it.

    A run without a (sound) checkpoint is accepted: :func:`resume` starts it over.
    """
    folder = Path(run_dir)
    config, meta = _read_run(folder)
    if locked_by_other(folder):
        lock = RunLock(folder)
        raise RunLockedError(f"--resume {str(folder)!r}: the run is still training{lock._holder()}; stop it first")
    return config, meta


def resume(
    run_dir: str | os.PathLike,
    progress: bool = True,
    command: Sequence[str] | None = None,
    trust_pickle: bool = False,
    total_timesteps: int | None = None,
) -> Path:
    """Continue the run in ``run_dir`` from its newest sound checkpoint to its total timesteps; returns the run dir.

    Holds the folder's lock throughout (a second resume gets
    :class:`~agents.run_folder.RunLockedError`); a run without a sound
    checkpoint starts over from step 0 with its ``config.yml``.
    ``trust_pickle`` allows old pickled statistics and replay buffers.
    ``total_timesteps`` (``--timesteps``) sets a new total, above the
    checkpoint's steps: a finished run goes on, recorded in ``config.yml``
    and the resume's entry in ``meta.json``.
    """
    folder = Path(run_dir)
    prepare_resume(folder)
    with RunLock(folder):
        config, meta = _read_run(folder)  # read under the lock, so no other writer's update is lost
        sweep_temp_files(folder)
        normalizes = config["hyperparams"]["normalize"] is not False
        sound, damaged = sound_checkpoints(folder, normalizes, first_only=True)
        if sound and not trust_pickle:
            refuse_pickled_checkpoint(sound[0])  # before anything is written: a refused resume leaves no trace
        done = sound[0]["timesteps"] if sound else 0
        if total_timesteps is not None and (not _is_int(total_timesteps) or total_timesteps <= done):
            raise ValueError(f"--timesteps with --resume must be an int above the checkpoint's {done} steps, "
                             f"got {total_timesteps!r}")  # fmt: skip
        if not sound and not restartable(folder, normalizes):
            raise ValueError(f"--resume {str(folder)!r}: no sound checkpoint ({'; '.join(damaged)})")
        previous_total = int(config["total_timesteps"])
        if total_timesteps is not None and total_timesteps != previous_total:
            config["total_timesteps"] = meta["total_timesteps"] = int(total_timesteps)
            atomic_write_text(folder / "config.yml", _yaml_text(config))
        command = [str(c) for c in (command or sys.argv)]
        previous = (folder / "command.txt").read_text(encoding="utf-8") if (folder / "command.txt").is_file() else ""
        atomic_write_text(folder / "command.txt", previous + shlex.join(command) + "\n")
        meta["completed"] = False
        if not sound:
            print(f"note: {folder} has no sound checkpoint (a run stopped early): starting it over", flush=True)
            clear_for_restart(folder, keep=("config.yml", "command.txt", "meta.json"))
            meta.setdefault("restarts", []).append({"time": _now(), "command": command, "damaged": damaged})
            run = Run(folder, config, meta)
            run.write_meta()
            return _train_session(run, fresh=True, progress=progress)
        meta.setdefault("resumes", []).append(
            {"time": _now(), "from_timesteps": done, "command": command, "git_commit": git_state()[0],
             **({"total_timesteps": [previous_total, int(total_timesteps)]} if total_timesteps is not None else {})}
        )  # fmt: skip
        run = Run(folder, config, meta, trust_pickle=trust_pickle)
        run.write_meta()
        return _train_session(run, fresh=False, progress=progress)


__all__ = [
    "ALGOS",
    "Run",
    "TrainOptions",
    "apply_overrides",
    "check_training_seed",
    "default_hyperparams_path",
    "evaluate_model",
    "load_hyperparams",
    "make_training_env",
    "model_kwargs",
    "parse_overrides",
    "prepare_resume",
    "prepare_training",
    "read_latest_checkpoint",
    "resume",
    "train",
    "validate_hyperparams",
    "write_model",
]
