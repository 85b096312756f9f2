"""Many robots in one pymunk space: the physics of the native vector env (:mod:`spacecapture_env.vector`).

Why one space: a space step has a fixed cost beyond its bodies and constraints;
N robots in one space pay it once per sub-step, not N times (measured on this
robot: ≈ 1.3–1.5× cheaper per robot-sub-step than N spaces, README "Native vector env").
The robots stay exactly those of N single envs — each slot holds the bodies,
constraints and shapes of a :class:`~spacecapture_env.world.RobotWorld` built by
its own :class:`~spacecapture_env.env.SpaceCaptureEnv` — and never act on each
other, so each one's trajectory is bit-identical to the single env's:

* Constraints of different robots share no body, so the solver's sequence of
  operations on one robot's bodies is that robot's constraints in their own
  order.  Removing a constraint swaps the space's last one into its place, which
  would change that order for another robot: after every removal the
  constraints are re-added slot by slot in each world's build order
  (:meth:`SharedSpace._reorder_constraints`).
* Shapes never push (robot shapes share one non-colliding group, the target is
  a sensor), so they matter only for the collision test.  Each slot's shapes get
  their own collision types, and the begin handler of (robot *i*, target *i*)
  sets world *i*'s ``collided`` flag only: a robot touching another env's target
  is not a collision.
* Shapes cost a broad-phase pair for every overlapping pair, and N robots at
  one origin all overlap: with every shape in, a sub-step cost more than N
  separate spaces.  So a slot's shapes (its robot's and its target's) are in the
  space only while a contact is possible within the coming decision
  (:class:`spacecapture_env.contact_gate.ContactGate`): a shape added while
  nothing touches it reports the same first contact as one that was always there.

With ``threads`` > 1 the slots are split into that many partitions of contiguous slots, each its
own pymunk space with the same rules; the partitions' sub-steps run in parallel threads
(:meth:`SharedSpace.step`: pymunk's C step releases the GIL; the sub-step watch of the learner's
capture test steps them in turn instead, one sub-step at a time).
"""

from __future__ import annotations

import functools
import queue
import threading
import weakref
from collections.abc import Callable, Sequence

import numpy as np
import pymunk
import pymunk.batch

from .world import COLLISION_TYPE_GRIPPER, RobotWorld

try:  # the C step without pymunk's Python bookkeeping, as RobotWorld.step uses it
    from pymunk._chipmunk import lib as _cp
except ImportError:  # pragma: no cover - other pymunk builds: the public API
    _cp = None

# Collision types of slot i: robot SLOT_COLLISION_TYPE_BASE + 2i, target that + 1 (the gripper keeps its own
# type, which no handler watches, as in a single world): far above the single world's types 1–3.
SLOT_COLLISION_TYPE_BASE = 16
BODY_FIELDS = (
    pymunk.batch.BodyFields.ANGLE
    | pymunk.batch.BodyFields.POSITION
    | pymunk.batch.BodyFields.VELOCITY
    | pymunk.batch.BodyFields.ANGULAR_VELOCITY
)
BODY_ROW = 6  # angle, x, y, vx, vy, angular velocity (rad, m, m/s, rad/s): pymunk.batch's packing order
BODIES_PER_SLOT = 5  # base, link 1, link 2, wheel rotor, target
MOTOR_CONSTRAINTS = 6  # per robot: 3 governed motors × 2 SimpleMotors, the last of a world's constraints
MOTOR_VALUES = 2 * MOTOR_CONSTRAINTS  # (max force, rate) of each


def _world_bodies(world: RobotWorld) -> tuple[pymunk.Body, ...]:
    """A world's bodies in the rows :meth:`SharedSpace.read_bodies` returns: base, link 1, link 2, wheel, target."""
    return (world.base, world.link1, world.link2, world.wheel, world.target)


def _world_constraints(world: RobotWorld) -> tuple[pymunk.Constraint, ...]:
    """A world's constraints in its own build order (the order its solver visits them)."""
    motors = tuple(c for motor in world.motors for c in motor.constraints)
    return (world.pivot1, world.pivot2, world.wheel_axle, world.limit1, world.limit2, *motors)


def _robot_shapes(world: RobotWorld) -> tuple[pymunk.Shape, ...]:
    return tuple(s for s in world.space.shapes if s.body is not world.target)


class SharedSpace:
    """``num_envs`` slots, each holding one world's robot and target, in one pymunk space per partition."""

    def __init__(self, num_envs: int, iterations: int, threads: int = 1) -> None:
        # Slots in contiguous blocks, one pymunk space per block; blocks step in parallel threads (see step).
        self.partitions = max(1, min(threads, num_envs))
        self.spaces = [pymunk.Space() for _ in range(self.partitions)]
        for space in self.spaces:
            space.gravity = (0.0, 0.0)
            space.damping = 1.0  # as RobotWorld: no damping in vacuum
            space.iterations = iterations
        self._partition_of = [slot * self.partitions // num_envs for slot in range(num_envs)]
        self.worlds: list[RobotWorld | None] = [None] * num_envs
        self._shapes: list[tuple[pymunk.Shape, ...]] = [()] * num_envs
        self.shapes_in = np.zeros(num_envs, dtype=bool)
        self.collided = np.zeros(num_envs, dtype=bool)  # slot i's robot began touching its target (this step)
        self._rows = np.zeros((num_envs, BODIES_PER_SLOT), dtype=np.intp)
        self._buffers = [pymunk.batch.Buffer() for _ in self.spaces]
        self._motor_ptrs: list[tuple[object, ...]] = [()] * num_envs
        self._target_ptrs: list[object] = [None] * num_envs
        # The motor rates last written (NaN: none yet).  A rate changes only near a joint stop, so a row
        # whose rates are bit for bit the last ones writes its six forces alone.
        self._rates = np.full((num_envs, MOTOR_VALUES // 2), np.nan)
        for slot in range(num_envs):
            robot_type, target_type = self.collision_types(slot)
            self._space_of(slot).on_collision(
                robot_type, target_type, begin=functools.partial(self._robot_hits_target, slot)
            )
        self._workers = [_PartitionWorker() for _ in range(self.partitions - 1)]
        # A space dropped without close() still ends its threads (they hold no reference to it).
        self._finalizer = weakref.finalize(self, _PartitionWorker.release_all, list(self._workers))

    def _space_of(self, slot: int) -> pymunk.Space:
        return self.spaces[self._partition_of[slot]]

    def close(self) -> None:
        """Stop the partitions' threads (a closed space is not stepped again)."""
        self._finalizer()  # asks every worker to end (once: a later call or garbage collection does nothing)
        for worker in self._workers:
            worker.join()
        self._workers = []

    @staticmethod
    def collision_types(slot: int) -> tuple[int, int]:
        """(robot, target) collision types of ``slot``."""
        return SLOT_COLLISION_TYPE_BASE + 2 * slot, SLOT_COLLISION_TYPE_BASE + 2 * slot + 1

    def _robot_hits_target(self, slot: int, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        world = self.worlds[slot]
        if world is not None:
            world.collided = True  # what decision.substep_event reads
            self.collided[slot] = True

    # --- slots ------------------------------------------------------------------------
    def attach(self, slot: int, world: RobotWorld) -> None:
        """Move ``world``'s bodies and constraints (not yet its shapes) out of its own space into ``slot``."""
        if self.worlds[slot] is not None:
            self.detach(slot)
        robot_type, target_type = self.collision_types(slot)
        shapes = (*_robot_shapes(world), world.target_shape)
        for shape in shapes:
            if shape is world.target_shape:
                shape.collision_type = target_type
            elif shape.collision_type != COLLISION_TYPE_GRIPPER:
                shape.collision_type = robot_type
        bodies, constraints = _world_bodies(world), _world_constraints(world)
        world.space.remove(*shapes, *constraints, *bodies)
        self._space_of(slot).add(*bodies, *constraints)  # appended: every other robot keeps its constraint order
        self.worlds[slot] = world
        self._shapes[slot] = shapes
        self.shapes_in[slot] = False
        motors = constraints[-MOTOR_CONSTRAINTS:]
        self._motor_ptrs[slot] = tuple(c._constraint for c in motors) if _cp is not None else motors
        self._target_ptrs[slot] = world.target._body if _cp is not None else world.target
        self._rates[slot] = np.nan
        self._index_bodies()

    def detach(self, *slots: int) -> None:
        """Take the robots of ``slots`` out of the space (their episodes are over; their worlds are left empty).

        The others' constraints are put back in their build order once, however many robots leave.
        """
        left: set[int] = set()
        for slot in slots:
            world = self.worlds[slot]
            if world is None:
                continue
            self.set_shapes(slot, False)
            self._space_of(slot).remove(*_world_constraints(world), *_world_bodies(world))
            self.worlds[slot] = None
            left.add(self._partition_of[slot])
        for partition in left:
            self._reorder_constraints(partition)
        if left:
            self._index_bodies()

    def set_shapes(self, slot: int, present: bool) -> None:
        """Put ``slot``'s shapes in the space or take them out (only while none touches another)."""
        if bool(self.shapes_in[slot]) == present or self.worlds[slot] is None:
            return
        if present:
            self._space_of(slot).add(*self._shapes[slot])
        else:
            self._space_of(slot).remove(*self._shapes[slot])
        self.shapes_in[slot] = present

    def _reorder_constraints(self, partition: int) -> None:
        constraints = [
            c
            for slot, world in enumerate(self.worlds)
            if world is not None and self._partition_of[slot] == partition
            for c in _world_constraints(world)
        ]
        if constraints:
            self.spaces[partition].remove(*constraints)
            self.spaces[partition].add(*constraints)

    def _index_bodies(self) -> None:
        """Rows of every slot's bodies in the partitions' pymunk.batch body order, one table after another.

        (Any add or remove may change that order.)
        """
        ids: list[int] = []
        for space in self.spaces:
            buffer = pymunk.batch.Buffer()
            pymunk.batch.get_space_bodies(space, pymunk.batch.BodyFields.BODY_ID, buffer)
            ids.extend(np.frombuffer(buffer.int_buf(), dtype=np.uintp).tolist())
        row_of = {int(body_id): row for row, body_id in enumerate(ids)}
        for slot, world in enumerate(self.worlds):
            # An empty slot (a parked env) reads row 0: meaningless, but in range of the smaller table.
            self._rows[slot] = [row_of[body.id] for body in _world_bodies(world)] if world is not None else 0

    # --- per decision -----------------------------------------------------------------
    def read_bodies(self) -> np.ndarray:
        """(num_envs, 5, 6) array: per slot base, link 1, link 2, wheel, target × (angle, x, y, vx, vy, ω), SI.

        One C call per partition for all its bodies; rows of empty slots are meaningless.
        """
        tables = []
        for space, buffer in zip(self.spaces, self._buffers, strict=True):
            buffer.clear()
            pymunk.batch.get_space_bodies(space, BODY_FIELDS, buffer)
            tables.append(np.frombuffer(buffer.float_buf(), dtype=np.float64).reshape(-1, BODY_ROW))
        table = tables[0] if len(tables) == 1 else np.concatenate(tables)
        if not len(table):  # every slot empty
            return np.zeros((*self._rows.shape, BODY_ROW))
        return table[self._rows]

    def command(self, slots: Sequence[int], positions: np.ndarray, velocities: np.ndarray, motors: np.ndarray) -> None:
        """Set each slot's target and motors for the coming decision.

        The kinematic target is placed at ``positions`` (m) moving at ``velocities`` (m/s), as
        ``RobotWorld.set_target``; ``motors`` (N, 12) are ``vector_math.motor_values`` rows: per
        governed motor (wheel, joint 1, joint 2) the up SimpleMotor's max force and rate, then the down one's.
        """
        targets, motor_ptrs = self._target_ptrs, self._motor_ptrs
        rates = motors[:, 1::2]
        fresh = (rates.view(np.int64) != self._rates[slots].view(np.int64)).any(axis=1).tolist()
        self._rates[slots] = rates
        rows = zip(slots, positions.tolist(), velocities.tolist(), motors.tolist(), strict=True)
        if _cp is None:  # pragma: no cover
            for slot, p, v, row in rows:
                targets[slot].position, targets[slot].velocity = tuple(p), tuple(v)
                for k, motor in enumerate(motor_ptrs[slot]):
                    motor.max_force, motor.rate = row[2 * k], row[2 * k + 1]
            return
        set_p, set_v = _cp.cpBodySetPosition, _cp.cpBodySetVelocity
        set_force, set_rate = _cp.cpConstraintSetMaxForce, _cp.cpSimpleMotorSetRate
        for (slot, p, v, row), new_rates in zip(rows, fresh, strict=True):
            set_p(targets[slot], p)
            set_v(targets[slot], v)
            m = motor_ptrs[slot]
            set_force(m[0], row[0])
            set_force(m[1], row[2])
            set_force(m[2], row[4])
            set_force(m[3], row[6])
            set_force(m[4], row[8])
            set_force(m[5], row[10])
            if new_rates:
                set_rate(m[0], row[1])
                set_rate(m[1], row[3])
                set_rate(m[2], row[5])
                set_rate(m[3], row[7])
                set_rate(m[4], row[9])
                set_rate(m[5], row[11])

    def step(self, substeps: int, h: float, watch: Callable[[int], bool] | None = None) -> None:
        """``substeps`` physics sub-steps of ``h`` s for every robot at once.

        With ``watch``, it is called after each sub-step with the sub-steps done; once it
        returns True (nothing left to watch) the remaining sub-steps run without it, each
        partition's in its own thread (pymunk's C step releases the GIL).
        """
        if _cp is None:  # pragma: no cover - other pymunk builds: the public API, one partition after another
            for k in range(substeps):
                for space in self.spaces:
                    space.step(h)
                if watch is not None and watch(k + 1):
                    watch = None
            return
        for space in self.spaces:
            space._locked = True  # as RobotWorld.step: nothing is added or removed during a step
        try:
            k = 0
            while watch is not None and k < substeps:
                for space in self.spaces:
                    _cp.cpSpaceStep(space._space, h)
                k += 1
                if watch(k):
                    watch = None
            if k < substeps:
                self._step_partitions(substeps - k, h)
        finally:
            for space in self.spaces:
                space._locked = False

    def _step_partitions(self, count: int, h: float) -> None:
        """``count`` sub-steps of every partition: the first here, each other one in its worker's thread.

        Every started worker is waited for before anything is raised (no space is left stepping).
        """
        started = list(zip(self._workers, self.spaces[1:], strict=False))  # none after close(): all here
        for worker, space in started:
            worker.start(space._space, count, h)
        try:
            for space in [self.spaces[0], *self.spaces[1 + len(started) :]]:
                _substeps(space._space, count, h)
        finally:
            errors = [worker.wait() for worker, _ in started]
        for error in errors:
            if error is not None:
                raise error


def _substeps(cp_space: object, count: int, h: float) -> None:
    """``count`` C sub-steps of ``h`` s of one pymunk space, without pymunk's Python bookkeeping."""
    step = _cp.cpSpaceStep
    for _ in range(count):
        step(cp_space, h)


class _PartitionWorker:
    """A thread that steps one partition's space when asked (a persistent thread: starting one costs more)."""

    def __init__(self) -> None:
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._done: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._serve, name="spacecapture-physics", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while (job := self._jobs.get()) is not None:
            try:
                _substeps(*job)
                self._done.put(None)
            except BaseException as exc:  # handed to the stepping thread, which raises it
                self._done.put(exc)

    def start(self, cp_space: object, count: int, h: float) -> None:
        self._jobs.put((cp_space, count, h))

    def wait(self) -> BaseException | None:
        """Block until the started job is done: None, or the exception it raised."""
        return self._done.get()

    def join(self) -> None:
        """Wait for the thread to end (after :meth:`release_all` asked it to)."""
        self._thread.join()

    @staticmethod
    def release_all(workers: list[_PartitionWorker]) -> None:
        """Ask ``workers``' threads to end, without waiting (``close``, or a space garbage-collected unclosed)."""
        for worker in workers:
            worker._jobs.put(None)
