"""Ray, for ``spacecapture benchmark --backend ray`` and ``spacecapture sweep``: one job, the Ray session and its tasks.

* :func:`ray_session` — a local Ray (``ray.init(num_cpus=N)``, N the machine's
  CPUs unless given) or a connection to a cluster (``address``, e.g.
  ``HEAD:6379`` after ``ray start --head``, or ``auto`` on a cluster node).  A
  session already started by the caller is used as it is and left running.
* :func:`ray_map` — ``[fn(item) for item in items]`` with each call a Ray task of
  one CPU, results in the order of ``items``.  The work functions are the local
  backend's own (:func:`agents.benchmark._run_pair`), so both backends compute the
  same numbers.  Env ids registered in this process only (``gym.register`` in a
  script or a test) are registered in the workers too, the way a forked process
  pool inherits them.
* :func:`missing_ray` / :data:`RAY_INSTALL_HINT` — the usage error when ray is not
  installed.

On a cluster every node must have this package installed the same way (the
workers import ``agents`` and ``spacecapture_env``), and the paths a task writes
(the sweep's run folders) must be on a filesystem every node sees.

Imports ray only inside functions: the CLI is built without it.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

RAY_INSTALL_HINT = 'install the ray extra from the checkout: pip install -e ".[ray]"'


def missing_ray(what: str, tune: bool = False) -> str | None:
    """The usage error for ``what`` (e.g. ``--backend ray``) if ray (with Tune, for ``tune``) cannot be imported."""
    names = ["ray", "ray.tune"] if tune else ["ray"]
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a module set to None in sys.modules, or a broken parent package
            found = False
        if not found:
            return f"{what} needs {name}, which is not installed: {RAY_INSTALL_HINT}"
    if tune:
        try:
            import ray.tune  # noqa: F401  (Tune's own dependencies: pandas, pyarrow, ...)
        except ImportError as exc:
            return f"{what} needs ray[tune], which is not fully installed ({exc}): {RAY_INSTALL_HINT}"
    return None


def init_kwargs(address: str | None = None, num_cpus: int | None = None) -> dict[str, Any]:
    """``ray.init`` keywords: a cluster at ``address``, else a local Ray of ``num_cpus`` (default: the machine's)."""
    if address:
        if num_cpus is not None:
            raise ValueError("a Ray cluster's CPUs are its own: give --address or a local CPU count, not both")
        return {"address": address}
    cpus = (os.cpu_count() or 1) if num_cpus is None else int(num_cpus)
    if cpus < 1:
        raise ValueError(f"local Ray needs at least 1 CPU, got {cpus}")
    return {"num_cpus": cpus, "include_dashboard": False}


def _signal_handlers() -> dict[int, Any]:
    """The Python handlers of SIGINT, SIGTERM and SIGUSR1 (main thread only: elsewhere none can be set)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    handlers = {}
    for name in ("SIGINT", "SIGTERM", "SIGUSR1"):
        number = getattr(signal, name, None)
        if number is not None and signal.getsignal(number) is not None:
            handlers[number] = signal.getsignal(number)
    return handlers


def _restore(handlers: dict[int, Any]) -> None:
    for number, handler in handlers.items():
        signal.signal(number, handler)


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[None]:
    """Within: a Ray session (see :func:`init_kwargs`); one this call started is shut down at the end.

    ``ray.init`` sets its own SIGTERM handler (a bare ``sys.exit``) and Tune its SIGINT one, and neither
    puts the previous one back: this process's handlers (the CLI's, which turn SIGTERM into an
    interrupt that cleans up) are restored after ``ray.init`` and again at the end.
    """
    import ray

    handlers = _signal_handlers()
    try:
        if ray.is_initialized():
            yield
            return
        ray.init(**init_kwargs(address, num_cpus))
        _restore(handlers)
        try:
            yield
        finally:
            ray.shutdown()
    finally:
        _restore(handlers)


def local_env_specs(env_ids: Iterable[str]) -> dict[str, Any]:
    """The gymnasium specs of ``env_ids`` as registered here (a worker registers those it lacks)."""
    import gymnasium as gym

    return {env_id: gym.spec(env_id) for env_id in dict.fromkeys(env_ids)}


def register_specs(specs: dict[str, Any]) -> None:
    """Register each spec of ``specs`` whose id is not registered here (after the package's own ids)."""
    import gymnasium as gym

    import spacecapture_env  # noqa: F401  (registers the package's ids first)

    for env_id, spec in specs.items():
        if env_id not in gym.registry:
            gym.registry[env_id] = spec


def _task(fn: Callable[[Any], Any], item: Any, specs: dict[str, Any]) -> Any:
    register_specs(specs)
    return fn(item)


def ray_map(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    num_cpus: int | None = None,
    address: str | None = None,
    env_ids: Iterable[str] = (),
) -> list[Any]:
    """``[fn(item) for item in items]``, each call a one-CPU Ray task, in a :func:`ray_session`.

    ``fn`` must be a module-level function (the workers import it by name);
    ``env_ids`` are the env ids the items use, registered in the workers if
    only this process knows them.
    """
    import ray

    specs = local_env_specs(env_ids)
    with ray_session(address, num_cpus):
        remote = ray.remote(num_cpus=1)(_task)
        return ray.get([remote.remote(fn, item, specs) for item in items])


__all__ = [
    "RAY_INSTALL_HINT",
    "init_kwargs",
    "local_env_specs",
    "missing_ray",
    "ray_map",
    "ray_session",
    "register_specs",
]
