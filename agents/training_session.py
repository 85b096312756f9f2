"""One training session: one job, the learn loop of a run and its bookkeeping.

:class:`Run` (the run folder's files: meta.json, checkpoints, the evaluation
log), the SB3 callback that checkpoints and evaluates on schedule, behaviour
cloning before RL, and :func:`_train_session` — build the envs, create or
load the model (a resume: the newest sound checkpoint, nothing unpickled),
learn to the total and write the final model.  :mod:`agents.train` decides
*which* session to run (new, restarted or resumed) and holds the lock.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from spacecapture_env.io import atomic_write_bytes, atomic_write_text

from .algorithms import OFF_POLICY, algorithm_class, training_policy
from .hyperparam_schema import model_kwargs, normalize_kwargs
from .run_folder import read_latest_checkpoint
from .run_metadata import _json_text, _now, env_short_name, write_model
from .training_env import EVAL_LOG_COLUMNS, eval_row, evaluate_model, make_training_env, resume_seed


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
        self.schedule: Any = None  # the tolerance curriculum's schedule (config "curriculum"), shared by the envs
        if config.get("curriculum"):
            from spacecapture_env.curriculum import CurriculumSchedule

            self.schedule = CurriculumSchedule()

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
            **({"curriculum": self.schedule.state()} if self.schedule is not None else {}),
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
        # Only the latest replay buffer is kept (SAC/TD3/TQC buffers reach ~100 MB); models are small and all kept.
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
        from .eval_seeds import evaluation_seeds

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
        if self.schedule is not None:
            row["curriculum_stage"] = self.schedule.stage  # the training envs' stage; the score is the strict test's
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
        + (f", curriculum stage {row['curriculum_stage']}" if "curriculum_stage" in row else "")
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
    if run.schedule is not None:
        run.meta["curriculum"] = run.schedule.state()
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


def _behaviour_cloning(run: Run, model: Any, vecnorm: Any, config: Mapping[str, Any]) -> tuple[Any, Any]:
    """Clone the expert (:mod:`agents.bc`) into ``model``; the demonstrations (raw obs, actions), for DAgger."""
    from .bc import action_scale, collect_demonstrations, fit_actor

    bc = config["bc"]
    episodes = config["bc_demos"]
    print(f"behaviour cloning: {episodes} cpc expert episodes on {run.env_id} ...", flush=True)
    start = time.perf_counter()
    obs, actions, stats = collect_demonstrations(
        run.env_id, episodes, config["seed"], run.frame_stack, env_kwargs=run.env_kwargs
    )
    collect_s = time.perf_counter() - start
    losses = fit_actor(model, vecnorm, obs, actions, bc)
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
                "action_scale": action_scale(actions).tolist(),
                "collect_wall_s": round(collect_s, 1),
            },
        }
    )
    return obs, actions


def _training_objects(hp: Mapping[str, Any], algo: str, action_dim: int) -> dict[str, Any]:
    """The run's own SB3 objects that a checkpoint stores pickled (rebuilt here, never unpickled)."""
    kwargs = model_kwargs(hp, algo, action_dim)
    keys = (
        "learning_rate",
        "clip_range",
        "clip_range_vf",
        "train_freq",
        "action_noise",
        "replay_buffer_class",
        "replay_buffer_kwargs",
    )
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
        run.env_id,
        run.env_kwargs,
        hp["n_envs"],
        seed,
        run.frame_stack,
        norm,
        config["vec"],
        run.schedule,
        config.get("physics_threads", 1),  # a run folder from before the option: one thread
    )
    try:
        cls = algorithm_class(run.algo)
        tb = _tensorboard_dir(run.dir)
        if fresh:
            kwargs = model_kwargs(hp, run.algo, int(np.prod(venv.action_space.shape)))
            policy = training_policy(run.algo, hp["policy"])  # RecurrentPPO's: agents/lstm_policy.py
            model = cls(policy, venv, seed=seed, device=config["device"], tensorboard_log=tb, verbose=0, **kwargs)
            if config["bc_demos"]:
                demonstrations = _behaviour_cloning(run, model, vecnorm, config)
                if config.get("dagger"):  # only here, in a fresh session: a resume never runs DAgger again
                    from .dagger import run_dagger

                    run_dagger(run, model, vecnorm, *demonstrations)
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
            if run.schedule is not None:  # the stage and outcomes the checkpoint was taken at
                from .sb3_loading import read_sidecar

                run.schedule.load_state(read_sidecar(used["model_path"]).get("curriculum") or {"stage": 0})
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
