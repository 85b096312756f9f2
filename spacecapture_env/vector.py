"""The native vector env: N SpaceCapture envs stepped in one call, their robots in one pymunk space.

``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds a
:class:`SpaceCaptureVectorEnv` for every registered SpaceCapture id, with the
same keyword arguments as ``gym.make`` (and so does ``gym.make_vec(id, N)`` with no
mode named: gymnasium prefers an id's vector entry point).  Sub-env *i* is exactly a single env:
seeded ``seed + i`` (or ``seed[i]``), it draws from its own generator in the
single env's order and follows the same trajectory, bit for bit — observations,
rewards, terminations, truncations and every ``info`` entry
(``tests/test_vector_env.py``).  What differs is the cost: one space step moves
every robot (:mod:`.shared_space`), and the per-step arithmetic runs once over
all envs in numpy (:mod:`.vector_math`) instead of once per env in Python.

Autoreset is gymnasium 1.x's default, ``AutoresetMode.NEXT_STEP``
(``metadata["autoreset_mode"]``): the step after an episode ends resets that
env, ignores its action and returns its reset observation and info with reward
0 and neither flag, as ``SyncVectorEnv`` does.  Chosen envs restart with chosen seeds through
``reset(seed=[…], options={"reset_mask": m})`` (the others go on untouched); :meth:`park`
takes finished envs out of the physics until such a reset names them.  ``info`` is gymnasium's vector
layout, a dict of arrays with ``_key`` masks.  The time limit is the envs' own
``time_limit_s``; an explicit ``max_episode_steps`` adds ``TimeLimit``'s
truncation, as it does for ``gym.make``.

``physics_threads=T`` (default 1; a keyword of ``gym.make_vec`` with this mode, not of ``gym.make``)
splits the robots into T pymunk spaces of contiguous envs and steps them in T threads: pymunk's C
step releases the GIL, so on a machine with a free core the physics costs about 1/T as much wall
time (README, "Native vector env").  A robot's trajectory does not depend on its space's other
robots, so T changes nothing but the speed (tested).  Use 1 where every core is busy already
(``spacecapture benchmark --jobs 2``, two trainings).

Resets (per env, as the single env: a fresh world each episode), the
``estimate``/``goal`` observations' filters and ``render`` run per env; the
rest of a step is batched.  ``render_mode="human"`` is refused (one window per
env is the sync vector env's job); ``"rgb_array"`` returns one frame per env.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, create_empty_array

from .arguments import (
    check_max_episode_steps,
    check_num_envs,
    check_physics_threads,
    check_seed,
    check_vector_actions,
)
from .config import InputTypeError, short_repr
from .contact_gate import ContactGate
from .decision import SUBSTEP_GATE_SPEED_M_S, substep_event
from .env import SpaceCaptureEnv
from .robot import BASE_RATE_TIME_CONSTANT_S
from .shared_space import BODIES_PER_SLOT, BODY_ROW, SharedSpace
from .soundness import LINEAR_MOMENTUM_GUARD
from .vector_math import (
    SENSED_SIZE,
    TIME_LIMIT_ROUND_OFF_S,
    RobotConstants,
    TaskConstants,
    evaluate,
    hypot,
    motor_values,
    observe,
    sense,
    step_infos,
    step_targets,
)
from .world import SOLVER_ITERATIONS

GUARD_PRECHECK_SHARE = 0.9  # rows beyond this share of a guard bound get the single env's exact check
# PhysicsGuard's bounded entries of a sensed row: joint rates, wheel momentum, angular and linear momentum.
SENSED_JOINT_RATES, SENSED_H_W, SENSED_L, SENSED_P = [4, 5], 6, 11, [12, 13]
ACTION_DIM = 3
NOISE_DRAWS = 9  # standard normals per observation (Sensors.observe)


class SpaceCaptureVectorEnv(VectorEnv):
    """``num_envs`` SpaceCapture envs with the same keyword arguments, stepped together (module docstring)."""

    def __init__(
        self, num_envs: int = 1, max_episode_steps: int | None = None, physics_threads: int = 1, **env_kwargs: Any
    ) -> None:
        self.num_envs = check_num_envs(num_envs)
        self._max_steps = check_max_episode_steps(max_episode_steps)
        threads = check_physics_threads(physics_threads)
        if env_kwargs.get("render_mode") == "human":
            raise ValueError(
                "render_mode='human' is not offered by the native vector env (allowed: None, 'rgb_array'); "
                "use gym.make_vec(..., vectorization_mode='sync') for windows"
            )
        self.envs = [SpaceCaptureEnv(**env_kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.render_mode = first.render_mode
        self.metadata = {
            "autoreset_mode": AutoresetMode.NEXT_STEP,
            "render_modes": ["rgb_array"],
            "render_fps": first.metadata["render_fps"],
        }
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._period, self._rate = first.decision_period, first.decision_rate
        self._substeps = max(1, round(self._period / first.physics_substep))
        self._h = self._period / self._substeps
        self._time_limit = first.time_limit_s
        self._k = RobotConstants(first)
        self._task_k = TaskConstants(first.task)
        self._gate = ContactGate(first.robot_params, first.limits, first.target_radius, self._period, self.num_envs)
        self._space = SharedSpace(self.num_envs, SOLVER_ITERATIONS, threads)
        n = self.num_envs
        self._bodies = np.zeros((n, BODIES_PER_SLOT, BODY_ROW))
        self._sensed = np.zeros((n, SENSED_SIZE))
        self._target_pos, self._target_vel = np.zeros((n, 2)), np.zeros((n, 2))
        self._turn, self._accel_std = np.zeros(n), np.zeros(n)
        self._steps, self._t, self._distance = np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n)
        self._case = np.full(n, "D", dtype=object)
        self._autoreset = np.zeros(n, dtype=bool)
        self._parked = np.zeros(n, dtype=bool)  # out of the physics until a reset names them (park)
        self._every_env = np.arange(n)
        self._rngs = [env.np_random for env in self.envs]
        self._draws = [rng.standard_normal for rng in self._rngs]  # bound once: called every step
        self._noise = np.empty((n, NOISE_DRAWS))  # every env's noise of a step (observe reads it, keeps none)
        self._noise_rows = list(self._noise)  # its rows as views, made once
        self._tasks = [env.task for env in self.envs]  # CaptureTask objects live as long as their env
        self._obs = create_empty_array(self.single_observation_space, n)
        self._ready = False
        robot = first.robot
        self._rate_scale = robot._rate_scale
        self._held_torque_scale = np.array(robot._torque_scale) * np.array([-1.0, 1.0, 1.0])
        self._torque_limits = np.array([self._k.wheel_torque_max, *self._k.joint_torque_max])
        self._no_tracking = np.zeros((n, ACTION_DIM), dtype=bool)  # torque mode: no motor tracks a rate (read only)
        self._noise_scale = first.sensors._scale
        self._wheel_momentum_max = first.limits.wheel_momentum_max
        guard = first._guard
        limits = np.full(SENSED_SIZE, np.inf)
        limits[SENSED_L], limits[SENSED_JOINT_RATES], limits[SENSED_H_W] = (
            guard._momentum_guard,
            guard._rate_guard,
            guard._wheel_guard,
        )
        limits[SENSED_P] = LINEAR_MOMENTUM_GUARD / math.sqrt(2.0)  # |P| beyond its bound has a component beyond this
        self._guard_limits = GUARD_PRECHECK_SHARE * limits

    # --- gymnasium API -----------------------------------------------------------------
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every env (``options["reset_mask"]``: only those), seeds as ``SyncVectorEnv``'s."""
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            first_seed = check_seed(seed)
            seeds = [first_seed + i for i in range(n)]
        elif isinstance(seed, Sequence) and not isinstance(seed, (str, bytes)):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"reset seed: a list of seeds must have num_envs={n} entries, got {len(seeds)}")
        else:
            raise InputTypeError(f"reset seed must be None, an int or a list of {n} ints, got {short_repr(seed)}")
        options = dict(options) if options else {}
        mask = options.pop("reset_mask", None)
        mask = np.ones(n, dtype=bool) if mask is None else self._check_mask(mask, "options['reset_mask']")
        infos: dict[str, Any] = {}
        observations = [None] * n
        self._space.detach(*np.flatnonzero(mask).tolist())
        self._ready = False  # until every env is back: a reset that raises (bad options) needs another
        for i in np.flatnonzero(mask).tolist():
            observations[i], info = self.envs[i].reset(seed=seeds[i], options=options or None)
            self._load(i)
            infos = self._add_info(infos, info, i)
        self._refresh()
        self._autoreset[mask] = False
        self._parked[mask] = False
        self._ready = True
        for i in np.flatnonzero(mask).tolist():
            self._set_obs(i, observations[i])
        return self._copy_obs(), infos

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One decision for every env; an env whose episode ended last step is reset instead (NEXT_STEP)."""
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        resetting = self._autoreset.copy()
        idle = resetting | self._parked
        some_idle = idle.any()
        live = np.flatnonzero(~idle) if some_idle else self._every_env
        a = check_vector_actions(actions, self.num_envs, ACTION_DIM, live)
        ending = np.flatnonzero(resetting).tolist() if some_idle else []
        self._space.detach(*ending)  # finished episodes leave before the others move
        events: dict[int, tuple] = {}
        chord = None
        if live.size:
            chord = self._advance(live, a if live.size == self.num_envs else a[live], events)
        reset_results = {}
        for i in ending:
            reset_results[i] = self.envs[i].reset()
            self._load(i)
        self._refresh()
        n = self.num_envs
        if live.size == n:  # no env resets this step: the outcome is every env's
            rewards, terminated, truncated, infos = self._outcome(live, a, chord, events)
        else:
            rewards = np.zeros(n)
            terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
            infos = {}
            if live.size:
                rewards[live], terminated[live], truncated[live], infos = self._outcome(live, a[live], chord, events)
        if live.size != n:  # parked or reset rows: every info entry over all envs, theirs masked out or reset
            infos = self._merge_reset_infos(infos, live, reset_results)
            for i, (obs, _) in reset_results.items():
                self._set_obs(i, obs)
        self._autoreset = terminated | truncated
        return self._copy_obs(), rewards, terminated, truncated, infos

    def render(self) -> tuple[Any, ...] | None:
        """One ``rgb_array`` frame per env (None without a render mode)."""
        if self.render_mode is None:
            return None
        for i in range(self.num_envs):
            self._sync_env(i)
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        self._space.close()
        for env in self.envs:
            env.close()

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call (or read) ``name`` on every sub-env, as ``SyncVectorEnv.call`` (e.g. ``set_capture_test``)."""
        out = []
        for i in range(self.num_envs):
            attr = getattr(self.sub_env(i), name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return self.call(name)

    def park(self, mask: np.ndarray) -> None:
        """Envs of ``mask`` (bool, (num_envs,)) leave the physics until a reset names them (``reset_mask``).

        Meant for an env whose episode ended: a parked env is neither stepped nor autoreset; its action is
        ignored, its observation stays the last, its reward is 0, its flags False and its info entries masked.
        """
        mask = self._check_mask(mask, "park mask")
        self._space.detach(*np.flatnonzero(mask).tolist())
        self._parked |= mask
        self._autoreset[mask] = False

    def _check_mask(self, mask: Any, name: str) -> np.ndarray:
        n = self.num_envs
        if not isinstance(mask, np.ndarray) or mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(f"{name} must be a bool array of shape ({n},) with a True entry")
        return mask.copy()

    def sub_env(self, i: int) -> SpaceCaptureEnv:
        """Env ``i`` itself, its time, step count and target brought up to date (for attribute reads and calls)."""
        self._sync_env(i)
        return self.envs[i]

    # --- one step ---------------------------------------------------------------------
    def _commands(self, live: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tracking, command) of each live robot's wheel and joint motors, as ``SpaceRobot.set_action`` sets them."""
        k = self._k
        if self.envs[0].control_mode == "torque":
            # −(a0·s0) is a0·(−s0) bit for bit: the rotor receives −τ_base; GovernedMotor.hold_torque clips.
            held = a * self._held_torque_scale
            np.maximum(held, -self._torque_limits, out=held)  # np.clip's min(max(·)), as above
            return self._no_tracking[: len(a)], np.minimum(held, self._torque_limits, out=held)
        commands = np.zeros(a.shape)
        r0, r1, r2 = self._rate_scale
        for j, (i, (a0, a1, a2)) in enumerate(zip(live.tolist(), a.tolist(), strict=True)):
            th0, w0, th1, th2 = self._sensed[i, :4].tolist()
            h_b, _ = self.envs[i].model.momentum_coefficients((th0, th1, th2))
            tau = h_b * (a0 * r0 - w0) / BASE_RATE_TIME_CONSTANT_S
            tau = math.copysign(min(abs(tau), k.wheel_torque_max), tau)
            commands[j] = (min(max(-tau, -k.wheel_torque_max), k.wheel_torque_max), float(a1 * r1), float(a2 * r2))
        tracking = np.zeros(a.shape, dtype=bool)
        tracking[:, 1:] = True
        return tracking, commands

    def _advance(self, live: np.ndarray, a: np.ndarray, events: dict[int, tuple]) -> np.ndarray:
        """Move targets, set motors and shapes, run the physics; fills ``events``; returns chord velocities."""
        period = self._period
        sel = slice(None) if live.size == self.num_envs else live  # every env steps: views, not copies
        tracking, commands = self._commands(live, a)
        accelerated = self._accel_std[sel] > 0.0
        accel = None
        if accelerated.any():
            accel = np.zeros((live.size, 2))
            for j in np.flatnonzero(accelerated).tolist():
                i = int(live[j])
                accel[j] = self._rngs[i].normal(0.0, self._accel_std[i], size=2)
        start = self._target_pos[live]
        position, velocity = step_targets(
            start, self._target_vel[sel], self._turn[sel], accel, accelerated if accel is not None else None, period
        )
        self._target_pos[sel], self._target_vel[sel] = position, velocity
        chord = (position - start) * self._rate  # decision.move_target's chord velocity
        space = self._space
        speed = np.sqrt(chord[:, 0] * chord[:, 0] + chord[:, 1] * chord[:, 1])
        bodies = self._bodies[sel]
        present = space.shapes_in[live]
        needed = self._gate.needed(sel, bodies, start, speed, present, accelerated)
        for j in np.flatnonzero(needed != present).tolist():
            space.set_shapes(int(live[j]), bool(needed[j]))
        motors = motor_values(bodies[:, :3, 0], tracking, commands, self._k)
        space.command(live.tolist(), start, chord, motors)
        space.collided[sel] = False  # as the single env clears world.collided before its physics
        watch = None
        if self.envs[0].capture_check == "substep":
            watch = self._event_watch(live, chord, events)
        space.step(self._substeps, self._h, watch)
        return chord

    def _event_watch(self, live: np.ndarray, chord: np.ndarray, events: dict[int, tuple]) -> Any:
        """The sub-step test of the envs whose decision starts near the target (``decision.substep_gate_open``)."""
        pending = []
        for j, i in enumerate(live.tolist()):
            env = self.envs[i]
            if self._distance[i] <= env.task.capture_tolerance + SUBSTEP_GATE_SPEED_M_S * self._period:
                env.world.collided = False  # the flag substep_event reads
                pending.append((i, env.world, env.task, tuple(chord[j].tolist())))
        if not pending:
            return None
        h = self._h

        def watch(done: int) -> bool:
            for entry in list(pending):
                i, world, task, velocity = entry
                if substep_event(world, task, velocity):  # the single env stops here: keep its state
                    events[i] = (done * h, world.sense(), world.target_position(), world.collided)
                    pending.remove(entry)
            return not pending

        return watch

    def _outcome(
        self, live: np.ndarray, a: np.ndarray, chord: np.ndarray, events: dict[int, tuple]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Rewards, flags and infos of the live envs after the physics, as ``SpaceCaptureEnv.step`` makes them."""
        period = self._period
        sel = slice(None) if live.size == self.num_envs else live  # every env steps: views, not copies
        sensed, tp, tv = self._sensed[sel], self._target_pos[sel], self._target_vel[sel]
        collided = self._space.collided[sel]
        if events:  # rows change below: this step's own copies
            sensed, tp, tv, collided = sensed.copy(), tp.copy(), tv.copy(), collided.copy()
        self._steps[sel] += 1
        steps = self._steps[sel]
        t = steps * period
        for j, i in enumerate(live.tolist() if events else ()):
            if i in events:
                elapsed, state, position, hit = events[i]
                sensed[j], collided[j] = state, hit
                if elapsed < period:  # env.py: t_start + elapsed, t_start = (steps − 1) · period
                    t[j] = (steps[j] - 1) * period + elapsed
                    tp[j], tv[j] = position, chord[j]
        self._t[sel] = t
        gaps = hypot(np.concatenate((tp - sensed[:, 7:9], tv - sensed[:, 9:11])))  # decision.gap, both at once
        distance, rel_speed = gaps[: live.size], gaps[live.size :]
        tests = self._tasks if live.size == self.num_envs else [self._tasks[i] for i in live.tolist()]
        tol = np.array([test.capture_tolerance for test in tests])  # per env: set_capture_test may move one alone
        speed_max = np.array([test.capture_speed_max for test in tests])
        reward, terms, captured, suspect = evaluate(
            self._task_k,
            self._distance[sel],
            distance,
            rel_speed,
            sensed,
            a,
            collided,
            tol,
            speed_max,
            self._guard_limits,
        )
        for j in np.flatnonzero(suspect).tolist():  # PhysicsGuard.check, exactly, on rows near or past a bound
            self.envs[int(live[j])]._guard.check(tuple(sensed[j].tolist()), float(t[j]))
        self._distance[sel] = distance
        terminated = captured | collided
        truncated = ~terminated & (t >= self._time_limit - TIME_LIMIT_ROUND_OFF_S)
        if self._max_steps is not None:  # gymnasium's TimeLimit: truncated at the step count, whatever else
            truncated |= steps >= self._max_steps
        reason = np.full(live.size, None, dtype=object)
        reason[captured] = "captured"
        reason[collided] = "collision"
        if self.render_mode is not None:  # the status line the renderer draws (SpaceCaptureEnv._status)
            for i, why, cut in zip(live.tolist(), reason.tolist(), truncated.tolist(), strict=True):
                self.envs[i]._status = why or ("time limit" if cut else "running")
        if live.size == self.num_envs:  # Sensors.observe's draw from each env's own generator, into kept rows
            noise = self._noise
            for draw, row in zip(self._draws, self._noise_rows, strict=True):
                draw(out=row)
        else:
            noise = np.empty((live.size, NOISE_DRAWS))
            for j, i in enumerate(live.tolist()):
                self._rngs[i].standard_normal(out=noise[j])
        raw = observe(sensed, tp, noise, self._noise_scale, self._wheel_momentum_max)
        target_velocity = self._target_vel[sel]  # the path's, at the decision's end (copied into the info)
        infos = step_infos(sensed, reason, terms, t, distance, rel_speed, tp, target_velocity, self._case[sel])
        obs_mode = self.envs[0].obs_mode
        if obs_mode == "sensors":
            self._set_rows(live, raw)
        else:
            fractions = (t / self._time_limit).tolist()
            for j, i in enumerate(live.tolist()):
                env = self.envs[i]
                obs = env._observation.build(raw[j], fractions[j])
                if obs_mode == "goal":
                    reward[j] = env._goal_reward(obs["achieved_goal"], obs["desired_goal"], None)
                self._set_obs(i, obs)
        return reward, terminated, truncated, infos

    # --- bookkeeping ------------------------------------------------------------------
    def _load(self, i: int) -> None:
        """Take env ``i``'s fresh episode (after its own ``reset``) into the shared space and the arrays."""
        env = self.envs[i]
        self._space.attach(i, env.world)
        self._rngs[i] = env.np_random  # a seeded reset makes a new generator: take the episode's
        self._draws[i] = self._rngs[i].standard_normal
        self._gate.hold[i] = 0  # a new episode: look at its gap before its first decision
        target = env.target
        self._target_pos[i], self._target_vel[i] = target.position, target.velocity
        self._turn[i], self._accel_std[i] = target.turn_rate, target.accel_std
        self._steps[i], self._t[i], self._distance[i] = 0, 0.0, env._distance
        self._case[i] = env.case

    def _refresh(self) -> None:
        """Read every body once; the sensed state of every env for the next decision."""
        self._bodies = self._space.read_bodies()
        self._sensed = sense(self._bodies, self._k)

    def _sync_env(self, i: int) -> None:
        """Write env ``i``'s batched state back into its own object (for render, attribute reads)."""
        env = self.envs[i]
        if env.target is None:
            return
        env.target.position, env.target.velocity = self._target_pos[i].copy(), self._target_vel[i].copy()
        env._steps, env._t, env._distance = int(self._steps[i]), float(self._t[i]), float(self._distance[i])

    def _merge_reset_infos(self, infos: dict[str, Any], live: np.ndarray, resets: dict[int, tuple]) -> dict[str, Any]:
        """The step's infos over all envs: live rows from the step, reset rows from each env's reset info."""
        n = self.num_envs
        out: dict[str, Any] = {}
        for key, value in infos.items():
            if key[0] != "_":  # an empty object array holds None, as gymnasium's _add_info fills one
                full = np.zeros((n, *value.shape[1:]), value.dtype) if value.dtype != object else np.empty(n, object)
                full[live] = value
                out[key] = full
        for i in sorted(resets):
            out = self._add_info(out, resets[i][1], i)
        live_mask = np.zeros(n, dtype=bool)
        live_mask[live] = True
        for key in [k for k in out if k[0] != "_"]:
            mask = out["_" + key] = live_mask.copy()  # a parked env reports nothing
            for i, (_, info) in resets.items():
                mask[i] = key in info
        return out

    def _set_obs(self, i: int, obs: Any) -> None:
        if isinstance(self._obs, dict):
            for key, value in obs.items():
                self._obs[key][i] = value
        else:
            self._obs[i] = obs

    def _set_rows(self, rows: np.ndarray, values: np.ndarray) -> None:
        self._obs[rows] = values

    def _copy_obs(self) -> Any:
        if isinstance(self._obs, dict):
            return {key: value.copy() for key, value in self._obs.items()}
        return self._obs.copy()


def make_vector_env(num_envs: int = 1, **kwargs: Any) -> SpaceCaptureVectorEnv:
    """The ids' ``vector_entry_point``: ``gym.make_vec(id, num_envs, vectorization_mode="vector_entry_point")``."""
    return SpaceCaptureVectorEnv(num_envs=num_envs, **kwargs)


__all__ = ["SpaceCaptureVectorEnv", "make_vector_env"]
