"""``spacecapture train``: PPO, SAC or TD3 (Stable-Baselines3) on a SpaceCapture env, with runs that survive a kill.

    spacecapture train --algo {ppo,sac,td3} --env SpaceCapture-CaseB-v1 [--timesteps N] --seed S
        [--n-envs K] [--hyperparams FILE] [--set KEY=VALUE ...] [--run-dir DIR] [--resume RUN_DIR]
        [--eval-every STEPS] [--eval-episodes E] [--eval-seed B] [--checkpoint-every STEPS]
        [--bc-demos [EPISODES]] [--bc-epochs N] [--bc-batch-size B] [--bc-lr LR] [--vec {dummy,subproc}]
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
``config.yml``; rl_zoo3 would pass file keys to the SB3 constructor.

Environments
------------
``make_vec_env`` (``DummyVecEnv``, or ``SubprocVecEnv`` with ``--vec
subproc``) of :func:`agents.evaluate.make_env` (so a ``time_limit_s`` in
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
    tb/<algo>_1/               TensorBoard event files (SB3's, plus eval/*; a resume appends to the same folder)
    checkpoints/
        step_<N>.zip           model after N env steps ...
        step_<N>.json          ... its evaluator sidecar (algo, frame_stack, ...)
        step_<N>_vecnormalize.json   normalization statistics, plain JSON (agents.normalization)
        step_<N>_replay_buffer.npz   (SAC/TD3; arrays, no pickle; only the latest is kept)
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
policy has been updated: after PPO's first rollout or SAC/TD3's
``learning_starts``, with no evaluation at step 0 unless behaviour cloning
trained the policy; 0: never) the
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
the newest *sound* checkpoint's model, statistics and (SAC/TD3) replay buffer
(a damaged one is skipped with a warning naming it), without unpickling
anything (:mod:`agents.safe_load`; ``--trust-pickle`` for old runs), and
continues with ``reset_num_timesteps=False`` to the original total.  Rows of
``eval_log`` after the checkpoint (from the lost part of the run) are dropped,
so the log stays that of the model's own history.  A run with no sound
checkpoint starts over from step 0.  The k-th resume
seeds its envs with ``S + k·n_envs + rank`` (wrapped below 1 000 000), so it
does not replay the episodes the run began with.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import io
import json
import math
import os
import platform
import re
import shlex
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from spacecapture_env.io import atomic_write_bytes, atomic_write_text

from .evaluate import EVALUATION_SEED_BASE, SEED_BLOCK
from .exit_cleanup import sweep_temp_files
from .hyperparam_schema import (
    ALGOS,
    OFF_POLICY,
    RUN_DEFAULTS,
    _algo_class,
    _check_algo,
    _is_int,
    apply_overrides,
    default_hyperparams_path,
    first_update_step,
    load_hyperparams,
    model_kwargs,
    normalize_kwargs,
    parse_overrides,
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
from .safe_yaml import load_yaml_file

DEFAULT_ENV = "SpaceCapture-CaseB-v1"
VEC_KINDS = ("dummy", "subproc")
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
EVAL_LOG_COLUMNS = (
    "timesteps",
    "time",
    "episodes",
    "success_rate",
    "mean_return",
    "mean_time_to_capture_s",
    "mean_final_capture_error_m",
    "collisions",
    "eval_wall_s",
)
EXIT_SIGNAL_BASE = 128  # shell convention: exit status 128 + signal number (130 for Ctrl-C, 143 for SIGTERM)


# =========================================================================== environments and seeds
def check_training_seed(seed: Any, n_envs: int = 1) -> int:
    """``seed`` if env seeds ``seed .. seed + n_envs − 1`` are all below 1 000 000 (the evaluation seeds)."""
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"--seed must be an int ≥ 0, got {seed!r}")
    if seed + n_envs - 1 >= EVALUATION_SEED_BASE:
        raise ValueError(
            f"--seed {seed}: training env seeds seed + rank (rank < n_envs = {n_envs}) must stay below "
            f"{EVALUATION_SEED_BASE}, where the evaluation seeds begin (agents.evaluate.EVALUATION_SEED_BASE)"
        )
    return int(seed)


def resume_seed(seed: int, resumes: int, n_envs: int) -> int:
    """Env seed base of the ``resumes``-th resume: ``seed + resumes·n_envs``, wrapped below 1 000 000 − n_envs."""
    return (int(seed) + int(resumes) * int(n_envs)) % (EVALUATION_SEED_BASE - int(n_envs) + 1)


def make_training_env(
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    n_envs: int,
    seed: int,
    frame_stack: int,
    normalize: Mapping[str, Any] | None,
    vec: str = "dummy",
) -> tuple[Any, Any]:
    """(vec env to train on, its ``VecNormalize`` or None): make_vec_env → VecFrameStack → VecNormalize."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecFrameStack, VecNormalize

    from .evaluate import make_env

    check_training_seed(seed, n_envs)
    if vec not in VEC_KINDS:
        raise ValueError(f"--vec must be one of {list(VEC_KINDS)}, got {vec!r}")
    factory = functools.partial(make_env, env_id, dict(env_kwargs) if env_kwargs else None)
    venv = make_vec_env(
        factory,
        n_envs=n_envs,
        seed=seed,
        vec_env_cls=SubprocVecEnv if vec == "subproc" else DummyVecEnv,
        monitor_kwargs={"info_keywords": ("is_success",)},
    )
    if frame_stack > 1:
        venv = VecFrameStack(venv, n_stack=frame_stack)
    vecnorm = None
    if normalize is not None:
        vecnorm = VecNormalize(venv, training=True, **normalize)
        venv = vecnorm
    return venv, vecnorm


# =========================================================================== evaluation during training
def evaluate_model(
    model: Any,
    algo: str,
    frame_stack: int,
    vecnorm: Any,
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    episodes: int,
    seed: int,
) -> dict[str, Any]:
    """Evaluate the in-memory ``model`` as :func:`agents.evaluate.evaluate` evaluates a saved one.

    The model is served by :class:`agents.evaluate.SB3Policy` with copies of
    ``vecnorm``'s observation statistics (evaluation never updates them) and
    ``frame_stack``, on a fresh env, episodes on the seeds
    ``evaluation_seeds(episodes, seed)``, deterministically.  Returns
    ``{"seeds", "per_episode", "aggregate"}`` (aggregate as in the report).
    """
    from .evaluate import SB3Policy, evaluation_seeds, make_env, run_episode, summarize

    seeds = evaluation_seeds(episodes, seed)
    stats: dict[str, Any] = {}
    if vecnorm is not None and vecnorm.norm_obs:
        stats = {
            "obs_mean": np.array(vecnorm.obs_rms.mean, copy=True),
            "obs_var": np.array(vecnorm.obs_rms.var, copy=True),
            "clip_obs": vecnorm.clip_obs,
            "epsilon": vecnorm.epsilon,
        }
    policy = SB3Policy(model, algo, frame_stack=frame_stack, source="<in-memory>", **stats)
    env = make_env(env_id, env_kwargs)
    try:
        per_episode = [run_episode(env, policy, s).metrics() for s in seeds]
    finally:
        env.close()
    return {"seeds": seeds, "per_episode": per_episode, "aggregate": summarize(per_episode)}


def eval_row(timesteps: int, result: Mapping[str, Any], wall_s: float) -> dict[str, Any]:
    """One ``eval_log`` row (units: s, m) from :func:`evaluate_model`'s result."""
    agg = result["aggregate"]
    return {
        "timesteps": int(timesteps),
        "time": _now(),
        "episodes": len(result["per_episode"]),
        "success_rate": agg["success_rate"]["mean"],
        "mean_return": agg["episode_return"]["mean"],
        "mean_time_to_capture_s": agg["time_to_capture"]["mean"],
        "mean_final_capture_error_m": agg["final_capture_error"]["mean"],
        "collisions": agg["termination_reasons"].get("collision", 0),
        "eval_wall_s": round(wall_s, 2),
    }


# =========================================================================== run directory
def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def env_short_name(env_id: str) -> str:
    """``SpaceCapture-CaseB-v1`` → ``CaseB`` (for run directory names)."""
    name = re.sub(r"-v\d+$", "", re.sub(r"^SpaceCapture-?", "", env_id))
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", name)
    return name or "SpaceCapture"


def default_run_dir(algo: str, env_id: str, seed: int, root: str | os.PathLike = "runs") -> Path:
    """``runs/<algo>-<env short name>-s<seed>-<YYYYmmdd-HHMMSS>`` (a ``-2``, ``-3`` … suffix if taken)."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{algo}-{env_short_name(env_id)}-s{seed}-{stamp}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def git_state(folder: str | os.PathLike | None = None) -> tuple[str | None, bool | None]:
    """(commit of ``git rev-parse HEAD``, whether tracked files differ from it) or (None, None) without git."""
    cwd = Path(folder) if folder is not None else Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None, None
    return (commit or None), bool(dirty)


def run_metadata() -> dict[str, Any]:
    """Versions (package, python, torch, SB3, gymnasium, numpy), git commit, machine and start time."""
    import gymnasium
    import stable_baselines3
    import torch

    import spacecapture_env

    commit, dirty = git_state()
    return {
        "package": "spacecapture",
        "version": spacecapture_env.__version__,
        "git_commit": commit,
        "git_dirty": dirty,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "hostname": platform.node(),
        },
        "start_time": _now(),
    }


def _yaml_text(data: Any) -> str:
    import yaml

    class PlainDumper(yaml.SafeDumper):
        def ignore_aliases(self, data: Any) -> bool:  # no &id001 anchors: the file is read by people too
            return True

    return yaml.dump(data, Dumper=PlainDumper, sort_keys=False, allow_unicode=True)


def _json_text(data: Any) -> str:
    from .evaluate import to_jsonable

    return json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n"


def _model_bytes(model: Any) -> bytes:
    # SB3's save(path) writes the file in place; saving into memory lets atomic_write_bytes rename it whole.
    buffer = io.BytesIO()
    model.save(buffer)
    return buffer.getvalue()


def write_model(model: Any, vecnorm: Any, zip_path: Path, sidecar: Mapping[str, Any]) -> dict[str, str | None]:
    """Write ``<zip>``, ``<zip>_vecnormalize.json`` (if normalizing) and the ``<zip>.json`` sidecar, each atomically.

    The statistics are plain JSON (:mod:`agents.normalization`), never a
    pickle.  Returns the file names written ({"model", "vecnormalize", "sidecar"}).
    """
    from .normalization import normalization_text, stats_paths
    from .sb3_loading import sidecar_paths

    json_path = sidecar_paths(zip_path)[0]
    norm_path, old_pickle = stats_paths(zip_path)
    atomic_write_bytes(zip_path, _model_bytes(model))
    norm_name = None
    if vecnorm is not None:
        atomic_write_text(norm_path, normalization_text(vecnorm))
        norm_name = norm_path.name
    elif norm_path.exists():
        norm_path.unlink()  # a stale one would be applied by the evaluator
    old_pickle.unlink(missing_ok=True)  # an old-format file beside a new model would be refused or misapplied
    atomic_write_text(json_path, _json_text(dict(sidecar)))
    return {"model": zip_path.name, "vecnormalize": norm_name, "sidecar": json_path.name}


def check_bc_options(epochs: Any, batch_size: Any, lr: Any) -> dict[str, Any]:
    """Behaviour cloning settings as config.yml's ``bc`` entry; ``ValueError`` naming the flag and its range."""
    if not _is_int(epochs) or not 1 <= epochs <= MAX_BC_EPOCHS:
        raise ValueError(f"--bc-epochs must be an int in [1, {MAX_BC_EPOCHS}], got {epochs!r}")
    if not _is_int(batch_size) or not 1 <= batch_size <= MAX_BC_BATCH_SIZE:
        raise ValueError(f"--bc-batch-size must be an int in [1, {MAX_BC_BATCH_SIZE}], got {batch_size!r}")
    if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not (math.isfinite(lr) and 0 < lr <= 1):
        raise ValueError(f"--bc-lr must be a finite number in (0, 1], got {lr!r}")
    return {"epochs": int(epochs), "batch_size": int(batch_size), "lr": float(lr)}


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
    vec: str = "dummy"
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

    _check_algo(options.algo)
    if options.timesteps is not None and (not _is_int(options.timesteps) or options.timesteps < 1):
        raise ValueError(f"--timesteps must be an int ≥ 1, got {options.timesteps!r}")
    validate_arguments(options.env_id, "zero", 1, 0, options.env_kwargs)
    make_env(options.env_id, options.env_kwargs).close()  # bad env kwargs fail now, not in a worker
    path = Path(options.hyperparams) if options.hyperparams else default_hyperparams_path(options.algo)
    params = load_hyperparams(path, options.algo, options.env_id)
    overrides = parse_overrides(options.overrides)
    if options.n_envs is not None:
        overrides["n_envs"] = options.n_envs
    params = apply_overrides(params, overrides, options.algo)
    resolved = {**RUN_DEFAULTS, **params}
    timesteps = options.timesteps if options.timesteps is not None else resolved.get("n_timesteps")
    if timesteps is None:
        raise ValueError(f"--timesteps is required: {path.name} sets no n_timesteps for {options.env_id}")
    bc = check_bc_options(options.bc_epochs, options.bc_batch_size, options.bc_lr)
    n_envs = resolved["n_envs"]
    check_training_seed(options.seed, n_envs)
    if options.bc_demos:
        from .bc import demonstration_seeds

        demonstration_seeds(options.bc_demos, options.seed)
    if options.eval_every is not None and (not _is_int(options.eval_every) or options.eval_every < 0):
        raise ValueError(f"--eval-every must be an int ≥ 0 (env steps; 0: none), got {options.eval_every!r}")
    if not _is_int(options.eval_episodes) or not 1 <= options.eval_episodes <= SEED_BLOCK:
        raise ValueError(f"--eval-episodes must be an int in [1, {SEED_BLOCK}], got {options.eval_episodes!r}")
    if not _is_int(options.eval_seed) or options.eval_seed < 0:
        raise ValueError(f"--eval-seed must be an int ≥ 0, got {options.eval_seed!r}")
    if options.checkpoint_every is not None and (not _is_int(options.checkpoint_every) or options.checkpoint_every < 1):
        raise ValueError(f"--checkpoint-every must be an int ≥ 1 (env steps), got {options.checkpoint_every!r}")
    if options.vec not in VEC_KINDS:
        raise ValueError(f"--vec must be one of {list(VEC_KINDS)}, got {options.vec!r}")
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
        "vec": options.vec,
        "device": options.device,
        "torch_threads": int(options.torch_threads),
        "run_dir": str(run_dir),
        "cli_args": options.cli_args or {},
    }


class Run:
    """The files of one run directory and the bookkeeping around a training session."""

    def __init__(self, run_dir: Path, config: dict[str, Any], meta: dict[str, Any], trust_pickle: bool = False) -> None:
        self.dir = Path(run_dir)
        self.config = config
        self.meta = meta
        self.trust_pickle = trust_pickle  # --resume may unpickle old-format checkpoint files
        self.algo: str = config["algo"]
        self.env_id: str = config["env_id"]
        self.env_kwargs: dict[str, Any] | None = config.get("env_kwargs")
        self.frame_stack: int = int(config["hyperparams"]["frame_stack"])
        self.total: int = int(config["total_timesteps"])
        self.eval_rows: list[dict[str, Any]] = []
        self.checkpoints = self.dir / "checkpoints"

    # ---- metadata
    def write_meta(self) -> None:
        atomic_write_text(self.dir / "meta.json", _json_text(self.meta))

    def sidecar(self, model: Any) -> dict[str, Any]:
        return {
            "algo": self.algo,
            "frame_stack": self.frame_stack,
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "timesteps": int(model.num_timesteps),
            "seed": int(self.config["seed"]),
            "vecnormalize": self.config["hyperparams"]["normalize"] is not False,
            "command": self.meta.get("command"),
            "run_dir": str(self.dir),
        }

    # ---- checkpoints
    def save_checkpoint(self, model: Any, vecnorm: Any) -> dict[str, Any]:
        """Write ``checkpoints/step_<N>.*`` then point ``latest.json`` at it; old replay buffers are removed."""
        steps = int(model.num_timesteps)
        stem = f"step_{steps:010d}"
        names = write_model(model, vecnorm, self.checkpoints / f"{stem}.zip", self.sidecar(model))
        replay = None
        # Called from a callback, the buffer lacks the transition of the current step (SB3 stores it after the
        # callback): a resume loses that one transition, nothing else.  Arrays in an .npz, not SB3's pickle.
        if self.algo in OFF_POLICY and getattr(model, "replay_buffer", None) is not None:
            from .safe_load import replay_buffer_bytes

            replay = f"{stem}_replay_buffer.npz"
            atomic_write_bytes(self.checkpoints / replay, replay_buffer_bytes(model.replay_buffer))
        pointer = {"timesteps": steps, **names, "replay_buffer": replay, "time": _now()}
        atomic_write_text(self.checkpoints / "latest.json", _json_text(pointer))
        # Only the latest replay buffer is kept (SAC/TD3 buffers reach ~100 MB); models are small and all kept.
        for old in self.checkpoints.glob("step_*_replay_buffer.*"):
            if old.name != replay:
                old.unlink(missing_ok=True)
        return pointer

    def latest_checkpoint(self) -> dict[str, Any]:
        return read_latest_checkpoint(self.dir)

    # ---- evaluation log
    def load_eval_log(self, up_to: int | None = None) -> None:
        path = self.dir / "eval_log.json"
        rows: list[dict[str, Any]] = []
        if path.is_file():
            rows = list(json.loads(path.read_text(encoding="utf-8")).get("rows", []))
        if up_to is not None:
            rows = [r for r in rows if r["timesteps"] <= up_to]
        self.eval_rows = rows

    def write_eval_log(self) -> None:
        lines = [",".join(EVAL_LOG_COLUMNS)]
        for row in self.eval_rows:
            lines.append(",".join(_csv_cell(row.get(c)) for c in EVAL_LOG_COLUMNS))
        atomic_write_text(self.dir / "eval_log.csv", "\n".join(lines) + "\n")
        from .evaluate import evaluation_seeds

        doc = {
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "deterministic": True,
            "eval_seed_block": self.config["eval_seed"],
            "seeds": evaluation_seeds(self.config["eval_episodes"], self.config["eval_seed"]),
            "units": {"mean_time_to_capture_s": "s", "mean_final_capture_error_m": "m", "eval_wall_s": "s"},
            "rows": self.eval_rows,
        }
        atomic_write_text(self.dir / "eval_log.json", _json_text(doc))

    def evaluate(self, model: Any, vecnorm: Any) -> dict[str, Any]:
        """Evaluate ``model`` now and write the row to the log, *before* the checkpoint of the same step.

        Written in that order, a kill can lose neither: a row whose checkpoint
        was never written is dropped at the resume and computed again.
        """
        start = time.perf_counter()
        result = evaluate_model(
            model,
            self.algo,
            self.frame_stack,
            vecnorm,
            self.env_id,
            self.env_kwargs,
            self.config["eval_episodes"],
            self.config["eval_seed"],
        )
        row = eval_row(model.num_timesteps, result, time.perf_counter() - start)
        row["aggregate"] = result["aggregate"]
        self.eval_rows.append(row)
        self.write_eval_log()
        return row


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


# =========================================================================== the training loop
def _run_callback(run: Run, vecnorm: Any, progress: bool) -> Any:
    """One SB3 callback: checkpoints, periodic evaluation and the tqdm bar, in that order at a step."""
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__(verbose=0)
            self.bar: Any = None
            self.shown = 0
            self.next_checkpoint = 0
            self.next_eval = 0

        @staticmethod
        def _next(now: int, every: int) -> int:
            return (now // every + 1) * every

        def _on_training_start(self) -> None:
            now = int(self.model.num_timesteps)
            self.next_checkpoint = self._next(now, run.config["checkpoint_every"])
            every = run.config["eval_every"]
            self.next_eval = self._next(now, every) if every else math.inf
            self.shown = now
            if progress and sys.stderr.isatty():
                from tqdm import tqdm

                self.bar = tqdm(
                    total=run.total,
                    initial=now,
                    unit="step",
                    unit_scale=True,
                    dynamic_ncols=True,
                    desc=f"{run.algo} {env_short_name(run.env_id)}",
                )
                if run.eval_rows:
                    self._postfix(run.eval_rows[-1])

        def _postfix(self, row: Mapping[str, Any]) -> None:
            if self.bar is not None:
                self.bar.set_postfix_str(f"eval success {100 * row['success_rate']:.0f}% @ {row['timesteps']}")

        def _on_step(self) -> bool:
            now = int(self.model.num_timesteps)
            if self.bar is not None:
                self.bar.update(now - self.shown)
            self.shown = now
            if now >= run.total:
                # The last rollout's update is still to come: the final checkpoint and evaluation follow learn().
                return True
            # The evaluation first: its row is on disk before the checkpoint that would skip past it.
            if now >= self.next_eval and now <= run.config.get("eval_after", 0):
                self.next_eval = self._next(now, run.config["eval_every"])  # no update yet: nothing new to score
            if now >= self.next_eval:
                row = run.evaluate(self.model, vecnorm)
                _report_eval(row, self.bar)
                self.logger.record("eval/success_rate", row["success_rate"])
                self.logger.record("eval/mean_return", row["mean_return"])
                if row["mean_time_to_capture_s"] is not None:
                    self.logger.record("eval/mean_time_to_capture_s", row["mean_time_to_capture_s"])
                self.logger.dump(now)
                self._postfix(row)
                self.next_eval = self._next(now, run.config["eval_every"])
            if now >= self.next_checkpoint:
                run.save_checkpoint(self.model, vecnorm)
                self.next_checkpoint = self._next(now, run.config["checkpoint_every"])
            return True

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()
                self.bar = None

    return RunCallback()


def _report_eval(row: Mapping[str, Any], bar: Any = None) -> None:
    ttc = row["mean_time_to_capture_s"]
    text = (
        f"[{row['timesteps']} steps] eval: success {100 * row['success_rate']:.0f}% of {row['episodes']}, "
        f"return {row['mean_return']:.2f}, time to capture {'–' if ttc is None else f'{ttc:.1f} s'}, "
        f"collisions {row['collisions']}"
    )
    if bar is not None:
        bar.write(text)
    else:
        print(text, flush=True)


def _learn(run: Run, model: Any, vecnorm: Any, fresh: bool, progress: bool) -> None:
    """Train to ``run.total`` steps, then write the final model, a last checkpoint and evaluation, and meta.json."""
    remaining = run.total - int(model.num_timesteps)
    session = {"start_time": _now(), "start_timesteps": int(model.num_timesteps)}
    start = time.perf_counter()
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=_run_callback(run, vecnorm, progress),
                tb_log_name=run.algo,
                reset_num_timesteps=fresh,
                progress_bar=False,
            )
    except KeyboardInterrupt:
        # Keep what was learned: a checkpoint at the interrupted step (--resume continues from it).
        run.save_checkpoint(model, vecnorm)
        session.update(_session_end(model, start, session, completed=False))
        run.meta.setdefault("sessions", []).append(session)
        run.write_meta()
        raise
    steps = int(model.num_timesteps)
    _evaluate_if_due(run, model, vecnorm, final=True)  # before the checkpoint, as in the callback
    write_model(model, vecnorm, run.dir / "model.zip", run.sidecar(model))
    run.save_checkpoint(model, vecnorm)
    session.update(_session_end(model, start, session, completed=True))
    run.meta.setdefault("sessions", []).append(session)
    run.meta.update(
        {
            "end_time": session["end_time"],
            "completed": True,
            "final_timesteps": steps,
            "fps": session["fps"],
        }
    )
    if run.eval_rows:
        run.meta["final_eval"] = {k: v for k, v in run.eval_rows[-1].items() if k != "aggregate"}
    run.write_meta()


def _evaluate_if_due(run: Run, model: Any, vecnorm: Any, final: bool = False) -> None:
    """Evaluate at the model's step unless the log has it: at the end, or at an eval step a resume starts on."""
    every = run.config["eval_every"]
    steps = int(model.num_timesteps)
    if not every or any(row["timesteps"] == steps for row in run.eval_rows):
        return
    if final or (steps % every == 0 and steps > run.config.get("eval_after", 0)):
        _report_eval(run.evaluate(model, vecnorm))


def _session_end(model: Any, start: float, session: Mapping[str, Any], completed: bool) -> dict[str, Any]:
    wall = time.perf_counter() - start
    done = int(model.num_timesteps) - int(session["start_timesteps"])
    return {
        "end_time": _now(),
        "end_timesteps": int(model.num_timesteps),
        "wall_time_s": round(wall, 2),
        # Env steps per second of this session, evaluations and checkpoints included.
        "fps": round(done / wall, 1) if wall > 0 else None,
        "completed": completed,
    }


def _tensorboard_dir(run_dir: Path) -> str | None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        warnings.warn(
            'tensorboard is not installed (pip install tensorboard, or pip install -e ".[train]" in the checkout): '
            "training continues without TensorBoard logs",
            stacklevel=2,
        )
        return None
    return str(run_dir / "tb")


def _behaviour_cloning(run: Run, model: Any, vecnorm: Any, config: Mapping[str, Any]) -> None:
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    from .bc import collect_demonstrations, pretrain

    bc = config["bc"]
    episodes = config["bc_demos"]
    print(f"behaviour cloning: {episodes} cpc expert episodes on {run.env_id} ...", flush=True)
    start = time.perf_counter()
    obs, actions, stats = collect_demonstrations(
        run.env_id, episodes, config["seed"], run.frame_stack, env_kwargs=run.env_kwargs
    )
    collect_s = time.perf_counter() - start
    if vecnorm is not None and vecnorm.norm_obs:
        # The policy is cloned in the normalized space: fit the statistics on the demonstrations first.
        # Their count (N samples) makes RL's later updates move them only gradually.
        rms = RunningMeanStd(shape=vecnorm.obs_rms.mean.shape)
        rms.update(obs.astype(np.float64))
        vecnorm.obs_rms = rms
        inputs = vecnorm.normalize_obs(obs)
    else:
        inputs = obs
    losses = pretrain(model, inputs, actions, bc["epochs"], bc["batch_size"], bc["lr"])
    print(
        f"behaviour cloning: {stats['steps']} samples, expert success {100 * stats['success_rate']:.0f}%, "
        f"loss {losses[0]:.4f} → {losses[-1]:.4f} over {len(losses)} epochs ({time.perf_counter() - start:.0f} s)",
        flush=True,
    )
    run.meta.update(
        {
            "bc_demos": episodes,
            "bc_demo_success_rate": stats["success_rate"],
            "bc_final_loss": losses[-1],
            "bc": {
                "samples": stats["steps"],
                "seeds": stats["seeds"],
                "demo_mean_return": stats["mean_return"],
                "demo_mean_time_to_capture_s": stats["mean_time_to_capture"],
                "losses": losses,
                "epochs": bc["epochs"],
                "batch_size": bc["batch_size"],
                "lr": bc["lr"],
                "collect_wall_s": round(collect_s, 1),
            },
        }
    )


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


def _training_objects(hp: Mapping[str, Any], algo: str, action_dim: int) -> dict[str, Any]:
    """The run's own SB3 objects that a checkpoint stores pickled (rebuilt here, never unpickled)."""
    kwargs = model_kwargs(hp, algo, action_dim)
    keys = ("learning_rate", "clip_range", "clip_range_vf", "train_freq", "action_noise")
    return {key: kwargs[key] for key in keys if key in kwargs}


def _train_session(run: Run, fresh: bool, progress: bool) -> Path:
    import torch

    config = run.config
    hp = config["hyperparams"]
    torch.set_num_threads(config["torch_threads"])
    resumes = len(run.meta.get("resumes", []))
    seed = config["seed"] if fresh else resume_seed(config["seed"], resumes, hp["n_envs"])
    norm = normalize_kwargs(hp["normalize"], hp.get("gamma", 0.99))
    venv, vecnorm = make_training_env(
        run.env_id, run.env_kwargs, hp["n_envs"], seed, run.frame_stack, norm, config["vec"]
    )
    try:
        cls = _algo_class(run.algo)
        tb = _tensorboard_dir(run.dir)
        if fresh:
            kwargs = model_kwargs(hp, run.algo, int(np.prod(venv.action_space.shape)))
            model = cls(hp["policy"], venv, seed=seed, device=config["device"], tensorboard_log=tb, verbose=0, **kwargs)
            if config["bc_demos"]:
                _behaviour_cloning(run, model, vecnorm, config)
                run.write_meta()
            if config["eval_every"] and (config["bc_demos"] or not config.get("eval_after", 0)):
                _report_eval(run.evaluate(model, vecnorm))  # before checkpoint 0, as at every step
            run.save_checkpoint(model, vecnorm)
        else:
            from .run_folder import load_newest_sound_checkpoint

            training = _training_objects(hp, run.algo, int(np.prod(venv.action_space.shape)))
            model, venv, used, skipped = load_newest_sound_checkpoint(
                run.dir,
                run.algo,
                venv,
                vecnorm,
                config["device"],
                training,
                run.trust_pickle,
                replay_buffer=run.algo in OFF_POLICY,
                tensorboard_log=tb,
            )
            vecnorm = venv if vecnorm is not None else None
            run.meta["resumes"][-1].update({"from_timesteps": used["timesteps"], "skipped_checkpoints": skipped})
            run.write_meta()
            model.set_random_seed(seed)
            run.load_eval_log(up_to=int(model.num_timesteps))
            run.write_eval_log()
            print(f"resuming {run.dir} at {model.num_timesteps} of {run.total} steps", flush=True)
            _evaluate_if_due(run, model, vecnorm)  # an evaluation point a kill prevented (older runs)
        _learn(run, model, vecnorm, fresh=fresh, progress=progress)
    finally:
        venv.close()
    return run.dir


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


def _refuse_pickles(checkpoint: Mapping[str, Any]) -> None:
    """``PickleRefusedError`` if ``checkpoint`` keeps statistics or a replay buffer in the old pickled formats."""
    from .safe_load import TRUST_HINT, PickleRefusedError

    files = (checkpoint["vecnormalize_path"], checkpoint["replay_buffer_path"])
    pickled = [p for p in files if p and p.endswith(".pkl")]
    if pickled:
        raise PickleRefusedError(
            f"checkpoint {checkpoint['stem']} keeps {', '.join(Path(p).name for p in pickled)} as pickles (an older "
            f"version's format), which can run code when loaded; refused, {TRUST_HINT}"
        )


def resume(
    run_dir: str | os.PathLike,
    progress: bool = True,
    command: Sequence[str] | None = None,
    trust_pickle: bool = False,
) -> Path:
    """Continue the run in ``run_dir`` from its newest sound checkpoint to its total timesteps; returns the run dir.

    Holds the folder's lock throughout (a second resume gets
    :class:`~agents.run_folder.RunLockedError`); a run without a sound
    checkpoint starts over from step 0 with its ``config.yml``.
    ``trust_pickle`` allows old pickled statistics and replay buffers.
    """
    folder = Path(run_dir)
    prepare_resume(folder)
    with RunLock(folder):
        config, meta = _read_run(folder)  # read under the lock, so no other writer's update is lost
        sweep_temp_files(folder)
        normalizes = config["hyperparams"]["normalize"] is not False
        sound, damaged = sound_checkpoints(folder, normalizes, first_only=True)
        if sound and not trust_pickle:
            _refuse_pickles(sound[0])  # before anything is written: a refused resume leaves no trace
        command = [str(c) for c in (command or sys.argv)]
        previous = (folder / "command.txt").read_text(encoding="utf-8") if (folder / "command.txt").is_file() else ""
        atomic_write_text(folder / "command.txt", previous + shlex.join(command) + "\n")
        meta["completed"] = False
        if not sound:
            if not restartable(folder, normalizes):
                raise ValueError(f"--resume {str(folder)!r}: no sound checkpoint ({'; '.join(damaged)})")
            print(f"note: {folder} has no sound checkpoint (a run stopped early): starting it over", flush=True)
            clear_for_restart(folder, keep=("config.yml", "command.txt", "meta.json"))
            meta.setdefault("restarts", []).append({"time": _now(), "command": command, "damaged": damaged})
            run = Run(folder, config, meta)
            run.write_meta()
            return _train_session(run, fresh=True, progress=progress)
        meta.setdefault("resumes", []).append(
            {"time": _now(), "from_timesteps": sound[0]["timesteps"], "command": command, "git_commit": git_state()[0]}
        )
        run = Run(folder, config, meta, trust_pickle=trust_pickle)
        run.write_meta()
        return _train_session(run, fresh=False, progress=progress)


# =========================================================================== command line
RUN_OPTIONS = (
    "algo", "env", "timesteps", "seed", "n_envs", "hyperparams", "overrides", "run_dir", "eval_every",
    "eval_episodes", "eval_seed", "checkpoint_every", "bc_demos", "bc_epochs", "bc_batch_size", "bc_lr", "vec",
    "env_kwargs", "device", "torch_threads",
)  # fmt: skip


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture train`` (run-defining ones default to None so --resume can refuse them)."""
    from .cli import _json_object, _non_negative_int, _positive_float, _positive_int

    parser.add_argument("--algo", choices=ALGOS, default=None, help="algorithm (required unless --resume)")
    parser.add_argument("--env", default=None, help=f"gymnasium env id (default: {DEFAULT_ENV})")
    parser.add_argument(
        "--timesteps",
        metavar="N",
        type=_positive_int,
        default=None,
        help="env steps in all (default: the hyper-parameter file's n_timesteps)",
    )
    parser.add_argument(
        "--seed",
        metavar="S",
        type=_non_negative_int,
        default=None,
        help=f"training seed (default: 0): env seeds SEED + rank < {EVALUATION_SEED_BASE}; with --bc-demos SEED ≤ 999",
    )
    parser.add_argument(
        "--n-envs", metavar="K", type=_positive_int, default=None, help="parallel envs (default: the YAML's n_envs)"
    )
    parser.add_argument(
        "--hyperparams",
        metavar="FILE",
        default=None,
        help="hyper-parameter YAML (default: agents/hyperparams/ALGO.yml)",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        metavar="KEY=VALUE",
        nargs="+",
        action="extend",
        default=None,
        help="override hyper-parameters, VALUE parsed as YAML; dotted keys reach into dicts "
        "(e.g. --set learning_rate=1.0e-4 policy_kwargs.net_arch=[64,64])",
    )
    parser.add_argument(
        "--run-dir", metavar="DIR", default=None, help="run directory (default: runs/ALGO-ENV-sSEED-TIMESTAMP)"
    )
    parser.add_argument(
        "--resume", metavar="RUN_DIR", default=None, help="continue RUN_DIR from its latest checkpoint (its settings)"
    )
    parser.add_argument(
        "--eval-every",
        metavar="STEPS",
        type=_non_negative_int,
        default=None,
        help="evaluate every STEPS env steps, deterministically, on fixed evaluation seeds (default: 10%% of the "
        "run; 0: never)",
    )
    parser.add_argument(
        "--eval-episodes",
        metavar="E",
        type=_positive_int,
        default=None,
        help=f"episodes per evaluation (default: {DEFAULT_EVAL_EPISODES})",
    )
    parser.add_argument(
        "--eval-seed",
        metavar="B",
        type=_non_negative_int,
        default=None,
        help=f"evaluation seed block, as in 'spacecapture evaluate --seed' (default: {DEFAULT_EVAL_SEED}; the "
        "benchmark reports block 0)",
    )
    parser.add_argument(
        "--checkpoint-every",
        metavar="STEPS",
        type=_positive_int,
        default=None,
        help="checkpoint every STEPS env steps (default: 10%% of the run)",
    )
    parser.add_argument(
        "--bc-demos",
        metavar="EPISODES",
        type=_non_negative_int,
        nargs="?",
        const=DEFAULT_BC_DEMOS,
        default=None,
        help=f"behaviour cloning warm start from EPISODES cpc expert episodes (bare flag: {DEFAULT_BC_DEMOS}; "
        "default: none)",
    )
    parser.add_argument(
        "--bc-epochs", metavar="N", type=_positive_int, default=None,
        help=f"behaviour cloning: epochs over the demonstrations (default: {DEFAULT_BC_EPOCHS})",
    )  # fmt: skip
    parser.add_argument(
        "--bc-batch-size", metavar="B", type=_positive_int, default=None,
        help=f"behaviour cloning: minibatch size (default: {DEFAULT_BC_BATCH_SIZE})",
    )  # fmt: skip
    parser.add_argument(
        "--bc-lr", metavar="LR", type=_positive_float, default=None,
        help=f"behaviour cloning: Adam learning rate (default: {DEFAULT_BC_LR:g})",
    )  # fmt: skip
    parser.add_argument("--vec", choices=VEC_KINDS, default=None, help="vectorized env class (default: dummy)")
    parser.add_argument(
        "--env-kwargs",
        type=_json_object,
        default=None,
        metavar="JSON",
        help="keyword arguments for gym.make as a JSON object, e.g. '{\"time_limit_s\": 60}' (training and "
        "evaluation envs)",
    )
    parser.add_argument("--device", metavar="DEV", default=None, help="torch device (default: cpu)")
    parser.add_argument(
        "--torch-threads",
        metavar="T",
        type=_positive_int,
        default=None,
        help="torch intra-op threads (default: 1; small MLPs gain little from more)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="with --resume: allow checkpoint files in the old pickled formats (*_vecnormalize.pkl, "
        "*_replay_buffer.pkl, models with pickled fields); unpickling can run code, so only for runs you made",
    )


def options_from_args(args: argparse.Namespace) -> TrainOptions:
    """:class:`TrainOptions` from parsed ``spacecapture train`` arguments (defaults filled in)."""
    if args.algo is None:
        raise ValueError("--algo is required (or --resume RUN_DIR)")
    cli_args = {k: v for k, v in vars(args).items() if k not in ("run",) and not callable(v)}

    def pick(value: Any, default: Any) -> Any:
        return default if value is None else value

    return TrainOptions(
        algo=args.algo,
        timesteps=args.timesteps,
        env_id=pick(args.env, DEFAULT_ENV),
        seed=pick(args.seed, 0),
        n_envs=args.n_envs,
        hyperparams=args.hyperparams,
        overrides=list(args.overrides or []),
        run_dir=args.run_dir,
        eval_every=args.eval_every,
        eval_episodes=pick(args.eval_episodes, DEFAULT_EVAL_EPISODES),
        eval_seed=pick(args.eval_seed, DEFAULT_EVAL_SEED),
        checkpoint_every=args.checkpoint_every,
        bc_demos=pick(args.bc_demos, 0),
        bc_epochs=pick(args.bc_epochs, DEFAULT_BC_EPOCHS),
        bc_batch_size=pick(args.bc_batch_size, DEFAULT_BC_BATCH_SIZE),
        bc_lr=pick(args.bc_lr, DEFAULT_BC_LR),
        vec=pick(args.vec, "dummy"),
        env_kwargs=args.env_kwargs,
        device=pick(args.device, "cpu"),
        torch_threads=pick(args.torch_threads, 1),
        progress=not args.no_progress,
        command=list(getattr(args, "argv", None) or sys.argv),
        cli_args=cli_args,
    )


TRAIN_MODULES = ("yaml", "torch", "stable_baselines3")  # (import name): what the train extra brings


def _missing_train_modules() -> list[str]:
    """The train extra's modules that cannot be imported (checked before anything is validated or written)."""
    import importlib.util

    def missing(name: str) -> bool:
        try:
            return importlib.util.find_spec(name) is None
        except (ImportError, ValueError):  # a module set to None in sys.modules, or a broken parent package
            return True

    return [name for name in TRAIN_MODULES if missing(name)]


def run_train_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``spacecapture train``: start a run (or ``--resume`` one); bad options are usage errors (status 2)."""
    command = list(getattr(args, "argv", None) or sys.argv)
    missing = _missing_train_modules()
    if missing:
        from .run_checks import TRAIN_INSTALL_HINT

        parser.error(f"spacecapture train needs {', '.join(missing)}, which is not installed: {TRAIN_INSTALL_HINT}")
    try:
        if args.resume is not None:
            given = [
                "--set" if name == "overrides" else f"--{name.replace('_', '-')}"
                for name in RUN_OPTIONS
                if getattr(args, name) is not None
            ]
            if given:
                raise ValueError(f"--resume takes its settings from RUN_DIR/config.yml; drop {', '.join(given)}")
            prepare_resume(args.resume)
        else:
            options = options_from_args(args)
            prepare_training(options)  # validate everything before anything is written
    except ValueError as exc:
        parser.error(str(exc))
    if args.trust_pickle and args.resume is None:
        parser.error("--trust-pickle only applies to --resume (a new run writes no pickles)")
    try:
        if args.resume is not None:
            run_dir = resume(
                args.resume, progress=not args.no_progress, command=command, trust_pickle=args.trust_pickle
            )
        else:
            run_dir = train(options)
    except ValueError as exc:  # a refusal (lock, pickle) or a failure with its cause named: no traceback
        parser.error(str(exc))
    except KeyboardInterrupt as exc:
        print("\ninterrupted: the last checkpoint is kept; continue with --resume", file=sys.stderr)
        return EXIT_SIGNAL_BASE + getattr(exc, "signum", signal.SIGINT)
    print(f"done: {run_dir / 'model.zip'} (spacecapture evaluate --policy {run_dir / 'model.zip'})")
    return 0


__all__ = [
    "ALGOS",
    "TrainOptions",
    "add_train_arguments",
    "apply_overrides",
    "check_training_seed",
    "default_hyperparams_path",
    "evaluate_model",
    "load_hyperparams",
    "make_training_env",
    "model_kwargs",
    "parse_overrides",
    "prepare_training",
    "read_latest_checkpoint",
    "resume",
    "run_train_command",
    "train",
    "validate_hyperparams",
    "write_model",
]
