"""Scripted policies for spacecapture: the paper's CP&C expert and classical baselines.

``make_policy(name, env, **keywords)`` builds one by name; every policy answers SB3's
``predict(observation, state=None, episode_start=None, deterministic=True)``.
``"cpc-paper"`` is the paper's method as published, ``"cpc"`` the same with our
additions (:data:`ADDITIONS`, each a keyword switch of both).
"""

from __future__ import annotations

import inspect
from typing import Any

from .classical import AttitudeHoldPolicy, GJMPolicy
from .cpc import ADDITIONS, CPCPolicy, PaperCPCPolicy
from .planning import Plan
from .policy_base import Policy, RandomPolicy, ZeroPolicy
from .robot_model import RobotKnowledge

POLICIES: dict[str, type[Policy]] = {
    "cpc": CPCPolicy,
    "cpc-paper": PaperCPCPolicy,
    "gjm": GJMPolicy,
    "attitude-hold": AttitudeHoldPolicy,
    "zero": ZeroPolicy,
    "random": RandomPolicy,
}


def policy_keywords(name: str) -> list[str]:
    """The keywords ``make_policy(name, env, ...)`` accepts."""
    cls = POLICIES[name]
    if issubclass(cls, CPCPolicy):
        return list(ADDITIONS)
    params = list(inspect.signature(cls.__init__).parameters.values())[2:]  # past self, knowledge
    return [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def make_policy(name: str, env: Any, **kwargs: Any) -> Policy:
    """Build the scripted policy ``name`` for ``env`` (reads only its robot configuration).

    ``ValueError`` for an unknown name, ``TypeError`` naming a keyword the policy does not take.
    """
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; choose one of {sorted(POLICIES)}")
    accepted = policy_keywords(name)
    for key in kwargs:
        if key not in accepted:
            raise TypeError(f"policy {name!r} takes no keyword {key!r}; it takes: {', '.join(accepted) or 'none'}")
    return POLICIES[name](RobotKnowledge.from_env(env), **kwargs)


__all__ = ["ADDITIONS", "POLICIES", "Plan", "Policy", "RobotKnowledge", "make_policy", "policy_keywords"]
