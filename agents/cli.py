"""The ``spacecapture`` command line (console script ``spacecapture = "agents.cli:main"``).

    spacecapture evaluate --policy cpc --env SpaceCapture-Paper-v1 --episodes 20 --seed 0 \\
        [--json out.json] [--plot DIR] [--video FILE.gif|FILE.mp4] [--env-kwargs JSON] [--no-progress]
        [--allow-env-mismatch] [--torch-threads T]

Output paths are checked writable before the first episode (:mod:`agents.run_checks`).

Also ``python -m agents.cli ...``.  Subcommands live in :data:`SUBCOMMANDS`:
each is a (help, add-arguments function, run function) triple, so another
one (``train``, ``benchmark``) is added by writing its two functions and one
entry.  A run function gets the parsed arguments and the parser (for
``parser.error``) and returns the exit status.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .arg_types import json_object, non_negative_int, positive_float, positive_int

DEFAULT_ENV = "SpaceCapture-Paper-v1"
DEFAULT_BENCHMARK_OUT = "runs/benchmark"  # untracked (runs/ is git-ignored): never over the shipped results/
VIDEO_MAX_FRAMES = 300  # default cap on animation frames: the frame stride is chosen to stay under it
VIDEO_SIZE = 400  # px, square frames of the animation
EXIT_SIGNAL_BASE = 128  # shell convention: exit status 128 + signal number (130 for Ctrl-C, 143 for SIGTERM)


# --------------------------------------------------------------------------- evaluate
def add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture evaluate``."""
    from .evaluate import EVALUATION_SEED_BASE, SEED_BLOCK, scripted_policy_names
    from .run_checks import DEFAULT_EVAL_TORCH_THREADS

    parser.add_argument(
        "--policy",
        default="cpc",
        help=f"scripted policy ({', '.join(scripted_policy_names())}) or the path of a saved SB3 model .zip "
        "(default: %(default)s)",
    )
    parser.add_argument("--env", default=DEFAULT_ENV, help="gymnasium env id (default: %(default)s)")
    parser.add_argument(
        "--episodes", type=positive_int, default=20, help=f"episodes, 1–{SEED_BLOCK} (default: %(default)s)"
    )
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=0,
        help=f"evaluation seed block: episode i uses env seed {EVALUATION_SEED_BASE} + {SEED_BLOCK}·SEED + i "
        "(default: %(default)s)",
    )
    parser.add_argument("--json", metavar="FILE", default=None, help="write the full report (per episode too) as JSON")
    parser.add_argument(
        "--plot", metavar="DIR", default=None, help="record episode 0 of the evaluation, write fig6/fig7/fig8.png here"
    )
    parser.add_argument(
        "--video",
        metavar="FILE",
        default=None,
        help="film episode 0 of the evaluation and write it as FILE.gif or FILE.mp4 (MP4 needs imageio-ffmpeg)",
    )
    parser.add_argument(
        "--video-fps", type=positive_float, default=20.0, help="animation frame rate, frames/s (default: %(default)s)"
    )
    parser.add_argument(
        "--video-stride",
        type=positive_int,
        default=None,
        help=f"keep every N-th decision as a frame (default: enough to stay under {VIDEO_MAX_FRAMES} frames)",
    )
    parser.add_argument(
        "--env-kwargs",
        type=json_object,
        default=None,
        metavar="JSON",
        help="keyword arguments for gym.make as a JSON object, e.g. '{\"time_limit_s\": 60}' "
        "(time_limit_s sets the episode length; max_episode_steps allowed)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_vec_envs_argument(parser)
    parser.add_argument(
        "--physics-threads",
        metavar="T",
        type=positive_int,
        default=1,
        help="with --vec-envs > 1: the native vector env's physics in T threads (default: %(default)s); the "
        "same numbers, faster where a core is free",
    )
    parser.add_argument(
        "--allow-env-mismatch",
        action="store_true",
        help="score a saved model on another env id than the one its sidecar names (e.g. a -v0 model on -v1)",
    )
    parser.add_argument(
        "--torch-threads",
        metavar="T",
        type=positive_int,
        default=DEFAULT_EVAL_TORCH_THREADS,
        help="torch intra-op threads for a saved model (default: %(default)s; one small forward pass per decision "
        "gains nothing from more)",
    )
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="allow a model whose loading unpickles objects (an unknown algorithm or policy class, an old "
        "*_vecnormalize.pkl): unpickling can run code, so only for files you made or trust",
    )


def add_vec_envs_argument(parser: argparse.ArgumentParser) -> None:
    """``--vec-envs N``: a scripted policy's episodes N at a time on the native vector env (same numbers)."""
    from .vector_rollout import DEFAULT_VEC_ENVS

    parser.add_argument(
        "--vec-envs",
        metavar="N",
        type=positive_int,
        default=DEFAULT_VEC_ENVS,
        help="scripted policies: play N episodes at a time on the native vector env, each the episode the "
        "single-env loop plays (same numbers, faster); 1: that loop; saved models always use it "
        "(default: %(default)s)",
    )


def _frame_stride(args: argparse.Namespace, env_id: str, env_kwargs: dict[str, Any] | None) -> int:
    if args.video_stride is not None:
        return args.video_stride
    from .evaluate import make_env
    from .time_limit import episode_steps

    env = make_env(env_id, env_kwargs)
    try:
        max_steps = episode_steps(env)
    finally:
        env.close()
    return max(1, math.ceil(max_steps / VIDEO_MAX_FRAMES))


def run_evaluate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``spacecapture evaluate``: evaluate, print the report, optionally write JSON, figures and an animation."""
    from .eval_report import format_report, report_json
    from .evaluate import evaluate, evaluate_recorded, make_env, validate_arguments
    from .run_checks import check_output_dir, check_output_file, check_video_path, set_torch_threads

    try:
        validate_arguments(
            args.env, args.policy, args.episodes, args.seed, args.env_kwargs, args.vec_envs, args.physics_threads
        )
        make_env(args.env, args.env_kwargs).close()  # bad env kwargs are usage errors, found before any episode
        # Every output is checked before the first episode: a run must not fail at its end on a bad path.
        if args.json is not None:
            check_output_file(args.json, "--json")
        if args.plot is not None:
            check_output_dir(args.plot, "--plot")
        if args.video is not None:
            check_video_path(args.video)
        set_torch_threads(args.torch_threads)
    except ValueError as exc:
        parser.error(str(exc))

    command = list(getattr(args, "argv", None) or sys.argv)
    options = {
        "seed": args.seed,
        "env_kwargs": args.env_kwargs,
        "progress": not args.no_progress,
        "command": command,
        "trust_pickle": args.trust_pickle,
        "allow_env_mismatch": args.allow_env_mismatch,
        "vec_envs": args.vec_envs,
        "physics_threads": args.physics_threads,
    }
    # --plot/--video record episode 0 while the evaluation runs it: no episode runs twice.
    recording = args.plot is not None or args.video is not None
    stride = _frame_stride(args, args.env, args.env_kwargs) if args.video is not None else None
    try:
        # A damaged, refused or mismatched model is a ValueError naming the file: a usage error, not a traceback.
        if recording:
            size = (VIDEO_SIZE, VIDEO_SIZE) if args.video is not None else None
            report, episode = evaluate_recorded(
                args.env, args.policy, args.episodes, frame_stride=stride, frame_size=size, **options
            )
        else:
            report, episode = evaluate(args.env, args.policy, args.episodes, **options), None
    except ValueError as exc:
        parser.error(str(exc))
    if report["env_mismatch"]:
        print(f"note: {report['env_mismatch']} (--allow-env-mismatch)", file=sys.stderr)
    print(format_report(report))
    if args.json is not None:
        from spacecapture_env.io import atomic_write_text

        atomic_write_text(args.json, report_json(report))
        print(f"\nwrote {args.json}")

    if episode is not None:
        from . import plots

        if args.plot is not None:
            folder = Path(args.plot)
            assert episode.record is not None
            written = [
                plots.fig6_attitude_and_joints(episode.record, folder / "fig6.png"),
                plots.fig7_target_relative(episode.record, folder / "fig7.png"),
                plots.fig8_snapshots(episode.record, folder / "fig8.png"),
            ]
            print("wrote " + ", ".join(str(p) for p in written))
        if args.video is not None:
            assert episode.frames is not None
            path = plots.write_video(episode.frames, args.video, args.video_fps)
            print(f"wrote {path} ({len(episode.frames)} frames, every {stride} decisions, {args.video_fps:g} fps)")
    return 0


# --------------------------------------------------------------------------- benchmark
def add_benchmark_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture benchmark``."""
    from .benchmark import DEFAULT_ENVS, DEFAULT_POLICIES

    parser.add_argument("--episodes", type=positive_int, default=100, help="episodes per (policy, env) (default: 100)")
    parser.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES), help="scripted policies or model zips")
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS), help="env ids (default: the four case envs)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="evaluation seed block (default: 0)")
    parser.add_argument(
        "--jobs",
        type=positive_int,
        default=None,
        help="worker processes (default: 2); with --backend ray, local Ray's CPUs (default: the machine's)",
    )
    parser.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: a process pool; ray: each (policy, env) pair a Ray task (default: %(default)s)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the Ray cluster to run on (HEAD:6379 after 'ray start --head', or auto); "
        "default: a local Ray",
    )
    add_vec_envs_argument(parser)
    parser.add_argument(
        "--out",
        default=DEFAULT_BENCHMARK_OUT,
        help="output folder (default: %(default)s, untracked; the README's tables come from results/)",
    )
    parser.add_argument("--runs", default=None, help="also score every finished training run under this folder")
    parser.add_argument("--learned-episodes", type=positive_int, default=20, help="episodes per run (default: 20)")
    parser.add_argument("--ship", default=None, help="copy the best run per (algo, env) here (e.g. agents/pretrained)")
    parser.add_argument("--no-scripted", action="store_true", help="with --runs: skip the scripted-policy table")


def run_benchmark_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``spacecapture benchmark``: the whole comparison table."""
    from .benchmark import markdown_table, run_benchmark, run_learned

    if args.no_scripted and args.runs is None:
        parser.error("--no-scripted needs --runs")
    if args.backend == "ray":
        from .ray_backend import missing_ray

        if args.address is not None and args.jobs is not None:
            parser.error("--jobs sets local Ray's CPUs; with --address the cluster's resources decide")
        problem = missing_ray("--backend ray")
        if problem:
            parser.error(problem)
    elif args.address is not None:
        parser.error("--address needs --backend ray")
    jobs = args.jobs if args.jobs is not None or args.backend == "ray" else 2
    backend = {"backend": args.backend, "address": args.address}
    from .run_checks import check_output_dir

    try:
        check_output_dir(args.out, "--out")
        if args.ship is not None:
            check_output_dir(args.ship, "--ship")
    except ValueError as exc:
        parser.error(str(exc))
    if not args.no_scripted:
        try:
            reports = run_benchmark(
                args.episodes,
                list(args.policies),
                args.envs,
                args.out,
                jobs,
                args.seed,
                args.argv,
                vec_envs=args.vec_envs,
                **backend,
            )
        except ValueError as exc:
            parser.error(str(exc))
        print(markdown_table(reports))
        print(f"wrote {Path(args.out) / 'benchmark.json'} and {Path(args.out) / 'benchmark.md'}")
    if args.runs is not None:
        try:
            summary = run_learned(args.runs, args.learned_episodes, args.out, jobs, args.ship, args.argv, **backend)
        except ValueError as exc:
            parser.error(str(exc))
        print((Path(args.out) / "learned.md").read_text())
        print(f"wrote learned.json, learned.md, learning_curves.png under {args.out}; shipped {summary['shipped']}")
    return 0


# --------------------------------------------------------------------------- train
def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture train`` (defined in :mod:`agents.train_cli`)."""
    from .train_cli import add_train_arguments as add

    add(parser)


def run_train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``spacecapture train``: train PPO, SAC, TD3, TQC or RecurrentPPO into a run directory, or ``--resume`` one."""
    from .train_cli import run_train_command

    return run_train_command(args, parser)


# --------------------------------------------------------------------------- recipe
def add_recipe_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture recipe`` (defined in :mod:`agents.capture_recipe`)."""
    from .capture_recipe import add_recipe_arguments as add

    add(parser)


def run_recipe_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``spacecapture recipe``: PPO on the learner's interface, from scratch or as a residual on cpc."""
    from .capture_recipe import run_recipe

    return run_recipe(args, parser, list(args.argv))


# --------------------------------------------------------------------------- sweep
def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture sweep`` (defined in :mod:`agents.sweep`)."""
    from .sweep import add_sweep_arguments as add

    add(parser)


def run_sweep(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``spacecapture sweep``: trainings and hyper-parameter searches as Ray Tune trials."""
    from .sweep import run_sweep_command

    return run_sweep_command(args, parser)


# --------------------------------------------------------------------------- entry point
AddArguments = Callable[[argparse.ArgumentParser], None]
Run = Callable[[argparse.Namespace, argparse.ArgumentParser], int]

SUBCOMMANDS: dict[str, tuple[str, AddArguments, Run]] = {
    "evaluate": (
        "evaluate a scripted policy or a saved SB3 model on fixed evaluation seeds",
        add_evaluate_arguments,
        run_evaluate,
    ),
    "benchmark": (
        "evaluate every policy on every env id with the fixed evaluation seeds and write the table",
        add_benchmark_arguments,
        run_benchmark_command,
    ),
    "train": (
        "train PPO, SAC, TD3, TQC or RecurrentPPO on a SpaceCapture env into a run directory with checkpoints "
        "and evaluations",
        add_train_arguments,
        run_train,
    ),
    "recipe": (
        "train PPO (or RecurrentPPO: --algo ppo_lstm) on a learner's env id with the capture recipe "
        "(curriculum, checkpoint selection), "
        "from scratch or as a residual on cpc (--residual-on cpc)",
        add_recipe_arguments,
        run_recipe_command,
    ),
    "sweep": (
        "train algorithms × envs × seeds, or search hyper-parameters, as Ray Tune trials (each a train run folder)",
        add_sweep_arguments,
        run_sweep,
    ),
}


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The top-level parser and one sub-parser per entry of :data:`SUBCOMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="spacecapture",
        description="spacecapture: free-floating space robot capture benchmark (Xu et al., 2009).",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    subparsers: dict[str, argparse.ArgumentParser] = {}
    for name, (help_text, add_arguments, run) in SUBCOMMANDS.items():
        sub = commands.add_parser(name, help=help_text, description=help_text[:1].upper() + help_text[1:] + ".")
        add_arguments(sub)
        sub.set_defaults(run=run)
        subparsers[name] = sub
    return parser, subparsers


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``) and run the subcommand; returns its exit status.

    Bad arguments exit with status 2 and a message naming the argument (argparse).
    """
    parser, subparsers = build_parser()
    args_list = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(args_list)
    args.argv = ["spacecapture", *args_list]
    from .exit_cleanup import terminations_as_interrupts

    # SIGTERM/SIGHUP end a command like Ctrl-C: atomic writers remove their temporary files, training checkpoints.
    with terminations_as_interrupts():
        try:
            return int(args.run(args, subparsers[args.command]))
        except KeyboardInterrupt as exc:
            print(f"\ninterrupted ({exc or 'SIGINT'})", file=sys.stderr)
            return EXIT_SIGNAL_BASE + getattr(exc, "signum", signal.SIGINT)


if __name__ == "__main__":
    sys.exit(main())
