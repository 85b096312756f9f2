"""The reinforcement learning algorithms of the project: one table from rl_zoo3's name to the class and its kind.

Every module that needs to know an algorithm reads :data:`ALGORITHMS`:
``spacecapture train`` (:data:`TRAINABLE` are its ``--algo`` choices and
the hyper-parameter schema's algorithms), the checkpoints (:data:`OFF_POLICY`
runs save a replay buffer), the safe loader (which policy classes it rebuilds
by name, and which algorithm a zip's policy module means) and the evaluator
(:data:`RECURRENT` models carry an LSTM state through an episode).

Names are rl-baselines3-zoo's ``--algo`` names (``ppo_lstm`` is sb3-contrib's
``RecurrentPPO``), so a run folder, its sidecar and ``python -m rl_zoo3.train``
agree.  Classes are imported on first use: the table itself needs neither
Stable-Baselines3 nor sb3-contrib.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from typing import Any

SB3 = "stable_baselines3"
SB3_CONTRIB = "sb3_contrib"
CONTRIB_INSTALL_HINT = 'pip install sb3-contrib (part of the train extra: pip install -e ".[train]")'


@dataclasses.dataclass(frozen=True)
class Algorithm:
    """What the project knows of one algorithm (without importing it)."""

    name: str  # rl_zoo3's --algo name, used in config.yml, sidecars and agents/hyperparams/<name>.yml
    package: str  # the import name of the library that provides it
    class_name: str  # the class in that package
    off_policy: bool  # learns from a replay buffer, saved beside each checkpoint for --resume
    recurrent: bool  # keeps an LSTM state through an episode (predict's state and episode_start)
    # Policy aliases the safe loader rebuilds by name; the first is the default.  SAC's and TQC's
    # MultiInputPolicy reads a Dict observation (obs_mode="goal", with HER: agents/hyperparams/her.yml).
    policies: tuple[str, ...]
    policy_module: str  # module of those policies' class, as a zip's plain copy of the pickle names it
    trainable: bool = False  # a choice of spacecapture train (a schema and agents/hyperparams/<name>.yml)
    # "module:Class", a subclass of the default policy that computes the same numbers faster: training builds it
    # for the default alias and the safe loader rebuilds either class as it (agents/lstm_policy.py says why).
    fast_policy: str = ""
    behaviour_cloning: bool = False  # agents.bc.pretrain knows its actor (--bc-demos)

    @property
    def default_policy(self) -> str:
        return self.policies[0]

    @property
    def policy_modules(self) -> tuple[str, ...]:
        """Modules a saved zip's policy class may come from: its library's, and the fast policy's if any."""
        return (self.policy_module, self.fast_policy.split(":")[0]) if self.fast_policy else (self.policy_module,)


_SPECS = (
    Algorithm(
        name="ppo", package=SB3, class_name="PPO", off_policy=False, recurrent=False, policies=("MlpPolicy",),
        policy_module="stable_baselines3.common.policies", trainable=True, behaviour_cloning=True,
    ),
    Algorithm(
        name="sac", package=SB3, class_name="SAC", off_policy=True, recurrent=False,
        policies=("MlpPolicy", "MultiInputPolicy"),
        policy_module="stable_baselines3.sac.policies", trainable=True, behaviour_cloning=True,
    ),
    Algorithm(
        name="td3", package=SB3, class_name="TD3", off_policy=True, recurrent=False, policies=("MlpPolicy",),
        policy_module="stable_baselines3.td3.policies", trainable=True, behaviour_cloning=True,
    ),
    Algorithm(
        name="tqc", package=SB3_CONTRIB, class_name="TQC", off_policy=True, recurrent=False,
        policies=("MlpPolicy", "MultiInputPolicy"),
        policy_module="sb3_contrib.tqc.policies", trainable=True,
    ),
    Algorithm(
        name="ppo_lstm", package=SB3_CONTRIB, class_name="RecurrentPPO", off_policy=False, recurrent=True,
        policies=("MlpLstmPolicy",), policy_module="sb3_contrib.common.recurrent.policies", trainable=True,
        fast_policy="agents.lstm_policy:SegmentedLstmPolicy",
    ),
    # Loadable for evaluation only (models trained elsewhere): no schema, no hyper-parameter file.
    Algorithm(
        name="a2c", package=SB3, class_name="A2C", off_policy=False, recurrent=False, policies=("MlpPolicy",),
        policy_module="stable_baselines3.common.policies",
    ),
    Algorithm(
        name="ddpg", package=SB3, class_name="DDPG", off_policy=True, recurrent=False, policies=("MlpPolicy",),
        policy_module="stable_baselines3.td3.policies",
    ),
)  # fmt: skip
ALGORITHMS: dict[str, Algorithm] = {spec.name: spec for spec in _SPECS}
ALGORITHM_NAMES = tuple(ALGORITHMS)
TRAINABLE = tuple(name for name, spec in ALGORITHMS.items() if spec.trainable)
OFF_POLICY = tuple(name for name, spec in ALGORITHMS.items() if spec.off_policy)
RECURRENT = tuple(name for name, spec in ALGORITHMS.items() if spec.recurrent)
BEHAVIOUR_CLONING = tuple(name for name, spec in ALGORITHMS.items() if spec.behaviour_cloning)
# Tried in turn when neither a sidecar nor the zip's policy module names the algorithm: the ones runs write.
TRY_ORDER = TRAINABLE


def algorithm(name: Any, choices: tuple[str, ...] = ALGORITHM_NAMES, field: str = "algo") -> Algorithm:
    """The :class:`Algorithm` called ``name``; ``ValueError`` naming ``field`` unless it is one of ``choices``."""
    if not isinstance(name, str) or name not in choices:
        raise ValueError(f"{field} must be one of {list(choices)}, got {name!r}")
    return ALGORITHMS[name]


def _import(package: str) -> Any:
    try:
        return importlib.import_module(package)
    except ImportError as exc:
        if package == SB3:
            from .run_checks import TRAIN_INSTALL_HINT

            hint = TRAIN_INSTALL_HINT
        else:
            hint = CONTRIB_INSTALL_HINT
        raise ValueError(f"this algorithm needs {package.replace('_', '-')}, which is not installed: {hint}") from exc


def algorithm_class(name: str) -> Any:
    """The SB3 / sb3-contrib class of ``name``, imported now; ``ValueError`` if unknown or not installed."""
    spec = algorithm(name)
    _import(SB3)  # sb3-contrib builds on Stable-Baselines3: name the base library first when it is missing
    return getattr(_import(spec.package), spec.class_name)


def fast_policy_class(name: str) -> Any:
    """``name``'s :attr:`Algorithm.fast_policy` class, imported now; None if it has none."""
    spec = algorithm(name)
    if not spec.fast_policy:
        return None
    module, class_name = spec.fast_policy.split(":")
    return getattr(_import(module), class_name)


def training_policy(name: str, alias: str) -> Any:
    """The policy for ``name``'s constructor: the default alias's fast equivalent (if any), else ``alias`` itself."""
    fast = fast_policy_class(name)
    return fast if fast is not None and alias == algorithm(name).default_policy else alias


def algorithm_of_policy_module(module: str, data: Mapping[str, Any]) -> str | None:
    """The algorithm whose policies live in ``module`` (a saved zip's policy class); None if none or unsure.

    PPO and A2C share SB3's ``common.policies``: PPO's zip stores its
    ``clip_range``, A2C's does not.
    """
    names = [name for name, spec in ALGORITHMS.items() if module in spec.policy_modules]
    if set(names) == {"ppo", "a2c"}:
        return "ppo" if "clip_range" in data else "a2c"
    if set(names) == {"td3", "ddpg"}:
        return "td3"  # DDPG is TD3 with one critic and no policy delay (those are in its zip): it loads as TD3
    return names[0] if len(names) == 1 else None


__all__ = [
    "ALGORITHMS",
    "ALGORITHM_NAMES",
    "BEHAVIOUR_CLONING",
    "OFF_POLICY",
    "RECURRENT",
    "TRAINABLE",
    "TRY_ORDER",
    "Algorithm",
    "algorithm",
    "algorithm_class",
    "algorithm_of_policy_module",
    "fast_policy_class",
    "training_policy",
]
