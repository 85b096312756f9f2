"""``spacecapture sweep``: trainings (algorithm × env × seed) and hyper-parameter searches as Ray Tune trials.

    spacecapture sweep --algos ppo sac --envs SpaceCapture-CaseB-v1 --seeds 0 1 2 [--timesteps N]
        [--set KEY=VALUE ...] [--env-kwargs JSON] [--eval-every STEPS] [--eval-episodes E] [--eval-seed B]
        [--out runs/sweep] [--address ADDR | --jobs N] [--cpus-per-trial C]
    spacecapture sweep --algos ppo --envs SpaceCapture-CaseB-v1 --seeds 0 --search optuna --trials K \\
        --space 'learning_rate=loguniform(1e-5,1e-3)' 'n_epochs=randint(5,20)' [--space-file FILE]
        [--metric success_rate|mean_return] [--search-seed S] ...

Each trial is one ``spacecapture train`` run (or one per seed, in a search):
the trial builds that command's argument list, parses it with the train
command's own parser and calls :func:`agents.train.train`, so its run folder
under ``--out`` is a normal one (config.yml, command.txt with the equivalent
``spacecapture train`` command, eval_log, checkpoints, model.zip), loadable by
``spacecapture evaluate --policy RUN/model.zip`` and ``spacecapture benchmark
--runs``.  Grid trials are named ``<algo>-<env short name>-s<seed>``; search
trials add ``-<trial id>``.  Tune's own records go to ``--out/tune/``, the
sweep's summary to ``--out/sweep.json``.

Search (``--search optuna`` or ``random``, ``--trials K``): one algorithm and
one env; each trial draws the ``--space`` hyper-parameters (on top of the
``--set`` ones), trains every ``--seeds`` seed, and its objective is the mean
over those runs of the *last* evaluation in ``eval_log.json`` (``--metric``:
success rate or mean return), maximised.  That evaluation is the training
side's (``--eval-seed``, default 1, never 0): the benchmark reports seed block 0,
so a search never picks hyper-parameters on the reported test episodes.

Search spaces (:mod:`agents.sweep_space`), never evaluated as code: ``KEY=uniform(LOW,HIGH)``,
``KEY=loguniform(LOW,HIGH)`` (0 < LOW), ``KEY=randint(LOW,HIGH)`` (an int in
[LOW, HIGH], both included) and ``KEY=choice(V1,V2,...)`` (each value YAML,
e.g. ``policy_kwargs.net_arch=choice([64,64],[256,256])``).  ``--space-file``
is a YAML mapping of KEY to such a string, or to a list (a choice).  Every
bound and choice is checked as a hyper-parameter before the first trial.

Ray: a local Ray with ``--jobs`` CPUs (default: the machine's), or the
cluster at ``--address`` (:mod:`agents.ray_backend`); each trial takes
``--cpus-per-trial`` CPUs (and as many torch threads).  On a cluster ``--out``
must be a folder every node sees.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .arg_types import json_object, non_negative_int, positive_int
from .sweep_space import (
    candidate_points,
    check_space,
    load_space_file,
    override_items,
    parse_space_item,
    tune_space,
)

DEFAULT_SWEEP_OUT = "runs/sweep"
METRICS = ("success_rate", "mean_return")
SEARCHES = ("optuna", "random")


# --------------------------------------------------------------------------- one trial
def run_name(algo: str, env_id: str, seed: int) -> str:
    """``<algo>-<env short name>-s<seed>`` (a search trial adds ``-<trial id>``)."""
    from .run_metadata import env_short_name

    return f"{algo}-{env_short_name(env_id)}-s{seed}"


def train_argv(
    settings: Mapping[str, Any], algo: str, env_id: str, seed: int, sets: Sequence[str], run_dir: Path
) -> list[str]:
    """The ``spacecapture train`` command of one run of the sweep."""
    argv = ["spacecapture", "train", "--algo", algo, "--env", env_id, "--seed", str(seed), "--run-dir", str(run_dir)]
    for flag, key in (
        ("--timesteps", "timesteps"),
        ("--n-envs", "n_envs"),
        ("--hyperparams", "hyperparams"),
        ("--eval-every", "eval_every"),
        ("--eval-episodes", "eval_episodes"),
        ("--eval-seed", "eval_seed"),
        ("--checkpoint-every", "checkpoint_every"),
        ("--torch-threads", "cpus_per_trial"),
    ):
        if settings.get(key) is not None:
            argv += [flag, str(settings[key])]
    if settings.get("env_kwargs") is not None:
        argv += ["--env-kwargs", json.dumps(settings["env_kwargs"])]
    items = [*settings.get("overrides", []), *sets]
    if items:
        argv += ["--set", *items]
    return [*argv, "--no-progress"]


def options_from_argv(argv: Sequence[str]) -> Any:
    """:class:`~agents.train.TrainOptions` of a ``spacecapture train`` argument list, through the train parser."""
    from .train_cli import add_train_arguments, options_from_args

    parser = argparse.ArgumentParser(prog="spacecapture train", exit_on_error=False)
    add_train_arguments(parser)
    try:
        args = parser.parse_args(list(argv[2:]))
    except (SystemExit, argparse.ArgumentError):
        raise ValueError(f"not a valid train command: {' '.join(argv)}") from None
    args.argv = list(argv)
    return options_from_args(args)


def last_evaluation(run_dir: Path) -> dict[str, Any]:
    """The last row of the run's ``eval_log.json`` (training-side seed block, checked) with its run folder."""
    doc = json.loads((Path(run_dir) / "eval_log.json").read_text(encoding="utf-8"))
    if doc.get("eval_seed_block") == 0:
        raise ValueError(f"{run_dir}: evaluated on seed block 0, the reported one; a sweep reads block ≥ 1 only")
    rows = doc.get("rows") or []
    if not rows:
        raise ValueError(f"{run_dir}: eval_log.json has no evaluation")
    row = rows[-1]
    return {
        "run_dir": str(run_dir),
        "timesteps": int(row["timesteps"]),
        "success_rate": float(row["success_rate"]),
        "mean_return": float(row["mean_return"]),
        "eval_seed_block": doc.get("eval_seed_block"),
    }


def trial_runs(
    settings: Mapping[str, Any], config: Mapping[str, Any], trial_id: str
) -> list[tuple[str, str, int, Path]]:
    """(algo, env id, seed, run folder) of each run of a trial: one (grid) or one per seed (search)."""
    out = Path(settings["out"])
    if settings["mode"] == "grid":
        algo, env_id, seed = config["algo"], config["env"], int(config["seed"])
        return [(algo, env_id, seed, out / run_name(algo, env_id, seed))]
    algo, env_id = settings["algos"][0], settings["envs"][0]
    return [(algo, env_id, int(s), out / f"{run_name(algo, env_id, int(s))}-{trial_id}") for s in settings["seeds"]]


def trial_overrides(settings: Mapping[str, Any], config: Mapping[str, Any]) -> list[str]:
    """The ``--set`` items a trial drew (none in a grid)."""
    return override_items({k: v for k, v in config.items() if k in settings["space_keys"]})


def objective(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Means over a trial's runs of their last evaluations (the reported metrics: scalars only)."""
    return {
        "success_rate": sum(r["success_rate"] for r in results) / len(results),
        "mean_return": sum(r["mean_return"] for r in results) / len(results),
        "timesteps": min(r["timesteps"] for r in results),
    }


def trial(config: dict[str, Any], settings: dict[str, Any]) -> None:
    """One Tune trial: its runs through the train command's own path; reports their last evaluation."""
    from ray import tune

    from .train import train

    sets = trial_overrides(settings, config)
    results = []
    for algo, env_id, seed, run_dir in trial_runs(settings, config, tune.get_context().get_trial_id()):
        done = train(options_from_argv(train_argv(settings, algo, env_id, seed, sets, run_dir)))
        results.append(last_evaluation(Path(done)))
    tune.report(objective(results))


# --------------------------------------------------------------------------- the command
def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``spacecapture sweep``."""
    from .hyperparam_schema import ALGOS
    from .train import DEFAULT_ENV, DEFAULT_EVAL_EPISODES, DEFAULT_EVAL_SEED

    parser.add_argument("--algos", nargs="+", choices=ALGOS, required=True, help="algorithms")
    parser.add_argument("--envs", nargs="+", default=[DEFAULT_ENV], help=f"env ids (default: {DEFAULT_ENV})")
    parser.add_argument("--seeds", nargs="+", type=non_negative_int, default=[0], help="training seeds (default: 0)")
    parser.add_argument(
        "--timesteps", metavar="N", type=positive_int, default=None, help="env steps per run (default: the file's)"
    )
    parser.add_argument("--n-envs", metavar="K", type=positive_int, default=None, help="parallel envs per run")
    parser.add_argument("--hyperparams", metavar="FILE", default=None, help="hyper-parameter YAML for every run")
    parser.add_argument(
        "--set",
        dest="overrides",
        metavar="KEY=VALUE",
        nargs="+",
        action="extend",
        default=None,
        help="hyper-parameter overrides for every run, as in 'spacecapture train --set'",
    )
    parser.add_argument("--env-kwargs", type=json_object, default=None, metavar="JSON", help="gym.make keywords")
    parser.add_argument(
        "--eval-every", metavar="STEPS", type=positive_int, default=None, help="evaluate every STEPS (default: 10%%)"
    )
    parser.add_argument(
        "--eval-episodes",
        metavar="E",
        type=positive_int,
        default=DEFAULT_EVAL_EPISODES,
        help="episodes per evaluation (default: %(default)s)",
    )
    parser.add_argument(
        "--eval-seed",
        metavar="B",
        type=positive_int,
        default=DEFAULT_EVAL_SEED,
        help="evaluation seed block of the runs and the search objective, ≥ 1 (default: %(default)s; the "
        "benchmark reports block 0)",
    )
    parser.add_argument("--checkpoint-every", metavar="STEPS", type=positive_int, default=None)
    parser.add_argument("--out", default=DEFAULT_SWEEP_OUT, help="folder of the run folders (default: %(default)s)")
    parser.add_argument("--address", default=None, help="Ray cluster (HEAD:6379 or auto; default: a local Ray)")
    parser.add_argument("--jobs", type=positive_int, default=None, help="local Ray's CPUs (default: the machine's)")
    parser.add_argument("--cpus-per-trial", type=positive_int, default=1, help="CPUs per trial (default: 1)")
    parser.add_argument("--search", choices=SEARCHES, default=None, help="hyper-parameter search with Tune")
    parser.add_argument("--trials", type=positive_int, default=None, help="search trials")
    parser.add_argument(
        "--space", metavar="KEY=DIST(ARGS)", nargs="+", action="extend", default=None, help="search dimensions"
    )
    parser.add_argument("--space-file", metavar="FILE", default=None, help="search dimensions as a YAML mapping")
    parser.add_argument("--metric", choices=METRICS, default="success_rate", help="search objective, maximised")
    parser.add_argument("--search-seed", type=non_negative_int, default=0, help="the searcher's seed (default: 0)")


def _settings(args: argparse.Namespace) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The trials' settings and search dimensions; ``ValueError`` on a bad combination."""
    dims: list[dict[str, Any]] = []
    if args.search is None:
        if args.trials is not None or args.space or args.space_file:
            raise ValueError("--trials, --space and --space-file need --search")
    else:
        if len(args.algos) != 1 or len(args.envs) != 1:
            raise ValueError("--search tunes one algorithm on one env: give one --algos and one --envs")
        if args.trials is None:
            raise ValueError("--search needs --trials K")
        dims = [parse_space_item(item) for item in args.space or []]
        if args.space_file:
            dims += load_space_file(args.space_file)
        if not dims:
            raise ValueError("--search needs a search space: --space KEY=DIST(ARGS) ... or --space-file FILE")
        check_space(dims)
        fixed = {str(item).partition("=")[0].strip() for item in args.overrides or []}
        both = sorted(fixed & {d["key"] for d in dims})
        if both:
            raise ValueError(f"{', '.join(both)}: in --set and in the search space; give each key once")
    if args.address is not None and args.jobs is not None:
        raise ValueError("--jobs sets local Ray's CPUs; with --address the cluster's resources decide")
    settings = {
        "mode": "grid" if args.search is None else "search",
        "algos": list(dict.fromkeys(args.algos)),
        "envs": list(dict.fromkeys(args.envs)),
        "seeds": list(dict.fromkeys(args.seeds)),
        "timesteps": args.timesteps,
        "n_envs": args.n_envs,
        "hyperparams": str(Path(args.hyperparams).absolute()) if args.hyperparams else None,
        "overrides": list(args.overrides or []),
        "env_kwargs": args.env_kwargs,
        "eval_every": args.eval_every,
        "eval_episodes": args.eval_episodes,
        "eval_seed": args.eval_seed,
        "checkpoint_every": args.checkpoint_every,
        "cpus_per_trial": args.cpus_per_trial,
        "out": str(Path(args.out).absolute()),  # trials run in Tune's trial folders
        "space_keys": [d["key"] for d in dims],
    }
    return settings, dims


def validate(settings: Mapping[str, Any], dims: Sequence[Mapping[str, Any]]) -> None:
    """Every run's train command checked (options, hyper-parameters, free run folder) before any trial starts."""
    from .train import prepare_training

    if settings["mode"] == "grid":
        for algo in settings["algos"]:
            for env_id in settings["envs"]:
                for seed in settings["seeds"]:
                    run_dir = Path(settings["out"]) / run_name(algo, env_id, seed)
                    prepare_training(options_from_argv(train_argv(settings, algo, env_id, seed, [], run_dir)))
        return
    probe = Path(settings["out"]) / ".search-check"  # never written: prepare_training writes nothing
    for point in candidate_points(dims):
        for seed in settings["seeds"]:
            argv = train_argv(settings, settings["algos"][0], settings["envs"][0], seed, override_items(point), probe)
            try:
                prepare_training(options_from_argv(argv))
            except ValueError as exc:
                raise ValueError(f"search point {override_items(point)}: {exc}") from None


def run_sweep(
    settings: dict[str, Any],
    dims: Sequence[Mapping[str, Any]],
    address: str | None,
    jobs: int | None,
    metric: str = "success_rate",
    search: str | None = None,
    trials: int | None = None,
    search_seed: int = 0,
    command: list[str] | None = None,
) -> dict[str, Any]:
    """Run the sweep's trials with Tune; write and return ``sweep.json``'s content."""
    from ray import tune

    from spacecapture_env.io import atomic_write_text

    from .ray_backend import ray_session

    out = Path(settings["out"])
    trainable = tune.with_resources(tune.with_parameters(trial, settings=settings), {"cpu": settings["cpus_per_trial"]})
    if settings["mode"] == "grid":
        space = {
            "algo": tune.grid_search(settings["algos"]),
            "env": tune.grid_search(settings["envs"]),
            "seed": tune.grid_search(settings["seeds"]),
        }
        tune_config = tune.TuneConfig(reuse_actors=True)
    else:
        space = tune_space(dims)
        if search == "optuna":
            from ray.tune.search.optuna import OptunaSearch

            searcher: Any = OptunaSearch(metric=metric, mode="max", seed=search_seed)
        else:
            from ray.tune.search.basic_variant import BasicVariantGenerator

            searcher = BasicVariantGenerator(random_state=search_seed)
        tune_config = tune.TuneConfig(
            metric=metric, mode="max", search_alg=searcher, num_samples=int(trials or 1), reuse_actors=True
        )
    name = f"{settings['mode']}-{time.strftime('%Y%m%d-%H%M%S')}"
    run_config = tune.RunConfig(name=name, storage_path=str(out / "tune"), verbose=1)
    start = time.perf_counter()
    with ray_session(address, jobs):
        grid = tune.Tuner(trainable, param_space=space, tune_config=tune_config, run_config=run_config).fit()
    rows = []
    for result in grid:
        config = dict(result.config or {})
        metrics = result.metrics or {}
        runs = trial_runs(settings, config, str(metrics.get("trial_id", "")))
        row = {
            "config": config,
            "overrides": trial_overrides(settings, config),
            "error": None if result.error is None else str(result.error).strip().splitlines()[-1][:500],
            "runs": [],
        }
        if row["error"] is None:
            row["runs"] = [last_evaluation(run_dir) for *_, run_dir in runs]
            row.update(objective(row["runs"]))
        rows.append(row)
    summary: dict[str, Any] = {
        "command": command,
        "mode": settings["mode"],
        "search": search,
        "metric": metric,
        "eval_seed_block": settings["eval_seed"],
        "tune_experiment": str(out / "tune" / name),
        "wall_time_s": round(time.perf_counter() - start, 1),
        "trials": rows,
    }
    finished = [r for r in rows if r["error"] is None]
    if settings["mode"] == "search" and finished:
        best = max(finished, key=lambda r: (r[metric], r["mean_return"]))
        summary["best"] = {"overrides": best["overrides"], metric: best[metric], "runs": best["runs"]}
    atomic_write_text(out / "sweep.json", json.dumps(summary, indent=1, allow_nan=False, default=str) + "\n")
    return summary


def format_summary(summary: Mapping[str, Any]) -> str:
    """The trials as a Markdown table (one row per run)."""
    lines = ["| run | overrides | timesteps | success % | mean return |", "|---|---|---|---|---|"]
    for row in summary["trials"]:
        if row["error"] is not None:
            lines.append(f"| {row['config']} | failed: {row['error']} | | | |")
            continue
        for run in row["runs"]:
            lines.append(
                f"| {Path(run['run_dir']).name} | {' '.join(row['overrides']) or '–'} | {run['timesteps']} "
                f"| {100 * run['success_rate']:.0f} | {run['mean_return']:.2f} |"
            )
    if "best" in summary:
        metric = summary["metric"]
        best = summary["best"]
        block = summary["eval_seed_block"]
        lines += ["", f"best ({metric}, seed block {block}): {' '.join(best['overrides'])} → {best[metric]:.4g}"]
    return "\n".join(lines) + "\n"


def run_sweep_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``spacecapture sweep``: check everything, run the trials on Ray Tune, print and write the summary."""
    from .ray_backend import missing_ray
    from .run_checks import TRAIN_INSTALL_HINT, check_output_dir
    from .train_cli import _missing_train_modules

    problem = missing_ray("spacecapture sweep", tune=True)
    if problem:
        parser.error(problem)
    missing = _missing_train_modules()
    if missing:
        parser.error(f"spacecapture sweep needs {', '.join(missing)}, which is not installed: {TRAIN_INSTALL_HINT}")
    try:
        check_output_dir(args.out, "--out")
        settings, dims = _settings(args)
        validate(settings, dims)
    except ValueError as exc:
        parser.error(str(exc))
    command = list(getattr(args, "argv", None) or sys.argv)
    summary = run_sweep(
        settings, dims, args.address, args.jobs, args.metric, args.search, args.trials, args.search_seed, command
    )
    print(format_summary(summary))
    print(f"wrote {Path(settings['out']) / 'sweep.json'}; Tune's records: {summary['tune_experiment']}")
    failed = [row for row in summary["trials"] if row["error"] is not None]
    if failed:
        print(f"{len(failed)} of {len(summary['trials'])} trials failed", file=sys.stderr)
        return 1
    return 0


__all__ = [
    "add_sweep_arguments",
    "last_evaluation",
    "objective",
    "options_from_argv",
    "run_sweep",
    "run_sweep_command",
    "train_argv",
    "trial",
    "trial_overrides",
    "trial_runs",
]
