"""The scripted policies, gathered from their modules (kept so ``baselines.policies`` imports keep working).

* :mod:`baselines.policy_base` — the SB3-style interface and the floors ``"zero"``, ``"random"``;
* :mod:`baselines.capture` — the shared estimation, planning and control loop of the capture policies;
* :mod:`baselines.cpc` — the paper's expert: ``"cpc-paper"`` as published, ``"cpc"`` with our additions;
* :mod:`baselines.classical` — ``"gjm"`` and ``"attitude-hold"``.
"""

from __future__ import annotations

from .capture import WARMUP_STEPS, CapturePolicy
from .classical import AttitudeHoldPolicy, GJMPolicy
from .cpc import ADDITIONS, CPCPolicy, PaperCPCPolicy
from .policy_base import Policy, RandomPolicy, ZeroPolicy

__all__ = [
    "ADDITIONS",
    "WARMUP_STEPS",
    "AttitudeHoldPolicy",
    "CPCPolicy",
    "CapturePolicy",
    "GJMPolicy",
    "PaperCPCPolicy",
    "Policy",
    "RandomPolicy",
    "ZeroPolicy",
]
