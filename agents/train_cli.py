"""``spacecapture train``'s command line: one job, its options and the command that runs them.

:func:`add_train_arguments` (the options), :func:`options_from_args` (parsed
arguments → :class:`~agents.train.TrainOptions`) and :func:`run_train_command`
(validate everything, then :func:`~agents.train.train` or
:func:`~agents.train.resume`; bad options are usage errors, status 2).
:mod:`agents.cli` registers these; argument types come from :mod:`agents.arg_types`.
"""

from __future__ import annotations

import argparse
import signal
import sys
from typing import Any

from .arg_types import json_object, non_negative_int, positive_float, positive_int
from .dagger import DEFAULT_DAGGER_BETA, DEFAULT_DAGGER_EPISODES
from .eval_seeds import EVALUATION_SEED_BASE
from .hyperparam_schema import ALGOS
from .train import (
    DEFAULT_BC_BATCH_SIZE,
    DEFAULT_BC_DEMOS,
    DEFAULT_BC_EPOCHS,
    DEFAULT_BC_LR,
    DEFAULT_ENV,
    DEFAULT_EVAL_EPISODES,
    DEFAULT_EVAL_SEED,
    TrainOptions,
    prepare_resume,
    prepare_training,
    resume,
    train,
)
from .training_env import VEC_KINDS

EXIT_SIGNAL_BASE = 128  # shell convention: exit status 128 + signal number (130 for Ctrl-C, 143 for SIGTERM)
RUN_OPTIONS = (
    "algo", "env", "timesteps", "seed", "n_envs", "hyperparams", "overrides", "run_dir", "eval_every",
    "eval_episodes", "eval_seed", "checkpoint_every", "bc_demos", "bc_epochs", "bc_batch_size", "bc_lr",
    "dagger_rounds", "dagger_episodes", "dagger_beta", "vec", "env_kwargs", "device", "torch_threads",
    "curriculum", "physics_threads",
)  # fmt: skip


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture train`` (run-defining ones default to None so --resume can refuse them)."""
    parser.add_argument("--algo", choices=ALGOS, default=None, help="algorithm (required unless --resume)")
    parser.add_argument("--env", default=None, help=f"gymnasium env id (default: {DEFAULT_ENV})")
    parser.add_argument(
        "--timesteps",
        metavar="N",
        type=positive_int,
        default=None,
        help="env steps in all (default: the hyper-parameter file's n_timesteps); with --resume: the run's new "
        "total, above its checkpoint's steps (a finished run goes on)",
    )
    parser.add_argument(
        "--seed",
        metavar="S",
        type=non_negative_int,
        default=None,
        help=f"training seed (default: 0): env seeds SEED + rank < {EVALUATION_SEED_BASE}; with --bc-demos SEED ≤ 999",
    )
    parser.add_argument(
        "--n-envs", metavar="K", type=positive_int, default=None, help="parallel envs (default: the YAML's n_envs)"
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
        type=non_negative_int,
        default=None,
        help="evaluate every STEPS env steps, deterministically, on fixed evaluation seeds (default: 10%% of the "
        "run; 0: never)",
    )
    parser.add_argument(
        "--eval-episodes",
        metavar="E",
        type=positive_int,
        default=None,
        help=f"episodes per evaluation (default: {DEFAULT_EVAL_EPISODES})",
    )
    parser.add_argument(
        "--eval-seed",
        metavar="B",
        type=non_negative_int,
        default=None,
        help=f"evaluation seed block, as in 'spacecapture evaluate --seed' (default: {DEFAULT_EVAL_SEED}; the "
        "benchmark reports block 0)",
    )
    parser.add_argument(
        "--checkpoint-every",
        metavar="STEPS",
        type=positive_int,
        default=None,
        help="checkpoint every STEPS env steps (default: 10%% of the run)",
    )
    parser.add_argument(
        "--bc-demos",
        metavar="EPISODES",
        type=non_negative_int,
        nargs="?",
        const=DEFAULT_BC_DEMOS,
        default=None,
        help=f"behaviour cloning warm start from EPISODES cpc expert episodes (bare flag: {DEFAULT_BC_DEMOS}; "
        "default: none)",
    )
    parser.add_argument(
        "--bc-epochs", metavar="N", type=positive_int, default=None,
        help=f"behaviour cloning: epochs over the demonstrations (default: {DEFAULT_BC_EPOCHS})",
    )  # fmt: skip
    parser.add_argument(
        "--bc-batch-size", metavar="B", type=positive_int, default=None,
        help=f"behaviour cloning: minibatch size (default: {DEFAULT_BC_BATCH_SIZE})",
    )  # fmt: skip
    parser.add_argument(
        "--bc-lr", metavar="LR", type=positive_float, default=None,
        help=f"behaviour cloning: Adam learning rate (default: {DEFAULT_BC_LR:g})",
    )  # fmt: skip
    parser.add_argument(
        "--dagger-rounds", metavar="R", type=positive_int, default=None,
        help="DAgger after behaviour cloning (needs --bc-demos): R rounds of learner-driven episodes labelled by "
        "a shadowing cpc, each followed by a refit on all data (default: none)",
    )  # fmt: skip
    parser.add_argument(
        "--dagger-episodes", metavar="K", type=positive_int, default=None,
        help=f"DAgger: episodes per round (default: {DEFAULT_DAGGER_EPISODES}; rounds × K ≤ 500)",
    )  # fmt: skip
    parser.add_argument(
        "--dagger-beta", metavar="B", type=float, default=None,
        help=f"DAgger: round i executes cpc's action with probability B^i, in [0, 1] (default: {DEFAULT_DAGGER_BETA})",
    )  # fmt: skip
    parser.add_argument("--vec", choices=VEC_KINDS, default=None, help="vectorized env class (default: dummy)")
    parser.add_argument(
        "--physics-threads",
        metavar="T",
        type=positive_int,
        default=None,
        help="with --vec native: step its physics in T threads (default: 1); the same episodes, faster where a "
        "core is free (a 2-core machine training one run)",
    )
    parser.add_argument(
        "--curriculum", action="store_true", default=None,
        help="train under spacecapture_env.curriculum's tolerance curriculum (0.10 m with no speed test, then "
        "tighter on measured success, to the strict test), one schedule shared by the training envs (needs --vec "
        "dummy); HER's relabelled rewards use the stage in force; evaluations always use the env's own test",
    )  # fmt: skip
    parser.add_argument(
        "--env-kwargs",
        type=json_object,
        default=None,
        metavar="JSON",
        help="keyword arguments for gym.make as a JSON object, e.g. '{\"time_limit_s\": 60}' (training and "
        "evaluation envs)",
    )
    parser.add_argument("--device", metavar="DEV", default=None, help="torch device (default: cpu)")
    parser.add_argument(
        "--torch-threads",
        metavar="T",
        type=positive_int,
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
        dagger_rounds=pick(args.dagger_rounds, 0),
        dagger_episodes=args.dagger_episodes,
        dagger_beta=args.dagger_beta,
        vec=pick(args.vec, "dummy"),
        physics_threads=pick(args.physics_threads, 1),
        curriculum=bool(args.curriculum),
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
                if getattr(args, name) is not None and name != "timesteps"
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
                args.resume, progress=not args.no_progress, command=command, trust_pickle=args.trust_pickle,
                total_timesteps=args.timesteps,
            )  # fmt: skip
        else:
            run_dir = train(options)
    except ValueError as exc:  # a refusal (lock, pickle) or a failure with its cause named: no traceback
        parser.error(str(exc))
    except KeyboardInterrupt as exc:
        print("\ninterrupted: the last checkpoint is kept; continue with --resume", file=sys.stderr)
        return EXIT_SIGNAL_BASE + getattr(exc, "signum", signal.SIGINT)
    print(f"done: {run_dir / 'model.zip'} (spacecapture evaluate --policy {run_dir / 'model.zip'})")
    return 0


__all__ = ["RUN_OPTIONS", "TRAIN_MODULES", "add_train_arguments", "options_from_args", "run_train_command"]
