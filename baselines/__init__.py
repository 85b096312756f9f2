"""Scripted policies for spacecapture: the paper's CP&C expert and classical baselines.

``make_policy(name, env)`` builds one by name; every policy answers SB3's
``predict(observation, state=None, episode_start=None, deterministic=True)``.
"""

from __future__ import annotations

from typing import Any

from .planning import Plan
from .policies import AttitudeHoldPolicy, CPCPolicy, GJMPolicy, Policy, RandomPolicy, ZeroPolicy
from .robot_model import RobotKnowledge

POLICIES: dict[str, type[Policy]] = {
    "cpc": CPCPolicy,
    "gjm": GJMPolicy,
    "attitude-hold": AttitudeHoldPolicy,
    "zero": ZeroPolicy,
    "random": RandomPolicy,
}


def make_policy(name: str, env: Any, **kwargs: Any) -> Policy:
    """Build the scripted policy ``name`` for ``env`` (reads only its robot configuration)."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; choose one of {sorted(POLICIES)}")
    return POLICIES[name](RobotKnowledge.from_env(env), **kwargs)


__all__ = ["POLICIES", "Plan", "Policy", "RobotKnowledge", "make_policy"]
